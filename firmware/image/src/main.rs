//! The flocktune controller as firmware for a Cortex-M4F robot MCU, run
//! under QEMU's mps2-an386 machine.
//!
//! At boot the image reads the gain blob from its flash slot (`.gain_slot`,
//! the last 4 KiB sector of the 1 MiB flash, see `memory.x`), validates it
//! with the same decoder the host uses, and reports the result over UART0
//! as one line:
//!
//! - `flocktune-image: gains ok: <n> robots, <m>-D, scenario <name>`
//! - `flocktune-image: no valid gains (<reason>); commanding zero acceleration`
//!
//! It then ends the QEMU run through semihosting, with success for valid
//! gains and failure otherwise.
#![no_std]
#![no_main]

mod uart;

use core::fmt::Write;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug::{self, EXIT_FAILURE, EXIT_SUCCESS};
use flocktune_firmware::blob::{self, CRC_LEN, HEADER_LEN, MAX_BLOB_LEN, MAX_PAYLOAD_LEN};

/// Size of the flash sector that holds the gain blob.
const SLOT_LEN: usize = 4096;

/// The gain slot: erased flash (0xFF) in a fresh image; `flocktune flash`
/// writes a blob into it.
#[link_section = ".gain_slot"]
#[used]
static GAIN_SLOT: [u8; SLOT_LEN] = [0xFF; SLOT_LEN];

/// Copies the blob out of flash: the header's payload length says how much
/// (volatile reads, so the compiler cannot assume the erased contents).
fn read_slot(buf: &mut [u8; MAX_BLOB_LEN]) -> &[u8] {
    let base = core::ptr::addr_of!(GAIN_SLOT).cast::<u8>();
    for (i, b) in buf.iter_mut().enumerate() {
        // In bounds: MAX_BLOB_LEN < SLOT_LEN.
        *b = unsafe { core::ptr::read_volatile(base.add(i)) };
    }
    let stated = usize::from(u16::from_le_bytes([buf[6], buf[7]]));
    let len = if stated <= MAX_PAYLOAD_LEN { HEADER_LEN + stated + CRC_LEN } else { MAX_BLOB_LEN };
    &buf[..len]
}

#[entry]
fn main() -> ! {
    let mut uart = uart::Uart0::take();
    let mut buf = [0u8; MAX_BLOB_LEN];
    let ok = match blob::decode(read_slot(&mut buf)) {
        Ok(valid) => {
            let r = valid.record();
            let _ = writeln!(
                uart,
                "flocktune-image: gains ok: {} robots, {}-D, scenario {}",
                r.agents, r.dimension, r.scenario
            );
            true
        }
        Err(e) => {
            let _ = writeln!(uart, "flocktune-image: no valid gains ({e}); commanding zero acceleration");
            false
        }
    };
    uart.flush();
    debug::exit(if ok { EXIT_SUCCESS } else { EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    debug::exit(EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
