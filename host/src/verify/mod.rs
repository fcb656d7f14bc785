//! Monte-Carlo verification of a gain set: T trials of one run, each from a
//! fresh random start and disturbance stream, in parallel and deterministic
//! (a trial's result depends only on its seed, which replays it in
//! `flocktune simulate --seed`).
//!
//! - [`trial`]: what one trial measures;
//! - [`stats`]: percentiles, the worst trials, and the certificate;
//! - [`table`]: the summary as one table, rendered as text and Markdown;
//! - [`made_for`]: what a blob was made and certified for, and how a run departs from it;
//! - [`replay`]: a certificate's trials run again and compared with what it says.

pub mod made_for;
pub mod replay;
pub mod stats;
pub mod table;
pub mod trial;

pub use stats::{Percentiles, VerifySummary};
pub use trial::TrialResult;

use crate::limits::MAX_TRIALS;
use crate::run::{run_observed, RunError};
use crate::sim::{NoRemote, RunSpec, SpecError};
use flocktune_shared::certificate::{ScenarioTrials, SubjectDigest, MAX_COVERED_SCENARIOS};
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions};
use flocktune_shared::verdict::ClaimDefect;
use flocktune_shared::{Certificate, GainRecord};
use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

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
    /// Its caller stopped it (the `stop` flag of [`verify_until`]).
    Stopped,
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
            Self::Stopped => f.write_str("the verification was stopped by its caller"),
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
    verify_until(template, trials, seed, pool, done, &AtomicBool::new(false))
}

/// [`verify`], stopped with [`VerifyError::Stopped`] within a step of
/// each running trial once `stop` is set (the Python package's Ctrl-C).
pub fn verify_until(
    template: &RunSpec,
    trials: u32,
    seed: u64,
    pool: &rayon::ThreadPool,
    done: &(dyn Fn(usize) + Sync),
    stop: &AtomicBool,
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
                let summary = match run_observed(&spec, &mut NoRemote, &mut Until(stop)) {
                    Ok(s) => s,
                    Err(RunError::Spec(e)) => return Err(VerifyError::Spec(e)),
                    Err(RunError::Observer(Stopped)) => return Err(VerifyError::Stopped),
                };
                done(finished.fetch_add(1, Ordering::Relaxed) + 1);
                Ok(TrialResult::of(t, &spec, &summary))
            },
            VerifyError::Cluster,
        )
    })
}

/// A trial's caller asked it to stop.
struct Stopped;

/// Watches a trial for its caller's stop.
struct Until<'a>(&'a AtomicBool);

impl crate::run::Observer for Until<'_> {
    type Error = Stopped;
    fn observe<const D: usize>(
        &mut self,
        _: &crate::metrics::StepMetrics,
        _: &crate::sim::Simulation<D>,
    ) -> Result<(), Stopped> {
        if self.0.load(Ordering::Relaxed) {
            return Err(Stopped);
        }
        Ok(())
    }
}

/// How `spec`'s trials are simulated, as a blob records it beside its certificate.
pub fn conditions_of(spec: &RunSpec) -> TrialConditions {
    TrialConditions {
        dt: spec.dt as f32,
        update: spec.integrator.update_rule(),
        target: match spec.target_term {
            flocktune_firmware::TargetTerm::Linear => TargetPull::Linear,
            flocktune_firmware::TargetTerm::Bounded => TargetPull::Bounded,
        },
        start: if spec.scenario.spawn.apart { StartRule::Apart } else { StartRule::Uniform },
    }
}

/// Why gains cannot be certified by a verification of a run.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum CertifyError {
    /// The run is of another flock than the gains are for.
    OtherFlock {
        /// Robots and dimension the gains are for.
        blob: (u32, u8),
        /// Robots and dimension the run has.
        run: (usize, u8),
    },
    /// The run is on another scenario than the gains are for.
    OtherScenario {
        /// The gains' scenario.
        gains: String,
        /// The run's.
        run: String,
    },
    /// The run's certificate would claim what the certificate policy
    /// refuses (`flocktune_firmware::deploy::policy::check_claim`).
    Claim(ClaimDefect),
    /// A scenario file named like a built-in scenario that is not it.
    NotTheBuiltin(String),
    /// Trials diverged: the state became non-finite or left the world.
    Diverged {
        /// Trials that diverged.
        diverged: usize,
        /// Trials run.
        trials: usize,
    },
    /// The run makes robots die or run without their filter, which no
    /// certificate records.
    Faults,
    /// No scenario to certify on.
    NoScenario,
    /// The certificate the trials would give is not one a blob can carry
    /// (a scenario without a name, ...).
    Certificate(flocktune_shared::CertificateError),
    /// More scenarios than a certificate covers ([`MAX_COVERED_SCENARIOS`]).
    TooManyScenarios(usize),
    /// The trials on this scenario run in other conditions, disturbances,
    /// robot, filter or parameters than on the gains' own, which one
    /// certificate cannot record.
    OtherConditions(String),
}

