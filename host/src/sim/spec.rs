//! What a run is: a validated scenario, parameters, gains, flock size,
//! steps, dt, integrator, target term, start and robot radius.

use super::faults::{Faults, FaultsError};
use super::integrator::{Integrator, MAX_SUBSTEPS};
use super::layout::Layout;
use super::target::{target_position, target_velocity};
use crate::limits::{MAX_DELAYED_STATES, MAX_REMEMBERING_ROBOTS};
pub use flocktune_firmware::control::safety::sampled::Cooperation;
use flocktune_firmware::control::safety::sampled::World;
use flocktune_firmware::control::safety::{SafetyError, SafetyFilter};
use flocktune_firmware::TargetTerm;
use flocktune_shared::robot::{Disturbance, DisturbanceError, SafetySettings, ValidRobot};
use flocktune_shared::scenario::{Scenario, MAX_AGENTS, MAX_COORDINATE, MAX_DT, MAX_STEPS, MIN_DT};
use flocktune_shared::{ValidGains, ValidParams};
use std::fmt;

/// Everything a run needs; [`RunSpec::check`] validates what the types do not.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// The scenario (validated).
    pub scenario: Scenario,
    /// Flocking parameters.
    pub params: ValidParams,
    /// Gains.
    pub gains: ValidGains,
    /// Flock size n, 1 to [`MAX_AGENTS`].
    pub agents: usize,
    /// Iterations Kd, 1 to [`MAX_STEPS`].
    pub steps: u32,
    /// Controller period dt, in (0, [`MAX_DT`]].
    pub dt: f64,
    /// Integrator.
    pub integrator: Integrator,
    /// Target term of the control law.
    pub target_term: TargetTerm,
    /// Seed of the random start.
    pub seed: u64,
    /// Start positions overriding the random ones (one per robot).
    pub initial_positions: Option<Layout>,
    /// The robots' body and actuators (radius, speed and acceleration
    /// limits, actuator lag).
    pub robot: ValidRobot,
    /// The robots' sensing noise, delay and loss.
    pub disturbance: Disturbance,
    /// The on-board safety filter every robot runs, if any.
    pub safety: Option<SafetySettings>,
    /// Which barriers the filter imposes.
    pub barriers: Barriers,
    /// What sampled barriers count on neighbours to do (rule S11).
    pub cooperation: Cooperation,
    /// The distance within which sampled barriers keep each robot's speed
    /// one it can stop from (rule S12; [`RunSpec::sensing_range`] is what
    /// `--keep-within-sight` takes), or none: not kept.
    pub sight: Option<f32>,
    /// Robots that die or run without the filter during the run.
    pub faults: Faults,
}

