//! The optimisation job (`flocktune optimize`): gains tuned for one or
//! several flock sizes in turn, from the safe job's defaults or the
//! paper's ([`Preset`]), checkpointed after every generation, resumed from
//! the last finished one, certified on trials the tuning never saw, and
//! written as an optimisation folder.
//!
//! [`plan`] checks everything a job can be refused for before any
//! simulation runs (every setting, each flock size's runs, the search box
//! against the gains a controller accepts, whether the tuned gains could
//! be certified); [`run`] does the work. Checkpoints live beside the
//! output folder (`.NAME.checkpoints/`), the folder is built beside its
//! target and moved into place when complete, so an interrupted or failed
//! run leaves an existing folder as it was. A checkpoint is resumed only
//! by a job of the same settings ([`Fingerprint`]) and only after its
//! contents pass the checks a fresh run's settings pass.

use crate::files::{
    check_folder_inputs, check_replaceable, read_bounded, write_atomic, FolderError, FolderKind, ReadError,
    StagedDir,
};
use crate::limits::{MAX_AGENTS, MAX_CHECKPOINT_BYTES, MAX_FLOCK_SIZES};
use crate::metrics::Thresholds;
use crate::notes::{Note, NoteLevel};
use crate::optimize::certify::{certify_best, Certification};
use crate::optimize::checkpoint::{Checkpoint, CheckpointError, Fingerprint};
use crate::optimize::fitness::Problem;
use crate::optimize::operators::{BoxError, Draw, GeneBound, Ordering, Sampling, SearchBox};
use crate::optimize::{
    derive_seed, Algorithm, Constraints, Objective, Search, SearchConfig, SearchError, SearchState,
};
use crate::output::optimization::{write_optimization, OutputError, Settings, SizeOutcome};
use crate::sim::{Barriers, Cooperation, Integrator, RunSpec, SpecError};
use crate::verify::{CertifyError, VerifyError};
use flocktune_firmware::TargetTerm;
use flocktune_shared::robot::{Disturbance, ValidRobot};
use flocktune_shared::scenario::Scenario;
use flocktune_shared::{GainRecord, Gains, SafetySettings};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering as AtomicOrdering};
use std::time::Instant;

/// Which defaults a job starts from; every setting given overrides its preset's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Preset {
    /// Gains that are safe to flash: CMA-ES ranking strings by their
    /// constraint violation, contacts and obstacle entries as broken
    /// constraints, five layouts started apart, the wide box
    /// ([`SearchBox::WIDE`]) drawn log-uniformly with no ordering, and the
    /// result certified over 100 trials the tuning never saw.
    #[default]
    Safe,
    /// The paper's GA exactly as Table I was made: rejecting broken
    /// constraints, Gaussian draws in the paper's box with its ordering,
    /// one layout of the scenario's start, no safety constraint, no
    /// certification.
    Paper,
}

/// Which optimiser a job asks for (its constants are the job's).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Optimiser {
    /// The paper's genetic algorithm.
    Ga,
    /// CMA-ES with the same budget.
    Cmaes,
}

/// An optimisation as asked for: `None` takes the preset's default.
#[derive(Clone, Debug)]
pub struct JobSpec {
    /// The defaults.
    pub preset: Preset,
    /// The scenario tuned on.
    pub scenario: Scenario,
    /// Other scenarios the gains are tuned and certified for beside it
    /// (rule O7; at most one: a certificate covers two).
    pub also_on: Vec<Scenario>,
    /// The flock sizes, tuned in turn ([`default_flock_sizes`] when none are given).
    pub agents: Vec<usize>,
    /// M: strings per generation.
    pub population: usize,
    /// K: parents the GA keeps [default 10; CMA-ES takes none].
    pub keep: Option<usize>,
    /// G: generations after the initial population.
    pub generations: u32,
    /// Most strings drawn for one slot before giving up.
    pub max_draws: usize,
    /// Iterations per simulation [default: the scenario's].
    pub steps: Option<u32>,
    /// Controller period [default: the scenario's].
    pub dt: Option<f64>,
    /// Seed of every random draw.
    pub seed: u64,
    /// S: layouts each string is scored on [Safe: 5; Paper: 1].
    pub layouts: Option<usize>,
    /// Theta1..Theta3.
    pub thresholds: Thresholds,
    /// Count contacts and obstacle entries as broken constraints (always so with [`Preset::Safe`]).
    pub require_safe: bool,
    /// How broken constraints are treated [Safe: rank; Paper: reject].
    pub constraints: Option<Constraints>,
    /// The optimiser [Safe: CMA-ES; Paper: the GA].
    pub optimiser: Option<Optimiser>,
    /// How a string's layouts' F are combined.
    pub objective: Objective,
    /// How genes are drawn [Safe: log-uniform; Paper: Gaussian].
    pub sampling: Option<Sampling>,
    /// The ordering strings obey [Safe: none; Paper: the paper's].
    pub ordering: Option<Ordering>,
    /// Gene intervals replacing the preset box's, in order.
    pub bounds: Vec<GeneBound>,
    /// Trials the tuned gains are certified over (0: not certified) [Safe: [`DEFAULT_CERTIFY_TRIALS`]; Paper: 0].
    pub certify_trials: Option<u32>,
    /// Integrator [default: [`Integrator::default_for`] the robot: the
    /// paper's update for a robot without limits, the exact motion for one
    /// with them].
    pub integrator: Option<Integrator>,
    /// Target term.
    pub target_term: TargetTerm,
    /// The robot [default: the scenario's].
    pub robot: Option<ValidRobot>,
    /// The sensing disturbances [default: the scenario's].
    pub disturbance: Option<Disturbance>,
    /// The on-board safety filter, if the robots run it.
    pub safety: Option<SafetySettings>,
    /// Which barriers the filter imposes.
    pub barriers: Barriers,
    /// What sampled barriers count on neighbours to do (rule S11).
    pub cooperation: Cooperation,
    /// Whether sampled barriers keep each robot's speed one it can stop
    /// from within its sensing range (rule S12; [`RunSpec::sensing_range`]).
    pub keep_within_sight: bool,
    /// Whether starts are drawn apart [Safe: apart; Paper: the scenario's rule].
    pub start_apart: Option<bool>,
    /// Files the job reads (a scenario file): the output folder may not hold them.
    pub inputs: Vec<PathBuf>,
}

