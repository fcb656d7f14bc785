//! Host side of flocktune: simulate flocks of firmware controllers.
//!
//! - [`sim`]: the simulator and its integrators;
//! - [`grid`]: O(n) neighbour search;
//! - [`hil`]: robots controlled by firmware images under QEMU;
//! - [`metrics`]: CoM error, cost F (equation 7), formation, distances, components;
//! - [`target`], [`world`]: the target's path and the obstacles;
//! - [`stability`]: linear stability of the integrators at given gains;
//! - [`optimize`]: the paper's genetic algorithm;
//! - [`rundata`], [`figures`], [`report`], [`folders`]: a run folder read back, its figures, its
//!   report, and finishing run and optimisation folders;
//! - [`files`]: atomic file writes.
#![deny(missing_docs)]

pub mod figures;
pub mod files;
pub mod folders;
pub mod grid;
pub mod hil;
pub mod metrics;
pub mod optimize;
pub mod report;
pub mod rundata;
pub mod sim;
pub mod stability;
pub mod target;
pub mod world;
