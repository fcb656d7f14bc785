//! Two gain slots, A and B, and two key sectors, A and B, in NOR flash:
//! the robot boots on the newest valid key set and the newest valid gains,
//! and an update writes the slot (or key sector) it does not use, so that
//! a power cut at any point of an update leaves it with a valid gain set
//! and key set, old or new.
//!
//! The key sectors work as the slots do: each holds a key store
//! (`trust::keys`) or is erased; the newest valid one is the one with the
//! higher epoch (A on a tie), both erased is no keys, and none valid but
//! one not erased is a corrupt store, which trusts nothing.
//!
//! Each slot is one or more whole erase sectors holding a blob or signed
//! blob from its start (the rest erased). There is no separate commit
//! record: a slot counts only if its contents pass [`trust::open`] (CRC,
//! and with keys the signature), which a slot whose erase or write was cut
//! short cannot, and the newest is the one with the higher sequence number
//! (a signed blob above an unsigned one; A on a tie). [`Slots::install`]
//! never touches the slot the robot runs on: it erases the other, writes
//! the new blob, reads it back and checks it as boot will, and only then
//! reports it installed. Flash is reached through the `embedded-storage`
//! [`NorFlash`] traits that HALs implement.

use core::fmt;
use embedded_storage::nor_flash::{NorFlash, NorFlashError, NorFlashErrorKind};

use crate::deploy::trust::{
    self, KeyStoreError, Opened, TrustError, TrustedKeys, MAX_KEY_STORE_LEN, MAX_SIGNED_LEN,
};

/// One of the two slots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SlotId {
    /// The first slot (the one `flocktune flash` writes).
    A,
    /// The second slot.
    B,
}

impl SlotId {
    /// The other slot.
    pub const fn other(self) -> Self {
        match self {
            Self::A => Self::B,
            Self::B => Self::A,
        }
    }

    /// `"A"` or `"B"`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::A => "A",
            Self::B => "B",
        }
    }
}

/// Why the slots could not be used or an install failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SlotsError {
    /// A slot's offset or length is not a whole number of erase sectors,
    /// or a slot is too short for the largest signed blob, or the two
    /// overlap or lie outside the flash.
    Layout,
    /// The flash reported an error (its kind).
    Flash(NorFlashErrorKind),
    /// What was read back differs from what was written.
    ReadBack(SlotId),
    /// The blob read back does not pass the check boot will make.
    Check(SlotId, TrustError),
    /// The blob to install is longer than a signed blob can be.
    TooLong(usize),
    /// The key store read back from a key sector does not pass.
    KeyCheck(SlotId, KeyStoreError),
    /// A key sector reads back another key store than was written.
    KeysReadBack(SlotId),
}

impl fmt::Display for SlotsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Layout => f.write_str("gain slots: not whole, separate erase sectors inside the flash"),
            Self::Flash(kind) => write!(f, "flash error: {kind}"),
            Self::ReadBack(slot) => {
                write!(f, "slot {} reads back other bytes than were written", slot.name())
            }
            Self::Check(slot, e) => {
                write!(f, "slot {} written, but its blob does not pass: {e}", slot.name())
            }
            Self::TooLong(n) => {
                write!(f, "a blob of {n} bytes is longer than any signed blob ({MAX_SIGNED_LEN})")
            }
            Self::KeysReadBack(sector) => {
                write!(f, "key sector {} reads back other keys than were written", sector.name())
            }
            Self::KeyCheck(sector, e) => {
                write!(f, "key sector {} written, but its key store does not pass: {e}", sector.name())
            }
        }
    }
}

impl core::error::Error for SlotsError {}

fn flash_error<E: NorFlashError>(e: E) -> SlotsError {
    SlotsError::Flash(e.kind())
}

/// What boot found in the slots.
#[derive(Clone, Debug, PartialEq)]
pub struct Boot {
    /// The slot to run and its blob: the newest valid one, if any.
    pub active: Option<(SlotId, Opened)>,
    /// Why each slot (A, then B) was not valid, where it was not.
    pub refused: [Option<TrustError>; 2],
}

/// What boot found in the key sectors.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum KeyBoot {
    /// Both sectors are erased: no keys.
    Erased,
    /// The newest valid key set, and its sector.
    Keys(SlotId, TrustedKeys),
    /// No sector holds a valid key set and one is not erased: the robot
    /// trusts nothing (the first defect, A's unless A is erased).
    Corrupt(KeyStoreError),
}

/// Where the slots and key sectors are: offsets into the flash device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Gain slots A and B.
    pub gains: [u32; 2],
    /// Key sectors A and B.
    pub keys: [u32; 2],
    /// Bytes of each (whole erase sectors).
    pub len: u32,
}

/// The two gain slots and two key sectors on a NOR flash device.
#[derive(Clone, Debug)]
pub struct Slots<F> {
    flash: F,
    layout: Layout,
}

