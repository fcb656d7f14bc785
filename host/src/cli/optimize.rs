//! `flocktune optimize`: the flags mapped onto the library's optimisation
//! job (`flocktune::jobs::optimize`), and its progress shown: a bar on a
//! terminal, one plain line per generation elsewhere.

use super::args::{count, seed, DynamicsArgs, StartArg};
use anyhow::{Context as _, Result};
use flocktune::input::ScenarioSource;
use flocktune::jobs::optimize::{self as job, Event, JobSpec, Optimiser, Preset, Progress, RunOptions};
use flocktune::limits::{
    MAX_AGENTS, MAX_DRAWS, MAX_GENERATIONS, MAX_LAYOUTS, MAX_POPULATION, MAX_STEPS, MAX_THREADS, MAX_TRIALS,
};
use flocktune::metrics::{Reach, Thresholds};
use flocktune::optimize::operators::{GeneBound, Ordering, Sampling};
use flocktune::optimize::{Constraints, Objective};
use flocktune::output::optimization::rejection_summary;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::{IsTerminal as _, Write as _};
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct OptimizeArgs {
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

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum ConstraintsArg {
    /// Redraw a string that breaks a constraint (the paper's).
    Reject,
    /// Keep it, ranked by its violation below every feasible string.
    Rank,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum AlgorithmArg {
    /// The paper's genetic algorithm.
    Ga,
    /// CMA-ES (needs --constraints rank).
    Cmaes,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum SamplingArg {
    /// Centred Gaussian, a quarter of the interval wide (the paper's reading).
    Gaussian,
    /// Uniform in the interval.
    Uniform,
    /// Uniform in the gene's logarithm.
    LogUniform,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum OrderingArg {
    /// c_alpha < c_t < c_beta for position and velocity gains.
    Paper,
    /// Any string in the box.
    None,
}

impl OptimizeArgs {
    /// The job the flags ask for.
    fn job_spec(self) -> Result<(JobSpec, RunFlags)> {
        let scenario = self.scenario.load()?;
        let from_file = matches!(self.scenario, ScenarioSource::File(_));
        let d = &self.dynamics;
        let mut spec = JobSpec::new(if self.paper { Preset::Paper } else { Preset::Safe }, scenario);
        if let Some(source) = &self.also_on {
            spec.also_on.push(other_scenario(source, &spec.scenario)?);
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
        let robot = d.robot.model(spec.scenario.robot())?;
        // No flag: the job's default for the robot (rule R4).
        spec.integrator = if d.integrator.is_none() && d.substeps.is_none() {
            None
        } else {
            Some(d.integrator(flocktune::sim::Integrator::default_for(robot.get()))?)
        };
        spec.target_term = d.target_term(flocktune_firmware::TargetTerm::Linear);
        spec.robot = Some(robot);
        spec.disturbance = Some(d.disturbance.model(spec.scenario.disturbance)?);
        if d.no_safety_filter {
            anyhow::bail!(
                "--no-safety-filter: optimize runs no safety filter unless --safety-filter asks for one"
            );
        }
        let barriers = d.barrier_choice(None)?;
        spec.safety = d.safety(None);
        if barriers.barriers == flocktune::sim::Barriers::Sampled && spec.safety.is_none() {
            anyhow::bail!("--barriers sampled: no safety filter runs (--safety-filter turns it on)");
        }
        spec.barriers = barriers.barriers;
        spec.cooperation = barriers.cooperation;
        spec.keep_within_sight = barriers.keeps_within_sight();
        spec.start_apart = d.start.map(|s| matches!(s, StartArg::Apart));
        if let ScenarioSource::File(path) = &self.scenario {
            spec.inputs.push(path.clone());
        }
        Ok((spec, RunFlags { out: self.out, resume: self.resume, gif: self.gif, threads: self.threads }))
    }
}

/// The flags that say where and how the job runs, not what it is.
struct RunFlags {
    out: PathBuf,
    resume: bool,
    gif: bool,
    threads: Option<usize>,
}

pub(crate) fn optimize(args: OptimizeArgs) -> Result<()> {
    let (spec, flags) = args.job_spec()?;
    let planned = job::plan(&spec)?;
    let pool = match planned.largest_run() {
        Some(run) => super::pool_for(run, flags.threads)?,
        None => super::args::pool(flags.threads)?,
    };
    if let Some((target, robot)) = planned.largest_run().and_then(|run| Reach::of(run).outrun_by(run)) {
        eprintln!("warning: {}", flocktune::metrics::Warning::TargetOutruns { target, robot });
    }
    let options = RunOptions { out: &flags.out, resume: flags.resume, gif: flags.gif };
    let mut shown = Shown { terminal: std::io::stderr().is_terminal(), bar: None };
    job::run(&planned, &options, &pool, &mut shown)?;
    // In an MPI job, the first process writes the outputs. They are
    // written: a reader that stops reading ends a job of one process
    // quietly; in a job of several the line is left unsaid, so that no
    // signal ends the process while its peers still talk to it.
    if flocktune::cluster::is_root() {
        if flocktune::cluster::size() <= 1 {
            super::output_only_from_here();
        }
        let mut stdout = std::io::stdout().lock();
        match writeln!(stdout, "wrote {}", flags.out.display()) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {}
            r => r.context("cannot write to stdout")?,
        }
    }
    Ok(())
}

/// The job's progress on stderr: a bar on a terminal, plain lines elsewhere.
struct Shown {
    terminal: bool,
    bar: Option<ProgressBar>,
}

fn progress_bar(agents: usize, generations: u32) -> ProgressBar {
    let bar = ProgressBar::new(u64::from(generations));
    if let Ok(style) = ProgressStyle::with_template("{prefix} [{bar:30}] gen {pos}/{len} {msg} ETA {eta}") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(format!("{agents} robots"));
    bar.set_message("simulating the initial population");
    bar
}

impl Progress for Shown {
    fn event(&mut self, event: Event<'_>) {
        match event {
            Event::Started { agents, generations, strings: (m, s), resumed_from, checkpoint } => {
                if let Some(g) = resumed_from {
                    eprintln!(
                        "{agents} robots: resumed from {} after generation {g} of {generations}",
                        checkpoint.display()
                    );
                }
                if self.terminal {
                    let bar = progress_bar(agents, generations);
                    bar.set_position(u64::from(resumed_from.unwrap_or(0)));
                    self.bar = Some(bar);
                } else if resumed_from.is_none() {
                    eprintln!(
                        "{agents} robots: simulating the initial population ({m} strings on {s} layouts)"
                    );
                }
            }
            Event::NoCheckpoint { agents, checkpoint } => eprintln!(
                "note: no checkpoint for {agents} robots in {}: starting at generation 0",
                checkpoint.parent().unwrap_or(checkpoint).display()
            ),
            Event::Generation { agents, state, generations, rate } => {
                let best = &state.population[0].eval;
                let message = if best.feasible() {
                    format!("best F {:.5}  {rate:.1} eval/s", best.score)
                } else {
                    format!("nothing feasible yet (least violation {:.3})  {rate:.1} eval/s", best.violation)
                };
                match &self.bar {
                    Some(bar) => {
                        bar.set_message(message);
                        bar.set_position(u64::from(state.generation));
                    }
                    None => {
                        eprintln!("{agents} robots: generation {}/{generations}: {message}", state.generation)
                    }
                }
            }
            Event::Tuned { agents, state, constraints, seconds } => {
                if let Some(bar) = self.bar.take() {
                    bar.finish_and_clear();
                }
                let best = &state.population[0];
                eprintln!(
                    "{agents} robots: best F {:.5} (worst layout {:.5}) after {} generations, {} strings simulated, {}, {seconds:.1} s",
                    best.eval.mean,
                    best.eval.worst,
                    state.generation,
                    state.evaluations,
                    rejection_summary(&state.rejections, constraints),
                );
                if !best.eval.feasible() {
                    eprintln!(
                        "warning: {agents} robots: no string met every constraint ({}; least violation {:.4}); \
                         the gains written are the least infeasible, not safe ones",
                        best.eval.verdict.name(),
                        best.eval.violation
                    );
                }
            }
            Event::Certified { agents, trials, certification: c, seconds } => {
                eprintln!("{agents} robots: {}, {seconds:.1} s", certified_line(c, trials));
            }
            Event::Written { figures, seconds, .. } => {
                eprintln!("{figures} figures and the reports: {seconds:.2} s");
            }
            _ => {}
        }
    }
}

/// The scenario of `--also-on`, with a note where its own robot,
/// disturbances or start rule differ from those the job runs it with
/// (those of `tuned_on` and the flags: one blob records one of each).
fn other_scenario(
    source: &ScenarioSource,
    tuned_on: &flocktune_shared::scenario::Scenario,
) -> Result<flocktune_shared::scenario::Scenario> {
    let other = source.load()?;
    if other.robot != tuned_on.robot
        || other.disturbance != tuned_on.disturbance
        || other.spawn.apart != tuned_on.spawn.apart
    {
        eprintln!(
            "note: --also-on {}: its runs take the robot, disturbances and start rule of the job (--scenario's and the flags'), not its own: one blob records one of each",
            other.name
        );
    }
    Ok(other)
}

/// What the shipped string's verification found, on each scenario tuned on.
fn certified_line(c: &flocktune::optimize::certify::Certification, trials: u32) -> String {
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
fn certified_words(safe: bool, trials: u32) -> &'static str {
    match (safe, trials >= flocktune_firmware::deploy::policy::GainPolicy::DEFAULT_MIN_TRIALS) {
        (true, true) => "certified",
        (true, false) => "clean, on fewer trials than the default policy's 100: weak evidence",
        (false, _) => "UNSAFE: flash will refuse it",
    }
}
