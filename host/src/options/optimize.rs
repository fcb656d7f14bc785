//! The options of `flocktune optimize` (and the Python package's
//! `optimize`): the flags mapped onto the library's optimisation job
//! ([`crate::jobs::optimize::JobSpec`]), with the notes they call for.

use super::args::{count, seed, DynamicsArgs, StartArg};
use super::{Note, NoteLevel, OptionsError};
use crate::input::ScenarioSource;
use crate::jobs::optimize::{self as job, JobSpec, Optimiser, Preset};
use crate::limits::{
    MAX_AGENTS, MAX_DRAWS, MAX_GENERATIONS, MAX_LAYOUTS, MAX_POPULATION, MAX_STEPS, MAX_THREADS, MAX_TRIALS,
};
use crate::metrics::Thresholds;
use crate::optimize::operators::{GeneBound, Ordering, Sampling};
use crate::optimize::{Constraints, Objective};
use std::path::PathBuf;

/// The options of an optimisation job, as the command line parses them.
#[derive(clap::Args)]
pub struct OptimizeArgs {
    /// Built-in scenario or TOML scenario file to tune on.
    #[arg(long, default_value = "paper-free")]
    scenario: ScenarioSource,
    /// Another built-in scenario or scenario file to tune and certify the
    /// gains for beside --scenario (rule O7): every string is scored on the
    /// layouts of both, the certificate covers both, each with its own
    /// trials (for example `--scenario paper-free --also-on paper-obstacles`).
    #[arg(long, value_name = "SCENARIO")]
    also_on: Option<ScenarioSource>,
    /// Flock sizes, comma-separated; each is tuned in turn [default: 45, the
    /// paper's GA experiment, on a built-in scenario; a scenario file's `agents`].
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true,
          value_parser = count::<usize>(1, i64::from(MAX_AGENTS)))]
    agents: Vec<usize>,
    /// M: strings per generation.
    #[arg(long, default_value_t = 15, allow_negative_numbers = true, value_parser = count::<usize>(3, MAX_POPULATION as i64))]
    population: usize,
    /// K: parents kept and mated each generation (even; M - K new strings
    /// join) [default: 10; the GA's only: CMA-ES takes the best M/2].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<usize>(2, MAX_POPULATION as i64))]
    keep: Option<usize>,
    /// G: generations after the initial population.
    #[arg(long, default_value_t = 15, allow_negative_numbers = true, value_parser = count::<u32>(0, i64::from(MAX_GENERATIONS)))]
    generations: u32,
    /// Iterations Kd per simulation [default: the scenario's].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<u32>(1, i64::from(MAX_STEPS)))]
    steps: Option<u32>,
    /// Controller period dt [default: the scenario's].
    #[arg(long, allow_hyphen_values = true)]
    dt: Option<f64>,
    /// Seed of every random draw (0 to 2^64 - 1).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = seed())]
    seed: u64,
    /// The paper's GA exactly, as Table I was made: `--constraints reject
    /// --algorithm ga --sampling gaussian --ordering paper`, the paper's
    /// box, one layout, uniform starts, no safety constraint and no
    /// certification (each can still be set). Without it the run tunes
    /// gains that are safe to flash (see the defaults of those flags).
    #[arg(long)]
    paper: bool,
    /// S: seeded random start layouts each string is scored on [default: 5; with --paper: 1].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<usize>(1, MAX_LAYOUTS as i64))]
    layouts: Option<usize>,
    /// Theta1: acceptance bound on the iteration difference e(k).
    #[arg(long, default_value_t = Thresholds::default().iteration_difference, allow_hyphen_values = true)]
    theta1: f64,
    /// Theta2: acceptance bound on the CoM distance to the target (for
    /// robots with limits, widened by the lead they cannot close: rule O6).
    #[arg(long, default_value_t = Thresholds::default().com_distance, allow_hyphen_values = true)]
    theta2: f64,
    /// Theta3: acceptance bound on the formation variance Tcf.
    #[arg(long, default_value_t = Thresholds::default().formation_variance, allow_hyphen_values = true)]
    theta3: f64,
    /// Also count contacts and obstacle entries as broken constraints
    /// [always so without --paper].
    #[arg(long)]
    require_safe: bool,
    /// Strings that break a constraint: `reject` redraws them (the paper's);
    /// `rank` keeps them, below every feasible string, ranked by their
    /// violation [default: rank; with --paper: reject].
    #[arg(long, value_enum)]
    constraints: Option<ConstraintsArg>,
    /// Optimiser: the paper's GA, or CMA-ES with the same budget (M strings
    /// per generation) [default: cmaes; with --paper: ga].
    #[arg(long, value_enum)]
    algorithm: Option<AlgorithmArg>,
    /// What a string's layouts' F are combined into: mean, worst, or
    /// cvar:ALPHA (the mean of the worst ALPHA fraction).
    #[arg(long, default_value = "mean")]
    objective: Objective,
    /// How new strings' genes are drawn in the search box [default:
    /// log-uniform; with --paper: gaussian].
    #[arg(long, value_enum)]
    sampling: Option<SamplingArg>,
    /// Whether strings must obey the paper's c_alpha < c_t < c_beta
    /// [default: none; with --paper: paper].
    #[arg(long, value_enum)]
    ordering: Option<OrderingArg>,
    /// One gene's search interval, GENE=LO:HI (repeatable; GENE one of c1a,
    /// c2a, c1b, c2b, c1t, c2t), replacing that gene's in the box [default:
    /// c_alpha and c_t in (0.1, 1000), c_beta in (1, 5000); with --paper
    /// the paper's box, c_alpha and c_t in (1, 100), c_beta in (100, 1500)].
    #[arg(long = "bound", value_name = "GENE=LO:HI")]
    bounds: Vec<GeneBound>,
    /// Verify the tuned gains over this many trials on seeds the tuning
    /// never saw and write them certified (0: write them unverified); if the
    /// best fails, the next feasible strings are tried, up to
    /// five [default: 600, which clean bound the risk of a contact per run
    /// at 0.5 % (95 % confidence); with --paper: 0].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<u32>(0, i64::from(MAX_TRIALS)))]
    certify_trials: Option<u32>,
    /// Most strings drawn for one slot before giving up.
    #[arg(long, default_value_t = 100, allow_negative_numbers = true, value_parser = count::<usize>(1, MAX_DRAWS as i64))]
    max_draws: usize,
    #[command(flatten)]
    dynamics: DynamicsArgs,
    /// Output folder (built beside it and moved into place when complete).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Worker threads for the simulations [default: all cores]; the result does not depend on it.
    #[arg(long, allow_negative_numbers = true, value_parser = count::<usize>(1, MAX_THREADS as i64))]
    threads: Option<usize>,
    /// Continue an interrupted run from its checkpoints.
    #[arg(long)]
    resume: bool,
    /// Also draw each flock size's run as an animated GIF (runs/N/run.gif; slower).
    #[arg(long)]
    gif: bool,
}