impl JobSpec {
    /// A job on `scenario` with every default of `preset` (the paper's
    /// M = 15, G = 15, seed 1).
    pub fn new(preset: Preset, scenario: Scenario) -> Self {
        Self {
            preset,
            scenario,
            also_on: Vec::new(),
            agents: Vec::new(),
            population: 15,
            keep: None,
            generations: 15,
            max_draws: 100,
            steps: None,
            dt: None,
            seed: 1,
            layouts: None,
            thresholds: Thresholds::default(),
            require_safe: false,
            constraints: None,
            optimiser: None,
            objective: Objective::Mean,
            sampling: None,
            ordering: None,
            bounds: Vec::new(),
            certify_trials: None,
            integrator: None,
            target_term: TargetTerm::Linear,
            robot: None,
            disturbance: None,
            safety: None,
            barriers: Barriers::Continuous,
            cooperation: Cooperation::Shared,
            keep_within_sight: false,
            start_apart: None,
            inputs: Vec::new(),
        }
    }
}

/// The flock sizes a job tunes when none are given: 45 (the paper's GA
/// experiment) on a built-in scenario, a scenario file's own.
pub fn default_flock_sizes(scenario: &Scenario, from_file: bool) -> Vec<usize> {
    if from_file {
        vec![scenario.agents as usize]
    } else {
        vec![45]
    }
}

/// One flock size, ready to tune.
#[derive(Clone, Debug)]
pub struct SizePlan {
    /// Flock size.
    pub agents: usize,
    /// What each string is scored on.
    pub problem: Problem,
    /// What a checkpoint of it must match.
    pub fingerprint: Fingerprint,
}

/// A job whose every setting has been checked: [`run`] it.
#[derive(Clone, Debug)]
pub struct Job {
    scenario: Scenario,
    config: SearchConfig,
    algorithm: Algorithm,
    layouts: usize,
    seed: u64,
    thresholds: Thresholds,
    require_safe: bool,
    objective: Objective,
    certify_trials: u32,
    sizes: Vec<SizePlan>,
    inputs: Vec<PathBuf>,
}

impl Job {
    /// The flock sizes, in the order they are tuned.
    pub fn sizes(&self) -> &[SizePlan] {
        &self.sizes
    }

    /// The search's counts and draws.
    pub fn config(&self) -> &SearchConfig {
        &self.config
    }

    /// The optimiser.
    pub fn algorithm(&self) -> Algorithm {
        self.algorithm
    }

    /// Trials the tuned gains are certified over (0: none).
    pub fn certify_trials(&self) -> u32 {
        self.certify_trials
    }

    /// The scenario tuned on, with the job's start rule.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The run of the largest flock size (what a thread pool is sized for).
    pub fn largest_run(&self) -> Option<&RunSpec> {
        self.sizes.iter().map(|s| &s.problem.template).max_by_key(|t| t.agents)
    }

    /// What the job was run with, as the folder's reports state it.
    pub fn settings(&self) -> Settings<'_> {
        Settings {
            scenario: &self.scenario,
            layouts: self.layouts,
            seed: self.seed,
            config: &self.config,
            ordering: self.sizes.first().map_or(Ordering::None, |s| s.problem.ordering),
            thresholds: self.thresholds,
            require_safe: self.require_safe,
            algorithm: self.algorithm,
            objective: self.objective,
        }
    }
}