/// Bytes written per call while installing: a page a small MCU's flash
/// programs at once (each call is one step a power cut can interrupt).
const WRITE_CHUNK: usize = 64;

impl<F: NorFlash> Slots<F> {
    /// The slots and key sectors of `layout` on `flash`: each whole erase
    /// sectors, none overlapping, all inside the flash, each long enough
    /// for the largest signed blob.
    pub fn new(flash: F, layout: Layout) -> Result<Self, SlotsError> {
        let sector = F::ERASE_SIZE as u64;
        let len = u64::from(layout.len);
        let all = [layout.gains[0], layout.gains[1], layout.keys[0], layout.keys[1]].map(u64::from);
        let whole = |x: u64| sector > 0 && x % sector == 0;
        let apart =
            all.iter().enumerate().all(|(i, a)| all[..i].iter().all(|b| a + len <= *b || b + len <= *a));
        let inside = all.iter().all(|a| a + len <= flash.capacity() as u64);
        let fits = len >= MAX_SIGNED_LEN as u64 && len >= MAX_KEY_STORE_LEN as u64;
        let aligned = WRITE_CHUNK % F::WRITE_SIZE == 0
            && MAX_SIGNED_LEN % F::READ_SIZE == 0
            && MAX_KEY_STORE_LEN % F::READ_SIZE == 0;
        if !(all.iter().all(|&a| whole(a)) && whole(len) && apart && inside && fits && aligned) {
            return Err(SlotsError::Layout);
        }
        Ok(Self { flash, layout })
    }

    /// The flash device back.
    pub fn into_flash(self) -> F {
        self.flash
    }

    const fn offset(&self, slot: SlotId) -> u32 {
        self.layout.gains[slot as usize]
    }

    const fn key_offset(&self, sector: SlotId) -> u32 {
        self.layout.keys[sector as usize]
    }

    /// The key store in key sector `sector`: none if it is erased.
    pub fn read_keys(
        &mut self,
        sector: SlotId,
    ) -> Result<Result<Option<TrustedKeys>, KeyStoreError>, SlotsError> {
        let mut buf = [0u8; MAX_KEY_STORE_LEN];
        self.flash.read(self.key_offset(sector), &mut buf).map_err(flash_error)?;
        Ok(TrustedKeys::read(&buf))
    }

    /// Reads both key sectors and picks the keys to trust: the newest valid set.
    pub fn boot_keys(&mut self) -> Result<KeyBoot, SlotsError> {
        let (a, b) = (self.read_keys(SlotId::A)?, self.read_keys(SlotId::B)?);
        Ok(match (a, b) {
            (Ok(Some(a)), Ok(Some(b))) if b.epoch() > a.epoch() => KeyBoot::Keys(SlotId::B, b),
            (Ok(Some(a)), _) => KeyBoot::Keys(SlotId::A, a),
            (_, Ok(Some(b))) => KeyBoot::Keys(SlotId::B, b),
            (Ok(None), Ok(None)) => KeyBoot::Erased,
            (Err(e), _) | (Ok(None), Err(e)) => KeyBoot::Corrupt(e),
        })
    }

    /// Writes `keys` into key sector `sector` (erase, write, read back,
    /// check); the other sector is not touched.
    pub fn install_keys(&mut self, sector: SlotId, keys: &TrustedKeys) -> Result<(), SlotsError> {
        let mut store = [0xFF; MAX_KEY_STORE_LEN];
        // The buffer holds the largest store.
        let len = keys.write(&mut store).unwrap_or(0);
        self.write_sector(self.key_offset(sector), &store[..len])?;
        match self.read_keys(sector)? {
            Ok(Some(read)) if read == *keys => Ok(()),
            Ok(_) => Err(SlotsError::KeysReadBack(sector)),
            Err(e) => Err(SlotsError::KeyCheck(sector, e)),
        }
    }

    /// Erases the sector at `offset` and writes `bytes` at its start, in
    /// pages of `WRITE_CHUNK` bytes padded with erased bytes.
    fn write_sector(&mut self, offset: u32, bytes: &[u8]) -> Result<(), SlotsError> {
        self.flash.erase(offset, offset + self.layout.len).map_err(flash_error)?;
        for (i, chunk) in bytes.chunks(WRITE_CHUNK).enumerate() {
            let mut page = [0xFF; WRITE_CHUNK];
            page[..chunk.len()].copy_from_slice(chunk);
            // The last page is padded to a whole number of write units with erased bytes.
            let len = chunk.len().div_ceil(F::WRITE_SIZE) * F::WRITE_SIZE;
            // i * WRITE_CHUNK < MAX_SIGNED_LEN, far below u32::MAX.
            self.flash.write(offset + (i * WRITE_CHUNK) as u32, &page[..len]).map_err(flash_error)?;
        }
        Ok(())
    }

