//! `flocktune flash`: writes a gain blob into the gain slot of a firmware image.
//!
//! The image (an ELF file, as a robot's programmer flashes it) has a
//! `.gain_slot` section: one erased 4 KiB flash sector at a fixed address.
//! The blob is validated with the firmware's decoder, written at the start of
//! that section and the rest of the sector left erased (0xFF); nothing else
//! in the image changes.

use anyhow::{bail, Context, Result};
use object::{Object, ObjectSection};
use std::path::Path;

/// Name of the image's gain-slot section.
pub const SLOT_SECTION: &str = ".gain_slot";

/// Where the slot is: its address and its bytes' offset and length in the file.
pub struct Slot {
    /// Load address of the slot.
    pub address: u64,
    /// Offset of the slot's bytes in the ELF file.
    pub offset: usize,
    /// Length of the slot.
    pub len: usize,
}

/// Finds the gain slot in an ELF image.
pub fn find_slot(elf: &[u8]) -> Result<Slot> {
    let file = object::File::parse(elf).context("not an ELF file")?;
    let section = file
        .section_by_name(SLOT_SECTION)
        .with_context(|| format!("the image has no {SLOT_SECTION} section"))?;
    let Some((offset, len)) = section.file_range() else {
        bail!("the image's {SLOT_SECTION} section has no bytes in the file");
    };
    let (offset, len) = (usize::try_from(offset)?, usize::try_from(len)?);
    if offset.checked_add(len).is_none_or(|end| end > elf.len()) {
        bail!("the image's {SLOT_SECTION} section lies outside the file");
    }
    Ok(Slot { address: section.address(), offset, len })
}

/// `flocktune flash --image ELF --gains BLOB -o OUT`.
pub fn flash(image: &Path, gains: &Path, output: &Path) -> Result<()> {
    let (bytes, slot) = write_slot(image, gains, output)?;
    println!(
        "wrote {}: {bytes} bytes of gains at {:#010x} (slot of {} bytes)",
        output.display(),
        slot.address,
        slot.len
    );
    Ok(())
}

/// Writes the validated blob `gains` into the slot of `image`, as `output`;
/// returns the blob's length and the slot.
pub fn write_slot(image: &Path, gains: &Path, output: &Path) -> Result<(usize, Slot)> {
    let blob = std::fs::read(gains).with_context(|| format!("cannot read {}", gains.display()))?;
    flocktune_firmware::blob::decode(&blob)
        .with_context(|| format!("{} is not a valid gain blob", gains.display()))?;
    let mut elf = std::fs::read(image).with_context(|| format!("cannot read {}", image.display()))?;
    let slot =
        find_slot(&elf).with_context(|| format!("{} is not a flocktune firmware image", image.display()))?;
    if blob.len() > slot.len {
        bail!("the blob ({} bytes) does not fit the image's gain slot ({} bytes)", blob.len(), slot.len);
    }
    let sector = &mut elf[slot.offset..slot.offset + slot.len];
    sector.fill(0xFF);
    sector[..blob.len()].copy_from_slice(&blob);
    crate::output::write_atomic(output, &elf)?;
    Ok((blob.len(), slot))
}
