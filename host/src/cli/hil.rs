//! `flocktune hil`: a scenario with `--mcu K` robots controlled by firmware
//! images under QEMU, compared with the all-native run of the same seed.
//! The robots run the gains in the image they are given (its flock size,
//! robot and safety filter with them), unless `--gains` names others,
//! which a copy of the image is flashed with.

use super::args::{count, OutArgs, RunArgs};
use anyhow::{bail, Context, Result};
use flocktune::files::{write_atomic, FolderKind, StagedDir};
use flocktune::hil::flashed::{image_gains, with_run_gains};
use flocktune::hil::report::Outcome;
use flocktune::hil::{compare_with_native, HilRemote, HilReport, QemuLink};
use flocktune::image::Image;
use flocktune::limits::{MAX_DEADLINE_MS, MAX_MCU, MAX_RETRIES};
use flocktune::output::folders::finish_run;
use flocktune::output::rundata::RunWriter;
use flocktune::run::Observer;
use flocktune::sim::RunSpec;
use flocktune_firmware::deploy::boot::BootLine;
use flocktune_firmware::TargetTerm;
use flocktune_shared::GainRecord;
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(clap::Args)]
pub(crate) struct HilArgs {
    /// The firmware image (ELF) built from firmware/image, with gains in it
    /// (flocktune flash) unless --gains is given.
    #[arg(long)]
    image: PathBuf,
    /// Robots controlled by QEMU instances (robots 0..K).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true, value_parser = count::<usize>(1, MAX_MCU as i64))]
    mcu: usize,
    /// Deadline for one reply, milliseconds.
    #[arg(long, default_value_t = 2000, allow_negative_numbers = true, value_parser = count::<u64>(1, MAX_DEADLINE_MS as i64))]
    deadline_ms: u64,
    /// Retries of an exchange before its robot is marked failed.
    #[arg(long, default_value_t = 2, allow_negative_numbers = true, value_parser = count::<u32>(0, i64::from(MAX_RETRIES)))]
    retries: u32,
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    out: OutArgs,
}

/// Refuses a run whose barriers `image` cannot run as the native robots do
/// (`unrunnable_barriers`), saying what would.
fn runnable_on(spec: &flocktune::sim::RunSpec, image: &Image) -> Result<()> {
    let world = spec.world();
    let takes = image.takes_sent_accelerations();
    if let Some(why) = flocktune_firmware::deploy::build::unrunnable_barriers(world.as_ref(), takes) {
        let fix = if world.is_some_and(|w| w.loses_messages()) {
            "--loss 0, or --barriers continuous"
        } else {
            "an image built with --features sent-accelerations, or no --send-accelerations"
        };
        bail!("{why}, so a HIL run would not be the native one ({fix})");
    }
    Ok(())
}

pub(crate) fn hil(mut args: HilArgs) -> Result<()> {
    let image =
        Image::read(&args.image).with_context(|| format!("firmware image {}", args.image.display()))?;
    let work = tempfile::tempdir().context("cannot create a temporary folder")?;
    let own = image_gains_for_run(&mut args, &image, work.path())?;
    let spec = super::run_spec(&args.run)?;
    runnable_on(&spec, &image)?;
    // The image's own gains run in their own world: a flag that changes it
    // would compare the robots with twins in another.
    if let Some(opened) = &own {
        let r = opened.blob.record();
        if spec.world() != r.world || spec.safety != r.safety {
            let said = |safety: bool, world| match safety {
                false => "no safety filter".to_owned(),
                true => format!(
                    "the safety filter, its barriers {}",
                    flocktune::verify::made_for::barrier_words(world)
                ),
            };
            bail!(
                "the image's gains run {}, and the flags give the run {}: hil compares each robot with its native twin in one world (drop the flags that change the filter, its barriers, the period, update rule or disturbances, or --gains FILE to flash the run's own gains)",
                said(r.safety.is_some(), r.world.as_ref()),
                said(spec.safety.is_some(), spec.world().as_ref()),
            );
        }
    }
    if spec.target_term != TargetTerm::Linear {
        bail!("the firmware image runs the paper's linear target term (the run has the bounded one: --target-term linear)");
    }
    if args.mcu > spec.agents {
        bail!("--mcu {} exceeds the flock size ({})", args.mcu, spec.agents);
    }
    if let Some(dir) = &args.out.out {
        let mut files = args.run.input_files();
        files.push(args.image.clone());
        let inputs: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
        flocktune::files::check_folder_inputs(dir, &inputs)?;
    }
    let folder = args.out.out.as_deref().map(|dir| StagedDir::begin(dir, FolderKind::Run)).transpose()?;
    let booted = booted_image(&args.image, image, own.as_ref(), &spec, work.path())?;
    let links = boot(&booted, args.mcu, &spec)?;
    let mut remote = HilRemote::new(links, Duration::from_millis(args.deadline_ms), args.retries);
    let context = || {
        let dir = args.out.out.as_deref().unwrap_or(Path::new("")).display().to_string();
        format!("cannot write the run folder {dir} (it is built beside it, then moved)")
    };
    let pool = super::args::pool(args.run.threads)?;
    let (outcome, writer) = pool.install(|| -> Result<_> {
        Ok(match &folder {
            Some(staged) => {
                let mut writer = RunWriter::create(
                    staged.path(),
                    usize::from(spec.scenario.dimension),
                    true,
                    args.out.record_every.unwrap_or(1),
                )
                .with_context(context)?;
                (compare(&spec, &mut remote, &mut writer).with_context(context)?, Some(writer))
            }
            None => (compare(&spec, &mut remote, &mut ())?, None),
        })
    })?;
    let report = HilReport::new(&outcome, &remote, args.mcu, &spec, own.is_some());
    let text = report_text(&report, &outcome, args.out.json)?;
    if let (Some(staged), Some(writer)) = (folder, writer) {
        let finish = || -> Result<()> {
            writer.finish(&outcome.hil, &spec.as_simulated())?;
            let json = serde_json::to_string_pretty(&report)?;
            write_atomic(&staged.path().join("hil.json"), json.as_bytes())?;
            finish_run(staged.path(), args.out.gif, &report_section(&report, &args.image))?;
            Ok(())
        };
        finish().with_context(context)?;
        staged.commit()?;
    }
    let failed = failed_robots(&report, args.mcu);
    // The robots are gone (and the run folder written) before the report
    // goes out: a reader that stops reading ends the command there.
    drop(remote);
    super::output_only_from_here();
    print!("{text}");
    failed
}