/// Checks `spec` and builds each flock size's problem: every refusal a
/// job can meet, before any simulation.
pub fn plan(spec: &JobSpec) -> Result<Job, JobError> {
    let paper = spec.preset == Preset::Paper;
    let t = spec.thresholds;
    for (name, value) in [
        ("--theta1", t.iteration_difference),
        ("--theta2", t.com_distance),
        ("--theta3", t.formation_variance),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(JobError::Threshold(name));
        }
    }
    check_flock_sizes(&spec.agents)?;
    check_other_scenarios(&spec.scenario, &spec.also_on)?;
    let algorithm = match (spec.optimiser.unwrap_or(pick(paper, Optimiser::Cmaes, Optimiser::Ga)), spec.keep)
    {
        (Optimiser::Cmaes, Some(_)) => return Err(JobError::KeepWithCmaes),
        (Optimiser::Cmaes, None) => Algorithm::Cmaes,
        (Optimiser::Ga, keep) => Algorithm::Ga { keep: keep.unwrap_or(10) },
    };
    let bounds =
        pick(paper, SearchBox::WIDE, SearchBox::PAPER).with_bounds(&spec.bounds).map_err(JobError::Bound)?;
    let config = SearchConfig {
        population: spec.population,
        generations: spec.generations,
        max_draws: spec.max_draws,
        draw: Draw {
            bounds,
            sampling: spec.sampling.unwrap_or(pick(paper, Sampling::LogUniform, Sampling::Gaussian)),
        },
        constraints: spec.constraints.unwrap_or(pick(paper, Constraints::Rank, Constraints::Reject)),
    };
    config.check().map_err(|error| JobError::Refused { agents: None, error })?;
    let mut scenario = spec.scenario.clone();
    if let Some(apart) = spec.start_apart.or((!paper).then_some(true)) {
        scenario.spawn.apart = apart;
    }
    let layouts = spec.layouts.unwrap_or(pick(paper, 5, 1));
    let require_safe = spec.require_safe || !paper;
    let certify_trials = spec.certify_trials.unwrap_or(pick(paper, DEFAULT_CERTIFY_TRIALS, 0));
    let ordering = spec.ordering.unwrap_or(pick(paper, Ordering::None, Ordering::Paper));
    let params = scenario.params.validate().map_err(JobError::Params)?;
    let robot = match spec.robot {
        Some(r) => r,
        None => scenario.robot().validate().map_err(JobError::Robot)?,
    };
    let common = Common {
        spec,
        scenario: &scenario,
        params,
        robot,
        layouts,
        require_safe,
        ordering,
        certify_trials,
        config: &config,
        algorithm,
    };
    let sizes = spec.agents.iter().map(|&agents| common.size(agents)).collect::<Result<Vec<_>, _>>()?;
    Ok(Job {
        scenario,
        config,
        algorithm,
        layouts,
        seed: spec.seed,
        thresholds: spec.thresholds,
        require_safe,
        objective: spec.objective,
        certify_trials,
        sizes,
        inputs: spec.inputs.clone(),
    })
}

/// What every flock size of a job shares, resolved.
struct Common<'a> {
    spec: &'a JobSpec,
    scenario: &'a Scenario,
    params: flocktune_shared::ValidParams,
    robot: ValidRobot,
    layouts: usize,
    require_safe: bool,
    ordering: Ordering,
    certify_trials: u32,
    config: &'a SearchConfig,
    algorithm: Algorithm,
}

impl Common<'_> {
    /// The run of `agents` robots on `scenario` the job scores (its gains
    /// replaced by each evaluation): the job's steps and dt, else
    /// `scenario`'s own; the job's update rule, robot, filter, and
    /// disturbances and start rule (else those of the scenario tuned on),
    /// whichever scenario it is, since one blob records one of each.
    fn template_on(
        &self,
        scenario: Scenario,
        placeholder: flocktune_shared::ValidGains,
        agents: usize,
    ) -> RunSpec {
        let spec = self.spec;
        let template = RunSpec {
            steps: spec.steps.unwrap_or(scenario.steps),
            dt: spec.dt.unwrap_or(scenario.dt),
            integrator: spec.integrator.unwrap_or_else(|| Integrator::default_for(self.robot.get())),
            target_term: spec.target_term,
            robot: self.robot,
            disturbance: spec.disturbance.unwrap_or(self.scenario.disturbance),
            safety: spec.safety,
            barriers: spec.barriers,
            cooperation: spec.cooperation,
            ..RunSpec::new(scenario, self.params, placeholder, agents)
        };
        RunSpec { sight: spec.keep_within_sight.then(|| template.sensing_range()), ..template }
    }

    /// Flock size `agents`'s problem, checked.
    fn size(&self, agents: usize) -> Result<SizePlan, JobError> {
        let (spec, scenario) = (self.spec, self.scenario);
        // Placeholder gains: every evaluation replaces them.
        let placeholder = Gains::paper(20).and_then(|g| g.validate().ok()).ok_or(JobError::NoTableI)?;
        let mut template = self.template_on(scenario.clone(), placeholder, agents);
        let mut others: Vec<RunSpec> = spec
            .also_on
            .iter()
            .map(|other| {
                let mut other = other.clone();
                other.spawn.apart = scenario.spawn.apart;
                self.template_on(other, placeholder, agents)
            })
            .collect();
        // One blob keeps one sight on every scenario it is for: the
        // shortest sensing range among them (rule S12), so that what the
        // robots cannot yet sense on any of them is never inside their
        // braking distance.
        if spec.keep_within_sight {
            let sight = others.iter().map(RunSpec::sensing_range).fold(template.sensing_range(), f32::min);
            template.sight = Some(sight);
            for o in &mut others {
                o.sight = Some(sight);
            }
        }
        template.check().map_err(|error| JobError::Spec { agents, error })?;
        for t in &others {
            t.check().map_err(|error| JobError::OtherSpec {
                name: t.scenario.name.to_string(),
                agents,
                error,
            })?;
        }
        if self.certify_trials > 0 {
            let tuned = GainRecord {
                dimension: scenario.dimension,
                agents: agents as u32,
                params: scenario.params,
                gains: *placeholder.get(),
                scenario: scenario.name.clone(),
                fitness: f32::NAN,
                seed: spec.seed,
                robot: *template.robot.get(),
                safety: template.safety,
                world: template.world(),
                certificate: None,
            };
            let specs: Vec<&RunSpec> = std::iter::once(&template).chain(&others).collect();
            crate::verify::check_certifiable(&tuned, &specs)
                .map_err(|error| JobError::NotCertifiable { agents, error })?;
        }
        let layout_seeds = (0..self.layouts as u64).map(|s| derive_seed(spec.seed, agents, 1 + s)).collect();
        let problem = Problem {
            template,
            others,
            layout_seeds,
            thresholds: spec.thresholds,
            require_safe: self.require_safe,
            objective: spec.objective,
            ordering: self.ordering,
        };
        Search::new(self.algorithm, self.config, &problem)
            .map_err(|error| JobError::Refused { agents: Some(agents), error })?;
        let fingerprint = Fingerprint::of(&problem, self.config, self.algorithm, spec.seed);
        Ok(SizePlan { agents, problem, fingerprint })
    }
}