/// Why a run cannot start.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SpecError {
    /// The flock has no robots.
    NoAgents,
    /// The flock has more than [`MAX_AGENTS`] robots.
    TooManyAgents(usize),
    /// The run has no steps.
    NoSteps,
    /// The run has more than [`MAX_STEPS`] steps.
    TooManySteps(u32),
    /// dt is not a positive finite number.
    Dt,
    /// dt exceeds [`MAX_DT`].
    DtTooLarge,
    /// dt is below [`MIN_DT`]: robots could not move in the resolution of
    /// their positions, and every measure of the run would be degenerate.
    DtTooSmall,
    /// The disturbance model is invalid.
    Disturbance(DisturbanceError),
    /// Twice the robot radius exceeds the sensing range r: contacts are
    /// found among the pairs within r, so they would be missed.
    RobotTooLarge {
        /// The radius.
        radius: f32,
        /// The sensing range r.
        range: f32,
    },
    /// The safety filter cannot run for this robot (no acceleration limit)
    /// or its settings are invalid.
    Safety(SafetyError),
    /// The faults' shares are invalid.
    Faults(FaultsError),
    /// Robots run without the filter in a run whose robots run none.
    UnfilteredWithoutFilter,
    /// Faults in a run of robots controlled elsewhere (hardware in the loop).
    FaultsOfRemoteRobots,
    /// The position noise exceeds the sensing range r.
    NoiseTooLarge {
        /// The noise's standard deviation.
        sigma: f32,
        /// The sensing range r.
        range: f32,
    },
    /// Bodies are to start apart but the spawn box is too crowded for it:
    /// the bodies would cover more than [`super::layout::MAX_APART_COVERAGE`]
    /// of it (2-D; a tenth of its volume in 3-D).
    CrowdedStart {
        /// The fraction of the box the bodies would cover.
        coverage: f64,
        /// The largest fraction allowed in this dimension.
        limit: f64,
    },
    /// Sampled barriers in a world that loses messages for more than
    /// [`MAX_REMEMBERING_ROBOTS`] robots, each remembering its neighbours
    /// (rule S13).
    TooManyRemembering(usize),
    /// The sensing delay would keep more than [`MAX_DELAYED_STATES`] robot states.
    DelayTooLong {
        /// Periods of delay.
        delay: u32,
        /// Robots.
        agents: usize,
    },
    /// Sub-steps outside 1 to [`MAX_SUBSTEPS`].
    Substeps(u32),
    /// The scenario's dimension differs from the simulation's.
    Dimension {
        /// The scenario's.
        scenario: u8,
        /// The simulation's.
        simulation: usize,
    },
    /// `initial_positions` has the wrong number of rows.
    InitialRows {
        /// Rows needed (the flock size).
        expected: usize,
        /// Rows given.
        found: usize,
    },
    /// A start position has the wrong number of coordinates.
    InitialColumns {
        /// The robot (0-based).
        robot: usize,
        /// Coordinates needed (the dimension).
        expected: usize,
        /// Coordinates given.
        found: usize,
    },
    /// A start position is NaN or infinite.
    InitialNotFinite {
        /// The robot (0-based).
        robot: usize,
    },
    /// A start coordinate exceeds [`MAX_COORDINATE`] in magnitude.
    InitialTooFar {
        /// The robot (0-based).
        robot: usize,
    },
    /// The target's path leaves the coordinate bound (or is not finite)
    /// during the run.
    TargetOutOfBounds {
        /// The first step at which it does.
        step: u32,
    },
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoAgents => f.write_str("a run needs at least one robot"),
            Self::TooManyAgents(n) => write!(f, "{n} robots: a run may have at most {MAX_AGENTS}"),
            Self::NoSteps => f.write_str("a run needs at least one step"),
            Self::TooManySteps(n) => write!(f, "{n} steps: a run may have at most {MAX_STEPS}"),
            Self::Dt => f.write_str("dt must be a positive finite number"),
            Self::DtTooLarge => write!(f, "dt may be at most {MAX_DT}"),
            Self::DtTooSmall => write!(f, "dt must be at least {MIN_DT:e}: shorter periods move nothing"),
            Self::Disturbance(e) => e.fmt(f),
            Self::RobotTooLarge { radius, range } => write!(
                f,
                "robot radius {radius}: contacts are detected among robots within the sensing range r = {range}, so the radius may be at most r / 2"
            ),
            Self::Safety(e) => e.fmt(f),
            Self::Faults(e) => e.fmt(f),
            Self::UnfilteredWithoutFilter => {
                f.write_str("--unfiltered needs a run whose robots run the safety filter (--safety-filter)")
            }
            Self::FaultsOfRemoteRobots => {
                f.write_str("robots controlled over a link cannot be made to die or run without their filter")
            }
            Self::CrowdedStart { coverage, limit } => write!(
                f,
                "robots cannot start apart: their bodies would cover {:.0} % of the spawn box (at most {:.0} %); \
                 give the spawn box more room, fewer robots or a smaller radius",
                100.0 * coverage,
                100.0 * limit
            ),
            Self::NoiseTooLarge { sigma, range } => write!(
                f,
                "position noise {sigma}: at most the sensing range r = {range} (noise wider than what a robot can sense)"
            ),
            Self::TooManyRemembering(n) => write!(
                f,
                "sampled barriers for {n} robots that lose messages, each remembering its neighbours' last ones: at most {MAX_REMEMBERING_ROBOTS} robots"
            ),
            Self::DelayTooLong { delay, agents } => write!(
                f,
                "a delay of {delay} periods for {agents} robots keeps {} past states; at most {MAX_DELAYED_STATES} are allowed",
                (u64::from(*delay) + 1) * *agents as u64
            ),
            Self::Substeps(n) => write!(f, "{n} sub-steps: between 1 and {MAX_SUBSTEPS} are allowed"),
            Self::Dimension { scenario, simulation } => {
                write!(f, "the scenario is {scenario}-D, the simulation {simulation}-D")
            }
            Self::InitialRows { expected, found } => {
                write!(f, "initial positions: {found} rows for a flock of {expected} robots")
            }
            Self::InitialColumns { robot, expected, found } => write!(
                f,
                "initial position of robot {robot}: {found} coordinates, the scenario is {expected}-D"
            ),
            Self::InitialNotFinite { robot } => {
                write!(f, "initial position of robot {robot}: not a finite number")
            }
            Self::InitialTooFar { robot } => write!(
                f,
                "initial position of robot {robot}: a coordinate exceeds {MAX_COORDINATE:e} in magnitude"
            ),
            Self::TargetOutOfBounds { step } => {
                write!(f, "the target's path leaves the coordinate bound {MAX_COORDINATE:e} at step {step}")
            }
        }
    }
}

