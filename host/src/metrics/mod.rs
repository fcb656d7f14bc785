//! What a run measures, step by step and over the run (`docs/equations.md`,
//! equations (6) and (7) and rules M1-M4): the centre of mass and its tracking
//! error, the cost F, the formation variance Tcf, pair distances and
//! contacts, obstacle clearances, and the r-disk graph's components.
//!
//! - [`recorder`]: measures each step of a [`crate::sim::Simulation`];
//! - [`cost`]: the cost F, accumulated step by step;
//! - [`convergence`]: the paper's acceptance thresholds Theta1..Theta3;
//! - [`reach`]: what robots with limits can do toward the target (rule O6);
//! - [`Summary`] and [`Warning`]: a whole run, and what makes it untrustworthy.

pub mod convergence;
pub mod cost;
pub mod reach;
pub mod recorder;

pub use convergence::{Convergence, Thresholds};
pub use reach::Reach;
pub use recorder::Recorder;

use crate::sim::IntegratorKind;
use flocktune_firmware::TargetTerm;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The distance below which two robots of radius `robot_radius` are in
/// contact (their bodies touch): twice the radius. What the recorder counts
/// as a collision, and what the run viewer marks.
pub fn contact_distance(robot_radius: f64) -> f64 {
    2.0 * robot_radius
}

/// Whether a robot of radius `robot_radius` at signed `clearance` from an
/// obstacle's surface touches or has entered it (its body reaches the
/// surface): what `robots_hit_obstacles` counts.
pub fn touches_obstacle(clearance: f64, robot_radius: f64) -> bool {
    clearance < robot_radius
}

/// Measurements of one step k (the state q(k), p(k)).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepMetrics {
    /// Step k.
    pub step: u32,
    /// Time t = k dt.
    pub t: f64,
    /// Centre of mass qbar (equation 6).
    pub com: Vec<f64>,
    /// Target position q_t.
    pub target: Vec<f64>,
    /// Tracking error ||qbar - q_t||.
    pub com_error: f64,
    /// sum_i ||q_i - q_t||, the integrand of equation (7).
    pub target_distance_sum: f64,
    /// Smallest distance between two robots closer than r (`None`: no pair within r).
    pub min_pair_distance: Option<f64>,
    /// Pairs closer than twice the robot radius.
    pub colliding_pairs: usize,
    /// Smallest signed clearance of a robot to an obstacle surface (`None`: no obstacles).
    pub min_obstacle_clearance: Option<f64>,
    /// Edges |E| of the r-disk graph.
    pub edges: usize,
    /// Connected components of the r-disk graph.
    pub components: usize,
    /// Tcf: mean of (||q_i - q_j|| - mean edge length)^2 over E (`None`: no edges).
    pub formation_variance: Option<f64>,
    /// The paper's iteration difference e(k-1) that led to this step (`None` at k = 0).
    pub iteration_difference: Option<f64>,
    /// Neighbours dropped for buffer capacity, all robots, in the control step that led here.
    pub dropped_neighbours: u32,
    /// Obstacles dropped for buffer capacity, all robots, in the control step that led here.
    pub dropped_obstacles: u32,
}

/// JSON writes non-finite numbers as `null`; read them back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// As [`nan_if_null`], for each element.
fn nans_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}

