//! The description of an experiment: flock, spawn box, target path, obstacles.
//!
//! Scenario files are TOML documents of this structure (see
//! `scenarios/*.toml` in the repository); the host validates them with
//! [`Scenario::validate`] before simulating anything.

use core::fmt;
use heapless::{String, Vec};
use serde::{Deserialize, Serialize};

use crate::certificate::ScenarioFacts;
use crate::robot::{Disturbance, DisturbanceError, RobotError, RobotModel};
use crate::{FlockParams, ParamsError};

/// Most obstacles a scenario may hold.
pub const MAX_OBSTACLES: usize = 64;
/// Most waypoints a waypoint path may hold.
pub const MAX_WAYPOINTS: usize = 64;
/// Longest scenario name, in bytes.
pub const MAX_NAME_LEN: usize = 32;
/// Largest flock a scenario (or a run) may have.
pub const MAX_AGENTS: u32 = 1_000_000;
/// Most iterations a scenario (or a run) may have.
pub const MAX_STEPS: u32 = 1_000_000;
/// Largest magnitude of a coordinate, length, speed or angle in a scenario.
/// Robots sense in `f32`, whose resolution at this magnitude is 1/16.
pub const MAX_COORDINATE: f32 = 1.0e6;
/// Longest controller period dt.
pub const MAX_DT: f64 = 1.0e3;
/// Shortest controller period dt: a microsecond, far below any robot's
/// (a period so short that the robots cannot move in the resolution of
/// their positions would make every run look perfect).
pub const MIN_DT: f64 = 1.0e-6;

/// Whether `dt` is a controller period a run may have: finite, in
/// [[`MIN_DT`], [`MAX_DT`]].
///
/// ```
/// use flocktune_shared::scenario::dt_in_range;
/// assert!(dt_in_range(0.02) && dt_in_range(1e-6) && dt_in_range(1e3));
/// assert!(!dt_in_range(1e-30) && !dt_in_range(0.0) && !dt_in_range(f64::NAN) && !dt_in_range(1e4));
/// ```
pub fn dt_in_range(dt: f64) -> bool {
    dt.is_finite() && (MIN_DT..=MAX_DT).contains(&dt)
}

/// [`dt_in_range`] for a period a blob stores in f32, compared in f32 (so
/// a run's f64 dt at a bound is in range when stored, and no f64
/// arithmetic reaches the firmware).
///
/// ```
/// use flocktune_shared::scenario::period_in_range;
/// assert!(period_in_range(0.02) && period_in_range(1e-6 as f32) && period_in_range(1e3));
/// assert!(!period_in_range(1e-30) && !period_in_range(f32::NAN) && !period_in_range(1e4));
/// ```
// Out of line: the blob, certificate and filter checks share one copy.
#[inline(never)]
pub fn period_in_range(dt: f32) -> bool {
    dt.is_finite() && (MIN_DT as f32..=MAX_DT as f32).contains(&dt)
}

/// A point or vector with as many coordinates as the scenario's dimension (2 or 3).
pub type Point = Vec<f32, 3>;

/// The path of the moving target (the gamma-agent).
///
/// The waypoint variant holds its points inline (no allocation), so it is
/// larger than the others; scenarios are few and long-lived.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum TargetPath {
    /// The paper's sine wave: q_t(t) = [x0 + speed t, y0 - amplitude sin(omega t) (, z0)].
    Sine {
        /// (x0, y0) or (x0, y0, z0).
        origin: Point,
        /// Forward speed along x.
        speed: f32,
        /// Amplitude of the sine along y.
        amplitude: f32,
        /// Angular frequency of the sine, rad per time unit.
        omega: f32,
    },
    /// A straight line: q_t(t) = start + velocity t.
    Line {
        /// Position at t = 0.
        start: Point,
        /// Constant velocity.
        velocity: Point,
    },
    /// A circle in the x-y plane: q_t(t) = centre + radius (cos(omega t + phase), sin(omega t + phase) (, 0)).
    Circle {
        /// Centre of the circle.
        centre: Point,
        /// Radius of the circle.
        radius: f32,
        /// Angular speed, rad per time unit (negative turns clockwise).
        omega: f32,
        /// Angle at t = 0, rad.
        phase: f32,
    },
    /// Straight segments through the points at constant speed, holding at the last point.
    Waypoints {
        /// The points, at least one.
        points: Vec<Point, MAX_WAYPOINTS>,
        /// Speed along the path.
        speed: f32,
    },
}

