//! The boards an image is built for, and where each keeps its gain slots
//! and key sectors in its chip's own erase sectors.
//!
//! Every board holds the same four deployment sections of
//! [`SECTION_LEN`] bytes (key sector B, gain slot B, key sector A, gain
//! slot A: [`DEPLOYMENT_LAYOUT`]), which [`Slots`](super::slots::Slots)
//! sees as one NOR flash of four equal sectors. Where the chip's erase
//! sectors are larger and of differing sizes (the STM32F4's 16, 64 and
//! 128 KiB, RM0090 section 3.3), each section sits at the start of an erase
//! sector of its own, which nothing else uses, and [`DeploymentFlash`]
//! maps the four onto them: erasing a section erases its whole sector,
//! programming writes the bytes in place.
//!
//! The host reads an image's board from its marker ([`Board::mark`]:
//! [`BOARD_MARK`] and a byte; an image without one is an mps2-an386
//! image) and refuses to write a blob into an image whose sections do not
//! lie where its board's map puts them.

use super::slots::Layout;
use embedded_storage::nor_flash::{
    check_erase, check_read, check_write, ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash,
};

/// Bytes of each deployment section: a gain slot or a key sector.
pub const SECTION_LEN: u32 = 4096;

/// The four sections as [`Slots`](super::slots::Slots) sees them on every
/// board: key sector B, slot B, key sector A and slot A, one after the
/// other from offset 0.
pub const DEPLOYMENT_LAYOUT: Layout =
    Layout { gains: [3 * SECTION_LEN, SECTION_LEN], keys: [2 * SECTION_LEN, 0], len: SECTION_LEN };

/// One erase sector of a chip: its number (as the chip's flash controller
/// names it), address and length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EraseSector {
    /// The number the flash controller erases it by.
    pub number: u8,
    /// Its first byte's address.
    pub address: u32,
    /// Its length, bytes.
    pub len: u32,
}

/// A board an image runs on; its number is the byte of its marker
/// ([`Board::mark`]), fixed once given.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
#[repr(u8)]
pub enum Board {
    /// QEMU's mps2-an386 (Arm's Cortex-M4 FPGA board model), budgeted to a
    /// small robot MCU: the sections in the last 16 KiB of a 1 MiB flash,
    /// in 4 KiB sectors.
    Mps2An386 = 0,
    /// The STM32F405 (the Crazyflie 2.x's MCU; QEMU's netduinoplus2
    /// carries an STM32F405RGT6): 1 MiB of flash in sectors 0 to 11, the
    /// sections at the starts of sectors 1 to 4.
    Stm32f405 = 1,
}

/// The STM32F405's erase sectors 0 to 11 (RM0090 table 5: four of
/// 16 KiB, one of 64 KiB, seven of 128 KiB from 0x0800_0000).
pub const STM32F405_SECTORS: [EraseSector; 12] = {
    let mut out = [EraseSector { number: 0, address: 0x0800_0000, len: 0 }; 12];
    let mut i = 0;
    let mut address = 0x0800_0000u32;
    while i < 12 {
        let len = if i < 4 {
            16 * 1024
        } else if i == 4 {
            64 * 1024
        } else {
            128 * 1024
        };
        out[i] = EraseSector { number: i as u8, address, len };
        address += len;
        i += 1;
    }
    out
};

impl Board {
    /// Every board, in the order of their marker bytes.
    pub const ALL: [Board; 2] = [Board::Mps2An386, Board::Stm32f405];

