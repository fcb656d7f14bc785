//! The robots' actuators in the world (`docs/robot-model.md`, rules R1 and
//! R2): the commanded acceleration saturated to the robot's limit, then
//! reached through a first-order lag.

use super::spec::widen;
use super::target::WorldVector;
use flocktune_shared::robot::ValidRobot;

/// Every robot's actuator state: the acceleration it applies now.
#[derive(Clone, Debug)]
pub struct Actuators<const D: usize> {
    max_accel: Option<f64>,
    /// The lag's blend over one period, 1 - exp(-dt / tau) (1: no lag).
    blend: f64,
    applied: Vec<WorldVector<D>>,
}

impl<const D: usize> Actuators<D> {
    /// `n` robots' actuators, at rest, for `robot` and controller period `dt`.
    pub fn new(robot: ValidRobot, dt: f64, n: usize) -> Self {
        let r = robot.get();
        let blend = r.actuator_lag.map_or(1.0, |tau| -(-dt / widen(tau)).exp_m1());
        Self { max_accel: r.max_accel.map(widen), blend, applied: vec![WorldVector::<D>::zeros(); n] }
    }

    /// Robot `i`'s applied acceleration after a period under `command`;
    /// whether the command exceeded the limit (rule R1: ||u|| is scaled back
    /// to `max_accel`; rule R2: a += (1 - exp(-dt / tau)) (u - a), the exact
    /// response of a' = (u - a) / tau to u held over dt).
    #[inline]
    pub fn actuate(&mut self, i: usize, command: &WorldVector<D>) -> (WorldVector<D>, bool) {
        let mut u = *command;
        let mut saturated = false;
        if let Some(max) = self.max_accel {
            let n = u.norm();
            if n > max {
                u *= max / n;
                saturated = true;
            }
        }
        let a = &mut self.applied[i];
        if self.blend == 1.0 {
            *a = u;
        } else {
            *a += (u - *a) * self.blend;
        }
        (*a, saturated)
    }

    /// The accelerations applied in the last period.
    pub fn applied(&self) -> &[WorldVector<D>] {
        &self.applied
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flocktune_shared::RobotModel;

    #[test]
    fn saturation_then_lag() {
        let robot = RobotModel { max_accel: Some(10.0), actuator_lag: Some(0.1), ..RobotModel::PAPER };
        let mut act = Actuators::<2>::new(robot.validate().unwrap(), 0.1, 1);
        let (a, saturated) = act.actuate(0, &WorldVector::<2>::new(30.0, 40.0));
        // Limited to (6, 8), then 1 - e^-1 of the way there from rest.
        let blend = 1.0 - (-1f64).exp();
        assert!(saturated && (a - WorldVector::<2>::new(6.0, 8.0) * blend).norm() < 1e-12, "{a}");
        let (b, saturated) = act.actuate(0, &WorldVector::<2>::new(6.0, 8.0));
        assert!(!saturated && b.norm() < 10.0 && b.norm() > a.norm());
        let mut ideal = Actuators::<2>::new(RobotModel::PAPER.validate().unwrap(), 0.1, 1);
        let u = WorldVector::<2>::new(3e5, -1.0);
        assert_eq!(ideal.actuate(0, &u), (u, false));
    }
}