/// An error naming every QEMU robot that failed, if any did.
fn failed_robots(report: &HilReport<'_>, mcu: usize) -> Result<()> {
    let failed = &report.stats.failed_robots;
    if failed.is_empty() {
        return Ok(());
    }
    let which: Vec<String> =
        failed.iter().map(|f| format!("robot {} at step {} ({})", f.robot, f.step, f.error)).collect();
    bail!(
        "{} of {mcu} QEMU robots failed, so the run was not driven by the firmware throughout: {}",
        failed.len(),
        which.join("; ")
    )
}

/// The image the QEMU robots boot: `path` as given when the run uses its
/// own gains (`own`), else a copy of `image` with the run's gains in `work`.
fn booted_image(
    path: &Path,
    image: Image,
    own: Option<&flocktune_firmware::deploy::trust::Opened>,
    spec: &RunSpec,
    work: &Path,
) -> Result<PathBuf> {
    if let Some(opened) = own {
        let r = opened.blob.record();
        eprintln!(
            "the robots run the image's gains: {} robots, {}-D, scenario `{}`{}",
            r.agents,
            r.dimension,
            r.scenario,
            if r.safety.is_some() { ", safety filter on" } else { "" }
        );
        return Ok(path.to_owned());
    }
    let copy = with_run_gains(image, &run_record(spec))
        .with_context(|| format!("firmware image {}", path.display()))?;
    let out = work.join("robot.elf");
    write_atomic(&out, copy.bytes()).with_context(|| format!("cannot write {}", out.display()))?;
    Ok(out)
}

/// The gains the run uses: the image's own (and the flock size and safety
/// filter they are for, where the flags say nothing), unless --gains names
/// others (`None`).
fn image_gains_for_run(
    args: &mut HilArgs,
    image: &Image,
    work: &Path,
) -> Result<Option<flocktune_firmware::deploy::trust::Opened>> {
    if args.run.gains.is_some() {
        return Ok(None);
    }
    let opened = image_gains(image).with_context(|| format!("firmware image {}", args.image.display()))?;
    let path = work.join("image-gains.blob");
    // The blob's own bytes: re-encoded, a format-4 certificate would not bind.
    let stored = image
        .running_blob()
        .with_context(|| format!("firmware image {}", args.image.display()))?
        .context("the image runs no gains")?;
    std::fs::write(&path, stored)?;
    args.run.gains = Some(flocktune::input::GainSource::File(path));
    args.run.agents.get_or_insert(opened.blob.record().agents as usize);
    if let Some(s) = opened.blob.record().safety {
        if !args.run.dynamics.safety_filter {
            args.run.dynamics.safety_filter = true;
            args.run.dynamics.safety_margin.get_or_insert(s.margin);
            args.run.dynamics.safety_gamma.get_or_insert(s.gamma);
        }
    }
    Ok(Some(opened))
}

fn compare<O: Observer>(spec: &RunSpec, remote: &mut HilRemote, observer: &mut O) -> Result<Outcome>
where
    O::Error: std::error::Error + Send + Sync + 'static,
{
    Ok(compare_with_native(spec, remote, observer)?)
}

/// The record of the run's own gains, as a copy of the image is flashed with.
fn run_record(spec: &RunSpec) -> GainRecord {
    GainRecord {
        dimension: spec.scenario.dimension,
        agents: spec.agents as u32,
        params: *spec.params.get(),
        gains: *spec.gains.get(),
        scenario: spec.scenario.name.clone(),
        fitness: f32::NAN,
        seed: spec.seed,
        robot: *spec.robot.get(),
        // The image filters every command as the native twins do.
        safety: spec.safety,
        world: spec.world(),
        certificate: None,
    }
}

