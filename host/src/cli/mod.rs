//! The `flocktune` command line: one thin module per subcommand over the
//! library; errors are reported here, at the edge, with their causes.

mod args;
mod certify;
mod compare;
mod flash;
mod gains;
mod hil;
#[cfg(feature = "mpi")]
mod mpi_job;
mod optimize;
mod plot;
mod robot;
mod signing;
mod simulate;
mod spec;
mod stability;
mod update;
mod verify;

use anyhow::Result;
use clap::{Parser, Subcommand};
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
    Simulate(simulate::SimulateArgs),
    /// Tune the six gains with the paper's genetic algorithm; write gain blobs.
    Optimize(optimize::OptimizeArgs),
    /// Print every field of a gain blob (non-zero exit for a bad blob).
    Inspect {
        /// The blob (a gain blob or a signed one).
        blob: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Check a signed blob's signature against this public key file
        /// (repeatable; up to 4): fail as an image trusting them would.
        #[arg(long, value_name = "KEY.pub")]
        trust: Vec<PathBuf>,
    },
    /// Make an Ed25519 key pair for signing gains: <STEM>.pub and <STEM>.key
    /// (never overwrites; the secret key is readable by its owner only and never printed).
    Keygen {
        /// Path and name of the pair, without extension.
        #[arg(short, long, value_name = "STEM")]
        output: PathBuf,
    },
    /// Sign a gain blob with a secret key, for images that trust its public
    /// key. Refuses unverified and unsafe gains, as flash does.
    Sign {
        /// The gain blob.
        #[arg(long)]
        gains: PathBuf,
        /// The secret key file (from keygen).
        #[arg(long, value_name = "KEY.key")]
        key: PathBuf,
        /// The blob's sequence number: a robot takes an update only with a
        /// higher one than its current gains'.
        #[arg(long, value_parser = args::count::<u32>(0, i64::from(u32::MAX)), allow_negative_numbers = true)]
        sequence: u32,
        /// The signed blob to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Sign unverified or unsafe gains anyway, with a warning.
        #[arg(long)]
        allow_unverified: bool,
        /// The fewest verification trials a certificate may rest on.
        #[arg(long, default_value_t = flocktune::image::FlashPolicy::MIN_TRIALS, allow_negative_numbers = true, value_parser = args::count::<u32>(1, i64::from(flocktune::limits::MAX_TRIALS)))]
        min_trials: u32,
    },
    /// Turn a TOML gains file (a blob's twin) into a gain blob.
    Pack {
        /// The TOML file: dimension, agents, [gains], optionally scenario, fitness, seed, [params].
        gains: PathBuf,
        /// The blob to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Write a gain blob into the gain slot of a firmware image (ELF), for
    /// the robot given by the robot flags (default: the paper's). Refuses
    /// unverified gains, gains whose certificate records contacts or
    /// obstacle entries, gains made for another robot model, and gains the
    /// image would not run (unsigned or wrongly signed, for an image that
    /// trusts keys).
    Flash {
        /// The firmware image.
        #[arg(long)]
        image: PathBuf,
        /// The gain blob (plain, or signed for an image that trusts keys).
        #[arg(long)]
        gains: PathBuf,
        /// Provision this public key file into the image (repeatable; up to
        /// 4; replaces the keys the image trusted): the image then runs only
        /// gains signed by one of them.
        #[arg(long, value_name = "KEY.pub")]
        trust: Vec<PathBuf>,
        /// The image to write, with the gains in its slot.
        #[arg(short, long)]
        output: PathBuf,
        /// The robot being flashed.
        #[command(flatten)]
        robot: robot::RobotArgs,
        /// Flash anyway what would be refused (unverified or unsafe gains,
        /// another robot's gains), with a warning; the image then boots
        /// reporting them unverified or unsafe.
        #[arg(long)]
        allow_unverified: bool,
        /// The fewest verification trials a certificate may rest on.
        #[arg(long, default_value_t = flocktune::image::FlashPolicy::MIN_TRIALS, allow_negative_numbers = true, value_parser = args::count::<u32>(1, i64::from(flocktune::limits::MAX_TRIALS)))]
        min_trials: u32,
    },
    /// Send signed gains to a robot over its link (its firmware image under
    /// QEMU): checked first, sent in chunks, checked again by the robot and
    /// written into its other gain slot.
    Update {
        /// The robot's firmware image (with trusted keys: flash --trust).
        #[arg(long)]
        image: PathBuf,
        /// The signed blob (from sign).
        #[arg(long)]
        gains: PathBuf,
        /// Write the image as the robot's flash is after the update.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// The fewest verification trials a certificate may rest on.
        #[arg(long, default_value_t = flocktune::image::FlashPolicy::MIN_TRIALS, allow_negative_numbers = true, value_parser = args::count::<u32>(1, i64::from(flocktune::limits::MAX_TRIALS)))]
        min_trials: u32,
    },
    /// Run a scenario with some robots controlled by firmware images under QEMU.
    Hil(hil::HilArgs),
    /// Verify a gain set over random trials (Monte Carlo); certify a blob with the result.
    Verify(verify::VerifyArgs),
    /// Print the linear stability of both integrators at the given gains and dt.
    Stability(stability::StabilityArgs),
    /// Draw the best feasible F against strings simulated for several
    /// optimisation folders in one figure (e.g. GA against CMA-ES over seeds).
    Compare(compare::CompareArgs),
    /// Redraw the figures of a run or optimisation folder from its CSV files, without simulating.
    Plot {
        /// A folder written by `simulate --out`, `hil --out` or `optimize --out`.
        dir: PathBuf,
        /// Also draw run.gif in each run folder.
        #[arg(long)]
        gif: bool,
    },
}

/// Parses the command line, runs it, and reports an error with its causes.
pub(crate) fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    #[cfg(feature = "mpi")]
    let job = match mpi_job::join() {
        Ok(job) => job,
        Err(e) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            #[cfg(feature = "mpi")]
            if let Some(job) = &job {
                job.fail(&e);
            }
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(args) => simulate::simulate(args),
        Command::Optimize(args) => optimize::optimize(args),
        Command::Inspect { blob, json, trust } => gains::inspect(&blob, json, &trust),
        Command::Keygen { output } => signing::keygen(&output),
        Command::Sign { gains, key, sequence, output, allow_unverified, min_trials } => {
            let policy = flocktune::image::FlashPolicy { allow_unverified, min_trials };
            signing::sign(&gains, &key, sequence, &output, policy)
        }
        Command::Pack { gains, output } => gains::pack(&gains, &output),
        Command::Flash { image, gains, trust, output, robot, allow_unverified, min_trials } => {
            let policy = flocktune::image::FlashPolicy { allow_unverified, min_trials };
            flash::flash(&image, &gains, &trust, &output, &robot, policy)
        }
        Command::Hil(args) => hil::hil(args),
        Command::Update { image, gains, output, min_trials } => {
            let policy = flocktune::image::FlashPolicy { allow_unverified: false, min_trials };
            update::update(&image, &gains, output.as_deref(), policy)
        }
        Command::Verify(args) => verify::verify_command(args),
        Command::Stability(args) => stability::stability_table(args),
        Command::Compare(args) => compare::compare(args),
        Command::Plot { dir, gif } => plot::plot(&dir, gif),
    }
}