impl std::error::Error for SpecError {}

/// A [`RunSpec`] that passed its check for one dimension, with the safety
/// filter the check built: the simulator takes nothing else, so no run
/// starts from a spec nobody checked, and no filter is dropped on the way.
#[derive(Clone, Copy, Debug)]
pub struct CheckedSpec<'a> {
    spec: &'a RunSpec,
    safety: Option<SafetyFilter>,
}

impl<'a> CheckedSpec<'a> {
    /// The spec.
    pub fn spec(&self) -> &'a RunSpec {
        self.spec
    }

    /// The safety filter every robot runs, if any.
    pub fn safety(&self) -> Option<SafetyFilter> {
        self.safety
    }
}

/// Which barriers a run's safety filter imposes (`docs/robot-model.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Barriers {
    /// Rules S1 and S2: continuous-time barriers on exact states, what gain
    /// blobs ask for.
    #[default]
    Continuous,
    /// Rules S5 to S9: barriers held at the next sample, derived for the
    /// run's period, update rule, robot lag and sensing disturbances.
    Sampled,
}

impl Barriers {
    /// The name used on the command line and in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Continuous => "continuous",
            Self::Sampled => "sampled",
        }
    }
}

impl std::ops::Deref for CheckedSpec<'_> {
    type Target = RunSpec;

    fn deref(&self) -> &RunSpec {
        self.spec
    }
}

impl RunSpec {
    /// A run of a validated `scenario` with `agents` robots and `gains`, and
    /// the defaults of `flocktune simulate`: the scenario's steps, dt and
    /// parameters, the paper's integrator and linear target term, seed 1, a
    /// random start, the scenario's robot and disturbances.
    pub fn new(scenario: Scenario, params: ValidParams, gains: ValidGains, agents: usize) -> Self {
        Self {
            params,
            gains,
            agents,
            steps: scenario.steps,
            dt: scenario.dt,
            // Rule R4: a robot with limits moves by its exact motion.
            integrator: Integrator::default_for(&scenario.robot()),
            target_term: TargetTerm::Linear,
            seed: 1,
            initial_positions: None,
            // The scenario passed validation, its robot with it.
            robot: scenario.robot().validate().unwrap_or(ValidRobot::PAPER),
            disturbance: scenario.disturbance,
            safety: None,
            barriers: Barriers::Continuous,
            cooperation: Cooperation::Shared,
            sight: None,
            faults: Faults::NONE,
            scenario,
        }
    }

    /// The scenario as this run simulates it: its flock size, steps, dt,
    /// flocking parameters, robot and disturbances replaced by the run's
    /// (what `scenario.json` records).
    pub fn as_simulated(&self) -> Scenario {
        Scenario {
            agents: u32::try_from(self.agents).unwrap_or(u32::MAX),
            steps: self.steps,
            dt: self.dt,
            params: *self.params.get(),
            robot: Some(*self.robot.get()),
            disturbance: self.disturbance,
            ..self.scenario.clone()
        }
    }

    /// The safety filter the robots run, if any: with sampled barriers,
    /// derived for this run's period, update rule and disturbances.
    pub fn safety_filter(&self) -> Result<Option<SafetyFilter>, SpecError> {
        let Some(s) = self.safety else { return Ok(None) };
        let filter = SafetyFilter::new(self.robot, s.margin, s.gamma).map_err(SpecError::Safety)?;
        match self.world() {
            None => Ok(Some(filter)),
            Some(world) => filter.in_world(world).map(Some).map_err(SpecError::Safety),
        }
    }

