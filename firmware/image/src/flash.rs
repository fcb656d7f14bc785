//! The image's gain-slot flash as a NOR flash device (`embedded-storage`'s
//! traits, as a real part's HAL implements them): key sector B, slot B,
//! key sector A and slot A, four 4 KiB sections
//! (`flocktune_firmware::deploy::board::DEPLOYMENT_LAYOUT`).
//!
//! On mps2-an386 they are the last 16 KiB of the flash, from 0x000F_C000
//! (`memory-mps2-an386.x`), an address range that is RAM, so programming
//! is emulated as NOR flash does it: a write can only clear bits (the new
//! byte is the AND of old and new), an erase sets a whole 4 KiB sector to
//! 0xFF. On the STM32F405 each section is the start of its own erase
//! sector (1 to 4), erased and programmed by the chip's flash controller
//! (`stm32f405::ChipFlash`, through `DeploymentFlash`).

#[cfg(not(feature = "board-stm32f405"))]
use embedded_storage::nor_flash::{
    check_erase, check_read, check_write, ErrorType, NorFlash, NorFlashErrorKind, ReadNorFlash,
};

/// Bytes of one erase sector.
pub const SECTOR: usize = flocktune_firmware::deploy::board::SECTION_LEN as usize;

/// Where the slots and key sectors are in the device.
pub const LAYOUT: flocktune_firmware::deploy::slots::Layout =
    flocktune_firmware::deploy::board::DEPLOYMENT_LAYOUT;

/// Key sector B, slot B, key sector A and slot A: 4 sectors.
#[cfg(not(feature = "board-stm32f405"))]
pub const LEN: usize = 4 * SECTOR;

/// The device on the STM32F405: its flash controller behind the four
/// sections' map (in the measuring build, the sections kept in RAM:
/// QEMU's flash for the chip is read-only, and the measurement commits an
/// update).
#[cfg(feature = "board-stm32f405")]
pub type SlotFlash = flocktune_firmware::deploy::board::DeploymentFlash<crate::stm32f405::ChipFlash>;

/// The device over the sections; call once.
///
/// # Safety
///
/// At most one instance may exist, and nothing else may write the sections.
#[cfg(feature = "board-stm32f405")]
pub unsafe fn take() -> SlotFlash {
    use flocktune_firmware::deploy::board::{Board, DeploymentFlash};
    // SAFETY: as the caller promises.
    DeploymentFlash::new(Board::Stm32f405, unsafe { crate::stm32f405::ChipFlash::take() })
}

/// The device over the range the linker reserved; call once.
///
/// # Safety
///
/// At most one instance may exist, and nothing else may write the range.
#[cfg(not(feature = "board-stm32f405"))]
pub unsafe fn take() -> SlotFlash {
    SlotFlash { base: core::ptr::addr_of_mut!(__slots_start).cast::<u8>() }
}

#[cfg(not(feature = "board-stm32f405"))]
extern "C" {
    /// Key sector B, slot B, key sector A and slot A, from the linker
    /// (`memory-mps2-an386.x` places the four sections one after the other
    /// from this symbol).
    static mut __slots_start: [u8; LEN];
}

/// The device on mps2-an386; one instance owns the range.
#[cfg(not(feature = "board-stm32f405"))]
pub struct SlotFlash {
    base: *mut u8,
}

#[cfg(not(feature = "board-stm32f405"))]
impl ErrorType for SlotFlash {
    type Error = NorFlashErrorKind;
}

#[cfg(not(feature = "board-stm32f405"))]
impl ReadNorFlash for SlotFlash {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), Self::Error> {
        check_read(self, offset, bytes.len())?;
        for (i, b) in bytes.iter_mut().enumerate() {
            // SAFETY: in the device's range, checked above.
            *b = unsafe { core::ptr::read_volatile(self.base.add(offset as usize + i)) };
        }
        Ok(())
    }

    fn capacity(&self) -> usize {
        LEN
    }
}

#[cfg(not(feature = "board-stm32f405"))]
impl NorFlash for SlotFlash {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = SECTOR;

    fn erase(&mut self, from: u32, to: u32) -> Result<(), Self::Error> {
        check_erase(self, from, to)?;
        for i in from as usize..to as usize {
            // SAFETY: in the device's range, checked above.
            unsafe { core::ptr::write_volatile(self.base.add(i), 0xFF) };
        }
        Ok(())
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), Self::Error> {
        check_write(self, offset, bytes.len())?;
        for (i, b) in bytes.iter().enumerate() {
            // SAFETY: in the device's range, checked above.
            unsafe {
                let p = self.base.add(offset as usize + i);
                core::ptr::write_volatile(p, core::ptr::read_volatile(p) & b);
            }
        }
        Ok(())
    }
}
