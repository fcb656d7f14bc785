//! Named robots and sensing disturbances in the paper's units
//! (`docs/robot-model.md` explains the numbers).
//!
//! The paper's scenario fixes the scale: robots of radius 0.5 keep a
//! lattice distance d = 6.5 and follow a target whose speed reaches
//! 35 sqrt(2) = 49.5 per second. Read one unit as 10 cm: a robot 10 cm
//! across, 65 cm apart from its neighbours.

use flocktune_shared::robot::{Disturbance, RobotModel};

/// A small wheeled ground robot: top speed 60 (6 m/s, above the target's
/// 49.5 so the flock can keep up), acceleration 100 (10 m/s^2, the
/// traction limit mu g of rubber tyres, mu about 1), motors with a time
/// constant of 0.05 s.
pub const SMALL_GROUND_ROBOT: RobotModel =
    RobotModel { radius: 0.5, max_speed: Some(60.0), max_accel: Some(100.0), actuator_lag: Some(0.05) };

/// Realistic sensing: noise of standard deviation 0.05 (5 mm) on every
/// sensed position and 0.05 (5 mm/s) on every velocity coordinate, one
/// controller period (20 ms) of delay, 5 % of the neighbours' messages lost.
pub const REALISTIC_SENSING: Disturbance =
    Disturbance { position_noise: 0.05, velocity_noise: 0.05, delay: 1, loss: 0.05 };