/// `--constraints`'s values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
#[non_exhaustive]
pub enum ConstraintsArg {
    /// Redraw a string that breaks a constraint (the paper's).
    Reject,
    /// Keep it, ranked by its violation below every feasible string.
    Rank,
}

/// `--algorithm`'s values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
#[non_exhaustive]
pub enum AlgorithmArg {
    /// The paper's genetic algorithm.
    Ga,
    /// CMA-ES (needs --constraints rank).
    Cmaes,
}

/// `--sampling`'s values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
#[non_exhaustive]
pub enum SamplingArg {
    /// Centred Gaussian, a quarter of the interval wide (the paper's reading).
    Gaussian,
    /// Uniform in the interval.
    Uniform,
    /// Uniform in the gene's logarithm.
    LogUniform,
}

/// `--ordering`'s values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
#[non_exhaustive]
pub enum OrderingArg {
    /// c_alpha < c_t < c_beta for position and velocity gains.
    Paper,
    /// Any string in the box.
    None,
}

impl OptimizeArgs {
    /// The job the flags ask for, where it runs, and the notes it calls for.
    pub fn job(self) -> Result<OptimizeJob, OptionsError> {
        let mut notes = Vec::new();
        let scenario = self.scenario.load()?;
        let from_file = matches!(self.scenario, ScenarioSource::File(_));
        let mut spec = JobSpec::new(if self.paper { Preset::Paper } else { Preset::Safe }, scenario);
        if let Some(source) = &self.also_on {
            spec.also_on.push(other_scenario(source, &spec.scenario, &mut notes)?);
            if let ScenarioSource::File(path) = source {
                spec.inputs.push(path.clone());
            }
        }
        spec.agents = if self.agents.is_empty() {
            job::default_flock_sizes(&spec.scenario, from_file)
        } else {
            self.agents
        };
        spec.population = self.population;
        spec.keep = self.keep;
        spec.generations = self.generations;
        spec.max_draws = self.max_draws;
        spec.steps = self.steps;
        spec.dt = self.dt;
        spec.seed = self.seed;
        spec.layouts = self.layouts;
        spec.thresholds = Thresholds {
            iteration_difference: self.theta1,
            com_distance: self.theta2,
            formation_variance: self.theta3,
        };
        spec.require_safe = self.require_safe;
        spec.constraints = self.constraints.map(|c| match c {
            ConstraintsArg::Reject => Constraints::Reject,
            ConstraintsArg::Rank => Constraints::Rank,
        });
        spec.optimiser = self.algorithm.map(|a| match a {
            AlgorithmArg::Ga => Optimiser::Ga,
            AlgorithmArg::Cmaes => Optimiser::Cmaes,
        });
        spec.objective = self.objective;
        spec.sampling = self.sampling.map(|s| match s {
            SamplingArg::Gaussian => Sampling::Gaussian,
            SamplingArg::Uniform => Sampling::Uniform,
            SamplingArg::LogUniform => Sampling::LogUniform,
        });
        spec.ordering = self.ordering.map(|o| match o {
            OrderingArg::Paper => Ordering::Paper,
            OrderingArg::None => Ordering::None,
        });
        spec.bounds = self.bounds;
        spec.certify_trials = self.certify_trials;
        dynamics(&self.dynamics, &mut spec)?;
        if let ScenarioSource::File(path) = &self.scenario {
            spec.inputs.push(path.clone());
        }
        Ok(OptimizeJob {
            spec,
            out: self.out,
            resume: self.resume,
            gif: self.gif,
            threads: self.threads,
            notes,
        })
    }
}