/// Boots `mcu` robots and checks that each accepted the gains it was given,
/// with the safety filter exactly when the run has one.
fn boot(image: &Path, mcu: usize, spec: &RunSpec) -> Result<Vec<QemuLink>> {
    let mut links = Vec::with_capacity(mcu);
    for robot in 0..mcu {
        let link =
            QemuLink::spawn(image, Duration::from_secs(30)).with_context(|| format!("robot {robot}"))?;
        let filter = spec.safety.is_some();
        match link.boot().with_context(|| format!("robot {robot}"))? {
            BootLine::GainsOk { agents, dimension, safety_filter, .. }
                if agents as usize == spec.agents && dimension == spec.scenario.dimension =>
            {
                if safety_filter != filter {
                    let said = |on: bool| if on { "on" } else { "off" };
                    bail!(
                        "robot {robot}'s image reports its safety filter {}, but the run has it {}",
                        said(safety_filter),
                        said(filter)
                    )
                }
            }
            BootLine::GainsOk { agents, dimension, .. } => {
                bail!("robot {robot}'s image holds gains for {agents} robots in {dimension}-D, not the run's")
            }
            BootLine::NoGains { reason } => bail!("robot {robot}'s image refused its gains: {reason}"),
        }
        links.push(link);
    }
    Ok(links)
}

/// The run's report as `hil` prints it: one JSON object, or lines.
fn report_text(report: &HilReport<'_>, outcome: &Outcome, json: bool) -> Result<String> {
    use std::fmt::Write as _;
    let mut text = String::new();
    if json {
        return Ok(serde_json::to_string(report)? + "\n");
    }
    writeln!(
        text,
        "{} of {} robots on QEMU, {} steps: {} frames ({} with obstacles), {} failed, {} retries, mean round trip {:.0} us",
        report.mcu_robots,
        report.agents,
        report.steps,
        report.stats.frames_sent,
        report.stats.frames_with_obstacles,
        report.stats.frames_failed,
        report.stats.retries,
        report.stats.mean_round_trip_us
    )?;
    let g = &report.gains;
    writeln!(
        text,
        "gains ({}): c1a {} c2a {} c1b {} c2b {} c1t {} c2t {}",
        if report.gains_from_image { "the image's" } else { "the run's, flashed into a copy of the image" },
        g.c1a,
        g.c2a,
        g.c1b,
        g.c2b,
        g.c1t,
        g.c2t
    )?;
    if outcome.comparison.identical {
        writeln!(text, "identical to the all-native run, bit for bit")?;
    } else {
        writeln!(
            text,
            "differs from the all-native run: largest position difference {:e}",
            report.max_abs_difference
        )?;
    }
    if let Some(line) = filter_line(report) {
        writeln!(text, "{line}")?;
    }
    for f in &report.stats.failed_robots {
        writeln!(
            text,
            "robot {} failed at step {}: {} (driven by its native controller from then on)",
            f.robot, f.step, f.error
        )?;
    }
    for w in &outcome.hil.warnings {
        writeln!(text, "warning: {w}")?;
    }
    Ok(text)
}

/// What the QEMU robots' safety filters did, when the run has the filter.
fn filter_line(report: &HilReport<'_>) -> Option<String> {
    report.safety_filter.then(|| {
        format!(
            "safety filter on the QEMU robots: {} of {} commands answered were changed, {} of them braking for want of a safe command",
            report.stats.filtered_by_mcu + report.stats.braking_by_mcu,
            report.stats.frames_sent - report.stats.frames_failed,
            report.stats.braking_by_mcu
        )
    })
}

/// The HIL section of the run folder's report.
fn report_section(report: &HilReport<'_>, image: &Path) -> String {
    let mut extra = format!(
        "## Hardware in the loop\n\nRobots 0..{} of {} were controlled by {} QEMU instances of `{}` over their \
         UARTs, the rest by the native controller; the figures and measurements below are of that run.\n\n\
         | identical to the all-native run | largest position difference | frames | with obstacles | failed | retries | mean round trip |\n\
         |---|---|---|---|---|---|---|\n| {} | {} | {} | {} | {} | {} | {:.0} us |\n\n",
        report.mcu_robots - 1,
        report.agents,
        report.mcu_robots,
        image.display(),
        if report.identical_to_native { "yes, bit for bit" } else { "no" },
        if report.max_abs_difference == 0.0 { "0".into() } else { format!("{:e}", report.max_abs_difference) },
        report.stats.frames_sent,
        report.stats.frames_with_obstacles,
        report.stats.frames_failed,
        report.stats.retries,
        report.stats.mean_round_trip_us
    );
    if let Some(line) = filter_line(report) {
        extra.push_str(&format!("{line}\n\n"));
    }
    for f in &report.stats.failed_robots {
        extra.push_str(&format!(
            "- robot {} failed at step {}: {} (driven by its native controller from then on)\n",
            f.robot, f.step, f.error
        ));
    }
    extra
}