/// Trials the safe job certifies its gains over: clean, they bound the
/// risk of a contact or obstacle entry per run at 0.50 % (95 %
/// Clopper-Pearson, rule V4; 598 is the fewest that do).
pub const DEFAULT_CERTIFY_TRIALS: u32 = 600;

/// The safe job's `safe` or, with `paper`, the paper's `paper_value`.
fn pick<T>(paper: bool, safe: T, paper_value: T) -> T {
    if paper {
        paper_value
    } else {
        safe
    }
}

/// The other scenarios a job tunes on (rule O7): at most as many as a
/// certificate covers beside the gains' own, none the tuned-on one or
/// given twice, each of its dimension and flocking parameters.
fn check_other_scenarios(scenario: &Scenario, others: &[Scenario]) -> Result<(), JobError> {
    if others.len() >= flocktune_shared::certificate::MAX_COVERED_SCENARIOS {
        return Err(JobError::TooManyScenarios(others.len()));
    }
    for (i, other) in others.iter().enumerate() {
        let name = other.name.as_str();
        if name == scenario.name.as_str() || others[..i].iter().any(|o| o.name == other.name) {
            return Err(JobError::RepeatedScenario(name.to_owned()));
        }
        if other.params != scenario.params {
            return Err(JobError::OtherParams(name.to_owned()));
        }
        if other.dimension != scenario.dimension {
            return Err(JobError::OtherDimension {
                name: name.to_owned(),
                dimension: other.dimension,
                expected: scenario.dimension,
            });
        }
    }
    Ok(())
}

fn check_flock_sizes(agents: &[usize]) -> Result<(), JobError> {
    if agents.is_empty() {
        return Err(JobError::NoFlockSizes);
    }
    if agents.len() > MAX_FLOCK_SIZES {
        return Err(JobError::TooManyFlockSizes(agents.len()));
    }
    for (k, &n) in agents.iter().enumerate() {
        if n == 0 || n > MAX_AGENTS as usize {
            return Err(JobError::FlockSize(n));
        }
        if agents[..k].contains(&n) {
            return Err(JobError::DuplicateFlockSize(n));
        }
    }
    Ok(())
}

/// Where a job writes, whether it continues an interrupted one, and what
/// stops it.
#[derive(Clone, Copy, Debug)]
pub struct RunOptions<'a> {
    /// The optimisation folder (built beside it, moved into place when complete).
    pub out: &'a Path,
    /// Continue from the checkpoints beside `out`.
    pub resume: bool,
    /// Also draw each flock size's run as an animated GIF.
    pub gif: bool,
    /// Once set, the job stops ([`JobError::Stopped`]): after the
    /// generation it is in, its checkpoint kept, or within a step of each
    /// running trial of its certification.
    pub stop: Option<&'a AtomicBool>,
}

/// What a running job reports, in order.
#[derive(Debug)]
#[non_exhaustive]
pub enum Event<'a> {
    /// A flock size's search begins: from its initial population, or
    /// resumed after generation `resumed_from` from `checkpoint`.
    Started {
        /// Flock size.
        agents: usize,
        /// Generations the search runs after the initial population.
        generations: u32,
        /// Strings per generation and layouts per string.
        strings: (usize, usize),
        /// The last finished generation of the checkpoint resumed.
        resumed_from: Option<u32>,
        /// The checkpoint kept after every generation.
        checkpoint: &'a Path,
    },
    /// `--resume` found no checkpoint for a flock size: it starts afresh.
    NoCheckpoint {
        /// Flock size.
        agents: usize,
        /// Where it was looked for.
        checkpoint: &'a Path,
    },
    /// A generation finished (generation 0 is the initial population).
    Generation {
        /// Flock size.
        agents: usize,
        /// The state after it.
        state: &'a SearchState,
        /// Generations the search runs after the initial population.
        generations: u32,
        /// Strings simulated per second by this process so far.
        rate: f64,
    },
    /// A flock size's search finished.
    Tuned {
        /// Flock size.
        agents: usize,
        /// The final state (the best string first).
        state: &'a SearchState,
        /// How broken constraints were treated.
        constraints: Constraints,
        /// Seconds the search took in this process.
        seconds: f64,
    },
    /// The tuned gains were verified on unseen trials.
    Certified {
        /// Flock size.
        agents: usize,
        /// Trials per string.
        trials: u32,
        /// What was found.
        certification: &'a Certification,
        /// Seconds it took.
        seconds: f64,
    },
    /// The folder is in place.
    Written {
        /// The folder.
        out: &'a Path,
        /// Figures drawn.
        figures: usize,
        /// Seconds the folder took.
        seconds: f64,
    },
}

impl Event<'_> {
    /// What the event tells the user beyond progress: a resume that found
    /// no checkpoint (a note); gains that meet no constraint, or whose
    /// verification found them unsafe or rests on fewer trials than the
    /// default policy's (warnings).
    pub fn said(&self) -> Option<Note> {
        let note = |level, text| Some(Note { level, text });
        match self {
            Self::NoCheckpoint { agents, checkpoint } => note(
                NoteLevel::Note,
                format!(
                    "no checkpoint for {agents} robots in {}: starting at generation 0",
                    checkpoint.parent().unwrap_or(checkpoint).display()
                ),
            ),
            Self::Tuned { agents, state, .. } => {
                let best = &state.population.first()?.eval;
                if best.feasible() {
                    return None;
                }
                note(
                    NoteLevel::Warning,
                    format!(
                        "{agents} robots: no string met every constraint ({}; least violation {:.4}); \
                         the gains written are the least infeasible, not safe ones",
                        best.verdict.name(),
                        best.violation
                    ),
                )
            }
            Self::Certified { agents, trials, certification: c, .. }
                if !(c.is_safe()
                    && *trials >= flocktune_firmware::deploy::policy::GainPolicy::DEFAULT_MIN_TRIALS) =>
            {
                note(NoteLevel::Warning, format!("{agents} robots: {}", certified_line(c, *trials)))
            }
            _ => None,
        }
    }
}

