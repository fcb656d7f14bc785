//! Firmware images: the gain slot of an ELF built from `firmware/image`.
//!
//! The image (an ELF file, as a robot's programmer flashes it) has a
//! `.gain_slot` section: one erased 4 KiB flash sector at a fixed address.
//! [`write_slot`] validates a blob with the firmware's decoder, writes it at
//! the start of that section and leaves the rest of the sector erased
//! (0xFF); nothing else in the image changes.

use crate::files::{read_bounded, write_atomic, ReadError};
use crate::limits::{MAX_GAINS_BYTES, MAX_IMAGE_BYTES};
use flocktune_firmware::blob::{self, BlobError};
use object::{Object, ObjectSection};
use std::fmt;
use std::path::{Path, PathBuf};

/// Name of the image's gain-slot section.
pub const SLOT_SECTION: &str = ".gain_slot";

/// Where the slot is: its address and its bytes' offset and length in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slot {
    /// Load address of the slot.
    pub address: u64,
    /// Offset of the slot's bytes in the ELF file.
    pub offset: usize,
    /// Length of the slot.
    pub len: usize,
}

/// Why an image could not be read or written.
#[derive(Debug)]
#[non_exhaustive]
pub enum ImageError {
    /// A file could not be read.
    Read(ReadError),
    /// The image is not an ELF file.
    NotElf,
    /// The image has no gain slot: not a flocktune firmware image.
    NoSlot,
    /// The slot section has no bytes in the file, or they lie outside it.
    SlotOutsideFile,
    /// The gains file is not a valid blob.
    Blob(BlobError),
    /// The blob is larger than the slot.
    BlobTooLarge {
        /// Blob length.
        blob: usize,
        /// Slot length.
        slot: usize,
    },
    /// The output could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => e.fmt(f),
            Self::NotElf => f.write_str("not an ELF file, so not a flocktune firmware image"),
            Self::NoSlot => {
                write!(f, "the image has no {SLOT_SECTION} section: not a flocktune firmware image")
            }
            Self::SlotOutsideFile => write!(f, "the image's {SLOT_SECTION} section has no bytes in the file"),
            Self::Blob(e) => write!(f, "not a valid gain blob: {e}"),
            Self::BlobTooLarge { blob, slot } => {
                write!(f, "the blob ({blob} bytes) does not fit the image's gain slot ({slot} bytes)")
            }
            Self::Write { path, source } => write!(f, "cannot write {}: {source}", path.display()),
        }
    }
}

impl std::error::Error for ImageError {}

/// Finds the gain slot in an ELF image.
pub fn find_slot(elf: &[u8]) -> Result<Slot, ImageError> {
    let file = object::File::parse(elf).map_err(|_| ImageError::NotElf)?;
    let section = file.section_by_name(SLOT_SECTION).ok_or(ImageError::NoSlot)?;
    let (offset, len) = section.file_range().ok_or(ImageError::SlotOutsideFile)?;
    let (Ok(offset), Ok(len)) = (usize::try_from(offset), usize::try_from(len)) else {
        return Err(ImageError::SlotOutsideFile);
    };
    if offset.checked_add(len).is_none_or(|end| end > elf.len()) {
        return Err(ImageError::SlotOutsideFile);
    }
    Ok(Slot { address: section.address(), offset, len })
}

/// The image `elf` with the validated `blob` in its slot, erased after it.
pub fn with_blob(mut elf: Vec<u8>, blob: &[u8]) -> Result<(Vec<u8>, Slot), ImageError> {
    blob::decode(blob).map_err(ImageError::Blob)?;
    let slot = find_slot(&elf)?;
    if blob.len() > slot.len {
        return Err(ImageError::BlobTooLarge { blob: blob.len(), slot: slot.len });
    }
    let sector = &mut elf[slot.offset..slot.offset + slot.len];
    sector.fill(0xFF);
    sector[..blob.len()].copy_from_slice(blob);
    Ok((elf, slot))
}

/// Writes `image` with the blob file `gains` in its slot as `output`
/// (atomically); returns the blob's length and the slot.
pub fn write_slot(image: &Path, gains: &Path, output: &Path) -> Result<(usize, Slot), ImageError> {
    let blob = read_bounded(gains, MAX_GAINS_BYTES).map_err(ImageError::Read)?;
    let elf = read_bounded(image, MAX_IMAGE_BYTES).map_err(ImageError::Read)?;
    let (elf, slot) = with_blob(elf, &blob)?;
    write_atomic(output, &elf).map_err(|source| ImageError::Write { path: output.to_owned(), source })?;
    Ok((blob.len(), slot))
}