/// An obstacle, seen by the robots through its beta-agent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Obstacle {
    /// A circle (m = 2) or sphere (m = 3).
    Sphere {
        /// Centre y_k.
        centre: Point,
        /// Radius R_k.
        radius: f32,
    },
    /// A wall: the hyperplane through `point` with normal `normal`; robots
    /// belong on the side the normal points to.
    Wall {
        /// A point on the wall.
        point: Point,
        /// Normal of the wall (need not be unit length; must not be zero).
        normal: Point,
    },
}

/// The axis-aligned box in which robots start, uniformly at random, at rest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpawnBox {
    /// Lower corner.
    pub min: Point,
    /// Upper corner.
    pub max: Point,
    /// Whether robots start with their bodies apart: a robot drawn closer
    /// than twice the robot radius to one already placed is drawn again.
    /// The paper's starts (false) may put bodies in contact. Always
    /// written (binary encodings such as a checkpoint's cannot skip a
    /// field); absent from a file, false.
    #[serde(default)]
    pub apart: bool,
}

/// A complete experiment description.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, reported with results.
    pub name: String<MAX_NAME_LEN>,
    /// Dimension m of the space, 2 or 3.
    pub dimension: u8,
    /// Default flock size n.
    pub agents: u32,
    /// Default number of iterations Kd.
    pub steps: u32,
    /// Default time step (controller period) dt.
    pub dt: f64,
    /// Flocking parameters; the paper's when omitted.
    #[serde(default)]
    pub params: FlockParams,
    /// Where robots start.
    pub spawn: SpawnBox,
    /// The target's path.
    pub target: TargetPath,
    /// The obstacles (possibly none).
    #[serde(default)]
    pub obstacles: Vec<Obstacle, MAX_OBSTACLES>,
    /// The robots' body and actuators, if the scenario names them (without:
    /// the robot stored with the gains, else the paper's point robot of
    /// radius 0.5 without limits, [`Scenario::robot`]).
    #[serde(default)]
    pub robot: Option<RobotModel>,
    /// The robots' sensing disturbances; none when omitted.
    #[serde(default)]
    pub disturbance: Disturbance,
}

fn point(coords: &[f32]) -> Point {
    let mut p = Point::new();
    for &c in coords {
        // Capacity 3 holds every literal below.
        let _ = p.push(c);
    }
    p
}

impl Scenario {
    /// The paper's free-space experiment (section IV of the paper): 115
    /// robots in [0, 100]^2, the sine target, 400 iterations of dt = 0.02.
    pub fn paper_free() -> Self {
        let mut name = String::new();
        let _ = name.push_str("paper-free");
        Self {
            name,
            dimension: 2,
            agents: 115,
            steps: 400,
            dt: 0.02,
            params: FlockParams::PAPER,
            spawn: SpawnBox { min: point(&[0.0, 0.0]), max: point(&[100.0, 100.0]), apart: false },
            target: TargetPath::Sine {
                origin: point(&[100.0, 135.0]),
                speed: 35.0,
                amplitude: 35.0,
                omega: 1.0,
            },
            obstacles: Vec::new(),
            robot: None,
            disturbance: Disturbance::NONE,
        }
    }

    /// The paper's obstacle experiment: `paper-free` plus the two radius-20
    /// circles at (260, 135) and (260, 195). The paper's third obstacle
    /// (radius 4) has no legible position and is left out.
    pub fn paper_obstacles() -> Self {
        let mut s = Self::paper_free();
        s.name.clear();
        let _ = s.name.push_str("paper-obstacles");
        for centre in [[260.0, 135.0], [260.0, 195.0]] {
            let _ = s.obstacles.push(Obstacle::Sphere { centre: point(&centre), radius: 20.0 });
        }
        s
    }

