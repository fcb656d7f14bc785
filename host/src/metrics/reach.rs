//! What a robot with limits can do toward the target (rule O6 of
//! `docs/equations.md`): an upper bound on how far any robot can have
//! travelled by time t, and from it a lower bound on the CoM distance to
//! the target that no gains can beat. The acceptance test widens Theta2 by
//! that bound, so a flock whose robots cannot keep up with the target is
//! judged against the target's lead it cannot help, not against the
//! paper's ideal robots.

use crate::sim::RunSpec;

/// The limits that bound a robot's travel: its speed (the world's limit,
/// rule R3, or the speed rule S12 keeps it to within sight), its
/// acceleration (rule R1) and its actuator's lag (rule R2). Infinite where
/// the robot has no limit: the paper's robot reaches anywhere at once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    /// Largest speed, or infinity.
    speed: f64,
    /// Largest acceleration, or infinity.
    accel: f64,
    /// The actuator's time constant, or 0.
    lag: f64,
}

impl Reach {
    /// A robot without limits (the paper's): the allowance is always 0.
    pub const UNLIMITED: Self = Self { speed: f64::INFINITY, accel: f64::INFINITY, lag: 0.0 };

    /// The reach of the robots `spec` simulates (rule O6): the world's speed
    /// limit, and where the filter keeps a robot within sight (rule S12)
    /// the speed that rule keeps it to (`SafetyFilter::sight_speed`) plus
    /// one period of full acceleration (the rule acts along the velocity,
    /// and a period's command across it may add speed before the next
    /// takes it back); the acceleration limit and the lag.
    pub fn of(spec: &RunSpec) -> Self {
        let robot = spec.robot.get();
        let accel = robot.max_accel.map_or(f64::INFINITY, f64::from);
        let mut speed = robot.max_speed.map_or(f64::INFINITY, f64::from);
        let filter = spec.safety_filter().ok().flatten();
        let sight = filter.and_then(|f| match spec.scenario.dimension {
            3 => f.sight_speed::<3>(),
            _ => f.sight_speed::<2>(),
        });
        if let Some(sight) = sight {
            speed = speed.min(f64::from(sight) + accel * spec.dt);
        }
        let lag = robot.actuator_lag.map_or(0.0, f64::from);
        Self { speed, accel, lag }
    }

    /// The top speed (infinite where the robot has no limit).
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Whether the robot has no limit on its travel.
    pub fn is_unlimited(&self) -> bool {
        self.speed == f64::INFINITY && self.accel == f64::INFINITY
    }

    /// The largest speed a robot at rest at time 0 can have at time t:
    /// min(speed, max-accel (t - tau (1 - exp(-t / tau)))), the acceleration
    /// reaching max-accel through the lag (|a(t)| <= max-accel (1 - exp(-t / tau))).
    pub fn speed_at(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        if self.accel == f64::INFINITY {
            return self.speed;
        }
        let ramp = if self.lag > 0.0 { t - self.lag * (-(-t / self.lag).exp_m1()) } else { t };
        self.speed.min(self.accel * ramp)
    }

    /// The top speed of a target on `path` against this reach's, where the
    /// target outruns it: `Some((target, robot))` when no flock of these
    /// robots can keep up with the target at its fastest.
    pub fn outrun_by(&self, spec: &RunSpec) -> Option<(f64, f64)> {
        let target = target_top_speed(&spec.scenario.target);
        (target > self.speed).then_some((target, self.speed))
    }
}

/// The target's largest speed along its path.
pub fn target_top_speed(path: &flocktune_shared::scenario::TargetPath) -> f64 {
    use flocktune_shared::scenario::TargetPath;
    let norm = |v: &[f32]| v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
    match path {
        TargetPath::Sine { speed, amplitude, omega, .. } => {
            f64::from(*speed).hypot(f64::from(*amplitude) * f64::from(*omega))
        }
        TargetPath::Line { velocity, .. } => norm(velocity),
        TargetPath::Circle { radius, omega, .. } => (f64::from(*radius) * f64::from(*omega)).abs(),
        TargetPath::Waypoints { points, speed } => {
            if points.len() > 1 {
                f64::from(*speed)
            } else {
                0.0
            }
        }
    }
}

