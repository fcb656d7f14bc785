//! `flocktune hil`: a scenario with `--mcu K` robots controlled by firmware
//! images under QEMU, compared with the all-native run of the same seed.

use crate::{blobs, build_spec, flash, output, SimulateArgs};
use anyhow::{bail, Context, Result};
use flocktune::hil::{HilRemote, QemuLink};
use flocktune::sim::{run, run_with};
use flocktune_firmware::TargetTerm;
use flocktune_shared::GainRecord;
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args)]
pub(crate) struct HilArgs {
    /// The firmware image (ELF) built from firmware/image.
    #[arg(long)]
    image: PathBuf,
    /// Robots controlled by QEMU instances (robots 0..K).
    #[arg(long, default_value_t = 3)]
    mcu: usize,
    /// Deadline for one reply, milliseconds.
    #[arg(long, default_value_t = 2000)]
    deadline_ms: u64,
    /// Retries of an exchange before its robot is marked failed.
    #[arg(long, default_value_t = 2)]
    retries: u32,
    #[command(flatten)]
    sim: SimulateArgs,
}

pub(crate) fn hil(args: HilArgs) -> Result<()> {
    let mut spec = build_spec(&args.sim)?;
    if spec.target_term != TargetTerm::Linear {
        bail!("the firmware image runs the paper's linear target term; drop --target-term");
    }
    if args.mcu == 0 || args.mcu > spec.agents {
        bail!("--mcu must be between 1 and the flock size ({})", spec.agents);
    }
    if args.deadline_ms == 0 {
        bail!("--deadline-ms must be at least 1");
    }
    spec.record_trajectories = true;
    let record = GainRecord {
        dimension: spec.scenario.dimension,
        agents: spec.agents as u32,
        params: *spec.params.get(),
        gains: *spec.gains.get(),
        scenario: spec.scenario.name.clone(),
        fitness: f32::NAN,
        seed: spec.seed,
    };
    let dir = tempfile::tempdir().context("cannot create a temporary folder")?;
    let blob = dir.path().join("gains.blob");
    std::fs::write(&blob, blobs::encode(&record)?)?;
    let image = dir.path().join("robot.elf");
    flash::write_slot(&args.image, &blob, &image)?;
    let mut links = Vec::new();
    for robot in 0..args.mcu {
        let link =
            QemuLink::spawn(&image, Duration::from_secs(30)).with_context(|| format!("robot {robot}"))?;
        if !link.boot_line.contains("gains ok") {
            bail!("robot {robot}'s image refused its gains: {}", link.boot_line);
        }
        links.push(link);
    }
    let native = run(&spec)?;
    let mut remote = HilRemote::new(links, Duration::from_millis(args.deadline_ms), args.retries);
    let hil = run_with(&spec, &mut remote)?;
    let (a, b) = (native.trajectories.as_deref().unwrap_or(&[]), hil.trajectories.as_deref().unwrap_or(&[]));
    let identical = a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    let d = native.summary.dimension;
    let max_abs_difference = a
        .chunks_exact(2 * d)
        .zip(b.chunks_exact(2 * d))
        .flat_map(|(x, y)| x[..d].iter().zip(&y[..d]).map(|(p, q)| (p - q).abs()))
        .fold(0.0f64, f64::max);
    let stats = &remote.stats;
    let report = serde_json::json!({
        "identical_to_native": identical,
        "max_abs_difference": max_abs_difference,
        "mcu_robots": args.mcu,
        "agents": spec.agents,
        "steps": spec.steps,
        "frames_sent": stats.frames_sent,
        "frames_failed": stats.frames_failed,
        "retries": stats.retries,
        "mean_round_trip_us": stats.mean_round_trip_us,
        "frames_with_obstacles": stats.frames_with_obstacles,
        "dropped_neighbours": stats.dropped_neighbours,
        "dropped_obstacles": stats.dropped_obstacles,
        "failed_robots": stats.failed_robots,
        "cost_f_native": native.summary.cost_f,
        "cost_f_hil": hil.summary.cost_f,
    });
    if args.sim.json {
        println!("{report}");
    } else {
        println!(
            "{} of {} robots on QEMU, {} steps: {} frames ({} with obstacles), {} failed, {} retries, mean round trip {:.0} us",
            args.mcu,
            spec.agents,
            spec.steps,
            stats.frames_sent,
            stats.frames_with_obstacles,
            stats.frames_failed,
            stats.retries,
            stats.mean_round_trip_us
        );
        if identical {
            println!("identical to the all-native run, bit for bit");
        } else {
            println!("differs from the all-native run: largest position difference {max_abs_difference:e}");
        }
        for f in &stats.failed_robots {
            println!(
                "robot {} failed at step {}: {} (driven by its native controller from then on)",
                f.robot, f.step, f.reason
            );
        }
    }
    if let Some(dir) = &args.sim.out {
        output::write_run(dir, &hil, &spec.scenario)?;
        output::write_atomic(&dir.join("hil.json"), serde_json::to_string_pretty(&report)?.as_bytes())?;
        let mut extra = format!(
            "## Hardware in the loop\n\nRobots 0..{} of {} were controlled by {} QEMU instances of `{}` over their \
             UARTs, the rest by the native controller; the figures and measurements below are of that run.\n\n\
             | identical to the all-native run | largest position difference | frames | with obstacles | failed | retries | mean round trip |\n\
             |---|---|---|---|---|---|---|\n| {} | {} | {} | {} | {} | {} | {:.0} us |\n\n",
            args.mcu - 1,
            spec.agents,
            args.mcu,
            args.image.display(),
            if identical { "yes, bit for bit" } else { "no" },
            if max_abs_difference == 0.0 { "0".into() } else { format!("{max_abs_difference:e}") },
            stats.frames_sent,
            stats.frames_with_obstacles,
            stats.frames_failed,
            stats.retries,
            stats.mean_round_trip_us
        );
        for f in &stats.failed_robots {
            extra.push_str(&format!(
                "- robot {} failed at step {}: {} (driven by its native controller from then on)\n",
                f.robot, f.step, f.reason
            ));
        }
        output::finish_run(dir, args.sim.gif, &extra)?;
    }
    Ok(())
}
