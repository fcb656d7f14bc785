//! The flocktune flocking controller: `no_std`, no allocation, bounded memory.
//!
//! It implements the distributed flocking control with obstacle avoidance and
//! a moving target of La & Sheng (IEEE SMC 2009), equation (4), built on
//! Olfati-Saber (IEEE TAC 2006), for robots in 2-D or 3-D (`D` = 2 or 3):
//!
//! ```text
//! u_i = c1a sum_j phi_alpha(||q_j - q_i||_s) n_ij + c2a sum_j a_ij (p_j - p_i)
//!     + c1b sum_k phi_beta(||qhat_ik - q_i||_s) nhat_ik + c2b sum_k b_ik (phat_ik - p_i)
//!     - c1t (q_i - q_t) - c2t (p_i - p_t)
//! ```
//!
//! Every equation is restated, with the function that implements it, in
//! `docs/equations.md`. The modules:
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
//! - [`safety`]: the on-board safety filter (barrier certificates, an exact small QP);
//! - [`blob`]: the gain blob flashed onto a robot: encoding, decoding, validation;
//! - [`trust`]: signed gain blobs and the keys an image trusts;
//! - [`slots`]: the two gain slots in NOR flash, booted newest-valid-first;
//! - [`update`]: gain updates over the link: chunks, the checks, the install;
//! - [`service`]: a robot's side of its link: boot on the newest slot, serve
//!   sense frames and updates;
//! - [`boot`]: the line the firmware image reports at boot;
//! - [`wire`]: conversions between the controller's types and the HIL frames;
//! - [`link`], [`hil`]: the serial framing and the robot's side of hardware-in-the-loop.
//!
//! Parameters and gains are validated once ([`flocktune_shared::FlockParams::validate`],
//! [`flocktune_shared::Gains::validate`]) into a [`ControlLaw`] that the
//! controller trusts; nothing in this crate panics on any input.
#![no_std]
#![deny(missing_docs)]

pub mod action;
pub mod blob;
pub mod blocks;
pub mod boot;
pub mod buffer;
pub mod controller;
pub mod gamma;
pub mod hil;
pub mod law;
pub mod link;
pub mod math;
pub mod neighbour;
pub mod obstacle;
pub mod safety;
pub mod service;
pub mod slots;
pub mod trust;
pub mod update;
pub mod wire;

pub use controller::{Control, Controller, Sensed, Status};
pub use gamma::TargetTerm;
pub use law::ControlLaw;
pub use neighbour::Neighbour;
pub use obstacle::{BetaAgent, ObstacleShape};

/// A vector of the robot's space, R^D.
pub type Vector<const D: usize> = nalgebra::SVector<f32, D>;

/// The zero vector, in a `const` context.
pub(crate) const fn zero_vector<const D: usize>() -> Vector<D> {
    Vector::<D>::from_array_storage(nalgebra::ArrayStorage([[0.0; D]; 1]))
}

/// Position and velocity of a robot or of the target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentState<const D: usize> {
    /// Position q.
    pub q: Vector<D>,
    /// Velocity p.
    pub p: Vector<D>,
}
