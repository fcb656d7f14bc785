//! `flocktune verify`: Monte-Carlo verification of a gain set, its report,
//! and a certified blob.

use super::args::RunArgs;
use anyhow::{bail, Context, Result};
use flocktune::files::{check_replaceable, FolderKind};
use flocktune::sim::RunSpec;
use flocktune::verify::{verify, TrialResult, VerifySummary};
use flocktune_shared::Gains;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct VerifyArgs {
    #[command(flatten)]
    pub(crate) run: RunArgs,
    #[command(flatten)]
    pub(crate) trial: flocktune::options::verify::TrialArgs,
    /// Print the results as one JSON object on stdout.
    #[arg(long)]
    pub(crate) json: bool,
    /// Write report.md, trials.csv, verification.json, the figures and the
    /// worst trial's run folder into this folder (built beside it, moved
    /// into place when complete).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Verify this gain blob and write it, with the verification as its certificate, to --output.
    #[arg(long, requires = "output", conflicts_with = "gains")]
    pub(crate) certify: Option<PathBuf>,
    /// The certified blob to write (with --certify).
    #[arg(short, long, requires = "certify")]
    pub(crate) output: Option<PathBuf>,
    /// Write the certified blob over a file that is no gain blob (never over a key).
    #[arg(long, requires = "output")]
    pub(crate) force: bool,
}

/// One gain set's verification.
pub(crate) struct Verified {
    pub(crate) label: String,
    pub(crate) spec: RunSpec,
    pub(crate) trials: Vec<TrialResult>,
    pub(crate) summary: VerifySummary,
    /// The `simulate` command replaying each worst trial.
    pub(crate) replays: Vec<String>,
}

pub(crate) fn verify_command(mut args: VerifyArgs) -> Result<()> {
    // Everything that can be refused is refused before the trials run.
    // The blob to certify, read once.
    let certifying =
        args.certify.as_deref().map(super::gains::read_blob).transpose()?.map(|(valid, _)| valid);
    if let Some(blob) = &args.certify {
        args.run.gains = Some(flocktune::input::GainSource::File(blob.clone()));
    }
    if let Some(dir) = &args.out {
        check_replaceable(dir, FolderKind::Verification)?;
        let mut files = args.run.input_files();
        files.extend(args.certify.clone());
        let inputs: Vec<&std::path::Path> = files.iter().map(PathBuf::as_path).collect();
        flocktune::files::check_folder_inputs(dir, &inputs)?;
    }
    let spec = super::run_spec(&args.run)?;
    if spec.initial_positions.is_some() {
        bail!("verify draws a random start per trial: --initial-positions does not apply");
    }
    let certified_output = match (&args.certify, &certifying, &args.output) {
        (Some(blob), Some(valid), Some(output)) => {
            let files = args.run.input_files();
            let inputs: Vec<&std::path::Path> = files.iter().map(PathBuf::as_path).collect();
            Some(super::certify::check_certifiable(blob, valid, &spec, output, &inputs, args.force)?)
        }
        _ => None,
    };
    let pool = super::pool_for(&spec, args.run.threads)?;
    let seed = args.run.seed.unwrap_or(1);
    if let Some((target, robot)) = flocktune::metrics::Reach::of(&spec).outrun_by(&spec) {
        eprintln!("warning: {}", flocktune::metrics::Warning::TargetOutruns { target, robot });
    }
    let mut sets = vec![run_set(&args.run.gain_source().to_string(), &spec, &args, seed, &pool)?];
    let table_i = Gains::paper(spec.agents as u32).and_then(|g| g.validate().ok());
    if let Some(row) = table_i.filter(|row| row != &spec.gains) {
        let row_spec = RunSpec { gains: row, ..spec.clone() };
        sets.push(run_set(&format!("Table I ({} robots)", spec.agents), &row_spec, &args, seed, &pool)?);
    }
    // In an MPI job, the first process writes.
    if !flocktune::cluster::is_root() {
        return Ok(());
    }
    // The results first: a folder or blob that cannot be written loses nothing.
    if args.json {
        let stdout = std::io::stdout().lock();
        let mut out = std::io::BufWriter::new(stdout);
        serde_json::to_writer(&mut out, &json(&sets, seed))?;
        writeln!(out)?;
        out.flush()?;
    } else {
        for set in &sets {
            print!("{}", text(set, &args.run));
        }
    }
    if let Some(dir) = &args.out {
        flocktune::output::verification::write_verification(dir, &report_sets(&sets), seed)
            .with_context(|| format!("cannot write {}", dir.display()))?;
        if !args.json {
            println!("wrote {}", dir.display());
        }
    }
    if let (Some(blob), Some(valid), Some(out)) = (&args.certify, &certifying, &certified_output) {
        let set = &sets[0];
        super::certify::certify(blob, valid, out, (&set.spec, &set.trials, &set.summary), seed)?;
    }
    Ok(())
}

