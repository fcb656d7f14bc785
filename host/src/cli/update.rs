//! `flocktune update`: signed gains or a signed key set onto a robot over
//! its link (the firmware image under QEMU), in chunks, reported installed
//! only once the robot's flash, read back, boots them
//! (`flocktune::hil::update_robot`).

use anyhow::{Context, Result};
use flocktune::files::{read_bounded, OutputFile, OutputKind};
use flocktune::hil::{update_robot, Expected, UpdateOptions};
use flocktune::limits::MAX_GAINS_BYTES;
use std::path::Path;

pub(crate) fn update(
    image: &Path,
    file: &Path,
    what: &str,
    output: Option<&Path>,
    force: bool,
) -> Result<()> {
    let out = output.map(|o| OutputFile::check(o, &[image, file], OutputKind::Image, force)).transpose()?;
    let bytes = read_bounded(file, MAX_GAINS_BYTES)?;
    let work = tempfile::tempdir().context("a folder for the QEMU monitor's socket")?;
    let updated =
        update_robot(image, &bytes, force, work.path(), UpdateOptions::default()).with_context(|| {
            format!("updating the robot of {} with {what} {}", image.display(), file.display())
        })?;
    // The image written first: a reader that stops reading the lines below
    // ends the command, with nothing lost.
    let wrote = match out {
        Some(out) => {
            out.write(updated.image.bytes())?;
            Some(out.path().display().to_string())
        }
        None => None,
    };
    drop(work);
    super::output_only_from_here();
    match (&updated.checked.blob, updated.checked.expected) {
        (Some(opened), Expected::Gains { slot, sequence }) => {
            let r = opened.blob.record();
            println!(
                "sent {} ({} bytes): {} robots, {}-D, scenario `{}`, sequence {sequence}",
                file.display(),
                bytes.len(),
                r.agents,
                r.dimension,
                r.scenario
            );
            println!(
                "installed into slot {} after {} chunks{}; read back, the robot boots: {}",
                slot.name(),
                updated.pushed.chunks,
                if updated.pushed.resumed > 0 {
                    format!(", {} resumed", updated.pushed.resumed)
                } else {
                    String::new()
                },
                updated.boot_line
            );
        }
        (_, Expected::Keys { sector, epoch }) => {
            println!(
                "installed key set {epoch} into key sector {} after {} chunks; read back, the robot boots: {}",
                sector.name(),
                updated.pushed.chunks,
                updated.boot_line
            );
            if let Some(flocktune_shared::update::UpdateReply::KeysInstalled { gains_kept: false, .. }) =
                updated.pushed.installed
            {
                eprintln!(
                    "warning: every gain slot of the robot was signed by a key the new set leaves out: it runs \
                     none until gains signed by a trusted key arrive (flocktune update --gains)"
                );
            }
        }
        _ => {}
    }
    if let Some(path) = wrote {
        println!("wrote {path}: the image as the robot's flash is now");
    }
    Ok(())
}
