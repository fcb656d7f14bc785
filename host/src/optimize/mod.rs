//! Tuning the six gains: the paper's genetic algorithm and what it needs.
//!
//! - [`ga`]: the GA itself (ranking, mating, selection, the generation loop);
//! - [`operators`]: random strings and crossover in the search box;
//! - [`fitness`]: a string's F over seeded layouts and the acceptance test;
//! - [`checkpoint`]: the saved state of an interrupted run, bit-exact.

pub mod checkpoint;
pub mod fitness;
pub mod ga;
pub mod operators;

pub use ga::{derive_seed, rank, Candidate, Ga, GaConfig, GaError, GaState, GenerationRecord};
