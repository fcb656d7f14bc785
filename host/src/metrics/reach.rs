//! What a robot with limits can do toward the target (rule O6 of
//! `docs/equations.md`): an upper bound on how far any robot can have
//! travelled by time t, and from it a lower bound on the CoM distance to
//! the target that no gains can beat. The acceptance test widens Theta2 by
//! that bound, so a flock whose robots cannot keep up with the target is
//! judged against the target's lead it cannot help, not against the
//! paper's ideal robots.

use crate::sim::spec::widen;
use crate::sim::target::target_position;
use crate::sim::{Integrator, RunSpec};

/// The limits that bound a robot's travel: its speed (the world's limit,
/// rule R3, or the speed rule S12 keeps it to within sight), its
/// acceleration (rule R1) and, under the exact motion, its actuator's lag
/// (rule R2). Infinite where the robot has no limit: the paper's robot
/// reaches anywhere at once.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach {
    /// Largest speed, or infinity.
    speed: f64,
    /// Largest acceleration, or infinity.
    accel: f64,
    /// The actuator's time constant where the motion integrates it within
    /// the period (rule U4), else 0.
    lag: f64,
    /// The period dt and the last step the acceptance test counts (Kd - 1).
    dt: f64,
    last_step: u32,
    /// Where the target is at that step, in the run's dimension.
    last_target: Vec<f64>,
}

impl Reach {
    /// A robot without limits (the paper's): the allowance is always 0.
    pub const UNLIMITED: Self = Self {
        speed: f64::INFINITY,
        accel: f64::INFINITY,
        lag: 0.0,
        dt: 0.0,
        last_step: 0,
        last_target: Vec::new(),
    };

    /// The reach of the robots `spec` simulates (rule O6): the world's speed
    /// limit, and where the filter keeps a robot within sight (rule S12)
    /// the speed that rule keeps it to (`SafetyFilter::sight_speed`) plus
    /// one period of full acceleration (the rule acts along the velocity,
    /// and a period's command across it may add speed before the next
    /// takes it back); the acceleration limit; the lag under the exact
    /// motion only (the paper's and the symplectic update apply the
    /// period's blended acceleration over the whole period).
    pub fn of(spec: &RunSpec) -> Self {
        let robot = spec.robot.get();
        let accel = robot.max_accel.map_or(f64::INFINITY, widen);
        let mut speed = robot.max_speed.map_or(f64::INFINITY, widen);
        let filter = spec.safety_filter().ok().flatten();
        let sight = filter.and_then(|f| match spec.scenario.dimension {
            3 => f.sight_speed::<3>(),
            _ => f.sight_speed::<2>(),
        });
        if let Some(sight) = sight {
            speed = speed.min(widen(sight) + accel * spec.dt);
        }
        let lag = match spec.integrator {
            Integrator::Exact => robot.actuator_lag.map_or(0.0, widen),
            _ => 0.0,
        };
        let last_step = spec.steps.saturating_sub(1);
        let t = f64::from(last_step) * spec.dt;
        let last_target = match spec.scenario.dimension {
            3 => target_position::<3>(&spec.scenario.target, t).as_slice().to_vec(),
            _ => target_position::<2>(&spec.scenario.target, t).as_slice().to_vec(),
        };
        Self { speed, accel, lag, dt: spec.dt, last_step, last_target }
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
        let ramp = if self.lag > 0.0 { (t + self.lag * (-t / self.lag).exp_m1()).max(0.0) } else { t };
        self.speed.min(self.accel * ramp)
    }

    /// The travel bound s(k) at step k: the upper sum of
    /// [`Reach::speed_at`] over the periods up to it (rule O6).
    pub fn travel(&self, k: u32) -> f64 {
        (1..=k).map(|j| self.dt * self.speed_at(f64::from(j) * self.dt)).sum()
    }

    /// The target's top speed in `spec` against this reach's, where the
    /// target is the faster: `Some((target, robot))`, and no flock of these
    /// robots keeps up with the target at its fastest.
    pub fn outrun_by(&self, spec: &RunSpec) -> Option<(f64, f64)> {
        let target = target_top_speed(&spec.scenario.target);
        (target > self.speed).then_some((target, self.speed))
    }
}