    /// The sampled world the filter's barriers are derived for, where the
    /// robots run a filter with sampled barriers (what a gain blob of
    /// this run records): the run's period, update rule, disturbances,
    /// cooperation and sight.
    pub fn world(&self) -> Option<World> {
        (self.safety.is_some() && self.barriers == Barriers::Sampled).then(|| World {
            dt: self.dt as f32,
            update: self.integrator.update_rule(),
            disturbance: self.disturbance,
            cooperation: self.cooperation,
            sight: self.sight,
        })
    }

    /// How far a robot senses whatever it may run into (rule S12): the
    /// neighbours' range r, or the obstacles' r' where the scenario has
    /// obstacles and it is nearer.
    pub fn sensing_range(&self) -> f32 {
        let p = self.params.get();
        if self.scenario.obstacles.is_empty() {
            p.r
        } else {
            p.r.min(p.r_obs)
        }
    }

    /// The robot radius in the world's precision: the nearest `f64` to the
    /// radius's shortest decimal form (0.3 as `f32` is 0.3 here, not
    /// 0.30000001192...), so contacts are judged against the radius a user wrote.
    pub fn robot_radius(&self) -> f64 {
        widen(self.robot.get().radius)
    }

    /// The spec checked ([`Self::check`]) for a simulation of dimension
    /// `dimension`, with the safety filter the check builds: what
    /// [`super::Simulation::new`] takes.
    pub fn checked(&self, dimension: usize) -> Result<CheckedSpec<'_>, SpecError> {
        self.check()?;
        if usize::from(self.scenario.dimension) != dimension {
            return Err(SpecError::Dimension { scenario: self.scenario.dimension, simulation: dimension });
        }
        Ok(CheckedSpec { spec: self, safety: self.safety_filter()? })
    }

    /// Checks what the scenario's own validation does not cover, before
    /// anything is allocated: counts, dt, radius, sub-steps, the start
    /// positions, and that the target stays within the coordinate bound.
    pub fn check(&self) -> Result<(), SpecError> {
        self.check_counts()?;
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(SpecError::Dt);
        }
        if self.dt > MAX_DT {
            return Err(SpecError::DtTooLarge);
        }
        if self.dt < MIN_DT {
            return Err(SpecError::DtTooSmall);
        }
        self.disturbance.validate().map_err(SpecError::Disturbance)?;
        let range = self.params.get().r;
        let radius = self.robot.get().radius;
        if 2.0 * radius > range {
            return Err(SpecError::RobotTooLarge { radius, range });
        }
        if self.safety_filter()?.and_then(|f| f.world().copied()).is_some_and(|w| w.loses_messages())
            && self.agents > MAX_REMEMBERING_ROBOTS
        {
            return Err(SpecError::TooManyRemembering(self.agents));
        }
        self.faults.validate().map_err(SpecError::Faults)?;
        if self.faults.unfiltered > 0.0 && self.safety.is_none() {
            return Err(SpecError::UnfilteredWithoutFilter);
        }
        let sigma = self.disturbance.position_noise;
        if sigma > range {
            return Err(SpecError::NoiseTooLarge { sigma, range });
        }
        if self.disturbance.delay > 0
            && (u64::from(self.disturbance.delay) + 1).saturating_mul(self.agents as u64) > MAX_DELAYED_STATES
        {
            return Err(SpecError::DelayTooLong { delay: self.disturbance.delay, agents: self.agents });
        }
        let substeps = self.integrator.substeps();
        if !(1..=MAX_SUBSTEPS).contains(&substeps) {
            return Err(SpecError::Substeps(substeps));
        }
        if let Some(rows) = &self.initial_positions {
            self.check_start(rows)?;
        } else if self.scenario.spawn.apart {
            let coverage = super::layout::body_coverage(&self.scenario, self.agents, self.robot_radius());
            if coverage.is_nan() || coverage > super::layout::max_apart_coverage(self.scenario.dimension) {
                let limit = super::layout::max_apart_coverage(self.scenario.dimension);
                return Err(SpecError::CrowdedStart { coverage, limit });
            }
        }
        self.check_target()
    }

    fn check_counts(&self) -> Result<(), SpecError> {
        match self.agents {
            0 => return Err(SpecError::NoAgents),
            n if n > MAX_AGENTS as usize => return Err(SpecError::TooManyAgents(n)),
            _ => {}
        }
        match self.steps {
            0 => Err(SpecError::NoSteps),
            n if n > MAX_STEPS => Err(SpecError::TooManySteps(n)),
            _ => Ok(()),
        }
    }

    fn check_start(&self, rows: &Layout) -> Result<(), SpecError> {
        if rows.len() != self.agents {
            return Err(SpecError::InitialRows { expected: self.agents, found: rows.len() });
        }
        let m = usize::from(self.scenario.dimension);
        for (robot, r) in rows.iter().enumerate() {
            if r.len() != m {
                return Err(SpecError::InitialColumns { robot, expected: m, found: r.len() });
            }
            if !r.iter().all(|x| x.is_finite()) {
                return Err(SpecError::InitialNotFinite { robot });
            }
            if r.iter().any(|x| x.abs() > f64::from(MAX_COORDINATE)) {
                return Err(SpecError::InitialTooFar { robot });
            }
        }
        Ok(())
    }

    /// The target's position and velocity stay finite and within the
    /// coordinate bound at every step (O(steps), no allocation).
    fn check_target(&self) -> Result<(), SpecError> {
        match self.scenario.dimension {
            2 => self.check_target_in::<2>(),
            3 => self.check_target_in::<3>(),
            m => Err(SpecError::Dimension { scenario: m, simulation: 3 }),
        }
    }

    fn check_target_in<const D: usize>(&self) -> Result<(), SpecError> {
        let bound = f64::from(MAX_COORDINATE);
        let path = &self.scenario.target;
        for step in 0..=self.steps {
            let t = f64::from(step) * self.dt;
            let (q, p) = (target_position::<D>(path, t), target_velocity::<D>(path, t, self.dt));
            if !q.iter().chain(p.iter()).all(|x| x.is_finite() && x.abs() <= bound) {
                return Err(SpecError::TargetOutOfBounds { step });
            }
        }
        Ok(())
    }
}

