//! `flocktune flash`: a gain blob into the gain slot of a firmware image.

use anyhow::{Context, Result};
use std::path::Path;

pub(crate) fn flash(image: &Path, gains: &Path, output: &Path) -> Result<()> {
    let (bytes, slot) = flocktune::image::write_slot(image, gains, output)
        .with_context(|| format!("cannot flash {} into {}", gains.display(), image.display()))?;
    println!(
        "wrote {}: {bytes} bytes of gains at {:#010x} (slot of {} bytes)",
        output.display(),
        slot.address,
        slot.len
    );
    Ok(())
}
