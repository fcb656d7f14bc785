//! An image's deployment sections as the robot's flash: the key set it
//! trusts and the gains it runs, found as the robot finds them at boot
//! (`flocktune_firmware::link::service::Robot::boot`), and the image as a
//! robot's flash is after a run (its saved memory copied in).

use super::elf::{Image, SECTOR};
use super::ImageError;
use embedded_storage::nor_flash::{ErrorType, NorFlash, NorFlashErrorKind, ReadNorFlash};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::slots::{KeyBoot, Layout, SlotId, Slots};
use flocktune_firmware::deploy::trust::{self, Opened, TrustedKeys};

/// A robot's flash in memory, as a NOR flash (programming clears bits,
/// erasing sets a sector to 0xFF).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MemoryFlash(pub Vec<u8>);

impl ErrorType for MemoryFlash {
    type Error = NorFlashErrorKind;
}

impl ReadNorFlash for MemoryFlash {
    const READ_SIZE: usize = 1;
    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), Self::Error> {
        let o = offset as usize;
        let from = self.0.get(o..o + bytes.len()).ok_or(NorFlashErrorKind::OutOfBounds)?;
        bytes.copy_from_slice(from);
        Ok(())
    }
    fn capacity(&self) -> usize {
        self.0.len()
    }
}

impl NorFlash for MemoryFlash {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = SECTOR;
    fn erase(&mut self, from: u32, to: u32) -> Result<(), Self::Error> {
        let range = self.0.get_mut(from as usize..to as usize);
        range.ok_or(NorFlashErrorKind::OutOfBounds)?.fill(0xFF);
        Ok(())
    }
    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), Self::Error> {
        let o = offset as usize;
        let to = self.0.get_mut(o..o + bytes.len()).ok_or(NorFlashErrorKind::OutOfBounds)?;
        to.iter_mut().zip(bytes).for_each(|(m, b)| *m &= b);
        Ok(())
    }
}

impl Image {
    /// The slots and key sectors of an image with signed updates, on a
    /// copy of its deployment memory; `None` for an image without them.
    pub fn slots(&self) -> Option<Slots<MemoryFlash>> {
        let signed = self.sections().signed?;
        let (start, len) = self.sections().span();
        let mut memory = vec![0xFF; len];
        for s in self.sections().all() {
            let at = (s.address - start) as usize;
            memory[at..at + s.len].copy_from_slice(self.section(s));
        }
        // Every offset is within the span, bounded when the image was read.
        let at = |s: super::elf::Section| (s.address - start) as u32;
        let layout = Layout {
            gains: [at(self.sections().slot_a), at(signed.slot_b)],
            keys: [at(signed.keys_a), at(signed.keys_b)],
            len: SECTOR as u32,
        };
        Slots::new(MemoryFlash(memory), layout).ok()
    }

    /// The key set a robot booted from the image trusts (the newest valid
    /// of its key sectors): `None` if both are erased or it has none.
    pub fn keys(&self) -> Result<Option<(SlotId, TrustedKeys)>, ImageError> {
        let Some(mut slots) = self.slots() else { return Ok(None) };
        match slots.boot_keys().map_err(|_| ImageError::Unreadable)? {
            KeyBoot::Erased => Ok(None),
            KeyBoot::Keys(sector, keys) => Ok(Some((sector, keys))),
            KeyBoot::Corrupt(e) => Err(ImageError::KeyStore(e)),
        }
    }

    /// The certificate policy a robot booted from the image holds gains to:
    /// the one provisioned with its keys, else the one it is built with.
    pub fn policy(&self) -> Result<GainPolicy, ImageError> {
        Ok(self.keys()?.map_or(self.built_in_policy(), |(_, k)| k.policy()))
    }

    /// The gains a robot booted from the image runs, and their slot, found
    /// as it finds them: an image with signed updates runs the newest slot
    /// signed by one of its keys for its fleet (none without keys); one
    /// without runs the plain blob in slot A; either only of a blob format
    /// version the image reads (its marker's, [`Self::reads_blob_versions`]).
    /// `None` if it runs none.
    pub fn running(&self) -> Result<Option<(SlotId, Opened)>, ImageError> {
        let (oldest, newest) = self.reads_blob_versions();
        let Some(mut slots) = self.slots() else {
            let bytes = self.section(self.sections().slot_a);
            let opened = trust::open(&bytes[..trust::stored_len(bytes)], None).ok();
            return Ok(opened
                .filter(|o| (oldest..=newest).contains(&o.blob.version()))
                .map(|o| (SlotId::A, o)));
        };
        let Some((_, keys)) = self.keys()? else { return Ok(None) };
        let boot = slots.boot_reading(Some(&keys), oldest..=newest).map_err(|_| ImageError::Unreadable)?;
        Ok(boot.active)
    }

    /// The bytes of the gain blob the image runs, as stored (inside its
    /// envelope where it is signed): what a copy of its gains must carry,
    /// so that a certificate of an older format still binds them.
    pub fn running_blob(&self) -> Result<Option<Vec<u8>>, ImageError> {
        let Some((slot, _)) = self.running()? else { return Ok(None) };
        let section = match (slot, self.sections().signed) {
            (SlotId::B, Some(signed)) => signed.slot_b,
            _ => self.sections().slot_a,
        };
        let bytes = self.section(section);
        let stored = &bytes[..trust::stored_len(bytes)];
        Ok(Some(match trust::Envelope::parse(stored) {
            Ok(envelope) => envelope.blob.to_vec(),
            Err(_) => stored.to_vec(),
        }))
    }

    /// The image with `memory` (bytes of the robot's memory from
    /// `address`, as a run or a power cut leaves them) copied into its
    /// deployment sections where they overlap: the image as the robot's
    /// flash now is. Returns the bytes copied.
    pub fn with_flash_memory(mut self, address: u64, memory: &[u8]) -> (Self, usize) {
        let mut copied = 0;
        for section in self.sections().all() {
            let (start, end) = (section.address, section.address + section.len as u64);
            let (from, to) = (start.max(address), end.min(address.saturating_add(memory.len() as u64)));
            if from >= to {
                continue;
            }
            let n = (to - from) as usize;
            let mut bytes = self.section(section).to_vec();
            let (in_section, in_memory) = ((from - start) as usize, (from - address) as usize);
            bytes[in_section..in_section + n].copy_from_slice(&memory[in_memory..in_memory + n]);
            self.write_section(section, &bytes);
            copied += n;
        }
        (self, copied)
    }
}
