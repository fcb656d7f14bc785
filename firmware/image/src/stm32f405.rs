//! The STM32F405 board, through stm32f4xx-hal (the stm32-rs HAL): the
//! clock, the link on USART1 and the flash controller.
//!
//! - **Clock**: 168 MHz from an 8 MHz crystal on HSE through the PLL (the
//!   Crazyflie 2.x's), when the crystal starts within
//!   [`HSE_STARTUP_POLLS`] looks at its ready flag (about 100 ms on the
//!   reset clock, ST's HSE_STARTUP_TIMEOUT); otherwise the reset clock,
//!   HSI at 16 MHz. QEMU's netduinoplus2 models no RCC (its registers read
//!   zero), so there the crystal never starts and the image runs on HSI.
//! - **Link**: USART1 on PA9 (TX) and PA10 (RX), alternate function 7,
//!   1,000,000 bit/s, 8N1 (exact from 84 MHz APB2 and from 16 MHz HSI).
//!   Transmit is polled; receive sleeps in `wfi` until USART1's receive
//!   interrupt (IRQ 37) is pending, masked so no handler runs, as the
//!   mps2-an386 image does. QEMU connects its first `-serial` to USART1.
//! - **Flash**: sectors 1 to 4 erased by number and programmed byte by
//!   byte through the HAL's `UnlockedFlash` (locked again after each
//!   operation; the status flags cleared before it and the flash caches
//!   emptied after it), behind
//!   `DeploymentFlash`'s map of the four sections. QEMU models no flash
//!   controller: there its flash is read-only memory, an erase or a program
//!   changes nothing, and the read-back of an update fails (the update is
//!   refused, the running gains kept); `firmware/tests/board.rs` runs the
//!   slots on a model of the chip's flash instead.

use stm32f4xx_hal::pac::{self, interrupt::USART1 as USART1_IRQ, NVIC};
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::rcc::Config;
use stm32f4xx_hal::serial::{self, Serial};

/// Looks at HSE's ready flag before the image gives up on the crystal.
pub const HSE_STARTUP_POLLS: u32 = 400_000;
/// The link's rate, bit/s.
pub const BAUD: u32 = 1_000_000;

/// Sets the clock and the link up, and gives the link. Call once, at boot.
pub fn take() -> Link {
    // SAFETY: called once, at boot, before anything else reaches a
    // peripheral and before `ChipFlash::take`: the clock set-up writes the
    // flash's wait states, and after it the flash controller's registers
    // are `ChipFlash`'s alone.
    let dp = unsafe { pac::Peripherals::steal() };
    let config = if hse_starts(&dp.RCC) { Config::hse(8.MHz()).sysclk(168.MHz()) } else { Config::hsi() };
    let mut rcc = dp.RCC.freeze(config);
    let gpioa = dp.GPIOA.split(&mut rcc);
    let config = serial::Config::default().baudrate(BAUD.bps());
    let mut usart = match Serial::new(dp.USART1, (gpioa.pa9, gpioa.pa10), config, &mut rcc) {
        Ok(usart) => usart,
        // 1 Mbit/s divides both clocks exactly: unreachable, and with no
        // link there is nobody to tell.
        Err(_) => loop {
            cortex_m::asm::wfi();
        },
    };
    usart.listen(serial::Event::RxNotEmpty);
    // The receive interrupt only wakes `wfi`: it stays masked.
    cortex_m::interrupt::disable();
    // SAFETY: interrupts are masked (PRIMASK), so no handler runs.
    unsafe { NVIC::unmask(USART1_IRQ) };
    Link { usart }
}

/// Starts HSE and waits for it: whether it became ready in time (it is
/// switched off again when it did not).
fn hse_starts(rcc: &pac::RCC) -> bool {
    rcc.cr().modify(|_, w| w.hseon().set_bit());
    for _ in 0..HSE_STARTUP_POLLS {
        if rcc.cr().read().hserdy().bit_is_set() {
            return true;
        }
    }
    rcc.cr().modify(|_, w| w.hseon().clear_bit());
    false
}