impl fmt::Display for CertifyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::OtherFlock { blob: (n, m), run: (agents, dimension) } => write!(
                f,
                "the gains are for {n} robots in {m}-D: a certificate for them must verify that flock, not {agents} robots in {dimension}-D"
            ),
            Self::OtherScenario { gains, run } => write!(
                f,
                "cannot certify: the gains are for scenario `{gains}` and the trials run `{run}`: a certificate \
                 covers the gains' own scenario (a twin names it in `scenario = ...`)"
            ),
            Self::Claim(d) => write!(f, "cannot certify: {d}"),
            Self::NotTheBuiltin(name) => {
                write!(f, "cannot certify: the scenario is named `{name}` like the built-in one but differs from it")
            }
            Self::Diverged { diverged, trials } => write!(
                f,
                "{diverged} of {trials} trials diverged (the state became non-finite or left the world): such gains are not certified"
            ),
            Self::Faults => f.write_str(
                "cannot certify a run with --dying or --unfiltered: a certificate records no failed robots",
            ),
            Self::NoScenario => f.write_str("cannot certify: no scenario to run the trials on"),
            Self::Certificate(e) => write!(f, "cannot certify: {e}"),
            Self::TooManyScenarios(n) => write!(
                f,
                "cannot certify on {n} scenarios: a certificate covers at most {MAX_COVERED_SCENARIOS}"
            ),
            Self::OtherConditions(name) => write!(
                f,
                "cannot certify: the trials on `{name}` would run at another dt, update rule, target term, start \
                 rule, disturbance, robot, safety filter or flocking parameters than on the gains' own scenario, and \
                 one certificate records one of each"
            ),
        }
    }
}

impl std::error::Error for CertifyError {}

/// Checks, before any trial runs, that verifying `specs` (one run per
/// scenario to cover, the gains' own first) could certify `record`: the
/// same flock, at most [`MAX_COVERED_SCENARIOS`] scenarios, the same
/// trial conditions, disturbances, robot, safety filter and its
/// world, and flocking parameters on each (the blob records one of each), what the
/// certificate would claim allowed by the policy (`check_claim` on the
/// certificate the trials would give, which is also checked as a blob's
/// certificate is: no scenario twice, ...), and a scenario file named like
/// a built-in one is that one (but for how starts are drawn, which the
/// certificate records).
pub fn check_certifiable(record: &GainRecord, specs: &[&RunSpec]) -> Result<(), CertifyError> {
    let Some(first) = specs.first() else { return Err(CertifyError::NoScenario) };
    if specs.len() > MAX_COVERED_SCENARIOS {
        return Err(CertifyError::TooManyScenarios(specs.len()));
    }
    let mut parts = Vec::with_capacity(specs.len());
    for spec in specs {
        check_run(record, spec)?;
        let same = conditions_of(spec) == conditions_of(first)
            && spec.disturbance == first.disturbance
            && spec.robot == first.robot
            && spec.safety == first.safety
            && spec.world() == first.world()
            && spec.params == first.params;
        if !same {
            return Err(CertifyError::OtherConditions(spec.scenario.name.to_string()));
        }
        let summary = VerifySummary::of(&[], 0);
        parts.push(ScenarioTrials {
            trials: 1,
            worst_clearance: (!spec.scenario.obstacles.is_empty()).then_some(f32::MAX),
            ..scenario_trials(spec, &[], &summary, 0)
        });
    }
    let mut claimed = record.clone();
    claimed.robot = *first.robot.get();
    let certificate = certificate_over(first, parts);
    certificate.validate().map_err(CertifyError::Certificate)?;
    match flocktune_firmware::deploy::policy::check_claim(&claimed, &certificate) {
        Err(ClaimDefect::OtherScenario) => Err(CertifyError::OtherScenario {
            gains: record.scenario.to_string(),
            run: first.scenario.name.to_string(),
        }),
        other => other.map_err(CertifyError::Claim),
    }
}