/// Receives a job's [`Event`]s (the CLI shows them as a progress bar on a
/// terminal, plain lines elsewhere).
pub trait Progress {
    /// One event.
    fn event(&mut self, event: Event<'_>);
}

/// No progress shown.
impl Progress for () {
    fn event(&mut self, _: Event<'_>) {}
}

/// The checkpoint of flock size `agents` in the job's checkpoint folder `dir`.
pub fn checkpoint_path(dir: &Path, agents: usize) -> PathBuf {
    dir.join(format!("checkpoint-{agents}.ftck"))
}

/// The folder beside `out` that keeps a job's checkpoints.
pub fn checkpoint_dir(out: &Path) -> Result<PathBuf, JobError> {
    StagedDir::sibling(out, "checkpoints").map_err(JobError::Folder)
}

/// Runs `job` on `pool`, writing its folder to `options.out`; returns what
/// each flock size found. In an MPI job every process runs it and the
/// first writes the checkpoints and the folder.
pub fn run(
    job: &Job,
    options: &RunOptions<'_>,
    pool: &rayon::ThreadPool,
    progress: &mut dyn Progress,
) -> Result<Vec<SizeOutcome>, JobError> {
    let out = options.out;
    check_replaceable(out, FolderKind::Optimization).map_err(JobError::Folder)?;
    let inputs: Vec<&Path> = job.inputs.iter().map(PathBuf::as_path).collect();
    check_folder_inputs(out, &inputs).map_err(JobError::Inputs)?;
    let dir = checkpoint_dir(out)?;
    let mut resumed = Vec::with_capacity(job.sizes.len());
    for size in &job.sizes {
        resumed.push(resumed_state(&dir, size, job, options.resume, pool, progress)?);
    }
    let root = crate::cluster::is_root();
    // Made now, so that a folder that cannot be written fails before the work.
    if root {
        std::fs::create_dir_all(&dir).map_err(|source| JobError::CreateDir { path: dir.clone(), source })?;
    }
    let mut outcomes = Vec::with_capacity(job.sizes.len());
    for (size, state) in job.sizes.iter().zip(resumed) {
        outcomes.push(tune(job, size, state, pool, (&dir, options.stop), progress)?);
    }
    if !root {
        return Ok(outcomes);
    }
    let started = Instant::now();
    let staged = StagedDir::begin(out, FolderKind::Optimization).map_err(JobError::Folder)?;
    let figures = write_optimization(staged.path(), &job.settings(), &outcomes, options.gif)
        .map_err(|error| JobError::Output { out: out.to_owned(), error })?;
    staged.commit().map_err(JobError::Folder)?;
    progress.event(Event::Written {
        out,
        figures: figures.files().count(),
        seconds: started.elapsed().as_secs_f64(),
    });
    // The outputs are in place: this job's checkpoints are of no further
    // use (others, of flock sizes another job left, stay).
    for r in &outcomes {
        let _ = std::fs::remove_file(checkpoint_path(&dir, r.agents));
    }
    let _ = std::fs::remove_dir(&dir);
    Ok(outcomes)
}

/// The saved state to continue from, if there is one and `resume` asks for it.
fn resumed_state(
    dir: &Path,
    size: &SizePlan,
    job: &Job,
    resume: bool,
    pool: &rayon::ThreadPool,
    progress: &mut dyn Progress,
) -> Result<Option<SearchState>, JobError> {
    let path = checkpoint_path(dir, size.agents);
    if !path.exists() {
        if resume {
            progress.event(Event::NoCheckpoint { agents: size.agents, checkpoint: &path });
        }
        return Ok(None);
    }
    if !resume {
        return Err(JobError::InterruptedRun(path));
    }
    let bytes = read_bounded(&path, MAX_CHECKPOINT_BYTES as u64)
        .map_err(|error| JobError::ReadCheckpoint { path: path.clone(), error })?;
    let cp =
        Checkpoint::decode(&bytes).map_err(|error| JobError::Checkpoint { path: path.clone(), error })?;
    if cp.fingerprint != size.fingerprint {
        let differing = differing_settings(&cp.fingerprint, &size.fingerprint);
        return Err(JobError::OtherSettings { path, differing });
    }
    Search::new(job.algorithm, &job.config, &size.problem)
        .and_then(|search| search.check_state(&cp.state))
        .map_err(|error| JobError::BadCheckpoint { path: path.clone(), error })?;
    // The population's scores are simulated again: a checkpoint holds only
    // what its strings really score (the runs are deterministic, so an
    // honest checkpoint agrees bit for bit).
    let strings: Vec<_> = cp.state.population.iter().map(|c| c.string).collect();
    let again = pool
        .install(|| size.problem.evaluate(&strings))
        .map_err(|error| JobError::BadCheckpoint { path: path.clone(), error: error.into() })?;
    let same = |a: &crate::optimize::fitness::Evaluation, b: &crate::optimize::fitness::Evaluation| {
        [(a.score, b.score), (a.mean, b.mean), (a.worst, b.worst), (a.violation, b.violation)]
            .iter()
            .all(|(x, y)| x.to_bits() == y.to_bits())
            && a.verdict == b.verdict
    };
    if cp.state.population.iter().zip(&again).any(|(c, e)| !same(&c.eval, e)) {
        return Err(JobError::BadCheckpoint {
            path,
            error: SearchError::InconsistentState("its strings do not score what it says they do"),
        });
    }
    Ok(Some(cp.state))
}

fn save_checkpoint(dir: &Path, fingerprint: &Fingerprint, state: &SearchState) -> Result<(), JobError> {
    // In an MPI job, the first process keeps the checkpoint.
    if !crate::cluster::is_root() {
        return Ok(());
    }
    std::fs::create_dir_all(dir).map_err(|source| JobError::CreateDir { path: dir.to_owned(), source })?;
    let cp = Checkpoint { fingerprint: fingerprint.clone(), state: state.clone() };
    let path = checkpoint_path(dir, fingerprint.agents);
    write_atomic(&path, &cp.encode()).map_err(|source| JobError::WriteCheckpoint { path, source })
}

/// The error that stops a search. A search that fails (too many rejected
/// draws) fails the same way when resumed with the same settings: its
/// checkpoint is of no use, so it goes; one stopped by another process of
/// an MPI job keeps it.
fn give_up(error: SearchError, dir: &Path, agents: usize) -> JobError {
    let path = checkpoint_path(dir, agents);
    if let SearchError::Cluster(_) = error {
        return JobError::Search { agents: Some(agents), error, checkpoint: Some(path) };
    }
    if crate::cluster::is_root() {
        let _ = std::fs::remove_file(path);
        let _ = std::fs::remove_dir(dir);
    }
    JobError::Search { agents: Some(agents), error, checkpoint: None }
}

/// A stop flag never set.
static NEVER: AtomicBool = AtomicBool::new(false);

/// Whether `stop` is set.
fn stopped(stop: Option<&AtomicBool>) -> bool {
    stop.is_some_and(|s| s.load(AtomicOrdering::Relaxed))
}

/// Runs (or continues) the search for one flock size, checkpointing every
/// generation, then certifies its result.
fn tune(
    job: &Job,
    size: &SizePlan,
    resumed: Option<SearchState>,
    pool: &rayon::ThreadPool,
    (dir, stop): (&Path, Option<&AtomicBool>),
    progress: &mut dyn Progress,
) -> Result<SizeOutcome, JobError> {
    let SizePlan { agents, problem, fingerprint } = size;
    let agents = *agents;
    let search = Search::new(job.algorithm, &job.config, problem).map_err(|error| JobError::Search {
        agents: Some(agents),
        error,
        checkpoint: None,
    })?;
    let path = checkpoint_path(dir, agents);
    let generations = job.config.generations;
    progress.event(Event::Started {
        agents,
        generations,
        strings: (job.config.population, problem.layouts()),
        resumed_from: resumed.as_ref().map(|s| s.generation),
        checkpoint: &path,
    });
    let started = Instant::now();
    let evals_before = resumed.as_ref().map_or(0, |s| s.evaluations);
    let rate =
        |state: &SearchState| (state.evaluations - evals_before) as f64 / started.elapsed().as_secs_f64();
    let mut state = match resumed {
        Some(state) => state,
        None => {
            let state = pool
                .install(|| search.start(derive_seed(job.seed, agents, 0)))
                .map_err(|e| give_up(e, dir, agents))?;
            save_checkpoint(dir, fingerprint, &state)?;
            progress.event(Event::Generation { agents, state: &state, generations, rate: rate(&state) });
            if stopped(stop) {
                return Err(JobError::Stopped { agents, generation: state.generation, checkpoint: path });
            }
            state
        }
    };
    while !search.finished(&state) {
        pool.install(|| search.step(&mut state)).map_err(|e| give_up(e, dir, agents))?;
        save_checkpoint(dir, fingerprint, &state)?;
        progress.event(Event::Generation { agents, state: &state, generations, rate: rate(&state) });
        if stopped(stop) {
            return Err(JobError::Stopped { agents, generation: state.generation, checkpoint: path });
        }
    }
    let paper = match Gains::paper(agents as u32) {
        Some(g) => {
            let evals = pool.install(|| search.evaluate(&[g.to_array()])).map_err(|error| {
                JobError::Search { agents: Some(agents), error, checkpoint: Some(path.clone()) }
            })?;
            evals.first().map(|e| (g, *e))
        }
        None => None,
    };
    progress.event(Event::Tuned {
        agents,
        state: &state,
        constraints: job.config.constraints,
        seconds: started.elapsed().as_secs_f64(),
    });
    let certification = if job.certify_trials > 0 {
        let started = Instant::now();
        let c = certify_best(problem, &state, job.certify_trials, job.seed, pool, stop.unwrap_or(&NEVER))
            .map_err(|error| match error {
                VerifyError::Stopped => {
                    JobError::Stopped { agents, generation: state.generation, checkpoint: path.clone() }
                }
                error => JobError::Certify { agents, error },
            })?;
        progress.event(Event::Certified {
            agents,
            trials: job.certify_trials,
            certification: &c,
            seconds: started.elapsed().as_secs_f64(),
        });
        Some(c)
    } else {
        None
    };
    Ok(SizeOutcome { agents, state, paper, problem: problem.clone(), certification })
}

/// The settings in which two fingerprints differ, by name.
fn differing_settings(saved: &Fingerprint, now: &Fingerprint) -> Vec<String> {
    let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) =
        (serde_json::to_value(saved), serde_json::to_value(now))
    else {
        return Vec::new();
    };
    a.iter().filter(|(k, v)| b.get(*k) != Some(v)).map(|(k, _)| k.clone()).collect()
}

/// Why a job was refused or stopped.
#[derive(Debug)]
#[non_exhaustive]
pub enum JobError {
    /// An acceptance threshold (named by its flag) is not a positive finite number.
    Threshold(&'static str),
    /// No flock size to tune.
    NoFlockSizes,
    /// More flock sizes than [`MAX_FLOCK_SIZES`].
    TooManyFlockSizes(usize),
    /// A flock size outside 1..=[`MAX_AGENTS`].
    FlockSize(usize),
    /// A flock size given twice.
    DuplicateFlockSize(usize),
    /// K given for CMA-ES, which has none.
    KeepWithCmaes,
    /// A gene interval the box cannot take.
    Bound(BoxError),
    /// The scenario's flocking parameters are invalid.
    Params(flocktune_shared::ParamsError),
    /// The scenario's robot is invalid.
    Robot(flocktune_shared::robot::RobotError),
    /// Table I's row used as placeholder gains is missing.
    NoTableI,
    /// More other scenarios than a certificate covers beside the gains' own.
    TooManyScenarios(usize),
    /// An other scenario is the one tuned on, or given twice (by name).
    RepeatedScenario(String),
    /// An other scenario is of another dimension than the one tuned on.
    OtherDimension {
        /// Its name.
        name: String,
        /// Its dimension.
        dimension: u8,
        /// The tuned-on scenario's.
        expected: u8,
    },
    /// A flock size's runs cannot start.
    Spec {
        /// Flock size.
        agents: usize,
        /// Why.
        error: SpecError,
    },
    /// A flock size's runs on another scenario tuned on cannot start.
    OtherSpec {
        /// The scenario (`--also-on`).
        name: String,
        /// Flock size.
        agents: usize,
        /// Why.
        error: SpecError,
    },
    /// Another scenario tuned on has other flocking parameters than the
    /// one tuned on (a blob records one set).
    OtherParams(String),
    /// A flock size's tuned gains could not be certified.
    NotCertifiable {
        /// Flock size.
        agents: usize,
        /// Why.
        error: CertifyError,
    },
    /// The search cannot run with these settings (nothing was simulated).
    Refused {
        /// Flock size (`None`: the job's counts).
        agents: Option<usize>,
        /// Why.
        error: SearchError,
    },
    /// Its caller stopped it ([`RunOptions::stop`]) after a generation or
    /// during its certification; the checkpoint continues it.
    Stopped {
        /// Flock size.
        agents: usize,
        /// The last generation finished.
        generation: u32,
        /// The checkpoint kept.
        checkpoint: PathBuf,
    },
    /// The search stopped.
    Search {
        /// Flock size (`None`: the job's counts).
        agents: Option<usize>,
        /// Why.
        error: SearchError,
        /// The checkpoint kept to resume from (`None`: removed or none).
        checkpoint: Option<PathBuf>,
    },
    /// The output folder cannot be replaced or moved into place.
    Folder(FolderError),
    /// The output folder holds one of the job's inputs.
    Inputs(crate::files::OutputError),
    /// A checkpoint is there and resuming was not asked for.
    InterruptedRun(PathBuf),
    /// A checkpoint could not be read.
    ReadCheckpoint {
        /// The checkpoint.
        path: PathBuf,
        /// Why.
        error: ReadError,
    },
    /// A checkpoint is damaged or of another format.
    Checkpoint {
        /// The checkpoint.
        path: PathBuf,
        /// Why.
        error: CheckpointError,
    },
    /// A checkpoint of a job with other settings.
    OtherSettings {
        /// The checkpoint.
        path: PathBuf,
        /// The settings that differ, by name.
        differing: Vec<String>,
    },
    /// A checkpoint whose contents do not pass the checks.
    BadCheckpoint {
        /// The checkpoint.
        path: PathBuf,
        /// Why.
        error: SearchError,
    },
    /// A folder could not be made.
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A checkpoint could not be written.
    WriteCheckpoint {
        /// The checkpoint.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Verifying the tuned gains failed.
    Certify {
        /// Flock size.
        agents: usize,
        /// Why.
        error: VerifyError,
    },
    /// The optimisation folder could not be written.
    Output {
        /// The folder.
        out: PathBuf,
        /// Why.
        error: OutputError,
    },
}

impl fmt::Display for JobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Threshold(name) => write!(f, "{name} must be a positive finite number"),
            Self::NoFlockSizes => f.write_str("no flock size to tune"),
            Self::TooManyScenarios(n) => write!(
                f,
                "{n} other scenarios: gains are tuned and certified for at most {} beside --scenario",
                flocktune_shared::certificate::MAX_COVERED_SCENARIOS - 1
            ),
            Self::RepeatedScenario(name) => {
                write!(f, "--also-on {name}: scenario `{name}` is given twice (--scenario or --also-on)")
            }
            Self::OtherParams(name) => write!(
                f,
                "--also-on {name}: its flocking parameters ([params]) differ from those of --scenario: gains are tuned \
                 and certified for one set"
            ),
            Self::OtherDimension { name, dimension, expected } => write!(
                f,
                "--also-on {name}: its flock is {dimension}-D and the one tuned on {expected}-D: gains are for one dimension"
            ),
            Self::TooManyFlockSizes(n) => {
                write!(f, "--agents lists {n} flock sizes; at most {MAX_FLOCK_SIZES} are tuned in one run")
            }
            Self::FlockSize(n) => write!(f, "--agents {n}: a flock has 1 to {MAX_AGENTS} robots"),
            Self::DuplicateFlockSize(n) => write!(f, "--agents lists flock size {n} twice"),
            Self::KeepWithCmaes => {
                f.write_str("--keep is the GA's: CMA-ES recombines the best half of its --population samples")
            }
            Self::Bound(_) => f.write_str("--bound"),
            Self::Params(_) => f.write_str("invalid flocking parameters"),
            Self::Robot(_) => f.write_str("invalid robot model"),
            Self::NoTableI => f.write_str("Table I has no row for 20 robots"),
            Self::Spec { agents, .. } => write!(f, "{agents} robots"),
            Self::OtherSpec { name, agents, .. } => write!(f, "{agents} robots on --also-on {name}"),
            Self::NotCertifiable { agents, .. } => write!(
                f,
                "{agents} robots: the tuned gains could not be certified (--certify-trials 0 tunes without certifying)"
            ),
            Self::Refused { agents: None, .. } | Self::Search { agents: None, .. } => {
                f.write_str("the search cannot run")
            }
            Self::Refused { agents: Some(n), .. } => write!(f, "{n} robots: the search cannot run"),
            Self::Search { agents: Some(n), checkpoint: Some(path), .. } => {
                write!(f, "{n} robots: the search stopped (resume from {})", path.display())
            }
            Self::Search { agents: Some(n), checkpoint: None, .. } => {
                write!(f, "{n} robots: the search stopped (its checkpoint is removed)")
            }
            Self::Stopped { agents, generation, checkpoint } => write!(
                f,
                "{agents} robots: stopped by its caller after generation {generation} (resume from {})",
                checkpoint.display()
            ),
            Self::Folder(_) | Self::Inputs(_) => f.write_str("the optimisation folder cannot be written"),
            Self::InterruptedRun(path) => write!(
                f,
                "{} holds an interrupted run: pass --resume to continue it, or delete it to start over",
                path.display()
            ),
            Self::ReadCheckpoint { path, .. }
            | Self::Checkpoint { path, .. }
            | Self::BadCheckpoint { path, .. } => write!(f, "{} cannot be resumed", path.display()),
            Self::OtherSettings { path, differing } if differing.is_empty() => write!(
                f,
                "{} is from a run with other settings; resume it with the same flags",
                path.display()
            ),
            Self::OtherSettings { path, differing } => write!(
                f,
                "{} is from a run with other settings (differing: {}); resume it with the same flags",
                path.display(),
                differing.join(", ")
            ),
            Self::CreateDir { path, .. } => write!(f, "cannot create {}", path.display()),
            Self::WriteCheckpoint { path, .. } => write!(f, "cannot write {}", path.display()),
            Self::Certify { agents, .. } => write!(f, "{agents} robots: verifying the tuned gains"),
            Self::Output { out, .. } => write!(f, "cannot write {}", out.display()),
        }
    }
}

