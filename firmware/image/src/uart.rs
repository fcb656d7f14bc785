//! CMSDK UART0 of mps2-an386 (0x4000_4000).
//!
//! Transmit is polled. Receive sleeps in `wfi` until the UART's receive
//! interrupt (IRQ 0) is pending, with interrupts masked so no handler runs:
//! a core that sleeps instead of spinning on the status register lets QEMU
//! deliver the host's bytes without contention.

const BASE: usize = 0x4000_4000;
const DATA: *mut u32 = BASE as *mut u32;
const STATE: *mut u32 = (BASE + 0x04) as *mut u32;
const CTRL: *mut u32 = (BASE + 0x08) as *mut u32;
const INTCLEAR: *mut u32 = (BASE + 0x0C) as *mut u32;
const BAUDDIV: *mut u32 = (BASE + 0x10) as *mut u32;
/// NVIC set-enable and clear-pending registers for IRQs 0..31.
const NVIC_ISER0: *mut u32 = 0xE000_E100 as *mut u32;
const NVIC_ICPR0: *mut u32 = 0xE000_E280 as *mut u32;
const UART0_RX_IRQ: u32 = 1 << 0;
const RX_INTERRUPT: u32 = 1 << 3;

const TX_FULL: u32 = 1 << 0;
const RX_FULL: u32 = 1 << 1;
const TX_ENABLE: u32 = 1 << 0;
const RX_ENABLE: u32 = 1 << 1;

/// The UART, enabled for transmit and receive.
pub struct Uart0(());

impl Uart0 {
    /// Enables the UART. Call once, at boot.
    pub fn take() -> Self {
        // SAFETY: fixed MMIO registers of the CMSDK UART; single-threaded boot code.
        unsafe {
            core::ptr::write_volatile(BAUDDIV, 16);
            core::ptr::write_volatile(CTRL, TX_ENABLE | RX_ENABLE | RX_INTERRUPT);
            // The receive interrupt only wakes `wfi`: it stays masked.
            cortex_m::interrupt::disable();
            core::ptr::write_volatile(NVIC_ISER0, UART0_RX_IRQ);
        }
        Self(())
    }

    /// Sends one byte, waiting while the transmit buffer is full.
    pub fn write_byte(&mut self, b: u8) {
        // SAFETY: as in `take`.
        unsafe {
            while core::ptr::read_volatile(STATE) & TX_FULL != 0 {}
            core::ptr::write_volatile(DATA, u32::from(b));
        }
    }

    /// Receives one byte, sleeping until one arrives.
    pub fn read_byte(&mut self) -> u8 {
        // SAFETY: as in `take`.
        unsafe {
            while core::ptr::read_volatile(STATE) & RX_FULL == 0 {
                core::ptr::write_volatile(INTCLEAR, RX_FULL);
                core::ptr::write_volatile(NVIC_ICPR0, UART0_RX_IRQ);
                // Clear, then look again, then sleep: a byte that arrives
                // after the second look leaves the interrupt pending and
                // `wfi` returns at once.
                if core::ptr::read_volatile(STATE) & RX_FULL != 0 {
                    break;
                }
                cortex_m::asm::wfi();
            }
            core::ptr::read_volatile(DATA) as u8
        }
    }
}

impl core::fmt::Write for Uart0 {
    // Out of line: core::fmt calls it through a vtable anyway, and each
    // inlined copy costs flash.
    #[inline(never)]
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for b in s.bytes() {
            self.write_byte(b);
        }
        Ok(())
    }
}
