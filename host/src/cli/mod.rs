//! The `flocktune` command line: one thin module per subcommand over the
//! library; errors are reported here, at the edge, with their causes.

mod certify;
mod compare;
mod fit;
mod flash;
mod gains;
mod hil;
#[cfg(feature = "mpi")]
mod mpi_job;
mod optimize;
mod plot;
mod signing;
mod simulate;
mod stability;
mod update;
mod verify;
mod view;

use anyhow::Result;
use clap::{Parser, Subcommand};
use flocktune::options::{args, parse, robot, spec};
use flocktune_firmware::deploy::policy::GainPolicy;
use std::path::PathBuf;

/// A fleet's name on the command line.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FleetArg(pub(crate) flocktune_firmware::deploy::trust::FleetId);

impl std::str::FromStr for FleetArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        flocktune_firmware::deploy::trust::FleetId::new(s)
            .map(Self)
            .ok_or_else(|| format!("`{s}` is not a fleet name: 1 to 16 of a-z, 0-9, '.', '_', '-'"))
    }
}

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
    /// Tune the six gains (by default CMA-ES for gains safe to flash, certified;
    /// --paper: the paper's genetic algorithm); write gain blobs.
    Optimize(optimize::OptimizeArgs),
    /// Print every field of a gain blob, signed blob, signed key set or key store, and
    /// whether its gains are certified under the certificate policy; of a
    /// firmware image, the keys, policy and gains a robot booted from it
    /// holds (non-zero exit for a bad file).
    Inspect {
        /// The file (a gain blob, a signed blob, a signed key set, a key store or a firmware image).
        blob: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Check a signed blob's signature against this public key file
        /// (repeatable; up to 4) and its fleet against the keys': fail as an
        /// image trusting them would.
        #[arg(long, value_name = "KEY.pub")]
        trust: Vec<PathBuf>,
        /// The fleet the --trust keys are for [default: the key files'].
        #[arg(long, requires = "trust")]
        fleet: Option<FleetArg>,
        /// The fewest verification trials a certificate may rest on, as the
        /// image's policy asks.
        #[arg(long, default_value_t = GainPolicy::DEFAULT_MIN_TRIALS, allow_negative_numbers = true, value_parser = args::count::<u32>(1, i64::from(flocktune::limits::MAX_TRIALS)))]
        min_trials: u32,
    },
    /// Make an Ed25519 key pair for signing a fleet's gains: <STEM>.pub and
    /// <STEM>.key (never overwrites; the secret key is readable by its owner
    /// only and never printed).
    Keygen {
        /// Path and name of the pair, without extension (keep it out of
        /// version control: keys/ is in .gitignore).
        #[arg(short, long, value_name = "STEM")]
        output: PathBuf,
        /// The fleet (deployment) the pair is for: 1 to 16 of a-z, 0-9, '.',
        /// '_', '-' [default: STEM's file name].
        #[arg(long)]
        fleet: Option<FleetArg>,
    },
    /// Sign a gain blob with a secret key for its fleet, for images that
    /// trust its public key. Refuses gains not certified under the
    /// certificate policy, as flash does, and a certificate whose trials,
    /// run again, do not give what it says.
    Sign {
        /// The gain blob.
        #[arg(long)]
        gains: PathBuf,
        /// The secret key file (from keygen).
        #[arg(long, value_name = "KEY.key")]
        key: PathBuf,
        /// The blob's sequence number: a robot takes an update only with a
        /// higher one than its current gains'. Numbers from 2^31 on are
        /// refused without --force (few releases could follow them).
        #[arg(long, value_parser = args::count::<u32>(0, i64::from(u32::MAX)), allow_negative_numbers = true)]
        sequence: u32,
        /// The fleet to sign for [default: the key file's].
        #[arg(long)]
        fleet: Option<FleetArg>,
        /// The signed blob to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Sign gains that are not certified anyway, with a warning.
        #[arg(long)]
        allow_unverified: bool,
        /// The fewest verification trials a certificate may rest on.
        #[arg(long, default_value_t = GainPolicy::DEFAULT_MIN_TRIALS, allow_negative_numbers = true, value_parser = args::count::<u32>(1, i64::from(flocktune::limits::MAX_TRIALS)))]
        min_trials: u32,
        /// Sign a sequence number from 2^31 on, and write over a file that
        /// is no signed blob (never over a key).
        #[arg(long)]
        force: bool,
        /// The scenario file of one the certificate covers (or a built-in
        /// name), to run its trials again on before signing [default: the
        /// built-in scenarios it names].
        #[arg(long, conflicts_with = "no_replay")]
        scenario: Option<PathBuf>,
        /// Sign without running the certificate's trials again (the
        /// signer then vouches for it unchecked).
        #[arg(long)]
        no_replay: bool,
    },
    /// Make a signed key set: the keys a fleet's robots are to trust from
    /// now on (a rotation; revoke a key by leaving it out), signed by
    /// enough of the keys they trust now and of the new ones, for
    /// `flocktune update --keys`.
    Keyset {
        /// A public key of the new set (repeatable; 1 to 4).
        #[arg(long = "trust", value_name = "KEY.pub", required = true)]
        trust: Vec<PathBuf>,
        /// A secret key signing the set: enough of the robots' current
        /// keys for their threshold, and of the new ones for the new
        /// threshold (repeatable).
        #[arg(long = "sign", value_name = "KEY.key", required = true)]
        sign: Vec<PathBuf>,
        /// The key set's epoch: above the robots' current one (flocktune
        /// inspect of an image or key set shows it).
        #[arg(long, value_parser = args::count::<u32>(1, i64::from(u32::MAX)), allow_negative_numbers = true)]
        epoch: u32,
        /// The fleet [default: the key files'].
        #[arg(long)]
        fleet: Option<FleetArg>,
        /// How many of the new keys must sign the next key set.
        #[arg(long, default_value_t = 1, value_parser = args::count::<u8>(1, 4), allow_negative_numbers = true)]
        threshold: u8,
        /// The fewest verification trials a certificate may rest on, from now on.
        #[arg(long, default_value_t = GainPolicy::DEFAULT_MIN_TRIALS, allow_negative_numbers = true, value_parser = args::count::<u32>(1, i64::from(flocktune::limits::MAX_TRIALS)))]
        min_trials: u32,
        /// The signed key set to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Write over a file that is no signed key set (never over a key).
        #[arg(long)]
        force: bool,
    },
    /// Write a key store: the keys a robot trusts, their fleet and the
    /// policy gains are held to, in the bytes an image's key sector holds,
    /// for firmware that reads them itself (the C library's
    /// `flocktune_keys_read`, docs/c-library.md).
    Keystore {
        /// A public key to trust (repeatable; 1 to 4).
        #[arg(long = "trust", value_name = "KEY.pub", required = true)]
        trust: Vec<PathBuf>,
        /// The fleet [default: the key files'].
        #[arg(long)]
        fleet: Option<FleetArg>,
        /// How many of the keys must sign a key set that replaces them.
        #[arg(long, default_value_t = 1, value_parser = args::count::<u8>(1, 4), allow_negative_numbers = true)]
        threshold: u8,
        /// The fewest verification trials a certificate may rest on.
        #[arg(long, default_value_t = GainPolicy::DEFAULT_MIN_TRIALS, allow_negative_numbers = true, value_parser = args::count::<u32>(1, i64::from(flocktune::limits::MAX_TRIALS)))]
        min_trials: u32,
        /// The key set's epoch (a signed key set replacing it needs a higher one).
        #[arg(long, default_value_t = 1, value_parser = args::count::<u32>(1, i64::from(u32::MAX)), allow_negative_numbers = true)]
        epoch: u32,
        /// The key store to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Write over a file that is no key store (never over a key).
        #[arg(long)]
        force: bool,
    },
    /// Turn a TOML gains file (a blob's twin) into a gain blob; a
    /// certificate that no longer matches the gains is left out, and said so.
    Pack {
        /// The TOML file: dimension, agents, [gains], optionally scenario, fitness, seed, [params].
        gains: PathBuf,
        /// The blob to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Write over a file that is no gain blob (never over a key).
        #[arg(long)]
        force: bool,
    },
    /// Write a gain blob into the gain slot of a firmware image (ELF), for
    /// the robot given by the robot flags (default: the paper's). Refuses
    /// gains not certified under the image's certificate policy, gains made
    /// for another robot model, gains that roll the image's back, and gains
    /// the image would not run (unsigned or signed for another fleet or by
    /// another key, for an image built with signed updates).
    Flash(flash::FlashArgs),
    /// Send signed gains or a signed key set to a robot over its link (its
    /// firmware image under QEMU): checked first, sent in chunks, checked
    /// again by the robot, written into its other slot (or key sector), and
    /// reported installed only once its flash, read back, boots them.
    Update {
        /// The robot's firmware image (with trusted keys: flash --trust).
        #[arg(long)]
        image: PathBuf,
        /// The signed blob (from sign).
        #[arg(long, required_unless_present = "keys", conflicts_with = "keys")]
        gains: Option<PathBuf>,
        /// The signed key set (from keyset).
        #[arg(long)]
        keys: Option<PathBuf>,
        /// Write the image as the robot's flash is after the update.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Send a sequence number more than 65,536 above the robot's, and
        /// write over a file that is no firmware image (never over a key).
        #[arg(long)]
        force: bool,
    },
    /// Run a scenario with some robots controlled by firmware images under QEMU.
    Hil(hil::HilArgs),
    /// Verify a gain set over random trials (Monte Carlo); certify a blob with the result.
    Verify(verify::VerifyArgs),
    /// Print the linear stability of both integrators at the given gains and dt.
    Stability(stability::StabilityArgs),
    /// Whether a real robot, from its figures in SI units, fits a
    /// scenario's scale, and the flags that give it (docs/robot-board.md).
    Robot(fit::RobotCheckArgs),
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
    /// Write one self-contained HTML page that plays a run folder back in a
    /// browser (no network): robots, obstacles, paths, contacts, charts.
    View(view::ViewArgs),
}

