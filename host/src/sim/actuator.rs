//! The robots' actuators in the world (`docs/robot-model.md`, rules R1 and
//! R2): the commanded acceleration saturated to the robot's limit, then
//! reached through a first-order lag.

use super::spec::widen;
use super::target::WorldVector;
use flocktune_shared::robot::ValidRobot;

/// How a robot's actuators respond over one controller period; each
/// robot's state is the acceleration it applies now, kept by the caller.
#[derive(Clone, Copy, Debug)]
pub struct Actuator {
    max_accel: Option<f64>,
    /// The lag's time constant, if any.
    lag: Option<f64>,
    /// The lag's blend over one period, 1 - exp(-dt / tau) (1: no lag).
    blend: f64,
}

impl Actuator {
    /// The actuators of `robot` at controller period `dt`.
    pub fn new(robot: ValidRobot, dt: f64) -> Self {
        let r = robot.get();
        let blend = r.actuator_lag.map_or(1.0, |tau| -(-dt / widen(tau)).exp_m1());
        Self { max_accel: r.max_accel.map(widen), lag: r.actuator_lag.map(widen), blend }
    }

    /// The lag's blend over one period, 1 - exp(-dt / tau) (1: no lag).
    pub const fn blend(&self) -> f64 {
        self.blend
    }

    /// The acceleration limit, if any.
    pub const fn max_accel(&self) -> Option<f64> {
        self.max_accel
    }

    /// The lag's time constant tau, if the actuators have one.
    pub const fn lag(&self) -> Option<f64> {
        self.lag
    }

    /// `command` scaled back to the acceleration limit (rule R1), with
    /// whether it was longer.
    #[inline]
    pub fn saturate<const D: usize>(&self, command: &WorldVector<D>) -> (WorldVector<D>, bool) {
        let mut u = *command;
        if let Some(max) = self.max_accel {
            let n = u.norm();
            if n > max {
                u *= max / n;
                return (u, true);
            }
        }
        (u, false)
    }

    /// Updates a robot's applied acceleration `a` over a period under
    /// `command` and returns it, with whether the command exceeded the
    /// limit (rule R1: ||u|| is scaled back to `max_accel`; rule R2: a +=
    /// (1 - exp(-dt / tau)) (u - a), the exact response of a' = (u - a) /
    /// tau to u held over dt).
    #[inline]
    pub fn actuate<const D: usize>(
        &self,
        a: &mut WorldVector<D>,
        command: &WorldVector<D>,
    ) -> (WorldVector<D>, bool) {
        let (u, saturated) = self.saturate(command);
        if self.blend == 1.0 {
            *a = u;
        } else {
            *a += (u - *a) * self.blend;
        }
        (*a, saturated)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flocktune_shared::RobotModel;

    #[test]
    fn saturation_then_lag() {
        let robot = RobotModel { max_accel: Some(10.0), actuator_lag: Some(0.1), ..RobotModel::PAPER };
        let act = Actuator::new(robot.validate().unwrap(), 0.1);
        let mut applied = WorldVector::<2>::zeros();
        let (a, saturated) = act.actuate(&mut applied, &WorldVector::<2>::new(30.0, 40.0));
        // Limited to (6, 8), then 1 - e^-1 of the way there from rest.
        let blend = 1.0 - (-1f64).exp();
        assert!(saturated && (a - WorldVector::<2>::new(6.0, 8.0) * blend).norm() < 1e-12, "{a}");
        let (b, saturated) = act.actuate(&mut applied, &WorldVector::<2>::new(6.0, 8.0));
        assert!(!saturated && b.norm() < 10.0 && b.norm() > a.norm());
        let ideal = Actuator::new(RobotModel::PAPER.validate().unwrap(), 0.1);
        let u = WorldVector::<2>::new(3e5, -1.0);
        assert_eq!(ideal.actuate(&mut WorldVector::<2>::zeros(), &u), (u, false));
    }
}
