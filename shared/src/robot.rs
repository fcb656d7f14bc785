//! The robot a gain set drives and the world it senses: body, actuator
//! limits and lag ([`RobotModel`]), and sensing noise, delay and loss
//! ([`Disturbance`]). The defaults are the paper's ideal world.

use core::fmt;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

/// The largest speed or acceleration limit, as an integer (printed without
/// float formatting on the MCU).
const MAX_LIMIT_INT: u32 = 1_000_000;
/// The longest actuator time constant, as an integer.
const MAX_LAG_INT: u32 = 1_000;
/// The largest noise standard deviation, as an integer.
const MAX_NOISE_INT: u32 = 1_000;

/// The body and actuators of one robot.
///
/// A robot is a disc (a ball in 3-D) of `radius`; two robots closer than
/// twice it are in contact, a robot closer than it to an obstacle's
/// surface has entered the obstacle. Its commanded acceleration is
/// limited in norm to `max_accel`, reached through a first-order lag of
/// time constant `actuator_lag`, and its speed is limited to `max_speed`.
/// `None` is no limit (no lag): [`RobotModel::PAPER`], the paper's point
/// robot with a body for counting contacts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RobotModel {
    /// Body radius.
    pub radius: f32,
    /// Largest speed ||p_i||, or none.
    pub max_speed: Option<f32>,
    /// Largest acceleration ||u_i|| the actuators deliver, or none.
    pub max_accel: Option<f32>,
    /// Time constant tau of the actuator's first-order lag
    /// (a' = (u - a) / tau), or none (a = u at once).
    pub actuator_lag: Option<f32>,
}

impl Default for RobotModel {
    fn default() -> Self {
        Self::PAPER
    }
}

impl RobotModel {
    /// The paper's robot: radius 0.5, no limits, no lag.
    pub const PAPER: Self = Self { radius: 0.5, max_speed: None, max_accel: None, actuator_lag: None };

    /// The largest `max_speed` or `max_accel`.
    pub const MAX_LIMIT: f32 = MAX_LIMIT_INT as f32;
    /// The longest `actuator_lag`.
    pub const MAX_LAG: f32 = MAX_LAG_INT as f32;

    /// Checks the model: radius finite in [0, 10^6]; each limit and the lag,
    /// where given, finite, positive and at most its bound.
    ///
    /// ```
    /// use flocktune_shared::robot::{RobotError, RobotModel};
    /// assert_eq!(RobotModel::PAPER.validate().unwrap().get(), &RobotModel::PAPER);
    /// let bad = RobotModel { max_accel: Some(0.0), ..RobotModel::PAPER };
    /// assert_eq!(bad.validate(), Err(RobotError::MaxAccel));
    /// ```
    pub fn validate(&self) -> Result<ValidRobot, RobotError> {
        if !(self.radius.is_finite() && (0.0..=crate::scenario::MAX_COORDINATE).contains(&self.radius)) {
            return Err(RobotError::Radius);
        }
        let within = |v: Option<f32>, max: f32| v.is_none_or(|v| v.is_finite() && v > 0.0 && v <= max);
        if !within(self.max_speed, Self::MAX_LIMIT) {
            return Err(RobotError::MaxSpeed);
        }
        if !within(self.max_accel, Self::MAX_LIMIT) {
            return Err(RobotError::MaxAccel);
        }
        if !within(self.actuator_lag, Self::MAX_LAG) {
            return Err(RobotError::ActuatorLag);
        }
        Ok(ValidRobot(*self))
    }
}

/// A robot model that passed [`RobotModel::validate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidRobot(RobotModel);

impl ValidRobot {
    /// The paper's robot, valid by construction.
    pub const PAPER: Self = Self(RobotModel::PAPER);

    /// The validated model.
    pub const fn get(&self) -> &RobotModel {
        &self.0
    }
}

/// Why [`RobotModel::validate`] refused a robot model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum RobotError {
    /// The radius is not a finite number in [0, 10^6].
    Radius,
    /// The speed limit is not a finite number in (0, 10^6].
    MaxSpeed,
    /// The acceleration limit is not a finite number in (0, 10^6].
    MaxAccel,
    /// The actuator lag is not a finite number in (0, 1000].
    ActuatorLag,
}

impl fmt::Display for RobotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Radius => f.write_str("robot radius must be a finite number between 0 and 1000000"),
            Self::MaxSpeed => write!(f, "robot max-speed must be a finite number in (0, {MAX_LIMIT_INT}]"),
            Self::MaxAccel => write!(f, "robot max-accel must be a finite number in (0, {MAX_LIMIT_INT}]"),
            Self::ActuatorLag => {
                write!(f, "robot actuator-lag must be a finite time constant in (0, {MAX_LAG_INT}]")
            }
        }
    }
}

impl core::error::Error for RobotError {}

/// How a robot's sensing departs from the ideal: every robot, every step.
///
/// - Gaussian noise of standard deviation `position_noise` on each
///   coordinate of every sensed neighbour position, obstacle (its centre
///   or a point of its wall) and the robot's estimate of the target's
///   position; `velocity_noise` likewise on velocities;
/// - the controller at step k acts on what was sensed at step k - `delay`
///   (the robot's own state included: a sensing-to-actuation latency of
///   `delay` controller periods; before step `delay`, on the start);
/// - each neighbour's message is lost, independently, with probability
///   `loss` (a lost neighbour is not sensed that step).
///
/// [`Disturbance::NONE`] is the paper's ideal world.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct Disturbance {
    /// Standard deviation of the noise on sensed positions (each coordinate).
    pub position_noise: f32,
    /// Standard deviation of the noise on sensed velocities (each coordinate).
    pub velocity_noise: f32,
    /// Sensing delay L, in controller periods.
    pub delay: u32,
    /// Probability that a neighbour's message is lost at a step.
    pub loss: f32,
}

