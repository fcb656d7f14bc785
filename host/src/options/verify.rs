//! The options of `flocktune verify` (and the Python package's `verify`)
//! that say how a gain set is verified, beside those of its run.

use super::args::count;
use crate::limits::{MAX_TRIALS, MAX_WORST};

/// How many trials a verification runs, and how many of the worst it lists.
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct TrialArgs {
    /// Trials, each a fresh random start and disturbance stream drawn from --seed.
    #[arg(long, default_value_t = 100, allow_negative_numbers = true, value_parser = count::<u32>(1, i64::from(MAX_TRIALS)))]
    pub trials: u32,
    /// How many of the worst trials to list (smallest separation first).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true, value_parser = count::<usize>(0, MAX_WORST as i64))]
    pub worst: usize,
}