    /// The robot the scenario names, or the paper's.
    pub fn robot(&self) -> RobotModel {
        self.robot.unwrap_or(RobotModel::PAPER)
    }

    /// The built-in scenario called `name`, if there is one.
    pub fn builtin(name: &str) -> Option<Self> {
        match name {
            "paper-free" => Some(Self::paper_free()),
            "paper-obstacles" => Some(Self::paper_obstacles()),
            _ => None,
        }
    }

    /// What a certificate records of the scenario: its steps, dt and obstacles.
    pub fn facts(&self) -> ScenarioFacts {
        ScenarioFacts {
            steps: self.steps,
            dt: self.dt as f32,
            // At most MAX_OBSTACLES (64), which fits a u16.
            obstacles: self.obstacles.len() as u16,
        }
    }

    /// The facts of the built-in scenario called `name`, without building
    /// it: what a robot checks a certificate that names it against.
    ///
    /// ```
    /// use flocktune_shared::scenario::Scenario;
    /// for name in Scenario::BUILTIN_NAMES {
    ///     assert_eq!(Scenario::builtin_facts(name), Scenario::builtin(name).map(|s| s.facts()));
    /// }
    /// assert_eq!(Scenario::builtin_facts("corridor"), None);
    /// ```
    pub fn builtin_facts(name: &str) -> Option<ScenarioFacts> {
        let free = ScenarioFacts { steps: 400, dt: 0.02, obstacles: 0 };
        match name {
            "paper-free" => Some(free),
            "paper-obstacles" => Some(ScenarioFacts { obstacles: 2, ..free }),
            _ => None,
        }
    }

    /// Names of the built-in scenarios.
    pub const BUILTIN_NAMES: [&'static str; 2] = ["paper-free", "paper-obstacles"];

    /// Checks the whole description; the simulator trusts a scenario that passed.
    ///
    /// ```
    /// use flocktune_shared::scenario::{Scenario, ScenarioError};
    /// let mut s = Scenario::paper_obstacles();
    /// assert!(s.validate().is_ok());
    /// s.dimension = 4;
    /// assert_eq!(s.validate(), Err(ScenarioError::Dimension(4)));
    /// ```
    pub fn validate(&self) -> Result<(), ScenarioError> {
        use ScenarioError as E;
        let m = usize::from(self.dimension);
        if m != 2 && m != 3 {
            return Err(E::Dimension(self.dimension));
        }
        if self.name.chars().any(char::is_control) {
            return Err(E::NameNotPrintable);
        }
        if self.agents == 0 {
            return Err(E::NoAgents);
        }
        if self.agents > MAX_AGENTS {
            return Err(E::TooManyAgents(self.agents));
        }
        if self.steps == 0 {
            return Err(E::NoSteps);
        }
        if self.steps > MAX_STEPS {
            return Err(E::TooManySteps(self.steps));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(if self.dt.is_finite() { E::NotPositive(Item::Dt) } else { E::NotFinite(Item::Dt) });
        }
        if self.dt > MAX_DT {
            return Err(E::TooLarge(Item::Dt));
        }
        if self.dt < MIN_DT {
            return Err(E::DtTooSmall);
        }
        self.params.validate().map_err(E::Params)?;
        if let Some(robot) = &self.robot {
            robot.validate().map_err(E::Robot)?;
        }
        self.disturbance.validate().map_err(E::Disturbance)?;
        check_point(&self.spawn.min, m, Item::SpawnBox)?;
        check_point(&self.spawn.max, m, Item::SpawnBox)?;
        if self.spawn.min.iter().zip(&self.spawn.max).any(|(lo, hi)| lo > hi) {
            return Err(E::InvertedSpawnBox);
        }
        match &self.target {
            TargetPath::Sine { origin, speed, amplitude, omega } => {
                check_point(origin, m, Item::Target)?;
                check_finite(&[*speed, *amplitude, *omega], Item::Target)?;
            }
            TargetPath::Line { start, velocity } => {
                check_point(start, m, Item::Target)?;
                check_point(velocity, m, Item::Target)?;
            }
            TargetPath::Circle { centre, radius, omega, phase } => {
                check_point(centre, m, Item::Target)?;
                check_positive(*radius, Item::Target)?;
                check_finite(&[*omega, *phase], Item::Target)?;
            }
            TargetPath::Waypoints { points, speed } => {
                if points.is_empty() {
                    return Err(E::NoWaypoints);
                }
                for p in points {
                    check_point(p, m, Item::Target)?;
                }
                check_positive(*speed, Item::Target)?;
            }
        }
        for (k, obstacle) in self.obstacles.iter().enumerate() {
            let item = Item::Obstacle(k as u16);
            match obstacle {
                Obstacle::Sphere { centre, radius } => {
                    check_point(centre, m, item)?;
                    check_positive(*radius, item)?;
                }
                Obstacle::Wall { point, normal } => {
                    check_point(point, m, item)?;
                    check_point(normal, m, item)?;
                    if normal.iter().all(|c| *c == 0.0) {
                        return Err(E::ZeroNormal(k as u16));
                    }
                }
            }
        }
        Ok(())
    }
}

fn check_point(p: &Point, m: usize, item: Item) -> Result<(), ScenarioError> {
    if p.len() != m {
        return Err(ScenarioError::WrongLength { item, expected: m as u8, found: p.len() as u8 });
    }
    check_finite(p, item)
}

/// Every value finite and at most [`MAX_COORDINATE`] in magnitude.
fn check_finite(values: &[f32], item: Item) -> Result<(), ScenarioError> {
    if !values.iter().all(|v| v.is_finite()) {
        Err(ScenarioError::NotFinite(item))
    } else if values.iter().any(|v| v.abs() > MAX_COORDINATE) {
        Err(ScenarioError::TooLarge(item))
    } else {
        Ok(())
    }
}

fn check_positive(value: f32, item: Item) -> Result<(), ScenarioError> {
    check_finite(&[value], item)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::NotPositive(item))
    }
}

