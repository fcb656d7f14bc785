//! After tuning: the tuned gains verified on trials the tuning never saw,
//! the best of them that passes certified (rule O5 of `docs/equations.md`).
//!
//! Feasible on the tuning layouts is not safe: the strings of the final
//! population are verified in rank order, feasible ones only, on each
//! scenario tuned on (rule O7), and the first whose every trial on every
//! one is free of contacts and obstacle entries is the one the run ships;
//! at most [`MAX_CANDIDATES`] are tried. When none
//! passes, the best feasible string (or the best string, if none is
//! feasible) ships with its certificate, which says it is unsafe.

use super::fitness::Problem;
use super::state::{derive_seed, SearchState};
use crate::verify::{verify_until, TrialResult, VerifyError, VerifySummary};
use flocktune_shared::Gains;

/// The most strings verified before the best one is shipped unsafe.
pub const MAX_CANDIDATES: usize = 5;

/// The stream of [`derive_seed`] the verification trials are drawn from
/// (the layouts use streams 1 to S, the GA stream 0).
pub const VERIFICATION_STREAM: u64 = 1 << 40;

/// The string a run ships and what verifying it found on its own scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Certification {
    /// The name of the scenario tuned on.
    pub name: String,
    /// Its index in the final population.
    pub chosen: usize,
    /// Strings verified (the chosen one last).
    pub tried: usize,
    /// The seed the trials were drawn from.
    pub seed: u64,
    /// The chosen string's trials.
    pub trials: Vec<TrialResult>,
    /// Their summary.
    pub summary: VerifySummary,
    /// Table I's row for the flock size on the same trials, where the paper has one.
    pub table_i: Option<VerifySummary>,
    /// The same on each other scenario tuned on, in the problem's order.
    pub others: Vec<OtherScenario>,
}

/// What verifying the shipped string found on another scenario tuned on.
#[derive(Clone, Debug, PartialEq)]
pub struct OtherScenario {
    /// The scenario's name.
    pub name: String,
    /// The seed the trials were drawn from.
    pub seed: u64,
    /// The chosen string's trials.
    pub trials: Vec<TrialResult>,
    /// Their summary.
    pub summary: VerifySummary,
    /// Table I's row on the same trials, where the paper has one.
    pub table_i: Option<VerifySummary>,
}

impl Certification {
    /// Whether the shipped string had no contact and no obstacle entry on any scenario.
    pub fn is_safe(&self) -> bool {
        self.summary.is_safe() && self.others.iter().all(|o| o.summary.is_safe())
    }

    /// The bound the shipped blob's certificate states (rule V4): the
    /// largest of the scenarios' own, each counting a trial with both a
    /// contact and an obstacle entry twice, as a certificate does.
    pub fn risk(&self) -> Option<flocktune_shared::risk::RiskBound> {
        let count = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        let summaries = std::iter::once(&self.summary).chain(self.others.iter().map(|o| &o.summary));
        flocktune_shared::certificate::largest_bound(
            summaries.map(|s| {
                (count(s.trials), count(s.trials_with_contacts), count(s.trials_with_obstacle_entries))
            }),
        )
    }
}

/// Verifies the final population of `state` (tuned on `problem`) over
/// `trials` trials on each of its scenarios, drawn from the run's `seed`,
/// on `pool`; [`VerifyError::Stopped`] once `stop` is set.
pub fn certify_best(
    problem: &Problem,
    state: &SearchState,
    trials: u32,
    seed: u64,
    pool: &rayon::ThreadPool,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Certification, VerifyError> {
    let agents = problem.template.agents;
    let per = problem.layout_seeds.len().max(1);
    // Scenario k's trials: stream VERIFICATION_STREAM + k (the gains' own, k = 0, as before).
    let trial_seed = |k: usize| derive_seed(seed, agents, VERIFICATION_STREAM + k as u64);
    let scenarios = 1 + problem.others.len();
    let run = |gains: Gains, k: usize| -> Result<Option<Vec<TrialResult>>, VerifyError> {
        let Ok(valid) = gains.validate() else { return Ok(None) };
        let spec = problem.spec(valid, k * per);
        verify_until(&spec, trials, trial_seed(k), pool, &|_| {}, stop).map(Some)
    };
    // Every scenario, or (`stop_unsafe`) up to the first with an unsafe trial.
    let run_all = |gains: Gains, stop_unsafe: bool| -> Result<Option<Vec<Vec<TrialResult>>>, VerifyError> {
        let mut all = Vec::with_capacity(scenarios);
        for k in 0..scenarios {
            let Some(results) = run(gains, k)? else { return Ok(None) };
            let clean = results.iter().all(|t| !t.unsafe_trial());
            all.push(results);
            if stop_unsafe && !clean {
                break;
            }
        }
        Ok(Some(all))
    };
    let mut first: Option<(usize, Vec<Vec<TrialResult>>)> = None;
    let mut tried = 0;
    let feasible: Vec<usize> =
        (0..state.population.len()).filter(|&i| state.population[i].eval.feasible()).collect();
    let order: Vec<usize> = if feasible.is_empty() { vec![0] } else { feasible };
    for &i in order.iter().take(MAX_CANDIDATES) {
        // The first string verified ships if none passes, with its trials
        // on every scenario; a later one unsafe on one is not verified on the rest.
        let gains = Gains::from_array(state.population[i].string);
        let Some(results) = run_all(gains, first.is_some())? else { continue };
        tried += 1;
        let clean = results.len() == scenarios && results.iter().flatten().all(|t| !t.unsafe_trial());
        if clean || first.is_none() {
            first = Some((i, results));
        }
        if clean {
            break;
        }
    }
    let (chosen, mut results) = first.unwrap_or((0, Vec::new()));
    results.resize_with(scenarios, Vec::new);
    let table_i = |k: usize| -> Result<Option<VerifySummary>, VerifyError> {
        match Gains::paper(agents as u32) {
            Some(g) => Ok(run(g, k)?.map(|r| VerifySummary::of(&r, 0))),
            None => Ok(None),
        }
    };
    let mut others = Vec::with_capacity(scenarios - 1);
    for (k, (trials, template)) in results.split_off(1).into_iter().zip(&problem.others).enumerate() {
        others.push(OtherScenario {
            name: template.scenario.name.to_string(),
            seed: trial_seed(k + 1),
            summary: VerifySummary::of(&trials, 3),
            trials,
            table_i: table_i(k + 1)?,
        });
    }
    let own = results.pop().unwrap_or_default();
    Ok(Certification {
        name: problem.template.scenario.name.to_string(),
        chosen,
        tried,
        seed: trial_seed(0),
        summary: VerifySummary::of(&own, 3),
        trials: own,
        table_i: table_i(0)?,
        others,
    })
}
