//! Monte-Carlo verification of a gain set: T trials of one run, each from a
//! fresh random start and disturbance stream, in parallel and deterministic
//! (a trial's result depends only on its seed, which replays it in
//! `flocktune simulate --seed`).
//!
//! - [`trial`]: what one trial measures;
//! - [`stats`]: percentiles, the worst trials, and the certificate.

pub mod stats;
pub mod trial;

pub use stats::{Percentiles, VerifySummary};
pub use trial::TrialResult;

use crate::limits::MAX_TRIALS;
use crate::run::{run_observed, RunError};
use crate::sim::{NoRemote, RunSpec, SpecError};
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::GainRecord;
use std::fmt;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Why a verification cannot run.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum VerifyError {
    /// No trials were asked for.
    NoTrials,
    /// More trials than [`MAX_TRIALS`].
    TooManyTrials(u32),
    /// The run is invalid.
    Spec(SpecError),
    /// A verification needs random starts: the run has fixed start positions.
    FixedStart,
    /// Another process of an MPI job failed, or the exchange with it did.
    Cluster(crate::cluster::ClusterError),
}

impl fmt::Display for VerifyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoTrials => f.write_str("a verification needs at least one trial"),
            Self::TooManyTrials(t) => write!(f, "{t} trials: at most {MAX_TRIALS} are allowed"),
            Self::Spec(e) => e.fmt(f),
            Self::FixedStart => {
                f.write_str("a verification draws a random start per trial; fixed start positions were given")
            }
            Self::Cluster(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for VerifyError {}

/// The seed of trial `trial` of a verification seeded `seed`: a SplitMix64
/// mix of both, kept to 0..=2^63 - 1 so that `simulate --seed` takes it.
pub fn trial_seed(seed: u64, trial: u32) -> u64 {
    let mut z = seed ^ 0x7665_7269_6679_0000 ^ u64::from(trial).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (z ^ (z >> 31)) >> 1
}

/// Runs `trials` trials of `template` (its seed replaced by each trial's),
/// on `pool`'s threads; `done` is called with the number finished so far.
///
/// The results are in trial order and the same for any number of threads.
pub fn verify(
    template: &RunSpec,
    trials: u32,
    seed: u64,
    pool: &rayon::ThreadPool,
    done: &(dyn Fn(usize) + Sync),
) -> Result<Vec<TrialResult>, VerifyError> {
    if trials == 0 {
        return Err(VerifyError::NoTrials);
    }
    if trials > MAX_TRIALS {
        return Err(VerifyError::TooManyTrials(trials));
    }
    if template.initial_positions.is_some() {
        return Err(VerifyError::FixedStart);
    }
    template.check().map_err(VerifyError::Spec)?;
    let finished = AtomicUsize::new(0);
    pool.install(|| {
        crate::cluster::map_ordered(
            trials as usize,
            |t| {
                let t = t as u32;
                let spec = RunSpec { seed: trial_seed(seed, t), ..template.clone() };
                let summary = match run_observed(&spec, &mut NoRemote, &mut ()) {
                    Ok(s) => s,
                    Err(RunError::Spec(e)) => return Err(VerifyError::Spec(e)),
                    Err(RunError::Observer(never)) => match never {},
                };
                done(finished.fetch_add(1, Ordering::Relaxed) + 1);
                Ok(TrialResult::of(t, &spec, &summary))
            },
            VerifyError::Cluster,
        )
    })
}

/// How `spec`'s trials are simulated, as a blob records it beside its certificate.
pub fn conditions_of(spec: &RunSpec) -> TrialConditions {
    TrialConditions {
        dt: spec.dt as f32,
        update: match spec.integrator {
            crate::sim::Integrator::Paper => UpdateRule::Paper,
            crate::sim::Integrator::Symplectic { substeps } => UpdateRule::Symplectic(substeps),
        },
        target: match spec.target_term {
            flocktune_firmware::TargetTerm::Linear => TargetPull::Linear,
            flocktune_firmware::TargetTerm::Bounded => TargetPull::Bounded,
        },
        start: if spec.scenario.spawn.apart { StartRule::Apart } else { StartRule::Uniform },
    }
}

/// `record` certified by the verification `results` (summarised in
/// `summary`) of `spec` seeded `seed`: the robot, the safety filter and the
/// trial conditions the trials ran with, and their certificate.
pub fn certified(
    mut record: GainRecord,
    spec: &RunSpec,
    results: &[TrialResult],
    summary: &VerifySummary,
    seed: u64,
) -> GainRecord {
    record.robot = *spec.robot.get();
    record.certificate =
        Some(summary.certificate(results, &spec.scenario.name, spec.steps, spec.disturbance, seed));
    record.safety = spec.safety;
    record.conditions = Some(conditions_of(spec));
    record
}