/// A path as a shell reads it: absolute, single-quoted if it holds
/// anything but letters, digits and `/._-`.
fn shell_path(p: &std::path::Path) -> String {
    let text = std::path::absolute(p).unwrap_or_else(|_| p.to_owned()).display().to_string();
    if text.chars().all(|c| c.is_ascii_alphanumeric() || "/._-".contains(c)) {
        text
    } else {
        format!("'{}'", text.replace('\'', "'\\''"))
    }
}

/// The `simulate` command that replays trial seed `seed` of `set`.
pub(crate) fn replay_command(set: &Verified, run: &RunArgs, seed: u64) -> String {
    let spec = &set.spec;
    let gains = match &run.gain_source() {
        _ if set.label.starts_with("Table I") => "paper".to_owned(),
        flocktune::input::GainSource::File(p) => shell_path(p),
        flocktune::input::GainSource::Paper => "paper".to_owned(),
        // Not from the command line (the Python package's values): a file
        // of them is what the command takes.
        flocktune::input::GainSource::Values(_) => "GAINS.toml".to_owned(),
    };
    let scenario = match &run.scenario {
        Some(flocktune::input::ScenarioSource::File(p)) => shell_path(p),
        _ => spec.scenario.name.to_string(),
    };
    let mut c = format!(
        "flocktune simulate --scenario {scenario} --gains {gains} --agents {} --steps {} --dt {} --seed {seed}",
        spec.agents, spec.steps, spec.dt
    );
    // Every setting named, so the gains' own conditions change none.
    c += &format!(" --integrator {}", spec.integrator.name());
    if let flocktune::sim::Integrator::Symplectic { substeps } = spec.integrator {
        c += &format!(" --substeps {substeps}");
    }
    c += &format!(" --target-term {}", spec.target_term.name());
    let r = spec.robot.get();
    c += &format!(" --robot paper --robot-radius {}", r.radius);
    for (flag, v) in
        [("--max-speed", r.max_speed), ("--max-accel", r.max_accel), ("--actuator-lag", r.actuator_lag)]
    {
        if let Some(v) = v {
            c += &format!(" {flag} {v}");
        }
    }
    let d = &spec.disturbance;
    c += &format!(
        " --disturbance none --noise-position {} --noise-velocity {} --delay {} --loss {}",
        d.position_noise, d.velocity_noise, d.delay, d.loss
    );
    match spec.safety {
        Some(s) => {
            c += &format!(
                " --safety-filter --safety-margin {} --safety-gamma {} --barriers {}",
                s.margin,
                s.gamma,
                spec.barriers.name()
            );
            match spec.cooperation {
                flocktune::sim::Cooperation::Alone { neighbour_accel } => {
                    c += &format!(" --uncooperative-neighbours {neighbour_accel}")
                }
                flocktune::sim::Cooperation::Braking => c += " --braking-check",
                flocktune::sim::Cooperation::BrakingWithAccelerations => {
                    c += " --braking-check --send-accelerations"
                }
                _ => {}
            }
            // A sight other than the run's sensing range is the gain blob's.
            if spec.barriers == flocktune::sim::Barriers::Sampled && spec.sight == Some(spec.sensing_range())
            {
                c += " --keep-within-sight";
            }
        }
        None => c += " --no-safety-filter",
    }
    c += if spec.scenario.spawn.apart { " --start apart" } else { " --start uniform" };
    let f = &spec.faults;
    if f.any() {
        c += &format!(" --dying {} --unfiltered {}", f.dying, f.unfiltered);
        if f.silent {
            c += " --silent";
        }
    }
    c
}