/// The part of a scenario an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Item {
    /// The time step `dt`.
    Dt,
    /// The `spawn` box.
    SpawnBox,
    /// The `target` path.
    Target,
    /// Obstacle number k (0-based, in file order).
    Obstacle(u16),
}

impl fmt::Display for Item {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Dt => f.write_str("dt"),
            Self::SpawnBox => f.write_str("spawn box"),
            Self::Target => f.write_str("target path"),
            Self::Obstacle(k) => write!(f, "obstacle {k}"),
        }
    }
}

/// Why [`Scenario::validate`] refused a scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The dimension is neither 2 nor 3.
    Dimension(u8),
    /// The name holds a control character (it is printed in reports).
    NameNotPrintable,
    /// The flock has no robots.
    NoAgents,
    /// The flock has more than [`MAX_AGENTS`] robots.
    TooManyAgents(u32),
    /// The run has no steps.
    NoSteps,
    /// The run has more than [`MAX_STEPS`] steps.
    TooManySteps(u32),
    /// A value is NaN or infinite.
    NotFinite(Item),
    /// A coordinate, length or speed exceeds [`MAX_COORDINATE`] in
    /// magnitude, or dt exceeds [`MAX_DT`].
    TooLarge(Item),
    /// A length, radius, speed or time step is zero or negative.
    NotPositive(Item),
    /// dt is below [`MIN_DT`].
    DtTooSmall,
    /// A point has the wrong number of coordinates.
    WrongLength {
        /// Where the point is.
        item: Item,
        /// The scenario's dimension.
        expected: u8,
        /// The point's length.
        found: u8,
    },
    /// The spawn box's `min` exceeds its `max` in some coordinate.
    InvertedSpawnBox,
    /// A waypoint path has no points.
    NoWaypoints,
    /// Wall number k has a zero normal.
    ZeroNormal(u16),
    /// The flocking parameters are invalid.
    Params(ParamsError),
    /// The `[robot]` table is invalid.
    Robot(RobotError),
    /// The `[disturbance]` table is invalid.
    Disturbance(DisturbanceError),
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Dimension(m) => write!(f, "dimension must be 2 or 3, not {m}"),
            Self::NameNotPrintable => f.write_str("name: control characters are not allowed"),
            Self::NoAgents => f.write_str("the flock must have at least one robot"),
            Self::TooManyAgents(n) => write!(f, "{n} robots: a flock may have at most {MAX_AGENTS}"),
            Self::NoSteps => f.write_str("the run must have at least one step"),
            Self::TooManySteps(n) => write!(f, "{n} steps: a run may have at most {MAX_STEPS}"),
            Self::NotFinite(item) => write!(f, "{item}: a value is not a finite number"),
            Self::TooLarge(Item::Dt) => write!(f, "dt: the controller period may be at most {MAX_DT}"),
            Self::TooLarge(item) => {
                write!(f, "{item}: a value exceeds {MAX_COORDINATE:e} in magnitude, the largest allowed")
            }
            Self::NotPositive(item) => write!(f, "{item}: a length, radius, speed or step must be positive"),
            Self::DtTooSmall => write!(f, "dt: the controller period must be at least {MIN_DT:e}"),
            Self::WrongLength { item, expected, found } => {
                write!(f, "{item}: a point has {found} coordinates, the scenario's dimension is {expected}")
            }
            Self::InvertedSpawnBox => f.write_str("spawn box: min exceeds max in some coordinate"),
            Self::NoWaypoints => f.write_str("target path: a waypoint path needs at least one point"),
            Self::ZeroNormal(k) => write!(f, "obstacle {k}: a wall's normal must not be zero"),
            Self::Params(e) => write!(f, "{e}"),
            Self::Robot(e) => write!(f, "{e}"),
            Self::Disturbance(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for ScenarioError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_validate() {
        for name in Scenario::BUILTIN_NAMES {
            Scenario::builtin(name).unwrap().validate().unwrap();
        }
        assert!(Scenario::builtin("nope").is_none());
    }

    #[test]
    fn bad_obstacles_are_named() {
        let mut s = Scenario::paper_obstacles();
        s.obstacles[1] = Obstacle::Sphere { centre: point(&[1.0, 2.0]), radius: -3.0 };
        assert_eq!(s.validate(), Err(ScenarioError::NotPositive(Item::Obstacle(1))));
        s.obstacles[1] = Obstacle::Sphere { centre: point(&[1.0, 2.0, 3.0]), radius: 3.0 };
        assert_eq!(
            s.validate(),
            Err(ScenarioError::WrongLength { item: Item::Obstacle(1), expected: 2, found: 3 })
        );
        s.obstacles[1] = Obstacle::Wall { point: point(&[1.0, 2.0]), normal: point(&[0.0, 0.0]) };
        assert_eq!(s.validate(), Err(ScenarioError::ZeroNormal(1)));
        s.obstacles[1] = Obstacle::Sphere { centre: point(&[3e38, 2.0]), radius: 3.0 };
        assert_eq!(s.validate(), Err(ScenarioError::TooLarge(Item::Obstacle(1))));
    }

    #[test]
    fn counts_and_periods_have_bounds() {
        let s = Scenario::paper_free();
        assert_eq!(
            Scenario { agents: MAX_AGENTS + 1, ..s.clone() }.validate(),
            Err(ScenarioError::TooManyAgents(MAX_AGENTS + 1))
        );
        assert_eq!(
            Scenario { steps: u32::MAX, ..s.clone() }.validate(),
            Err(ScenarioError::TooManySteps(u32::MAX))
        );
        assert_eq!(Scenario { dt: 1e300, ..s.clone() }.validate(), Err(ScenarioError::TooLarge(Item::Dt)));
        let fast = TargetPath::Sine { origin: point(&[0.0, 0.0]), speed: 3e38, amplitude: 1.0, omega: 1.0 };
        assert_eq!(Scenario { target: fast, ..s }.validate(), Err(ScenarioError::TooLarge(Item::Target)));
    }

    #[test]
    fn postcard_round_trip() {
        let s = Scenario::paper_obstacles();
        let bytes = postcard::to_allocvec(&s).unwrap();
        assert_eq!(postcard::from_bytes::<Scenario>(&bytes).unwrap(), s);
    }
}