    /// The board's name, as its image's docs and the host's messages say it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Mps2An386 => "mps2-an386",
            Self::Stm32f405 => "stm32f405",
        }
    }

    /// The QEMU machine that models the board (`-machine`).
    pub const fn qemu_machine(self) -> &'static str {
        match self {
            Self::Mps2An386 => "mps2-an386",
            Self::Stm32f405 => "netduinoplus2",
        }
    }

    /// The address and length of the board's flash.
    pub const fn flash(self) -> (u32, u32) {
        match self {
            Self::Mps2An386 => (0, 1024 * 1024),
            Self::Stm32f405 => (0x0800_0000, 1024 * 1024),
        }
    }

    /// The erase sector that holds each deployment section, in the order of
    /// [`DEPLOYMENT_LAYOUT`]'s offsets (key sector B, slot B, key sector A,
    /// slot A); each section is the first [`SECTION_LEN`] bytes of its sector.
    pub const fn deployment_sectors(self) -> [EraseSector; 4] {
        match self {
            Self::Mps2An386 => {
                let base = 1024 * 1024 - 4 * SECTION_LEN;
                let mut out = [EraseSector { number: 0, address: base, len: SECTION_LEN }; 4];
                let mut i = 1;
                while i < 4 {
                    out[i] = EraseSector {
                        number: i as u8,
                        address: base + i as u32 * SECTION_LEN,
                        len: SECTION_LEN,
                    };
                    i += 1;
                }
                out
            }
            Self::Stm32f405 => {
                let s = STM32F405_SECTORS;
                [s[1], s[2], s[3], s[4]]
            }
        }
    }

    /// The address of the deployment section at `offset` of
    /// [`DEPLOYMENT_LAYOUT`] (a multiple of [`SECTION_LEN`] below four of them).
    pub const fn section_address(self, offset: u32) -> Option<u32> {
        if offset % SECTION_LEN != 0 || offset / SECTION_LEN >= 4 {
            return None;
        }
        Some(self.deployment_sectors()[(offset / SECTION_LEN) as usize].address)
    }

    /// The marker an image for this board carries ([`BOARD_MARK`] and the
    /// board's number).
    pub const fn mark(self) -> [u8; BOARD_MARK_LEN] {
        let mut out = [0u8; BOARD_MARK_LEN];
        let mut i = 0;
        while i < BOARD_MARK.len() {
            out[i] = BOARD_MARK[i];
            i += 1;
        }
        out[BOARD_MARK.len()] = self as u8;
        out
    }

    /// The board a marker's number names, if any.
    pub const fn from_mark_byte(byte: u8) -> Option<Self> {
        match byte {
            0 => Some(Self::Mps2An386),
            1 => Some(Self::Stm32f405),
            _ => None,
        }
    }
}

/// The prefix of the marker an image carries of its board, followed by the
/// board's number (one byte: 0 mps2-an386, 1 STM32F405); an image without
/// it was built for mps2-an386.
pub const BOARD_MARK: [u8; 24] = *b"flocktune-image: board: ";

/// Bytes of the marker [`Board::mark`] writes.
pub const BOARD_MARK_LEN: usize = BOARD_MARK.len() + 1;

/// A chip's flash, reached as its flash controller does: erase a sector by
/// its number, program bytes at an address, read. Programming can only
/// clear bits; an erase sets a whole sector to 0xFF.
pub trait ChipFlash {
    /// Why an erase or a program failed (the controller's error flags).
    type Error: core::fmt::Debug;

    /// Erases sector `number`.
    fn erase_sector(&mut self, number: u8) -> Result<(), Self::Error>;

    /// Programs `bytes` from `address` (the chip's word alignment held by
    /// the caller: [`DeploymentFlash`] writes whole words).
    fn program(&mut self, address: u32, bytes: &[u8]) -> Result<(), Self::Error>;

    /// Reads `bytes.len()` bytes from `address`.
    fn read(&mut self, address: u32, bytes: &mut [u8]);
}

/// Why [`DeploymentFlash`] failed: the chip's error, or a range outside the
/// four sections.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum DeploymentFlashError<E> {
    /// The chip's flash controller reported an error.
    Chip(E),
    /// The range is not whole words or sectors, or lies outside the sections.
    Range(NorFlashErrorKind),
}

impl<E: core::fmt::Debug> NorFlashError for DeploymentFlashError<E> {
    fn kind(&self) -> NorFlashErrorKind {
        match self {
            Self::Chip(_) => NorFlashErrorKind::Other,
            Self::Range(kind) => *kind,
        }
    }
}

/// The four deployment sections of `board` on its chip `C`, as one NOR
/// flash of four [`SECTION_LEN`]-byte sectors ([`DEPLOYMENT_LAYOUT`]).
pub struct DeploymentFlash<C> {
    chip: C,
    sectors: [EraseSector; 4],
}