fn report_sets(sets: &[Verified]) -> Vec<flocktune::output::verification::VerifiedSet<'_>> {
    sets.iter()
        .map(|s| flocktune::output::verification::VerifiedSet {
            label: &s.label,
            spec: &s.spec,
            trials: &s.trials,
            summary: &s.summary,
            replays: s.replays.clone(),
        })
        .collect()
}

fn run_set(
    label: &str,
    spec: &RunSpec,
    args: &VerifyArgs,
    seed: u64,
    pool: &rayon::ThreadPool,
) -> Result<Verified> {
    let bar = ProgressBar::new(u64::from(args.trial.trials));
    if let Ok(style) = ProgressStyle::with_template("{prefix} [{bar:30}] trial {pos}/{len} ETA {eta}") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(label.to_owned());
    let started = std::time::Instant::now();
    let trials = verify(spec, args.trial.trials, seed, pool, &|n| bar.set_position(n as u64))?;
    bar.finish_and_clear();
    eprintln!(
        "{label}: {} trials of {} robots x {} steps in {:.2} s",
        args.trial.trials,
        spec.agents,
        spec.steps,
        started.elapsed().as_secs_f64()
    );
    let summary = VerifySummary::of(&trials, args.trial.worst);
    let mut set =
        Verified { label: label.to_owned(), spec: spec.clone(), trials, summary, replays: Vec::new() };
    set.replays = set
        .summary
        .worst
        .iter()
        .map(|&w| replay_command(&set, &args.run, set.trials[w as usize].seed))
        .collect();
    Ok(set)
}

/// One gain set in `--json`, borrowed (serialised as it is written).
#[derive(serde::Serialize)]
struct SetJson<'a> {
    gains: &'a str,
    values: &'a flocktune_shared::Gains,
    summary: &'a VerifySummary,
    replays: &'a [String],
    trials: &'a [TrialResult],
}

/// `--json`'s object.
#[derive(serde::Serialize)]
struct VerifyJson<'a> {
    scenario: &'a str,
    agents: usize,
    steps: u32,
    seed: u64,
    robot: &'a flocktune_shared::RobotModel,
    disturbance: &'a flocktune_shared::Disturbance,
    /// The safety filter's settings, if the robots ran it.
    safety: Option<flocktune_shared::SafetySettings>,
    /// The sampled world its barriers were derived for; none: continuous.
    world: Option<flocktune_shared::barriers::World>,
    sets: Vec<SetJson<'a>>,
}

fn json(sets: &[Verified], seed: u64) -> VerifyJson<'_> {
    let first = &sets[0].spec;
    VerifyJson {
        scenario: first.scenario.name.as_str(),
        agents: first.agents,
        steps: first.steps,
        seed,
        robot: first.robot.get(),
        disturbance: &first.disturbance,
        safety: first.safety,
        world: first.world(),
        sets: sets
            .iter()
            .map(|s| SetJson {
                gains: &s.label,
                values: s.spec.gains.get(),
                summary: &s.summary,
                replays: &s.replays,
                trials: &s.trials,
            })
            .collect(),
    }
}

/// The verification as `verify` prints it.
pub(crate) fn text(set: &Verified, run: &RunArgs) -> String {
    let (s, spec) = (&set.summary, &set.spec);
    let mut t = format!(
        "{}: {} trials, {} robots on {}, {} steps\n",
        set.label, s.trials, spec.agents, spec.scenario.name, spec.steps
    );
    t += &flocktune::verify::table::text(s, !spec.scenario.obstacles.is_empty());
    for &w in &s.worst {
        let tr = &set.trials[w as usize];
        t += &format!(
            "worst: trial {} (seed {}): smallest distance {}, {} contacts, {} robots in obstacles\n",
            tr.trial,
            tr.seed,
            tr.min_separation.map_or("-".into(), |d| format!("{d:.4}")),
            tr.contacts,
            tr.obstacle_contacts
        );
    }
    if let Some(&w) = s.worst.first() {
        t += &format!("  replay: {}\n", replay_command(set, run, set.trials[w as usize].seed));
    }
    t
}
