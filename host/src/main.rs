//! `flocktune`: simulate flocks of firmware flocking controllers.

mod blobs;
mod flash;
mod hil_cli;
mod input;
mod optimize_cli;
mod output;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use flocktune::sim::{self, Integrator, RunSpec};
use flocktune::stability;
use flocktune_firmware::TargetTerm;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "flocktune",
    version,
    about = "Flocking control for mobile sensor robots: simulate, tune, deploy"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a flock tracking a moving target (La & Sheng 2009).
    Simulate(SimulateArgs),
    /// Tune the six gains with the paper's genetic algorithm; write gain blobs.
    Optimize(optimize_cli::OptimizeArgs),
    /// Print every field of a gain blob (non-zero exit for a bad blob).
    Inspect {
        /// The blob.
        blob: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Turn a TOML gains file (a blob's twin) into a gain blob.
    Pack {
        /// The TOML file: dimension, agents, [gains], optionally scenario, fitness, seed, [params].
        gains: PathBuf,
        /// The blob to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Write a gain blob into the gain slot of a firmware image (ELF).
    Flash {
        /// The firmware image.
        #[arg(long)]
        image: PathBuf,
        /// The gain blob.
        #[arg(long)]
        gains: PathBuf,
        /// The image to write, with the gains in its slot.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Run a scenario with some robots controlled by firmware images under QEMU.
    Hil(hil_cli::HilArgs),
    /// Print the linear stability of both integrators at the given gains and dt.
    Stability(StabilityArgs),
    /// Redraw the figures of a run or optimisation folder from its CSV files, without simulating.
    Plot {
        /// A folder written by `simulate --out`, `hil --out` or `optimize --out`.
        dir: PathBuf,
        /// Also draw run.gif in each run folder.
        #[arg(long)]
        gif: bool,
    },
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum IntegratorArg {
    /// The paper's update: q += dt p + dt^2/2 u, p = (q_new - q) / dt.
    Paper,
    /// u held over dt, physics in semi-implicit Euler sub-steps.
    Symplectic,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum TargetTermArg {
    /// -c1t (q_i - q_t) - c2t (p_i - p_t), the paper's equation (4).
    Linear,
    /// -c1t sigma_1(q_i - q_t) - c2t (p_i - p_t), Olfati-Saber's bounded pull.
    Bounded,
}

impl IntegratorArg {
    pub(crate) fn with_substeps(self, substeps: u32) -> Integrator {
        match self {
            Self::Paper => Integrator::Paper,
            Self::Symplectic => Integrator::Symplectic { substeps },
        }
    }
}

impl TargetTermArg {
    pub(crate) fn term(self) -> TargetTerm {
        match self {
            Self::Linear => TargetTerm::Linear,
            Self::Bounded => TargetTerm::Bounded,
        }
    }
}

/// How a run is integrated and judged; shared by `simulate`, `optimize` and `hil`.
#[derive(clap::Args)]
pub(crate) struct DynamicsArgs {
    /// Integrator.
    #[arg(long, value_enum, default_value = "paper")]
    pub(crate) integrator: IntegratorArg,
    /// Physics sub-steps per controller period (symplectic integrator).
    #[arg(long, default_value_t = 10)]
    pub(crate) substeps: u32,
    /// Target term of the control law.
    #[arg(long, value_enum, default_value = "linear")]
    pub(crate) target_term: TargetTermArg,
    /// Robot radius: robots closer than twice this collide.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub(crate) robot_radius: f64,
}

#[derive(clap::Args)]
pub(crate) struct SimulateArgs {
    /// Built-in scenario (paper-free, paper-obstacles) or a TOML scenario file.
    #[arg(long, default_value = "paper-free")]
    pub(crate) scenario: String,
    /// Flock size n [default: the scenario's, or the rows of --initial-positions].
    #[arg(long)]
    agents: Option<usize>,
    /// Seed of the random start positions.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Iterations Kd [default: the scenario's].
    #[arg(long)]
    steps: Option<u32>,
    /// Controller period dt [default: the scenario's].
    #[arg(long, allow_negative_numbers = true)]
    dt: Option<f64>,
    /// `paper` (the Table I row for the flock size), a gain blob, or a TOML gains file.
    #[arg(long, default_value = "paper")]
    gains: String,
    /// CSV of start positions, one `x,y` (or `x,y,z`) line per robot.
    #[arg(long)]
    initial_positions: Option<PathBuf>,
    #[command(flatten)]
    dynamics: DynamicsArgs,
    /// Write summary.json, scenario.json, metrics.csv, trajectories.csv, the
    /// figures (PNG and SVG) and report.md into this folder.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub(crate) json: bool,
    /// Also draw the run as an animated GIF (run.gif in --out; slower).
    #[arg(long, requires = "out")]
    pub(crate) gif: bool,
}

#[derive(clap::Args)]
struct StabilityArgs {
    /// Flock size whose Table I gains to analyse.
    #[arg(long, default_value_t = 115)]
    agents: usize,
    /// `paper` or a TOML gains file.
    #[arg(long, default_value = "paper")]
    gains: String,
    /// Controller period dt.
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    dt: f64,
    /// Physics sub-steps of the symplectic integrator.
    #[arg(long, default_value_t = 10)]
    substeps: u32,
    /// Neighbours at full consensus weight in the dense-cluster mode.
    #[arg(long, default_value_t = 6)]
    neighbours: usize,
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(args) => simulate(args),
        Command::Optimize(args) => optimize_cli::optimize(args),
        Command::Inspect { blob, json } => blobs::inspect(&blob, json),
        Command::Pack { gains, output } => blobs::pack(&gains, &output),
        Command::Flash { image, gains, output } => flash::flash(&image, &gains, &output),
        Command::Hil(args) => hil_cli::hil(args),
        Command::Stability(args) => stability_table(args),
        Command::Plot { dir, gif } => output::plot(&dir, gif),
    }
}

/// The run `simulate` (and `hil`) performs for these arguments, validated.
pub(crate) fn build_spec(args: &SimulateArgs) -> Result<RunSpec> {
    let scenario = input::load_scenario(&args.scenario)?;
    let initial_positions = args.initial_positions.as_deref().map(input::load_positions).transpose()?;
    let agents = match (args.agents, &initial_positions) {
        (Some(n), _) => n,
        (None, Some(rows)) => rows.len(),
        (None, None) => scenario.agents as usize,
    };
    let loaded = input::load_gains(&args.gains, agents)?;
    let gains = loaded.gains;
    let params = match loaded.params {
        Some(blob_params) => {
            if blob_params.get() != &scenario.params {
                eprintln!("note: using the flocking parameters stored with the gains, not the scenario's");
            }
            blob_params
        }
        None => scenario.params.validate().context("invalid flocking parameters")?,
    };
    if let Some((n, m)) = loaded.tuned_for {
        if n as usize != agents || m != scenario.dimension {
            eprintln!(
                "note: the gains were tuned for {n} robots in {m}-D; simulating {agents} in {}-D",
                scenario.dimension
            );
        }
    }
    let integrator = args.dynamics.integrator.with_substeps(args.dynamics.substeps);
    let spec = RunSpec {
        steps: args.steps.unwrap_or(scenario.steps),
        dt: args.dt.unwrap_or(scenario.dt),
        integrator,
        target_term: args.dynamics.target_term.term(),
        seed: args.seed,
        initial_positions,
        robot_radius: args.dynamics.robot_radius,
        record_trajectories: args.out.is_some(),
        ..RunSpec::new(scenario, params, gains, agents)
    };
    Ok(spec)
}

fn simulate(args: SimulateArgs) -> Result<()> {
    let spec = build_spec(&args)?;
    let out = sim::run(&spec)?;
    if let Some(dir) = &args.out {
        output::write_run(dir, &out, &spec.scenario)?;
        output::finish_run(dir, args.gif, "")?;
    }
    let s = &out.summary;
    if let Some(step) = s.diverged_at_step {
        eprintln!("warning: the state became non-finite at step {step}; the run stopped there");
    }
    if args.json {
        println!("{}", serde_json::to_string(s)?);
    } else {
        println!(
            "{} robots, {}-D, {} steps of dt = {}, integrator {}, target term {}",
            s.agents, s.dimension, s.steps, s.dt, s.integrator, s.target_term
        );
        println!("cost F (eq. 7)            {:.6}", s.cost_f);
        let at = |k: usize| s.com_error.get(k).copied().unwrap_or(f64::NAN);
        println!(
            "CoM error k=0 / 180 / end {:.4} / {:.4} / {:.4}",
            at(0),
            at(180),
            at(s.com_error.len() - 1)
        );
        println!(
            "min pair distance         {}",
            s.min_pair_distance.map_or("no pair within r".into(), |d| format!("{d:.4}"))
        );
        println!("collisions (< 2 x {})     {} pairs", s.robot_radius, s.collisions);
        if let Some(c) = s.min_obstacle_clearance {
            println!("min obstacle clearance    {c:.4}");
        }
        println!("components final / max    {} / {}", s.final_components, s.max_components);
        if let Some(dir) = &args.out {
            println!("wrote {}", dir.display());
        }
    }
    Ok(())
}

fn stability_table(args: StabilityArgs) -> Result<()> {
    if !(args.dt.is_finite() && args.dt > 0.0) {
        bail!("--dt must be a positive finite number");
    }
    let loaded = input::load_gains(&args.gains, args.agents)?;
    let params = loaded.params.map_or(flocktune_shared::FlockParams::PAPER, |p| *p.get());
    let modes = stability::modes(loaded.gains.get(), &params, args.dt, args.substeps, args.neighbours);
    println!("dt = {}, symplectic sub-steps = {}; stable when rho < 1", args.dt, args.substeps);
    println!(
        "{:<52} {:>10} {:>9} {:>11} {:>15}",
        "mode", "stiffness", "damping", "rho paper", "rho symplectic"
    );
    for m in modes {
        println!(
            "{:<52} {:>10.2} {:>9.2} {:>11.4} {:>15.4}",
            m.name, m.stiffness, m.damping, m.rho_paper, m.rho_symplectic
        );
    }
    Ok(())
}