/// The summary of a run, as `simulate --json` prints it and `summary.json` holds it.
///
/// Fields added after the first release default when absent, so older run
/// folders still load.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Flock size n.
    pub agents: usize,
    /// Dimension m.
    pub dimension: usize,
    /// Iterations Kd requested.
    pub steps: u32,
    /// Controller period.
    pub dt: f64,
    /// Integrator.
    pub integrator: IntegratorKind,
    /// Physics sub-steps per period (1 for the paper integrator).
    pub substeps: u32,
    /// Target term.
    pub target_term: TargetTerm,
    /// Seed of the random start.
    pub seed: u64,
    /// Gains (c1a, c2a, c1b, c2b, c1t, c2t).
    pub gains: flocktune_shared::Gains,
    /// Cost F of equation (7), trapezoid rule over k = 0..Kd.
    #[serde(deserialize_with = "nan_if_null")]
    pub cost_f: f64,
    /// ||qbar - q_t|| for k = 0..=steps.
    #[serde(deserialize_with = "nans_if_null")]
    pub com_error: Vec<f64>,
    /// Smallest distance between two robots over the run, among pairs closer than r.
    pub min_pair_distance: Option<f64>,
    /// Robot radius used for contacts.
    pub robot_radius: f64,
    /// Distinct pairs that came closer than twice the robot radius, those
    /// in contact at the start included: what safety verdicts count.
    pub collisions: usize,
    /// Of those, pairs that were not already that close at step 0.
    pub collisions_after_start: usize,
    /// First step with a collision.
    pub first_collision_step: Option<u32>,
    /// Smallest signed clearance to any obstacle over the run (negative: inside).
    pub min_obstacle_clearance: Option<f64>,
    /// Smallest clearance per obstacle over the run, in scenario order.
    pub obstacle_clearances: Vec<f64>,
    /// Robots whose body touched or entered an obstacle (clearance below
    /// the robot radius) at some step, the start included.
    pub robots_hit_obstacles: usize,
    /// Components of the r-disk graph at the last step.
    pub final_components: usize,
    /// Most components at any step.
    pub max_components: usize,
    /// Tcf at the last step.
    pub final_formation_variance: Option<f64>,
    /// Neighbours dropped for buffer capacity, over the run.
    pub dropped_neighbours: u64,
    /// Obstacles dropped for buffer capacity, over the run.
    pub dropped_obstacles: u64,
    /// Controller outputs zeroed because of non-finite input or overflow.
    pub non_finite_controls: u64,
    /// Step at which some state became non-finite or left the world
    /// (a coordinate beyond [`crate::limits::MAX_WORLD`]); the run stopped there.
    pub diverged_at_step: Option<u32>,
    /// Pairs closer than twice the robot radius at step 0.
    #[serde(default)]
    pub collisions_at_start: usize,
    /// Robots whose body overlapped an obstacle at step 0.
    #[serde(default)]
    pub robots_started_in_obstacles: usize,
    /// The robots' body and actuators.
    #[serde(default)]
    pub robot: flocktune_shared::RobotModel,
    /// The robots' sensing disturbances.
    #[serde(default)]
    pub disturbance: flocktune_shared::Disturbance,
    /// Robot-steps in which a robot's command or speed was at its limit.
    #[serde(default)]
    pub saturated_steps: u64,
    /// Those as a share of all robot-steps (the time spent saturated).
    #[serde(default)]
    pub saturated_fraction: f64,
    /// The on-board safety filter the robots ran, if any.
    #[serde(default)]
    pub safety: Option<flocktune_shared::SafetySettings>,
    /// Which barriers it imposed, if it ran (absent in summaries written
    /// before the choice existed: the continuous ones).
    #[serde(default)]
    pub safety_barriers: Option<crate::sim::Barriers>,
    /// What sampled barriers counted on neighbours to do (rule S11), if
    /// they ran (absent before the choice existed: shared).
    #[serde(default)]
    pub safety_cooperation: Option<crate::sim::Cooperation>,
    /// The sight sampled barriers kept speeds within (rule S12), if any.
    #[serde(default)]
    pub safety_sight: Option<f32>,
    /// Commands the safety filter changed.
    #[serde(default)]
    pub safety_modified: u64,
    /// Of those, commands for which no safe one existed (the robot braked).
    #[serde(default)]
    pub safety_infeasible: u64,
    /// Live robots at rest at the end while the target moves (rule M5:
    /// over the run's last tenth, moved less than
    /// [`recorder::AT_REST_SHARE`] of the target's displacement): a robot
    /// that stopped short of the target, held by the filter, a deadlock
    /// with its neighbours or an obstacle. 0 when the target did not move.
    #[serde(default)]
    pub robots_at_rest: usize,
    /// Everything that makes the run's results untrustworthy or unsafe.
    #[serde(default)]
    pub warnings: Vec<Warning>,
    /// What failed, and the contacts attributed (runs with faults only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<FaultSummary>,
}

/// The robots that failed in a run and the contacts they were in (rules F1 to F4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FaultSummary {
    /// Robots that died during the run.
    pub robots_dead: usize,
    /// Whether dead robots stopped broadcasting.
    pub silent: bool,
    /// Robots that ran no safety filter.
    pub robots_unfiltered: usize,
    /// Pairs that came into contact while at least one of them was alive
    /// (rule F4: a contact a live robot is involved in).
    pub contacts_with_live_robot: usize,
    /// Pairs in contact of which one ran no safety filter.
    pub contacts_with_unfiltered_robot: usize,
}

impl Summary {
    /// F as a report shows it: its value to six decimals, or "undefined"
    /// and why (never a number standing for nothing).
    pub fn cost_shown(&self) -> String {
        if self.cost_f.is_finite() {
            return format!("{:.6}", self.cost_f);
        }
        let why = self.warnings.iter().find_map(|w| match w {
            Warning::CostUndefined { why } => Some(why.to_string()),
            _ => None,
        });
        format!("undefined ({})", why.unwrap_or_else(|| "the run diverged".to_owned()))
    }
}