/// Parses the command line, runs it, and reports an error with its causes.
pub(crate) fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // A value of FLOCKTUNE_SIMD naming no registers is refused, not ignored.
    if let Err(e) = flocktune::sim::Registers::checked() {
        eprintln!("error: {e}");
        return std::process::ExitCode::FAILURE;
    }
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

/// Whether `command` writes only to its own output and files, never to a
/// child process's pipe (`hil` and `update` talk to QEMU robots, `flash`
/// may boot one, and an MPI job's ranks talk to each other).
const fn writes_only_its_output(command: &Command) -> bool {
    matches!(
        command,
        Command::Inspect { .. }
            | Command::Verify(_)
            | Command::Simulate(_)
            | Command::Stability(_)
            | Command::Robot(_)
            | Command::Compare(_)
            | Command::Pack { .. }
            | Command::Keygen { .. }
            | Command::Keystore { .. }
    )
}

/// A command whose output is piped into one that stops reading (`inspect
/// BLOB | head`) ends there, quietly, as Unix tools do, instead of
/// panicking on the closed pipe: the default action of `SIGPIPE`, which
/// Rust's runtime ignores. Only for commands that write to no child
/// process, which must not end when one of those exits.
fn end_quietly_on_a_closed_pipe(command: &Command) {
    #[cfg(unix)]
    if writes_only_its_output(command) {
        // SAFETY: restoring a signal's default disposition, before any
        // thread is started; no handler is installed.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    #[cfg(not(unix))]
    let _ = command;
}

/// From here on the command writes only its own output (`hil`, `update`
/// and `flash`, once their QEMU robots are gone and their files written;
/// `sign`, `keyset`, `plot` and `optimize`, once their files are written):
/// a reader that stops reading ends it quietly, as
/// [`end_quietly_on_a_closed_pipe`] does for the others from the start.
pub(crate) fn output_only_from_here() {
    #[cfg(unix)]
    // SAFETY: restoring a signal's default disposition; no handler is
    // installed, and no child process is written to from here on.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn run(cli: Cli) -> Result<()> {
    end_quietly_on_a_closed_pipe(&cli.command);
    match cli.command {
        Command::Simulate(args) => simulate::simulate(args),
        Command::Optimize(args) => optimize::optimize(args),
        Command::Inspect { blob, json, trust, fleet, min_trials } => {
            gains::inspect(&blob, json, &trust, fleet.map(|f| f.0), min_trials)
        }
        Command::Keygen { output, fleet } => signing::keygen(&output, fleet.map(|f| f.0)),
        Command::Sign {
            gains,
            key,
            sequence,
            fleet,
            output,
            allow_unverified,
            min_trials,
            force,
            scenario,
            no_replay,
        } => {
            use flocktune::signing::Replay;
            let replay = match (no_replay, scenario) {
                (true, _) => Replay::Skip,
                (false, Some(path)) => {
                    let source = flocktune::input::ScenarioSource::parse(&path.to_string_lossy());
                    Replay::On(Box::new(source.load()?))
                }
                (false, None) => Replay::Builtin,
            };
            let options = flocktune::signing::SignOptions {
                sequence,
                fleet: fleet.map(|f| f.0),
                policy: GainPolicy::new(min_trials).unwrap_or_default(),
                allow_unverified,
                force,
                replay,
            };
            signing::sign(&gains, &key, &output, options)
        }
        Command::Keystore { trust, fleet, threshold, min_trials, epoch, output, force } => {
            signing::keystore(&signing::KeystoreArgs {
                trust,
                fleet: fleet.map(|f| f.0),
                threshold,
                min_trials,
                epoch,
                output,
                force,
            })
        }
        Command::Keyset { trust, sign, epoch, fleet, threshold, min_trials, output, force } => {
            signing::keyset(&signing::KeysetArgs {
                trust,
                sign,
                epoch,
                fleet: fleet.map(|f| f.0),
                threshold,
                min_trials,
                output,
                force,
            })
        }
        Command::Pack { gains, output, force } => gains::pack(&gains, &output, force),
        Command::Flash(args) => flash::flash(&args),
        Command::Hil(args) => hil::hil(args),
        Command::Update { image, gains, keys, output, force } => {
            let (file, what) = match (gains, keys) {
                (Some(g), _) => (g, "signed gains"),
                (None, Some(k)) => (k, "key set"),
                // clap requires one of them.
                (None, None) => anyhow::bail!("give --gains or --keys"),
            };
            update::update(&image, &file, what, output.as_deref(), force)
        }
        Command::Verify(args) => verify::verify_command(args),
        Command::Stability(args) => stability::stability_table(args),
        Command::Robot(args) => fit::robot_check(args),
        Command::Compare(args) => compare::compare(args),
        Command::Plot { dir, gif } => plot::plot(&dir, gif),
        Command::View(args) => view::view(&args),
    }
}

/// The run `args` ask for, what it departs from said on stderr.
pub(crate) fn run_spec(args: &args::RunArgs) -> Result<flocktune::sim::RunSpec> {
    let built = spec::build_spec(args)?;
    print_notes(&built.notes);
    Ok(built.spec)
}

/// What the options depart from, on stderr.
pub(crate) fn print_notes(notes: &[flocktune::options::Note]) {
    for note in notes {
        eprintln!("{note}");
    }
}

/// A pool of worker threads for runs like `spec` ([`args::pool_for`]),
/// its note said on stderr.
pub(crate) fn pool_for(spec: &flocktune::sim::RunSpec, threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let (pool, note) = args::pool_for(spec, threads)?;
    if let Some(note) = note {
        eprintln!("{note}");
    }
    Ok(pool)
}