impl Default for Disturbance {
    fn default() -> Self {
        Self::NONE
    }
}

impl Disturbance {
    /// The ideal world: exact, instant, lossless sensing.
    pub const NONE: Self = Self { position_noise: 0.0, velocity_noise: 0.0, delay: 0, loss: 0.0 };

    /// The longest sensing delay, in controller periods.
    pub const MAX_DELAY: u32 = 100;
    /// The largest noise standard deviation.
    pub const MAX_NOISE: f32 = MAX_NOISE_INT as f32;

    /// Whether sensing is ideal.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// Checks the model: noises finite in [0, 1000], delay at most
    /// [`Disturbance::MAX_DELAY`], loss a probability in [0, 1].
    ///
    /// ```
    /// use flocktune_shared::robot::{Disturbance, DisturbanceError};
    /// assert!(Disturbance::NONE.validate().is_ok());
    /// let bad = Disturbance { loss: 1.5, ..Disturbance::NONE };
    /// assert_eq!(bad.validate(), Err(DisturbanceError::Loss));
    /// ```
    // Out of line: the blob, certificate and filter checks share one copy.
    #[inline(never)]
    pub fn validate(&self) -> Result<(), DisturbanceError> {
        let noise = |v: f32| v.is_finite() && (0.0..=Self::MAX_NOISE).contains(&v);
        if !noise(self.position_noise) {
            return Err(DisturbanceError::PositionNoise);
        }
        if !noise(self.velocity_noise) {
            return Err(DisturbanceError::VelocityNoise);
        }
        if self.delay > Self::MAX_DELAY {
            return Err(DisturbanceError::Delay(self.delay));
        }
        if !(0.0..=1.0).contains(&self.loss) {
            return Err(DisturbanceError::Loss);
        }
        Ok(())
    }
}

/// Why [`Disturbance::validate`] refused a disturbance model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum DisturbanceError {
    /// The position noise is not a finite number in [0, 1000].
    PositionNoise,
    /// The velocity noise is not a finite number in [0, 1000].
    VelocityNoise,
    /// The delay exceeds [`Disturbance::MAX_DELAY`] periods.
    Delay(u32),
    /// The loss is not a probability in [0, 1].
    Loss,
}

impl fmt::Display for DisturbanceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::PositionNoise => {
                write!(f, "disturbance position-noise must be a finite number in [0, {MAX_NOISE_INT}]")
            }
            Self::VelocityNoise => {
                write!(f, "disturbance velocity-noise must be a finite number in [0, {MAX_NOISE_INT}]")
            }
            Self::Delay(l) => {
                write!(f, "disturbance delay {l}: at most {} controller periods", Disturbance::MAX_DELAY)
            }
            Self::Loss => f.write_str("disturbance loss must be a probability in [0, 1]"),
        }
    }
}

impl core::error::Error for DisturbanceError {}

/// Settings of the on-board safety filter (`firmware::safety`): the
/// margin kept beyond contact and the barrier gain gamma.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SafetySettings {
    /// Distance kept beyond contact: 2 x radius + margin from neighbours,
    /// radius + margin from obstacle surfaces.
    pub margin: f32,
    /// Barrier gain gamma: how fast the barrier may shrink (h' >= -gamma h^3).
    pub gamma: f32,
}

impl SafetySettings {
    /// The defaults: margin 0.2, gamma 1.
    pub const DEFAULT: Self = Self { margin: 0.2, gamma: 1.0 };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_defect_is_named() {
        let r = RobotModel::PAPER;
        assert_eq!(RobotModel { radius: f32::NAN, ..r }.validate(), Err(RobotError::Radius));
        assert_eq!(RobotModel { radius: -0.1, ..r }.validate(), Err(RobotError::Radius));
        assert_eq!(RobotModel { max_speed: Some(f32::INFINITY), ..r }.validate(), Err(RobotError::MaxSpeed));
        assert_eq!(RobotModel { max_accel: Some(-1.0), ..r }.validate(), Err(RobotError::MaxAccel));
        assert_eq!(RobotModel { actuator_lag: Some(1e4), ..r }.validate(), Err(RobotError::ActuatorLag));
        let limited = RobotModel { max_speed: Some(2.0), max_accel: Some(5.0), actuator_lag: Some(0.1), ..r };
        assert_eq!(limited.validate().map(|v| *v.get()), Ok(limited));
        let d = Disturbance::NONE;
        assert_eq!(
            Disturbance { position_noise: -1.0, ..d }.validate(),
            Err(DisturbanceError::PositionNoise)
        );
        assert_eq!(
            Disturbance { velocity_noise: f32::NAN, ..d }.validate(),
            Err(DisturbanceError::VelocityNoise)
        );
        assert_eq!(Disturbance { delay: 101, ..d }.validate(), Err(DisturbanceError::Delay(101)));
        assert_eq!(Disturbance { loss: f32::NAN, ..d }.validate(), Err(DisturbanceError::Loss));
        assert_eq!(Disturbance { loss: 1.0, delay: 100, ..d }.validate(), Ok(()));
    }

    #[test]
    fn postcard_sizes() {
        let bytes = postcard::to_allocvec(&RobotModel::PAPER).unwrap();
        assert_eq!(bytes, [0, 0, 0, 0x3f, 0, 0, 0]);
        assert_eq!(RobotModel::POSTCARD_MAX_SIZE, 4 + 3 * 5);
    }
}