impl<C: ChipFlash> DeploymentFlash<C> {
    /// The sections of `board` on `chip`.
    pub fn new(board: Board, chip: C) -> Self {
        Self { chip, sectors: board.deployment_sectors() }
    }

    /// The chip, given back.
    pub fn into_chip(self) -> C {
        self.chip
    }

    /// The address of `offset` in the sections.
    fn address(&self, offset: u32) -> u32 {
        let sector = self.sectors[(offset / SECTION_LEN) as usize];
        sector.address + offset % SECTION_LEN
    }
}

impl<C: ChipFlash> ErrorType for DeploymentFlash<C> {
    type Error = DeploymentFlashError<C::Error>;
}

impl<C: ChipFlash> ReadNorFlash for DeploymentFlash<C> {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), Self::Error> {
        check_read(self, offset, bytes.len()).map_err(DeploymentFlashError::Range)?;
        // Section by section: a read may span two.
        let (mut offset, mut rest) = (offset, bytes);
        while !rest.is_empty() {
            let in_section = (SECTION_LEN - offset % SECTION_LEN) as usize;
            let (now, later) = rest.split_at_mut(in_section.min(rest.len()));
            let address = self.address(offset);
            self.chip.read(address, now);
            offset += now.len() as u32;
            rest = later;
        }
        Ok(())
    }

    fn capacity(&self) -> usize {
        4 * SECTION_LEN as usize
    }
}

impl<C: ChipFlash> NorFlash for DeploymentFlash<C> {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = SECTION_LEN as usize;

    fn erase(&mut self, from: u32, to: u32) -> Result<(), Self::Error> {
        check_erase(self, from, to).map_err(DeploymentFlashError::Range)?;
        let mut at = from;
        while at < to {
            let number = self.sectors[(at / SECTION_LEN) as usize].number;
            self.chip.erase_sector(number).map_err(DeploymentFlashError::Chip)?;
            at += SECTION_LEN;
        }
        Ok(())
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), Self::Error> {
        check_write(self, offset, bytes.len()).map_err(DeploymentFlashError::Range)?;
        // Section by section: sections are whole words, so each part is.
        let (mut offset, mut rest) = (offset, bytes);
        while !rest.is_empty() {
            let in_section = (SECTION_LEN - offset % SECTION_LEN) as usize;
            let (now, later) = rest.split_at(in_section.min(rest.len()));
            let address = self.address(offset);
            self.chip.program(address, now).map_err(DeploymentFlashError::Chip)?;
            offset += now.len() as u32;
            rest = later;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stm32f405_sectors_tile_its_megabyte() {
        let s = STM32F405_SECTORS;
        assert_eq!(s[4], EraseSector { number: 4, address: 0x0801_0000, len: 0x1_0000 });
        assert_eq!(s[11].address + s[11].len, 0x0810_0000);
        for board in Board::ALL {
            let (base, len) = board.flash();
            for (i, sector) in board.deployment_sectors().iter().enumerate() {
                assert!(
                    sector.len >= SECTION_LEN
                        && sector.address >= base
                        && sector.address + sector.len <= base + len
                );
                assert_eq!(board.section_address(i as u32 * SECTION_LEN), Some(sector.address));
            }
            assert_eq!(Board::from_mark_byte(board.mark()[BOARD_MARK.len()]), Some(board));
        }
        // The maps as memory-mps2-an386.x and memory-stm32f405.x state them
        // (key sector B, slot B, key sector A, slot A).
        let starts = |board: Board| board.deployment_sectors().map(|s| (s.number, s.address, s.len));
        assert_eq!(
            starts(Board::Mps2An386),
            [(0, 0xF_C000, 0x1000), (1, 0xF_D000, 0x1000), (2, 0xF_E000, 0x1000), (3, 0xF_F000, 0x1000)]
        );
        assert_eq!(
            starts(Board::Stm32f405),
            [
                (1, 0x0800_4000, 0x4000),
                (2, 0x0800_8000, 0x4000),
                (3, 0x0800_C000, 0x4000),
                (4, 0x0801_0000, 0x1_0000)
            ]
        );
        assert_eq!((Board::Mps2An386.mark()[24], Board::Stm32f405.mark()[24]), (0, 1));
    }
}