/// The allowance of one run (rule O6), step by step: the CoM at the start,
/// and how far a robot can have travelled since.
#[derive(Clone, Debug)]
pub struct Allowance {
    reach: Reach,
    start: Option<Vec<f64>>,
    travelled: f64,
    last_t: f64,
}

impl Allowance {
    /// For robots of `reach`, at rest at the start.
    pub fn new(reach: Reach) -> Self {
        Self { reach, start: None, travelled: 0.0, last_t: 0.0 }
    }

    /// Advances to a step at time `t` with the CoM `com` and the target at
    /// `target` (the first step seen is the start): returns the bound
    /// max(0, ||q_t(k) - qbar(0)|| - s(t)) on the CoM distance, s(t) the
    /// travel bound (the upper sum of [`Reach::speed_at`] over the steps:
    /// the bound only grows), and whether the step counts for acceptance:
    /// once the bound is 0 (the target within reach) or a robot could be at
    /// its top speed, so that a flock that set off late or slowly cannot
    /// pass on the lead the target had at the start.
    pub fn observe(&mut self, t: f64, com: &[f64], target: &[f64]) -> (f64, bool) {
        if self.reach.is_unlimited() {
            return (0.0, true);
        }
        let start = self.start.get_or_insert_with(|| com.to_vec());
        if t > self.last_t {
            self.travelled += (t - self.last_t) * self.reach.speed_at(t);
            self.last_t = t;
        }
        let lead = start.iter().zip(target).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        let bound = (lead - self.travelled).max(0.0);
        (bound, bound == 0.0 || self.reach.speed_at(t) >= self.reach.speed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_speed_bound_ramps_through_the_lag_and_stops_at_the_limit() {
        let reach = Reach { speed: 60.0, accel: 100.0, lag: 0.05 };
        assert_eq!(reach.speed_at(0.0), 0.0);
        // Without lag 100 t; with lag 100 (t - 0.05 (1 - e^(-t/0.05))): less.
        let t = 0.1;
        let expected = 100.0 * (t - 0.05 * (1.0 - (-2.0f64).exp()));
        assert!((reach.speed_at(t) - expected).abs() < 1e-12);
        assert!(reach.speed_at(t) < 100.0 * t);
        assert_eq!(reach.speed_at(5.0), 60.0);
        let unlagged = Reach { lag: 0.0, ..reach };
        assert!((unlagged.speed_at(0.2) - 20.0).abs() < 1e-12);
    }

    #[test]
    fn an_unlimited_robot_has_no_allowance_and_every_step_counts() {
        let mut a = Allowance::new(Reach::UNLIMITED);
        assert_eq!(a.observe(0.0, &[0.0, 0.0], &[100.0, 0.0]), (0.0, true));
        assert_eq!(a.observe(0.02, &[0.0, 0.0], &[100.0, 0.0]), (0.0, true));
    }

    #[test]
    fn the_allowance_is_the_lead_no_robot_can_close() {
        let reach = Reach { speed: 10.0, accel: f64::INFINITY, lag: 0.0 };
        let mut a = Allowance::new(reach);
        assert_eq!(a.observe(0.0, &[0.0, 0.0], &[100.0, 0.0]), (100.0, false));
        // After 1 s at 10 per second, a target standing at 100 is 90 away at
        // least; the robot could be at its top speed, so the step counts.
        let (bound, counts) = a.observe(1.0, &[3.0, 0.0], &[100.0, 0.0]);
        assert!((bound - 90.0).abs() < 1e-12 && counts);
        // Within reach, no allowance.
        let (bound, _) = a.observe(20.0, &[99.0, 0.0], &[100.0, 0.0]);
        assert_eq!(bound, 0.0);
    }
}