/// The target's largest speed along its path (0 for waypoints that do not move it).
pub fn target_top_speed(path: &flocktune_shared::scenario::TargetPath) -> f64 {
    use flocktune_shared::scenario::TargetPath;
    let norm = |v: &[f32]| v.iter().map(|x| widen(*x).powi(2)).sum::<f64>().sqrt();
    match path {
        TargetPath::Sine { speed, amplitude, omega, .. } => {
            widen(*speed).hypot(widen(*amplitude) * widen(*omega))
        }
        TargetPath::Line { velocity, .. } => norm(velocity),
        TargetPath::Circle { radius, omega, .. } => (widen(*radius) * widen(*omega)).abs(),
        TargetPath::Waypoints { points, speed } => {
            if points.windows(2).any(|w| w[0] != w[1]) {
                widen(*speed)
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
    /// Whether a robot could reach the target by the last counted step:
    /// then the paper's test holds unchanged (no allowance, every step counts).
    within_reach: bool,
    travelled: f64,
    last_t: f64,
}

impl Allowance {
    /// For robots of `reach`, at rest at the start.
    pub fn new(reach: Reach) -> Self {
        let within_reach = reach.is_unlimited();
        Self { reach, start: None, within_reach, travelled: 0.0, last_t: 0.0 }
    }

    /// Advances to a step at time `t` with the CoM `com` and the target at
    /// `target` (the first step seen is the start): returns the bound
    /// max(0, ||q_t(k) - qbar(0)|| - s(t)) on the CoM distance, s(t) the
    /// travel bound (the upper sum of [`Reach::speed_at`] over the steps),
    /// and whether the step counts for acceptance. Where a robot could
    /// reach the target's position at the last counted step (the target
    /// is within the robots' reach in the run), the paper's test stands:
    /// bound 0, every step counts. Otherwise a step counts once a robot
    /// could be at its top speed, so that a flock that set off late or
    /// slowly cannot pass on the lead the target had at the start.
    pub fn observe(&mut self, t: f64, com: &[f64], target: &[f64]) -> (f64, bool) {
        if self.within_reach {
            return (0.0, true);
        }
        let start = match &self.start {
            Some(start) => start,
            None => {
                let reach = &self.reach;
                let last_lead = distance(com, &reach.last_target);
                self.within_reach = last_lead <= reach.travel(reach.last_step);
                if self.within_reach {
                    return (0.0, true);
                }
                self.start.insert(com.to_vec())
            }
        };
        if t > self.last_t {
            self.travelled += (t - self.last_t) * self.reach.speed_at(t);
            self.last_t = t;
        }
        let bound = (distance(start, target) - self.travelled).max(0.0);
        (bound, bound == 0.0 || self.reach.speed_at(t) >= self.reach.speed)
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reach(speed: f64, accel: f64, lag: f64, last_step: u32) -> Reach {
        Reach { speed, accel, lag, dt: 1.0, last_step, last_target: vec![100.0, 0.0] }
    }

    #[test]
    fn the_speed_bound_ramps_through_the_lag_and_stops_at_the_limit() {
        let lagged = reach(60.0, 100.0, 0.05, 1);
        assert_eq!(lagged.speed_at(0.0), 0.0);
        // Without lag 100 t; with lag 100 (t - 0.05 (1 - e^(-t/0.05))): less.
        let t = 0.1;
        let expected = 100.0 * (t - 0.05 * (1.0 - (-2.0f64).exp()));
        assert!((lagged.speed_at(t) - expected).abs() < 1e-12);
        assert!(lagged.speed_at(t) < 100.0 * t);
        assert!(lagged.speed_at(1e-9) >= 0.0);
        assert_eq!(lagged.speed_at(5.0), 60.0);
        let unlagged = reach(60.0, 100.0, 0.0, 1);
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
        // 10 per second for 5 s cannot reach a target standing at 100.
        let mut a = Allowance::new(reach(10.0, f64::INFINITY, 0.0, 5));
        assert_eq!(a.observe(0.0, &[0.0, 0.0], &[100.0, 0.0]), (100.0, false));
        // After 1 s, it is 90 away at least; the robot could be at its top
        // speed, so the step counts.
        let (bound, counts) = a.observe(1.0, &[3.0, 0.0], &[100.0, 0.0]);
        assert!((bound - 90.0).abs() < 1e-12 && counts);
        let (bound, _) = a.observe(5.0, &[40.0, 0.0], &[100.0, 0.0]);
        assert!((bound - 50.0).abs() < 1e-12);
    }

    #[test]
    fn a_target_within_reach_in_the_run_keeps_the_papers_test() {
        // 20 s at 10 per second reach the target at 100: no allowance at
        // any step, every step counts, as for the paper's robot.
        let mut a = Allowance::new(reach(10.0, f64::INFINITY, 0.0, 20));
        assert_eq!(a.observe(0.0, &[0.0, 0.0], &[100.0, 0.0]), (0.0, true));
        assert_eq!(a.observe(1.0, &[0.0, 0.0], &[100.0, 0.0]), (0.0, true));
    }

    #[test]
    fn waypoints_that_do_not_move_the_target_give_it_no_speed() {
        use flocktune_shared::scenario::{Point, TargetPath};
        let p = |x: f32| Point::from_slice(&[x, 0.0]).unwrap();
        let still = TargetPath::Waypoints { points: [p(1.0), p(1.0)].into_iter().collect(), speed: 5.0 };
        assert_eq!(target_top_speed(&still), 0.0);
        let moving = TargetPath::Waypoints { points: [p(1.0), p(2.0)].into_iter().collect(), speed: 5.0 };
        assert_eq!(target_top_speed(&moving), 5.0);
    }
}
