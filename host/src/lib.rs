//! Host side of flocktune: simulate flocks of firmware controllers.
//!
//! - [`sim`]: the simulator and its integrators;
//! - [`grid`]: O(n) neighbour search;
//! - [`hil`]: robots controlled by firmware images under QEMU;
//! - [`metrics`]: CoM error, cost F (equation 7), formation, distances, components;
//! - [`target`], [`world`]: the target's path and the obstacles;
//! - [`stability`]: linear stability of the integrators at given gains;
//! - [`optimize`]: the paper's genetic algorithm.
#![deny(missing_docs)]

pub mod grid;
pub mod hil;
pub mod metrics;
pub mod optimize;
pub mod sim;
pub mod stability;
pub mod target;
pub mod world;
