//! What a robot computes each control period: the control law of La &
//! Sheng (2009), equation (4), over its fixed-capacity sensing buffers,
//! and the safety filter that may change the command.
//!
//! - [`math`]: the micromath-based scalar functions, their measured
//!   accuracy, and [`math::Real`] (one source, two precisions);
//! - [`blocks`]: sigma-norm, bump, phi, sigma_1;
//! - [`action`]: phi_alpha and phi_beta with their adjacency factors;
//! - [`gamma`]: the target (gamma-agent) term;
//! - [`obstacle`]: beta-agents of spheres and walls;
//! - [`neighbour`]: sensed neighbours (alpha-agents) and their order;
//! - [`buffer`]: the fixed-capacity nearest-first sensing buffer;
//! - [`law`]: the validated control law and its derived constants;
//! - [`controller`]: one robot's controller, capacities as const generics;
//! - [`lanes`]: equation (4) for several robots at once, each lane to the
//!   bit the robot's own;
//! - [`safety`]: the on-board safety filter (barrier certificates, an exact small QP).

pub mod action;
pub mod blocks;
pub mod buffer;
pub mod controller;
pub mod gamma;
pub mod lanes;
pub mod law;
pub mod math;
pub mod neighbour;
pub mod obstacle;
pub mod safety;
