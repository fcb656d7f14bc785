//! `flocktune update`: signed gains onto a robot over its link (the
//! firmware image under QEMU), in chunks (`flocktune::hil::update`).

use anyhow::{Context, Result};
use flocktune::files::{read_bounded, write_atomic};
use flocktune::hil::{check_update, push_update, QemuLink, UpdateOptions};
use flocktune::image::{slots_range, with_flash_memory, FlashPolicy};
use flocktune::limits::{MAX_GAINS_BYTES, MAX_IMAGE_BYTES};
use std::path::Path;
use std::time::Duration;

pub(crate) fn update(image: &Path, gains: &Path, output: Option<&Path>, policy: FlashPolicy) -> Result<()> {
    let elf = read_bounded(image, MAX_IMAGE_BYTES)?;
    let signed = read_bounded(gains, MAX_GAINS_BYTES)?;
    let (address, len) = slots_range(&elf).with_context(|| format!("{}", image.display()))?;
    let dir = tempfile::tempdir().context("a folder for the QEMU monitor's socket")?;
    let socket = dir.path().join("monitor.sock");
    let mut link = QemuLink::spawn_with_monitor(image, Duration::from_secs(30), &socket)
        .with_context(|| format!("cannot boot {}", image.display()))?;
    println!("robot: {}", link.boot_line);
    link.boot()?;
    let opened = check_update(&elf, &signed, policy)
        .with_context(|| format!("refusing to send {}", gains.display()))?;
    let r = opened.blob.record();
    println!(
        "sending {} ({} bytes): {} robots, {}-D, scenario `{}`, sequence {}",
        gains.display(),
        signed.len(),
        r.agents,
        r.dimension,
        r.scenario,
        opened.signer.sequence().unwrap_or(0)
    );
    let pushed = push_update(&mut link, &signed, UpdateOptions::default())
        .with_context(|| format!("updating the robot of {}", image.display()))?;
    println!(
        "installed into slot {} (sequence {}) after {} chunks{}",
        if pushed.slot == Some(1) { "B" } else { "A" },
        pushed.sequence.unwrap_or(0),
        pushed.chunks,
        if pushed.resumed > 0 { format!(", {} resumed", pushed.resumed) } else { String::new() }
    );
    let Some(output) = output else { return Ok(()) };
    let dump = dir.path().join("flash.bin");
    link.power_cut(address, len, &dump)?;
    let memory = std::fs::read(&dump).with_context(|| format!("cannot read {}", dump.display()))?;
    let (elf, _) = with_flash_memory(elf, address, &memory)?;
    write_atomic(output, &elf).with_context(|| format!("cannot write {}", output.display()))?;
    println!("wrote {}: the image as the robot's flash is now", output.display());
    Ok(())
}