impl std::error::Error for JobError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Bound(e) => Some(e),
            Self::Params(e) => Some(e),
            Self::Robot(e) => Some(e),
            Self::Spec { error, .. } | Self::OtherSpec { error, .. } => Some(error),
            Self::NotCertifiable { error, .. } => Some(error),
            Self::Refused { error, .. } | Self::Search { error, .. } | Self::BadCheckpoint { error, .. } => {
                Some(error)
            }
            Self::Folder(e) => Some(e),
            Self::Inputs(e) => Some(e),
            Self::ReadCheckpoint { error, .. } => Some(error),
            Self::Checkpoint { error, .. } => Some(error),
            Self::CreateDir { source, .. } | Self::WriteCheckpoint { source, .. } => Some(source),
            Self::Certify { error, .. } => Some(error),
            Self::Output { error, .. } => Some(error),
            _ => None,
        }
    }
}

/// What the shipped string's verification found, on each scenario tuned on,
/// and what that makes it (rule V4's risk bound).
pub fn certified_line(c: &Certification, trials: u32) -> String {
    let s = &c.summary;
    let on_first = if c.others.is_empty() { " ".to_owned() } else { format!(", on {}, ", c.name) };
    let mut found = format!(
        "{on_first}contacts in {} and obstacle entries in {} of them",
        s.trials_with_contacts, s.trials_with_obstacle_entries
    );
    for o in &c.others {
        found += &format!(
            "; on {}, contacts in {} and obstacle entries in {}",
            o.name, o.summary.trials_with_contacts, o.summary.trials_with_obstacle_entries
        );
    }
    let scenarios = if c.others.is_empty() {
        String::new()
    } else {
        format!(" on each of {} scenarios", 1 + c.others.len())
    };
    format!(
        "verified {} string(s) over {trials} unseen trials{scenarios}: the one shipped had{found} ({}; risk per run at \
         most {}, 95 % confidence)",
        c.tried,
        certified_words(c.is_safe(), trials),
        c.risk().map_or_else(|| "-".to_owned(), |b| b.to_string()),
    )
}

/// What a certification's outcome is called: certified only on at least the
/// default policy's trials (what a robot and `inspect` would call it).
pub fn certified_words(safe: bool, trials: u32) -> &'static str {
    match (safe, trials >= flocktune_firmware::deploy::policy::GainPolicy::DEFAULT_MIN_TRIALS) {
        (true, true) => "certified",
        (true, false) => "clean, on fewer trials than the default policy's 100: weak evidence",
        (false, _) => "UNSAFE: flash will refuse it",
    }
}