    /// The blob or signed blob stored in `slot`, as long as its header says.
    pub fn read<'b>(
        &mut self,
        slot: SlotId,
        buf: &'b mut [u8; MAX_SIGNED_LEN],
    ) -> Result<&'b [u8], SlotsError> {
        self.flash.read(self.offset(slot), buf).map_err(flash_error)?;
        Ok(&buf[..trust::stored_len(buf)])
    }

    /// The newest signed blob either slot holds whatever its signer: a
    /// well-framed envelope around a valid gain blob, its signature not
    /// checked (`Signer::Unchecked`). What was installed last, even after
    /// a key set revoked its signer: what an update must not roll back
    /// from (`deploy::update::held_to`).
    pub fn newest_installed(&mut self) -> Result<Option<(SlotId, Opened)>, SlotsError> {
        let mut buf = [0u8; MAX_SIGNED_LEN];
        let framed = |bytes: &[u8]| -> Option<Opened> {
            let envelope = trust::Envelope::parse(bytes).ok()?;
            let blob = crate::deploy::blob::decode(envelope.blob).ok()?;
            Some(Opened {
                blob,
                signer: trust::Signer::Unchecked { key: envelope.key, sequence: envelope.sequence },
            })
        };
        let a = framed(self.read(SlotId::A, &mut buf)?);
        let b = framed(self.read(SlotId::B, &mut buf)?);
        Ok(match (a, b) {
            (Some(a), Some(b)) if newer(&b, &a) => Some((SlotId::B, b)),
            (Some(a), _) => Some((SlotId::A, a)),
            (None, Some(b)) => Some((SlotId::B, b)),
            (None, None) => None,
        })
    }

    /// Checks both slots and picks the one to run: the newest valid.
    pub fn boot(&mut self, keys: Option<&TrustedKeys>) -> Result<Boot, SlotsError> {
        self.boot_reading(keys, crate::deploy::blob::MIN_VERSION..=crate::deploy::blob::VERSION)
    }

    /// [`Slots::boot`] as firmware that reads the gain blob format
    /// versions `reads` boots: a slot whose blob is of another version is
    /// refused ([`BlobError::UnsupportedVersion`]), as that firmware's
    /// decoder refuses it. For a host that models an image built with
    /// another range than its own (the image's versions marker).
    ///
    /// [`BlobError::UnsupportedVersion`]: crate::deploy::blob::BlobError::UnsupportedVersion
    pub fn boot_reading(
        &mut self,
        keys: Option<&TrustedKeys>,
        reads: core::ops::RangeInclusive<u16>,
    ) -> Result<Boot, SlotsError> {
        // Why a valid blob of a version outside `reads` is refused.
        let unread = |v| TrustError::Blob(crate::deploy::blob::BlobError::UnsupportedVersion(v));
        // Written into the answer as each slot is opened: a robot's stack
        // holds one opened blob besides it, not four (each is hundreds of
        // bytes; matched in place, not passed on by value).
        let mut buf = [0u8; MAX_SIGNED_LEN];
        let mut boot = Boot { active: None, refused: [None, None] };
        match trust::open(self.read(SlotId::A, &mut buf)?, keys) {
            Ok(a) if reads.contains(&a.blob.version()) => boot.active = Some((SlotId::A, a)),
            Ok(a) => boot.refused[0] = Some(unread(a.blob.version())),
            Err(e) => boot.refused[0] = Some(e),
        }
        match trust::open(self.read(SlotId::B, &mut buf)?, keys) {
            Ok(b) if !reads.contains(&b.blob.version()) => boot.refused[1] = Some(unread(b.blob.version())),
            Ok(b) => {
                if boot.active.as_ref().is_none_or(|(_, a)| newer(&b, a)) {
                    boot.active = Some((SlotId::B, b));
                }
            }
            Err(e) => boot.refused[1] = Some(e),
        }
        Ok(boot)
    }

    /// Writes `blob` into `slot` (erase, write, read back, check with
    /// `keys` as boot will); on success `slot` holds a valid blob. The
    /// other slot is not touched. Whether the blob may replace the running
    /// one (a higher sequence number, the same flock and robot) is the
    /// caller's decision.
    pub fn install(
        &mut self,
        slot: SlotId,
        blob: &[u8],
        keys: Option<&TrustedKeys>,
    ) -> Result<Opened, SlotsError> {
        if blob.len() > MAX_SIGNED_LEN {
            return Err(SlotsError::TooLong(blob.len()));
        }
        self.write_sector(self.offset(slot), blob)?;
        let mut buf = [0u8; MAX_SIGNED_LEN];
        let stored = self.read(slot, &mut buf)?;
        if stored != blob {
            return Err(SlotsError::ReadBack(slot));
        }
        trust::open(stored, keys).map_err(|e| SlotsError::Check(slot, e))
    }
}

/// Whether `b` is newer than `a`: a higher sequence number, a signed blob
/// above an unsigned one.
fn newer(b: &Opened, a: &Opened) -> bool {
    b.signer.sequence() > a.signer.sequence()
}