/// The nearest `f64` to the shortest decimal that reads back as `x`.
pub fn widen(x: f32) -> f64 {
    // Display of a finite f32 always parses as f64.
    x.to_string().parse().unwrap_or(f64::from(x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use flocktune_shared::conditions::UpdateRule;
    use flocktune_shared::robot::RobotModel;
    use flocktune_shared::Gains;

    fn spec() -> RunSpec {
        let scenario = Scenario::paper_free();
        let params = scenario.params.validate().unwrap();
        RunSpec::new(scenario, params, Gains::paper(20).unwrap().validate().unwrap(), 20)
    }

    #[test]
    fn sampled_barriers_are_derived_for_the_run_s_own_world() {
        let robot = RobotModel { max_accel: Some(100.0), actuator_lag: Some(0.05), ..RobotModel::PAPER };
        let disturbance = Disturbance { delay: 2, position_noise: 0.05, ..Disturbance::NONE };
        let base = RunSpec {
            safety: Some(SafetySettings::DEFAULT),
            robot: robot.validate().unwrap(),
            integrator: Integrator::Exact,
            dt: 0.02,
            disturbance,
            ..spec()
        };
        let continuous = base.safety_filter().unwrap().unwrap();
        assert_eq!(continuous.world(), None);
        let sampled =
            RunSpec { barriers: Barriers::Sampled, ..base.clone() }.safety_filter().unwrap().unwrap();
        let world = sampled.world().unwrap();
        assert_eq!((world.dt, world.update, world.disturbance), (0.02, UpdateRule::Exact, disturbance));
        let paper = RunSpec { barriers: Barriers::Sampled, integrator: Integrator::Paper, ..base.clone() };
        assert_eq!(paper.safety_filter().unwrap().unwrap().world().unwrap().update, UpdateRule::Paper);
        // Rule S13's memories bound the flock under sampled barriers that
        // lose messages only.
        let many = MAX_REMEMBERING_ROBOTS + 1;
        let lossy = Disturbance { loss: 0.05, ..disturbance };
        let crowd = RunSpec { barriers: Barriers::Sampled, agents: many, disturbance: lossy, ..base.clone() };
        assert_eq!(crowd.check(), Err(SpecError::TooManyRemembering(many)));
        let lossless = RunSpec { barriers: Barriers::Sampled, agents: many, ..base.clone() };
        assert!(!matches!(lossless.check(), Err(SpecError::TooManyRemembering(_))));
        assert!(!matches!(RunSpec { agents: many, ..base }.check(), Err(SpecError::TooManyRemembering(_))));
    }

    #[test]
    fn a_checked_spec_carries_its_filter_and_a_bad_filter_checks_no_spec() {
        // The paper's point robot has no acceleration bound: no filter for it.
        let unfilterable = RunSpec { safety: Some(SafetySettings::DEFAULT), ..spec() };
        assert!(matches!(unfilterable.checked(2), Err(SpecError::Safety(_))));
        let robot = RobotModel { max_accel: Some(20.0), ..RobotModel::PAPER }.validate().unwrap();
        let filtered = RunSpec { safety: Some(SafetySettings::DEFAULT), robot, ..spec() };
        assert!(filtered.checked(2).unwrap().safety().is_some());
        assert!(spec().checked(2).unwrap().safety().is_none());
        assert_eq!(spec().checked(3).map(|_| ()), Err(SpecError::Dimension { scenario: 2, simulation: 3 }));
    }

    #[test]
    fn each_defect_has_its_own_error() {
        assert_eq!(spec().check(), Ok(()));
        assert_eq!(RunSpec { agents: 0, ..spec() }.check(), Err(SpecError::NoAgents));
        assert_eq!(RunSpec { steps: 0, ..spec() }.check(), Err(SpecError::NoSteps));
        assert_eq!(RunSpec { agents: 2_000_000, ..spec() }.check(), Err(SpecError::TooManyAgents(2_000_000)));
        assert_eq!(RunSpec { steps: u32::MAX, ..spec() }.check(), Err(SpecError::TooManySteps(u32::MAX)));
        assert_eq!(RunSpec { dt: f64::NAN, ..spec() }.check(), Err(SpecError::Dt));
        assert_eq!(RunSpec { dt: 1e300, ..spec() }.check(), Err(SpecError::DtTooLarge));
        assert_eq!(RunSpec { dt: 1e-30, ..spec() }.check(), Err(SpecError::DtTooSmall));
        assert_eq!(RunSpec { dt: 5e-324, ..spec() }.check(), Err(SpecError::DtTooSmall), "subnormal");
        let disturbance = Disturbance { loss: 2.0, ..Disturbance::NONE };
        assert_eq!(
            RunSpec { disturbance, ..spec() }.check(),
            Err(SpecError::Disturbance(flocktune_shared::robot::DisturbanceError::Loss))
        );
        let big = flocktune_shared::RobotModel { radius: 4.0, ..flocktune_shared::RobotModel::PAPER };
        assert_eq!(
            RunSpec { robot: big.validate().unwrap(), ..spec() }.check(),
            Err(SpecError::RobotTooLarge { radius: 4.0, range: 7.8 })
        );
        let noisy = Disturbance { position_noise: 8.0, ..Disturbance::NONE };
        assert_eq!(
            RunSpec { disturbance: noisy, ..spec() }.check(),
            Err(SpecError::NoiseTooLarge { sigma: 8.0, range: 7.8 })
        );
        let late = Disturbance { delay: 100, ..Disturbance::NONE };
        assert_eq!(
            RunSpec { disturbance: late, agents: 100_000, ..spec() }.check(),
            Err(SpecError::DelayTooLong { delay: 100, agents: 100_000 })
        );
        let integrator = Integrator::Symplectic { substeps: 0 };
        assert_eq!(RunSpec { integrator, ..spec() }.check(), Err(SpecError::Substeps(0)));
        let rows = |r: Vec<f64>| Some(vec![r; 20]);
        assert_eq!(
            RunSpec { initial_positions: rows(vec![1.0, 2.0, 3.0]), ..spec() }.check(),
            Err(SpecError::InitialColumns { robot: 0, expected: 2, found: 3 })
        );
        assert_eq!(
            RunSpec { initial_positions: rows(vec![1.0, f64::NAN]), ..spec() }.check(),
            Err(SpecError::InitialNotFinite { robot: 0 })
        );
        assert_eq!(
            RunSpec { initial_positions: rows(vec![1.0, 1e300]), ..spec() }.check(),
            Err(SpecError::InitialTooFar { robot: 0 })
        );
        // 400 steps of dt = 1000 take the paper's sine target (35 per time unit) past 1e6 at step 29.
        assert_eq!(RunSpec { dt: 1000.0, ..spec() }.check(), Err(SpecError::TargetOutOfBounds { step: 29 }));
    }
}