/// The checks of [`check_certifiable`] on one run.
fn check_run(record: &GainRecord, spec: &RunSpec) -> Result<(), CertifyError> {
    if spec.faults.any() {
        return Err(CertifyError::Faults);
    }
    let scenario = &spec.scenario;
    if record.agents as usize != spec.agents || record.dimension != scenario.dimension {
        return Err(CertifyError::OtherFlock {
            blob: (record.agents, record.dimension),
            run: (spec.agents, scenario.dimension),
        });
    }
    if let Some(builtin) = flocktune_shared::scenario::Scenario::builtin(&scenario.name) {
        let mut own = scenario.clone();
        own.robot = None;
        own.disturbance = builtin.disturbance;
        own.spawn.apart = builtin.spawn.apart;
        if own != builtin {
            return Err(CertifyError::NotTheBuiltin(scenario.name.to_string()));
        }
    }
    Ok(())
}

/// What the verification `results` (summarised in `summary`) of `spec`
/// seeded `seed` found on its scenario: the scenario and its facts, the
/// steps, trials, seed, counts and worst distances.
pub fn scenario_trials(
    spec: &RunSpec,
    results: &[TrialResult],
    summary: &VerifySummary,
    seed: u64,
) -> ScenarioTrials {
    let count = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
    ScenarioTrials {
        scenario: spec.scenario.name.clone(),
        scenario_facts: spec.scenario.facts(),
        steps: spec.steps,
        trials: count(summary.trials),
        seed,
        trials_with_contacts: count(summary.trials_with_contacts),
        trials_with_obstacle_entries: count(summary.trials_with_obstacle_entries),
        worst_separation: VerifySummary::worst_separation(results),
        worst_clearance: VerifySummary::worst_clearance(results),
    }
}

/// The certificate of `parts` (at most [`MAX_COVERED_SCENARIOS`]; any
/// beyond are left out, which [`check_certifiable`] refuses first), their
/// trials run in `spec`'s conditions and disturbances; its subject not
/// yet set ([`certified`] binds it to a record).
fn certificate_over(spec: &RunSpec, parts: Vec<ScenarioTrials>) -> Certificate {
    Certificate {
        scenarios: parts.into_iter().take(MAX_COVERED_SCENARIOS).collect(),
        conditions: conditions_of(spec),
        disturbance: spec.disturbance,
        subject: SubjectDigest([0; flocktune_shared::certificate::SUBJECT_DIGEST_LEN]),
    }
}

/// One scenario's verification, as [`certified`] takes it.
#[derive(Clone, Copy, Debug)]
pub struct Verified<'a> {
    /// The run every trial made (but for its seed).
    pub spec: &'a RunSpec,
    /// The trials.
    pub results: &'a [TrialResult],
    /// Their summary.
    pub summary: &'a VerifySummary,
    /// The seed they were drawn from.
    pub seed: u64,
}

/// `record` certified by the verifications `runs`, one per scenario it
/// is to cover, the gains' own first: the robot, the safety filter and
/// its barriers' sampled world the trials ran with, and their
/// certificate, bound to the record
/// (`flocktune_firmware::deploy::blob::certify`).
pub fn certified(mut record: GainRecord, runs: &[Verified<'_>]) -> Result<GainRecord, CertifyError> {
    let Some(first) = runs.first() else { return Err(CertifyError::NoScenario) };
    for run in runs {
        if run.summary.trials_diverged > 0 {
            return Err(CertifyError::Diverged {
                diverged: run.summary.trials_diverged,
                trials: run.summary.trials,
            });
        }
    }
    let specs: Vec<&RunSpec> = runs.iter().map(|r| r.spec).collect();
    check_certifiable(&record, &specs)?;
    record.robot = *first.spec.robot.get();
    record.safety = first.spec.safety;
    record.world = first.spec.world();
    let parts = runs.iter().map(|r| scenario_trials(r.spec, r.results, r.summary, r.seed)).collect();
    Ok(flocktune_firmware::deploy::blob::certify(record, certificate_over(first.spec, parts)))
}
