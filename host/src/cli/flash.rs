//! `flocktune flash`: a gain blob into the gain slot of a firmware image,
//! under the flashing policy (`flocktune::image::FlashPolicy`).

use super::robot::RobotArgs;
use anyhow::{Context, Result};
use flocktune::image::{write_slot, FlashPolicy};
use flocktune_shared::RobotModel;
use std::path::Path;

pub(crate) fn flash(
    image: &Path,
    gains: &Path,
    output: &Path,
    robot: &RobotArgs,
    policy: FlashPolicy,
) -> Result<()> {
    let robot = robot.model(RobotModel::PAPER)?;
    let flashed = write_slot(image, gains, output, robot, policy)
        .with_context(|| format!("cannot flash {} into {}", gains.display(), image.display()))?;
    for refusal in &flashed.overridden {
        eprintln!("warning: --allow-unverified: flashed despite {refusal}");
    }
    if let Some(c) = &flashed.certificate {
        println!(
            "certificate: {} trials of {} steps on `{}` (seed {}), {} with contacts, {} with obstacle entries, worst separation {}",
            c.trials,
            c.steps,
            c.scenario,
            c.seed,
            c.trials_with_contacts,
            c.trials_with_obstacle_entries,
            super::gains::separation(c.worst_separation)
        );
    }
    println!(
        "wrote {}: {} bytes of {} gains at {:#010x} (slot of {} bytes)",
        output.display(),
        flashed.blob_len,
        flashed.verification.name(),
        flashed.slot.address,
        flashed.slot.len
    );
    Ok(())
}