/// Something a user must know before trusting a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Warning {
    /// The state became non-finite or left the world at `step`; the run stopped there.
    Diverged {
        /// The step.
        step: u32,
    },
    /// `count` of the `of` controller outputs were zeroed because their
    /// input was non-finite or the computation overflowed.
    ControlsZeroed {
        /// Zeroed outputs.
        count: u64,
        /// Controller outputs computed in the run.
        of: u64,
    },
    /// Neighbours in range did not fit the controllers' buffers.
    DroppedNeighbours {
        /// Over the run, all robots.
        count: u64,
    },
    /// Obstacles in range did not fit the controllers' buffers.
    DroppedObstacles {
        /// Over the run, all robots.
        count: u64,
    },
    /// Pairs of robots were in contact at the start.
    StartedInContact {
        /// The pairs.
        pairs: usize,
    },
    /// More distinct pairs were in contact than a run tracks: the contact
    /// counts are lower bounds.
    ContactsTruncated {
        /// Pairs tracked.
        tracked: usize,
    },
    /// Robots started overlapping an obstacle.
    StartedInObstacles {
        /// The robots.
        robots: usize,
    },
    /// The target at its fastest moves faster than the robots can (rule
    /// O6): where it is faster the flock falls behind whatever the gains.
    TargetOutruns {
        /// The target's top speed.
        target: f64,
        /// The robots' top speed: the world's limit, or what rule S12 keeps
        /// them to within sight, with a period's acceleration.
        robot: f64,
    },
    /// The cost F of equation (7) has no value for this run (it is
    /// recorded as NaN, `null` in JSON, and no output shows it as a number).
    CostUndefined {
        /// Why.
        why: CostGap,
    },
}

/// Why a run's cost F (equation 7) is undefined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum CostGap {
    /// Fewer than two steps were recorded (the run stopped at its start).
    TooShort,
    /// The flock started on the target: F divides by the distance at t = 0.
    StartsOnTarget,
    /// A distance was not finite.
    NotFinite,
}

impl CostGap {
    /// Why F is undefined for the distance sums `first` (at k = 0) and
    /// the integral over `intervals` steps; `None` when it is defined.
    pub fn of(first: f64, integral: f64, intervals: u64) -> Option<Self> {
        if intervals == 0 {
            Some(Self::TooShort)
        } else if !(first.is_finite() && integral.is_finite()) {
            Some(Self::NotFinite)
        } else if first <= 0.0 {
            Some(Self::StartsOnTarget)
        } else {
            None
        }
    }
}

impl fmt::Display for CostGap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::TooShort => "the run stopped before its second step",
            Self::StartsOnTarget => {
                "every robot started on the target, and F divides by their distance at t = 0"
            }
            Self::NotFinite => "a distance to the target was not finite",
        })
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Diverged { step } => write!(
                f,
                "the state diverged at step {step} (a value became non-finite or a robot went beyond {:e} \
                 from the origin); the run stopped there",
                crate::limits::MAX_WORLD
            ),
            Self::ControlsZeroed { count, of } if count == of => write!(
                f,
                "every one of the {of} controller outputs was zeroed (non-finite input or overflow): \
                 the robots were not controlled"
            ),
            Self::ControlsZeroed { count, of } => write!(
                f,
                "{count} of {of} controller outputs were zeroed (non-finite input or overflow)"
            ),
            Self::DroppedNeighbours { count } => {
                write!(f, "{count} neighbours in range did not fit the controllers' buffers and were ignored")
            }
            Self::DroppedObstacles { count } => {
                write!(f, "{count} obstacles in range did not fit the controllers' buffers and were ignored")
            }
            Self::StartedInContact { pairs: 1 } => f.write_str(
                "1 pair of robots starts in contact (closer than 2 x robot radius); it counts as a collision",
            ),
            Self::StartedInContact { pairs } => write!(
                f,
                "{pairs} pairs of robots start in contact (closer than 2 x robot radius); they count as collisions"
            ),
            Self::ContactsTruncated { tracked } => write!(
                f,
                "more than {tracked} distinct pairs of robots were in contact; the contact counts are lower bounds"
            ),
            Self::StartedInObstacles { robots: 1 } => {
                f.write_str("1 robot starts overlapping an obstacle; it counts as an obstacle contact")
            }
            Self::StartedInObstacles { robots } => write!(
                f,
                "{robots} robots start overlapping an obstacle; they count as obstacle contacts"
            ),
            Self::TargetOutruns { target, robot } => write!(
                f,
                "the target moves at up to {target:.1} per second, the robots at {robot:.1} at most \
                 (their speed limit, or the speed --keep-within-sight keeps them to): where the target \
                 is faster the flock falls behind it whatever the gains (rule O6)"
            ),
            Self::CostUndefined { why } => write!(f, "the cost F is undefined: {why}"),
        }
    }
}