/// The robot, its motion, disturbances, safety filter and start rule
/// the dynamics flags give `spec`.
fn dynamics(d: &DynamicsArgs, spec: &mut JobSpec) -> Result<(), OptionsError> {
    let robot = d.robot.model(spec.scenario.robot())?;
    // No flag: the job's default for the robot (rule R4).
    spec.integrator = if d.integrator.is_none() && d.substeps.is_none() {
        None
    } else {
        Some(d.integrator(crate::sim::Integrator::default_for(robot.get()))?)
    };
    spec.target_term = d.target_term(flocktune_firmware::TargetTerm::Linear);
    spec.robot = Some(robot);
    spec.disturbance = Some(d.disturbance.model(spec.scenario.disturbance)?);
    if d.no_safety_filter {
        return Err(OptionsError::NoFilterToTurnOff);
    }
    let barriers = d.barrier_choice(None)?;
    spec.safety = d.safety(None);
    if barriers.barriers == crate::sim::Barriers::Sampled && spec.safety.is_none() {
        return Err(OptionsError::NeedsSafetyFilter { barriers: true });
    }
    spec.barriers = barriers.barriers;
    spec.cooperation = barriers.cooperation;
    spec.keep_within_sight = barriers.keeps_within_sight();
    spec.start_apart = d.start.map(|s| matches!(s, StartArg::Apart));
    Ok(())
}

/// An optimisation job as its options ask for it: what it is, where and
/// how it runs, and what the options depart from.
#[non_exhaustive]
pub struct OptimizeJob {
    /// The job.
    pub spec: JobSpec,
    /// The output folder.
    pub out: PathBuf,
    /// Continue from the folder's checkpoints.
    pub resume: bool,
    /// Also draw each flock size's run as a GIF.
    pub gif: bool,
    /// Worker threads [default: all cores].
    pub threads: Option<usize>,
    /// What the options depart from.
    pub notes: Vec<Note>,
}

/// The scenario of `--also-on`, with a note where its own robot,
/// disturbances or start rule differ from those the job runs it with
/// (those of `tuned_on` and the flags: one blob records one of each).
fn other_scenario(
    source: &ScenarioSource,
    tuned_on: &flocktune_shared::scenario::Scenario,
    notes: &mut Vec<Note>,
) -> Result<flocktune_shared::scenario::Scenario, OptionsError> {
    let other = source.load()?;
    if other.robot != tuned_on.robot
        || other.disturbance != tuned_on.disturbance
        || other.spawn.apart != tuned_on.spawn.apart
    {
        notes.push(Note {
            level: NoteLevel::Note,
            text: format!(
                "--also-on {}: its runs take the robot, disturbances and start rule of the job (--scenario's and the flags'), not its own: one blob records one of each",
                other.name
            ),
        });
    }
    Ok(other)
}
