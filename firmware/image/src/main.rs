//! The flocktune controller as firmware for a Cortex-M4F robot MCU, run
//! under QEMU's mps2-an386 machine.
//!
//! At boot the image reads the gain blob from its flash slot (`.gain_slot`,
//! the last 4 KiB sector of the 1 MiB flash, see `memory.x`) and the public
//! keys it trusts from the sector before (`.trusted_keys`), checks the blob
//! as the host does (`flocktune_firmware::trust::open`: with keys, only a
//! blob signed by one of them; without, any valid blob), and reports the
//! result over UART0 as one text line
//! ([`flocktune_firmware::boot::BootLine`], which the host parses):
//!
//! - `flocktune-image: gains ok: <n> robots, <m>-D, scenario <name>, certified`
//!   (or `, UNVERIFIED gains`, or `, UNSAFE gains (...)` when the blob's
//!   certificate is missing or records contacts: such a blob gets in only
//!   with `flocktune flash --allow-unverified`, and runs); `safety filter
//!   on, ` before `scenario` when the blob asks for the on-board safety
//!   filter; `, signed by key <id>, sequence <n>` at the end for a signed blob
//! - `flocktune-image: no valid gains (<reason>); commanding zero acceleration`
//!   (the reason names what was wrong: an unsigned blob for an image with
//!   keys, a key it does not trust, a bad signature, a corrupt blob)
//!
//! Then it serves hardware-in-the-loop frames on the same UART forever:
//! each sense frame (postcard + CRC-32 + COBS, `docs/wire-format.md`) is
//! answered by a control frame from the same controller the simulator runs
//! (`Controller<D, 64, 8>`), each command through the blob's safety filter
//! when it has one (`flocktune_firmware::safety`); without valid gains every answer is zero
//! acceleration with status `NoGains`, and bytes that are not a valid frame
//! get a `BadFrame` answer. The link never stops serving.
#![no_std]
#![no_main]

#[cfg(feature = "measure-stack")]
mod measure;
mod uart;

use core::fmt::Write;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug::{self, EXIT_FAILURE};
use flocktune_firmware::boot::{BootLine, NoGainsLine};
use flocktune_firmware::hil::Responder;
use flocktune_firmware::link::{self, FrameReader, MAX_CONTROL_WIRE, MAX_SENSE_WIRE};
use flocktune_firmware::trust::{self, TrustError, TrustedKeys, MAX_KEY_STORE_LEN, MAX_SIGNED_LEN};
use flocktune_shared::frame::{ControlFrame, SenseFrame};

/// The controller's buffer capacities, from `FLOCKTUNE_CAPACITY` at build
/// time (default 64 neighbours and 8 obstacles, as in the simulator).
mod capacity {
    include!(concat!(env!("OUT_DIR"), "/capacity.rs"));
}
use capacity::{NEIGHBOURS, OBSTACLES};

/// The responder this image serves with, at its capacities.
type ImageResponder = Responder<NEIGHBOURS, OBSTACLES>;

/// Size of the flash sector that holds the gain blob.
const SLOT_LEN: usize = 4096;
/// Size of the flash sector that holds the trusted keys.
const KEYS_LEN: usize = 4096;

// The largest signed blob is read from the slot's start and the largest
// key store from the key sector's; each must fit, with room for formats
// to come.
const _: () = assert!(MAX_SIGNED_LEN <= SLOT_LEN / 4);
const _: () = assert!(MAX_KEY_STORE_LEN <= KEYS_LEN / 4);

/// The gain slot: erased flash (0xFF) in a fresh image; `flocktune flash`
/// writes a blob into it.
#[link_section = ".gain_slot"]
#[used]
static GAIN_SLOT: [u8; SLOT_LEN] = [0xFF; SLOT_LEN];

/// The public keys the image trusts: erased flash (0xFF, no keys) in a
/// fresh image; `flocktune flash --trust` writes a key store into it.
#[link_section = ".trusted_keys"]
#[used]
static TRUSTED_KEYS: [u8; KEYS_LEN] = [0xFF; KEYS_LEN];

/// Says to `flocktune flash` that this image runs the safety filter a blob
/// asks for (read at boot, so the linker keeps it).
#[used]
static SAFETY_FILTER_MARK: [u8; flocktune_firmware::boot::SAFETY_FILTER_MARK.len()] =
    flocktune_firmware::boot::SAFETY_FILTER_MARK;

/// Copies the first `N` bytes of a flash sector (volatile reads, so the
/// compiler cannot assume the erased contents it was built with).
fn read_flash<const N: usize, const LEN: usize>(sector: &'static [u8; LEN], buf: &mut [u8; N]) {
    const { assert!(N <= LEN) };
    let base = sector.as_ptr();
    for (i, b) in buf.iter_mut().enumerate() {
        // SAFETY: in bounds, N <= LEN; a read of a static.
        *b = unsafe { core::ptr::read_volatile(base.add(i)) };
    }
}

/// The blob or signed blob in the gain slot, as long as its header says.
fn read_slot(buf: &mut [u8; MAX_SIGNED_LEN]) -> &[u8] {
    read_flash(&GAIN_SLOT, buf);
    &buf[..trust::stored_len(buf)]
}

/// The keys the image trusts: none if the key sector is erased.
fn read_keys() -> Result<Option<TrustedKeys>, TrustError> {
    let mut buf = [0u8; MAX_KEY_STORE_LEN];
    read_flash(&TRUSTED_KEYS, &mut buf);
    TrustedKeys::read(&buf).map_err(TrustError::KeyStore)
}

#[entry]
fn main() -> ! {
    if cfg!(feature = "measure-stack") {
        #[cfg(feature = "measure-stack")]
        measure::run();
    }
    // SAFETY: a read of a static; it keeps the marker in the image.
    let _ = unsafe { core::ptr::read_volatile(core::ptr::addr_of!(SAFETY_FILTER_MARK)) };
    let mut uart = uart::Uart0::take();
    let mut buf = [0u8; MAX_SIGNED_LEN];
    let opened = read_keys().and_then(|keys| trust::open(read_slot(&mut buf), keys.as_ref()));
    let responder = match opened {
        Ok(opened) => {
            let valid = &opened.blob;
            let r = valid.record();
            let line = BootLine::GainsOk {
                agents: r.agents,
                dimension: r.dimension,
                safety_filter: valid.safety_filter().is_some(),
                scenario: &r.scenario,
                verification: valid.verification().state(),
                signer: opened.signer,
            };
            let _ = writeln!(uart, "{line}");
            Responder::for_blob(valid)
        }
        Err(e) => {
            let _ = writeln!(uart, "{}", NoGainsLine(e));
            Responder::new(None, None)
        }
    };
    serve(&mut uart, responder)
}

/// Answers every frame received on the UART, forever.
fn serve(uart: &mut uart::Uart0, mut responder: ImageResponder) -> ! {
    let mut reader: FrameReader<MAX_SENSE_WIRE> = FrameReader::new();
    let mut scratch = [0u8; 64];
    let mut wire = [0u8; MAX_CONTROL_WIRE];
    loop {
        let byte = uart.read_byte();
        let Some(received) = reader.push(byte) else { continue };
        let reply: ControlFrame = match received.and_then(link::decode::<SenseFrame>) {
            Ok(frame) => responder.respond(&frame),
            Err(_) => ImageResponder::bad_frame(),
        };
        if let Ok(len) = link::encode(&reply, &mut scratch, &mut wire) {
            for &b in &wire[..len] {
                uart.write_byte(b);
            }
        }
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    debug::exit(EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
