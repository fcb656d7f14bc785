//! Tuning the six gains: the paper's genetic algorithm, CMA-ES beside it,
//! and what both need.
//!
//! - [`ga`]: the GA itself (ranking, mating, selection, the generation loop);
//! - [`cmaes`]: CMA-ES in the search box's unit cube, with the GA's budget;
//! - [`operators`]: the search box, random strings and crossover;
//! - [`fitness`]: a string's F over seeded layouts, the acceptance test,
//!   the objective and the constraint violation;
//! - [`search`]: either algorithm behind one interface;
//! - [`certify`]: the tuned gains verified on unseen trials, the best safe one chosen;
//! - [`checkpoint`]: the saved state of an interrupted run, bit-exact.

pub mod certify;
pub mod checkpoint;
pub mod cmaes;
pub mod fitness;
pub mod ga;
pub mod operators;
pub mod search;

pub use fitness::{Constraints, Objective, Rejections};
pub use ga::{derive_seed, rank, Candidate, Ga, GaConfig, GaError, GaState, GenerationRecord};
pub use search::{Algorithm, Search};