/// The link: USART1.
pub struct Link {
    usart: Serial<pac::USART1>,
}

impl Link {
    /// Sends one byte, waiting while the transmit register is full.
    pub fn write_byte(&mut self, b: u8) {
        let _ = nb::block!(self.usart.write(b));
    }

    /// Receives one byte, sleeping until one arrives. A byte the USART
    /// flags with a framing, noise or overrun error is dropped (on an
    /// overrun the byte it still holds goes too); the frame they belonged
    /// to then fails its check and is answered `BadFrame`.
    pub fn read_byte(&mut self) -> u8 {
        loop {
            match self.usart.read() {
                Ok(b) => return b,
                Err(nb::Error::Other(_)) => continue,
                Err(nb::Error::WouldBlock) => {}
            }
            NVIC::unpend(USART1_IRQ);
            // Clear, then look again, then sleep: a byte that arrives after
            // the second look leaves the interrupt pending and `wfi`
            // returns at once.
            if self.usart.is_rx_not_empty() {
                continue;
            }
            cortex_m::asm::wfi();
        }
    }
}

impl core::fmt::Write for Link {
    // Out of line: core::fmt calls it through a vtable anyway.
    #[inline(never)]
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for b in s.bytes() {
            self.write_byte(b);
        }
        Ok(())
    }
}

#[cfg(all(feature = "signed-updates", not(feature = "measure-stack")))]
pub use flash_controller::ChipFlash;
#[cfg(all(feature = "signed-updates", feature = "measure-stack"))]
pub use ram_sections::RamSections as ChipFlash;

/// The measuring build's sections: in RAM with the flash's semantics (an
/// erase sets a section to 0xFF, programming only clears bits), since
/// QEMU's flash for the STM32F405 is read-only and the measurement
/// commits an update. The HAL's flash calls are not in its measured path.
#[cfg(all(feature = "signed-updates", feature = "measure-stack"))]
mod ram_sections {
    use flocktune_firmware::deploy::board::{Board, SECTION_LEN};

    const LEN: usize = SECTION_LEN as usize;

    /// The four sections (in `.bss`; erased at [`RamSections::take`]).
    static mut SECTIONS: [[u8; LEN]; 4] = [[0; LEN]; 4];

    /// The sections in RAM, addressed as the chip's flash.
    pub struct RamSections {
        sections: &'static mut [[u8; LEN]; 4],
    }

    impl RamSections {
        /// The sections, erased.
        ///
        /// # Safety
        ///
        /// At most one instance may exist.
        pub unsafe fn take() -> Self {
            // SAFETY: as the caller promises: the one reference to the static.
            let sections = unsafe { &mut *core::ptr::addr_of_mut!(SECTIONS) };
            for s in sections.iter_mut() {
                s.fill(0xFF);
            }
            Self { sections }
        }

        /// The section and the offset in it of chip address `address`.
        fn at(&mut self, address: u32) -> (&mut [u8; LEN], usize) {
            let sectors = Board::Stm32f405.deployment_sectors();
            let i = sectors.iter().position(|s| (s.address..s.address + SECTION_LEN).contains(&address));
            // DeploymentFlash addresses only inside the sections.
            let i = i.unwrap_or(0);
            (&mut self.sections[i], (address - sectors[i].address) as usize)
        }
    }

    impl flocktune_firmware::deploy::board::ChipFlash for RamSections {
        type Error = core::convert::Infallible;

        fn erase_sector(&mut self, number: u8) -> Result<(), Self::Error> {
            let sectors = Board::Stm32f405.deployment_sectors();
            if let Some(i) = sectors.iter().position(|s| s.number == number) {
                self.sections[i].fill(0xFF);
            }
            Ok(())
        }

        fn program(&mut self, address: u32, bytes: &[u8]) -> Result<(), Self::Error> {
            let (section, from) = self.at(address);
            for (m, b) in section[from..].iter_mut().zip(bytes) {
                *m &= b;
            }
            Ok(())
        }

