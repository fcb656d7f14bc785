//! The flocktune controller as firmware for a Cortex-M4F robot MCU, run
//! under QEMU's mps2-an386 machine.
//!
//! At boot the image reads the public keys it trusts from its key sector
//! (`.trusted_keys`) and the blobs in its two gain slots (`.gain_slot`, slot
//! A, the last 4 KiB sector of the 1 MiB flash, which `flocktune flash`
//! writes, and `.gain_slot_b`, slot B; see `memory.x`), checks each as the
//! host does (`flocktune_firmware::trust::open`: with keys, only a blob
//! signed by one of them; without, any valid blob), runs the newest valid
//! one (`flocktune_firmware::slots`), and reports the result over UART0
//! as one text line ([`flocktune_firmware::boot::BootLine`], which the host
//! parses):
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
//! Then it serves its UART forever (`flocktune_firmware::service::Robot`):
//! each sense frame (postcard + CRC-32 + COBS, `docs/wire-format.md`) is
//! answered by a control frame from the same controller the simulator runs
//! (`Controller<D, 64, 8>`), each command through the blob's safety filter
//! when it has one; without valid gains every answer is zero acceleration
//! with status `NoGains`, and bytes that are not a valid frame get a
//! `BadFrame` answer. Gain updates arrive on the same link in chunks; a
//! complete one that is signed by a trusted key, certified, made for the
//! running flock and robot and newer than the running gains is written into
//! the other slot, read back, and run from the next frame on. The link
//! never stops serving.
#![no_std]
#![no_main]

mod flash;
#[cfg(feature = "measure-stack")]
mod measure;
mod uart;

use core::fmt::Write;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug::{self, EXIT_FAILURE};
use flocktune_firmware::boot::NoGainsLine;
#[cfg(feature = "measure-stack")]
use flocktune_firmware::hil::Responder;
use flocktune_firmware::link::{self, FrameReader, MAX_HOST_WIRE, MAX_ROBOT_WIRE, ROBOT_SCRATCH};
use flocktune_firmware::service::Robot;
use flocktune_firmware::slots::Slots;
use flocktune_firmware::trust::{KeyStoreError, TrustedKeys, MAX_KEY_STORE_LEN, MAX_SIGNED_LEN};
use flocktune_shared::frame::{HostFrame, RobotFrame};

/// The controller's buffer capacities, from `FLOCKTUNE_CAPACITY` at build
/// time (default 64 neighbours and 8 obstacles, as in the simulator).
mod capacity {
    include!(concat!(env!("OUT_DIR"), "/capacity.rs"));
}
use capacity::{NEIGHBOURS, OBSTACLES};

/// The responder this image serves with, at its capacities.
#[cfg(feature = "measure-stack")]
type ImageResponder = Responder<NEIGHBOURS, OBSTACLES>;

/// The robot this image is: its slots, keys and responder.
type ImageRobot = Robot<flash::SlotFlash, NEIGHBOURS, OBSTACLES>;

/// Size of the flash sector that holds the gain blob.
const SLOT_LEN: usize = 4096;
/// Size of the flash sector that holds the trusted keys.
const KEYS_LEN: usize = 4096;

// The largest signed blob is read from the slot's start and the largest
// key store from the key sector's; each must fit, with room for formats
// to come.
const _: () = assert!(MAX_SIGNED_LEN <= SLOT_LEN / 4);
const _: () = assert!(MAX_KEY_STORE_LEN <= KEYS_LEN / 4);

/// Gain slot A: erased flash (0xFF) in a fresh image; `flocktune flash`
/// writes a blob into it (and erases slot B); an update may write it.
/// Written only through [`flash::SlotFlash`].
#[link_section = ".gain_slot"]
#[used]
static mut GAIN_SLOT_A: [u8; SLOT_LEN] = [0xFF; SLOT_LEN];

/// Gain slot B: erased in a fresh or freshly flashed image; an update may
/// write it. Written only through [`flash::SlotFlash`].
#[link_section = ".gain_slot_b"]
#[used]
static mut GAIN_SLOT_B: [u8; SLOT_LEN] = [0xFF; SLOT_LEN];

// The slots and the key sector are the three sectors SlotFlash covers.
const _: () = assert!(SLOT_LEN == flash::SECTOR && KEYS_LEN == flash::SECTOR);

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

/// The keys the image trusts: none if the key sector is erased (volatile
/// reads, so the compiler cannot assume the erased contents it was built
/// with).
fn read_keys() -> Result<Option<TrustedKeys>, KeyStoreError> {
    let mut buf = [0u8; MAX_KEY_STORE_LEN];
    let base = core::ptr::addr_of!(TRUSTED_KEYS).cast::<u8>();
    for (i, b) in buf.iter_mut().enumerate() {
        // SAFETY: in bounds, MAX_KEY_STORE_LEN < KEYS_LEN; a read of a static.
        *b = unsafe { core::ptr::read_volatile(base.add(i)) };
    }
    TrustedKeys::read(&buf)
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
    // Keep the slot statics (SlotFlash reaches them through the linker's range).
    let _ = (core::ptr::addr_of!(GAIN_SLOT_A), core::ptr::addr_of!(GAIN_SLOT_B), MAX_SIGNED_LEN);
    // SAFETY: the only instance; nothing else writes the slots.
    let device = unsafe { flash::SlotFlash::take() };
    let robot = Slots::new(device, flash::SLOT_A, flash::SLOT_B, SLOT_LEN as u32)
        .and_then(|slots| ImageRobot::boot(slots, read_keys()));
    let Ok(robot) = robot else {
        // The layout is fixed at build time; a flash error reading it is fatal.
        let _ = writeln!(uart, "flocktune-image: gain slots unreadable; halting");
        debug::exit(EXIT_FAILURE);
        loop {
            cortex_m::asm::wfi();
        }
    };
    match robot.boot_line() {
        Ok(line) => {
            let _ = writeln!(uart, "{line}");
        }
        Err(reason) => {
            let _ = writeln!(uart, "{}", NoGainsLine(reason));
        }
    }
    serve(&mut uart, robot)
}

/// Answers every frame received on the UART, forever.
fn serve(uart: &mut uart::Uart0, mut robot: ImageRobot) -> ! {
    let mut reader: FrameReader<MAX_HOST_WIRE> = FrameReader::new();
    let mut scratch = [0u8; ROBOT_SCRATCH];
    let mut wire = [0u8; MAX_ROBOT_WIRE];
    loop {
        let byte = uart.read_byte();
        let Some(received) = reader.push(byte) else { continue };
        let reply: RobotFrame = match received.and_then(link::decode::<HostFrame>) {
            Ok(frame) => robot.handle(&frame),
            Err(_) => ImageRobot::bad_frame(),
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
