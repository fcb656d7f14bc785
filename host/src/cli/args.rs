//! Argument groups shared by several subcommands, and the parsers that
//! bound every count a user gives (clap reports a value out of range with
//! the allowed range, before anything runs).

use clap::builder::{RangedI64ValueParser, RangedU64ValueParser};
use flocktune::input::{GainSource, ScenarioSource};
use flocktune::limits::{MAX_AGENTS, MAX_STEPS, MAX_SUBSTEPS};
use flocktune::sim::Integrator;
use flocktune_firmware::TargetTerm;
use std::path::PathBuf;

/// A count between `lo` and `hi`; negative input gets the range, not "unexpected argument".
pub(crate) fn count<T>(lo: i64, hi: i64) -> RangedI64ValueParser<T>
where
    T: TryFrom<i64> + Clone + Send + Sync + 'static,
    <T as TryFrom<i64>>::Error: std::error::Error + Send + Sync + 'static,
{
    RangedI64ValueParser::<T>::new().range(lo..=hi)
}

/// A `u64` count between `lo` and `hi` (for seeds and other full-range values: `count` for bounded ones).
pub(crate) fn wide(lo: u64, hi: u64) -> RangedU64ValueParser<u64> {
    RangedU64ValueParser::<u64>::new().range(lo..=hi)
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum IntegratorArg {
    /// The paper's update: q += dt p + dt^2/2 u, p = (q_new - q) / dt.
    Paper,
    /// u held over dt, physics in semi-implicit Euler sub-steps.
    Symplectic,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum TargetTermArg {
    /// -c1t (q_i - q_t) - c2t (p_i - p_t), the paper's equation (4).
    Linear,
    /// -c1t sigma_1(q_i - q_t) - c2t (p_i - p_t), Olfati-Saber's bounded pull.
    Bounded,
}

/// How a run is integrated and judged; shared by `simulate`, `optimize` and `hil`.
#[derive(clap::Args)]
pub(crate) struct DynamicsArgs {
    /// Integrator.
    #[arg(long, value_enum, default_value = "paper")]
    pub(crate) integrator: IntegratorArg,
    /// Physics sub-steps per controller period (symplectic integrator).
    #[arg(long, default_value_t = 10, allow_negative_numbers = true, value_parser = count::<u32>(1, i64::from(MAX_SUBSTEPS)))]
    pub(crate) substeps: u32,
    /// Target term of the control law.
    #[arg(long, value_enum, default_value = "linear")]
    pub(crate) target_term: TargetTermArg,
    /// Robot radius: robots closer than twice this are in contact.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub(crate) robot_radius: f64,
}

impl DynamicsArgs {
    pub(crate) fn integrator(&self) -> Integrator {
        match self.integrator {
            IntegratorArg::Paper => Integrator::Paper,
            IntegratorArg::Symplectic => Integrator::Symplectic { substeps: self.substeps },
        }
    }

    pub(crate) fn target_term(&self) -> TargetTerm {
        match self.target_term {
            TargetTermArg::Linear => TargetTerm::Linear,
            TargetTermArg::Bounded => TargetTerm::Bounded,
        }
    }
}

/// What one run is: shared by `simulate` and `hil`.
#[derive(clap::Args)]
pub(crate) struct RunArgs {
    /// Built-in scenario (paper-free, paper-obstacles) or a TOML scenario file.
    #[arg(long, default_value = "paper-free")]
    pub(crate) scenario: ScenarioSource,
    /// Flock size n [default: the scenario's, or the rows of --initial-positions].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<usize>(1, i64::from(MAX_AGENTS)))]
    pub(crate) agents: Option<usize>,
    /// Seed of the random start positions.
    #[arg(long, default_value_t = 1, value_parser = wide(0, u64::MAX))]
    pub(crate) seed: u64,
    /// Iterations Kd [default: the scenario's].
    #[arg(long, allow_negative_numbers = true, value_parser = count::<u32>(1, i64::from(MAX_STEPS)))]
    pub(crate) steps: Option<u32>,
    /// Controller period dt [default: the scenario's].
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) dt: Option<f64>,
    /// `paper` (the Table I row for the flock size), a gain blob, or a TOML gains file.
    #[arg(long, default_value = "paper")]
    pub(crate) gains: GainSource,
    /// CSV of start positions, one `x,y` (or `x,y,z`) line per robot.
    #[arg(long)]
    pub(crate) initial_positions: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) dynamics: DynamicsArgs,
}

/// Where a run's folder goes; shared by `simulate` and `hil`.
#[derive(clap::Args)]
pub(crate) struct OutArgs {
    /// Write summary.json, scenario.json, metrics.csv, trajectories.csv, the
    /// figures (PNG and SVG) and report.md into this folder (built beside
    /// it and moved into place when complete).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Write every K-th step (and the last) to metrics.csv and trajectories.csv.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = count::<u32>(1, i64::from(flocktune::limits::MAX_RECORD_EVERY)))]
    pub(crate) record_every: u32,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub(crate) json: bool,
    /// Also draw the run as an animated GIF (run.gif in --out; slower).
    #[arg(long, requires = "out")]
    pub(crate) gif: bool,
}
