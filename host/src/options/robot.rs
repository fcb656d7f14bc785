//! The robot-model and disturbance flags, over a scenario's `[robot]` and
//! `[disturbance]` tables (for `flash`, over the paper's robot); shared by
//! every subcommand that simulates or flashes.

use super::OptionsError;
use crate::sim::preset;
use flocktune_shared::robot::{Disturbance, RobotModel, ValidRobot};

/// The robot: body radius and actuator limits (each flag overrides the
/// scenario's `[robot]` table; the defaults are the paper's point robot).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct RobotArgs {
    /// Start from a named robot instead of the scenario's `[robot]` table (or the gains').
    #[arg(long, value_enum)]
    pub robot: Option<RobotPreset>,
    /// Robot radius: robots closer than twice this are in contact [default: the scenario's or the gains', else 0.5].
    #[arg(long, allow_hyphen_values = true)]
    pub robot_radius: Option<f32>,
    /// Largest speed ||p_i|| of a robot, or `none` [default: the scenario's or the gains', else none].
    #[arg(long, allow_hyphen_values = true, value_parser = limit)]
    pub max_speed: Option<Limit>,
    /// Largest acceleration ||u_i|| (the firmware clamps its command to it), or `none` [default: the scenario's or the gains', else none].
    #[arg(long, allow_hyphen_values = true, value_parser = limit)]
    pub max_accel: Option<Limit>,
    /// Time constant of the actuators' first-order lag, or `none` [default: the scenario's or the gains', else none].
    #[arg(long, allow_hyphen_values = true, value_parser = limit)]
    pub actuator_lag: Option<Limit>,
}

impl RobotArgs {
    /// `base` with the flags given applied, validated.
    pub fn model(&self, base: RobotModel) -> Result<ValidRobot, OptionsError> {
        let base = match self.robot {
            None => base,
            Some(RobotPreset::Paper) => RobotModel::PAPER,
            Some(RobotPreset::SmallGround) => preset::SMALL_GROUND_ROBOT,
        };
        let model = RobotModel {
            radius: self.robot_radius.unwrap_or(base.radius),
            max_speed: self.max_speed.map_or(base.max_speed, |l| l.0),
            max_accel: self.max_accel.map_or(base.max_accel, |l| l.0),
            actuator_lag: self.actuator_lag.map_or(base.actuator_lag, |l| l.0),
        };
        model.validate().map_err(OptionsError::Robot)
    }
}

/// The robot being flashed (`flash`): each flag overrides the paper's
/// point robot, the robot a blob is checked against.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct FlashedRobotArgs {
    /// Start from a named robot instead of the paper's.
    #[arg(long, value_enum)]
    pub robot: Option<RobotPreset>,
    /// The robot's radius [default: the named robot's, else the paper's 0.5].
    #[arg(long, allow_hyphen_values = true)]
    pub robot_radius: Option<f32>,
    /// The robot's largest speed, or `none` [default: the named robot's, else none].
    #[arg(long, allow_hyphen_values = true, value_parser = limit)]
    pub max_speed: Option<Limit>,
    /// The robot's largest acceleration, or `none` [default: the named robot's, else none].
    #[arg(long, allow_hyphen_values = true, value_parser = limit)]
    pub max_accel: Option<Limit>,
    /// Time constant of the robot's actuator lag, or `none` [default: the named robot's, else none].
    #[arg(long, allow_hyphen_values = true, value_parser = limit)]
    pub actuator_lag: Option<Limit>,
}

impl FlashedRobotArgs {
    /// The robot the flags name, validated.
    pub fn model(&self) -> Result<ValidRobot, OptionsError> {
        RobotArgs {
            robot: self.robot,
            robot_radius: self.robot_radius,
            max_speed: self.max_speed,
            max_accel: self.max_accel,
            actuator_lag: self.actuator_lag,
        }
        .model(RobotModel::PAPER)
    }
}

/// A limit given on the command line: a number, or `none` for no limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit(pub Option<f32>);

/// Parses a [`Limit`]: `none`, or a number (checked with the robot model).
fn limit(text: &str) -> Result<Limit, String> {
    if text.trim() == "none" {
        return Ok(Limit(None));
    }
    text.trim()
        .parse::<f32>()
        .map(|v| Limit(Some(v)))
        .map_err(|_| format!("`{text}` is neither a number nor `none`"))
}

/// Sensing disturbances (each flag overrides the scenario's `[disturbance]`
/// table; the defaults are the paper's exact, instant, lossless sensing).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct DisturbanceArgs {
    /// Standard deviation of the Gaussian noise on every sensed position
    /// coordinate (neighbours, obstacles, the target) [default: the scenario's, 0].
    #[arg(long, allow_hyphen_values = true)]
    pub noise_position: Option<f32>,
    /// Standard deviation of the Gaussian noise on every sensed velocity
    /// coordinate [default: the scenario's, 0].
    #[arg(long, allow_hyphen_values = true)]
    pub noise_velocity: Option<f32>,
    /// Sensing delay: the controller acts on what was sensed this many
    /// controller periods ago [default: the scenario's, 0].
    #[arg(long, allow_negative_numbers = true, value_parser = super::parse::count::<u32>(0, i64::from(Disturbance::MAX_DELAY)))]
    pub delay: Option<u32>,
    /// Probability that a neighbour's message is lost at a step [default: the scenario's, 0].
    #[arg(long, allow_hyphen_values = true)]
    pub loss: Option<f32>,
    /// Start from named disturbances instead of the scenario's `[disturbance]` table.
    #[arg(long, value_enum)]
    pub disturbance: Option<DisturbancePreset>,
}

/// Named robots (docs/robot-model.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RobotPreset {
    /// The paper's point robot with radius 0.5: no limits, no lag.
    Paper,
    /// A small wheeled ground robot in the paper's units: speed, traction and motor lag limited.
    SmallGround,
}

/// Named sensing disturbances (docs/robot-model.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DisturbancePreset {
    /// Exact, instant, lossless sensing (the paper's).
    None,
    /// Noise 0.05 on positions and velocities, one period of delay, 5 % loss.
    Realistic,
}

impl DisturbanceArgs {
    /// `base` with the flags given applied, validated.
    pub fn model(&self, base: Disturbance) -> Result<Disturbance, OptionsError> {
        let base = match self.disturbance {
            None => base,
            Some(DisturbancePreset::None) => Disturbance::NONE,
            Some(DisturbancePreset::Realistic) => preset::REALISTIC_SENSING,
        };
        let model = Disturbance {
            position_noise: self.noise_position.unwrap_or(base.position_noise),
            velocity_noise: self.noise_velocity.unwrap_or(base.velocity_noise),
            delay: self.delay.unwrap_or(base.delay),
            loss: self.loss.unwrap_or(base.loss),
        };
        model.validate().map_err(OptionsError::Disturbance)?;
        Ok(model)
    }
}