        fn read(&mut self, address: u32, bytes: &mut [u8]) {
            let (section, from) = self.at(address);
            for (b, m) in bytes.iter_mut().zip(&section[from..]) {
                *b = *m;
            }
        }
    }
}

/// The flash controller's side of the gain slots and key sectors (an
/// image without signed updates writes no flash).
#[cfg(all(feature = "signed-updates", not(feature = "measure-stack")))]
mod flash_controller {
    use flocktune_firmware::deploy::board::STM32F405_SECTORS;
    use stm32f4xx_hal::flash::{Error as FlashError, FlashExt, LockedFlash};
    use stm32f4xx_hal::pac;

    /// The chip's flash controller, unlocked for each erase or program.
    pub struct ChipFlash {
        flash: LockedFlash,
    }

    impl ChipFlash {
        /// The flash controller.
        ///
        /// # Safety
        ///
        /// At most one instance may exist; nothing else may reach the flash
        /// controller.
        pub unsafe fn take() -> Self {
            // SAFETY: as the caller promises. The clock set-up (`take`
            // above, which runs first) wrote FLASH_ACR's wait states and
            // is done with it.
            let dp = unsafe { pac::Peripherals::steal() };
            Self { flash: LockedFlash::new(dp.FLASH) }
        }
    }

    /// Clears the status register's error and end flags (write 1 to
    /// clear, RM0090 3.8.4): the HAL reads them after an operation but
    /// leaves them set, and a flag left from one failed operation would
    /// fail every later one.
    fn clear_status() {
        // SAFETY: FLASH_SR's flags are written only here, each write
        // clearing what it names; the HAL is not mid-operation.
        let flash = unsafe { &*pac::FLASH::ptr() };
        flash.sr().write(|w| {
            w.eop()
                .clear()
                .operr()
                .clear()
                .wrperr()
                .clear()
                .pgaerr()
                .clear()
                .pgperr()
                .clear()
                .pgserr()
                .clear()
        });
    }

    /// Empties the flash's instruction and data caches after their
    /// contents may have changed (RM0090 3.5.2: disable, reset, enable):
    /// else a read-back could return bytes cached before the erase.
    fn flush_caches() {
        // SAFETY: FLASH_ACR's cache bits; the wait states and prefetch
        // the clock set-up chose are kept (read-modify-write).
        let flash = unsafe { &*pac::FLASH::ptr() };
        let acr = flash.acr().read();
        let (instructions, data) = (acr.icen().bit_is_set(), acr.dcen().bit_is_set());
        flash.acr().modify(|_, w| w.icen().disabled().dcen().disabled());
        flash.acr().modify(|_, w| w.icrst().reset().dcrst().reset());
        flash.acr().modify(|_, w| w.icrst().no_reset().dcrst().no_reset());
        flash.acr().modify(|_, w| w.icen().bit(instructions).dcen().bit(data));
    }

    impl flocktune_firmware::deploy::board::ChipFlash for ChipFlash {
        type Error = FlashError;

        fn erase_sector(&mut self, number: u8) -> Result<(), FlashError> {
            clear_status();
            let erased = self.flash.unlocked().erase(number);
            flush_caches();
            erased
        }

        fn program(&mut self, address: u32, bytes: &[u8]) -> Result<(), FlashError> {
            let offset = (address - STM32F405_SECTORS[0].address) as usize;
            clear_status();
            let programmed = self.flash.unlocked().program(offset, bytes.iter());
            flush_caches();
            programmed
        }

        fn read(&mut self, address: u32, bytes: &mut [u8]) {
            let base = address as usize as *const u8;
            for (i, b) in bytes.iter_mut().enumerate() {
                // SAFETY: `DeploymentFlash` reads inside the deployment
                // sections, which are mapped flash.
                *b = unsafe { core::ptr::read_volatile(base.add(i)) };
            }
        }
    }
}
