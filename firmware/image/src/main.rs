//! The flocktune controller as firmware for a Cortex-M4F robot MCU: for
//! QEMU's mps2-an386 machine, or (feature `board-stm32f405`) for the
//! STM32F405, which QEMU's netduinoplus2 carries (`stm32f405.rs`). Both
//! boards run the same code from here on; each has its own memory map
//! (`memory-*.x`), link and flash device.
//!
//! At boot the image reads the keys it trusts from its two key sectors
//! (`.trusted_keys`, A, which `flocktune flash --trust` provisions, and
//! `.trusted_keys_b`, B, which a rotation writes: the newest valid one)
//! and the blobs in its two gain slots (`.gain_slot`, slot A, which
//! `flocktune flash` writes, and `.gain_slot_b`, slot B; each board's
//! map, `memory-mps2-an386.x` and `memory-stm32f405.x`, says where),
//! checks each as the host does (`flocktune_firmware::deploy::trust::open`:
//! only a blob signed by one of its keys for its fleet), runs the newest
//! valid one (`flocktune_firmware::deploy::slots`), and reports the result
//! over its link (UART0, or the STM32F405's USART1) as one text line
//! ([`flocktune_firmware::deploy::boot::BootLine`], which the host
//! parses). An image whose key sectors are erased or corrupt runs no gains
//! (it fails closed):
//!
//! - `flocktune-image: gains ok: <n> robots, <m>-D, scenario <name>, certified`
//!   (or `, UNVERIFIED gains (<reason>)`, or `, UNSAFE gains (...)` when
//!   the image's certificate policy does not accept the blob's
//!   certificate: such a blob gets in only with `flocktune flash
//!   --allow-unverified`, and runs); `safety filter on, ` before
//!   `scenario` when the blob asks for the on-board safety filter;
//!   `, signed by key <id>, sequence <n>` at the end for a signed blob
//! - `flocktune-image: no valid gains (<reason>); commanding zero acceleration`
//!   (the reason names what was wrong: an unsigned blob for an image with
//!   keys, a key it does not trust, a bad signature, a corrupt blob)
//!
//! Then it serves its UART forever (`flocktune_firmware::link::service::Robot`):
//! each sense frame (postcard + CRC-32 + COBS, `docs/wire-format.md`) is
//! answered by a control frame from the same controller the simulator runs
//! (`Controller<D, 64, 8>`), each command through the blob's safety filter
//! when it has one; without valid gains every answer is zero acceleration
//! with status `NoGains`, and bytes that are not a valid frame get a
//! `BadFrame` answer. Gain updates arrive on the same link in chunks; a
//! complete one that is signed by a trusted key for the robot's fleet,
//! certified under its policy, made for the running flock and robot and
//! newer than the running gains is written into the other slot, read back,
//! and run from the next frame on; a signed key set signed by enough of
//! the trusted keys and of its own is written into the other key sector.
//! The link never stops serving.
//!
//! Features choose the components (`Cargo.toml`; `docs/memory.md` has what
//! each costs): `planar` and `spatial` the dimensions served (an image for
//! one carries a marker, and `flocktune flash` refuses gains for the
//! other; its frames are answered `BadDimension`), `signed-updates` the
//! keys, signed blobs, both slots and updates, `safety-filter` the filter.
//! Without `signed-updates` the image is the controller alone: it runs a
//! plain gain blob from slot A (refusing one that asks for a filter it
//! was built without) and refuses every update step (`NoKeys`). Every
//! image carries its built-in certificate policy (`FLOCKTUNE_MIN_TRIALS`
//! at build time, 100 by default) as a marker `flocktune flash` reads.
#![no_std]
#![no_main]

#[cfg(feature = "signed-updates")]
mod flash;
#[cfg(feature = "measure-stack")]
mod measure;
#[cfg(feature = "board-stm32f405")]
mod stm32f405;
#[cfg(not(feature = "board-stm32f405"))]
mod uart;

/// The link to the host: UART0 on mps2-an386, USART1 on the STM32F405.
#[cfg(not(feature = "board-stm32f405"))]
type Link = uart::Uart0;
/// The link to the host: UART0 on mps2-an386, USART1 on the STM32F405.
#[cfg(feature = "board-stm32f405")]
type Link = stm32f405::Link;

/// The board this image is built for.
#[cfg(not(feature = "board-stm32f405"))]
const BOARD: flocktune_firmware::deploy::board::Board = flocktune_firmware::deploy::board::Board::Mps2An386;
/// The board this image is built for.
#[cfg(feature = "board-stm32f405")]
const BOARD: flocktune_firmware::deploy::board::Board = flocktune_firmware::deploy::board::Board::Stm32f405;

/// Sets the board up and gives its link. Call once, at boot.
fn take_link() -> Link {
    #[cfg(not(feature = "board-stm32f405"))]
    {
        uart::Uart0::take()
    }
    #[cfg(feature = "board-stm32f405")]
    {
        stm32f405::take()
    }
}

#[cfg(not(any(feature = "planar", feature = "spatial")))]
compile_error!("the image must serve 2-D or 3-D flocks: enable `planar`, `spatial` or both");

use core::fmt::Write;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug::{self, EXIT_FAILURE};
use flocktune_firmware::deploy::blob::ValidBlob;
use flocktune_firmware::link::hil::Responder;
use flocktune_firmware::link::{self, FrameReader, MAX_HOST_WIRE, MAX_ROBOT_WIRE, ROBOT_SCRATCH};
#[cfg(feature = "signed-updates")]
use flocktune_shared::frame::RobotFrame;

/// The controller's buffer capacities, from `FLOCKTUNE_CAPACITY` at build
/// time (default 64 neighbours and 8 obstacles, as in the simulator).
mod capacity {
    include!(concat!(env!("OUT_DIR"), "/capacity.rs"));
}
use capacity::{MIN_TRIALS, NEIGHBOURS, OBSTACLES};
use flocktune_firmware::deploy::boot::{policy_mark, POLICY_MARK_LEN};
use flocktune_firmware::deploy::policy::GainPolicy;

/// The image's built-in certificate policy.
const POLICY: GainPolicy = match GainPolicy::new(MIN_TRIALS) {
    Some(p) => p,
    None => panic!("FLOCKTUNE_MIN_TRIALS must be at least 1"),
};

/// Says to `flocktune flash` which certificate policy the image is built
/// with (read at boot, so the linker keeps it).
#[used]
static POLICY_MARK: [u8; POLICY_MARK_LEN] = policy_mark(POLICY);

/// The responder this image serves with, at its capacities.
type ImageResponder = Responder<NEIGHBOURS, OBSTACLES>;

/// The device interrupt vectors: QEMU's mps2-an386 has 32 device
/// interrupts, all to the default handler. (The image takes none: the
/// UART's receive interrupt, IRQ 0, stays masked and only wakes `wfi`.)
/// A robot MCU's own table comes from its device crate; cortex-m-rt's
/// generic one would hold 240 vectors, 832 bytes more.
#[cfg(not(feature = "board-stm32f405"))]
#[link_section = ".vector_table.interrupts"]
#[no_mangle]
static __INTERRUPTS: [unsafe extern "C" fn(); 32] = [{
    extern "C" {
        fn DefaultHandler();
    }
    DefaultHandler
}; 32];

/// Size of a flash sector: a gain slot, the key sector.
const SLOT_LEN: usize = 4096;

/// Gain slot A: erased flash (0xFF) in a fresh image; `flocktune flash`
/// writes a blob into it (and erases slot B); an update may write it.
/// Written only through `flash::SlotFlash`.
#[link_section = ".gain_slot"]
#[used]
static mut GAIN_SLOT_A: [u8; SLOT_LEN] = [0xFF; SLOT_LEN];

/// Says to `flocktune flash` that this image runs the safety filter a blob
/// asks for (read at boot, so the linker keeps it).
#[cfg(feature = "safety-filter")]
#[used]
static SAFETY_FILTER_MARK: [u8; flocktune_firmware::deploy::boot::SAFETY_FILTER_MARK.len()] =
    flocktune_firmware::deploy::boot::SAFETY_FILTER_MARK;

/// Says to `flocktune flash` that this image takes the accelerations
/// neighbours send (rule S15; read at boot, so the linker keeps it).
#[cfg(feature = "sent-accelerations")]
#[used]
static SENT_ACCELERATIONS_MARK: [u8; flocktune_firmware::deploy::boot::SENT_ACCELERATIONS_MARK.len()] =
    flocktune_firmware::deploy::boot::SENT_ACCELERATIONS_MARK;

/// Says to `flocktune flash` which dimension alone this image serves, if
/// it serves one only (read at boot, so the linker keeps it).
#[cfg(not(all(feature = "planar", feature = "spatial")))]
#[used]
static DIMENSION_MARK: [u8; 39] = if cfg!(feature = "planar") {
    flocktune_firmware::deploy::boot::PLANAR_ONLY_MARK
} else {
    flocktune_firmware::deploy::boot::SPATIAL_ONLY_MARK
};

/// Says to `flocktune flash` which gain blob versions this image reads
/// (read at boot, so the linker keeps it).
#[used]
static BLOB_VERSIONS_MARK: [u8; flocktune_firmware::deploy::boot::BLOB_VERSIONS_MARK_LEN] =
    flocktune_firmware::deploy::boot::blob_versions_mark();

/// Says to `flocktune` which board this image is built for: where its
/// sections must lie, and which QEMU machine runs it (read at boot, so
/// the linker keeps it).
#[used]
static BOARD_MARK: [u8; flocktune_firmware::deploy::board::BOARD_MARK_LEN] = BOARD.mark();

/// Keeps the markers in the image.
fn keep_marks() {
    // SAFETY: a read of a static.
    let _ = unsafe { core::ptr::read_volatile(core::ptr::addr_of!(BOARD_MARK)) };
    // SAFETY: a read of a static.
    let _ = unsafe { core::ptr::read_volatile(core::ptr::addr_of!(POLICY_MARK)) };
    // SAFETY: a read of a static.
    let _ = unsafe { core::ptr::read_volatile(core::ptr::addr_of!(BLOB_VERSIONS_MARK)) };
    #[cfg(feature = "safety-filter")]
    // SAFETY: a read of a static.
    let _ = unsafe { core::ptr::read_volatile(core::ptr::addr_of!(SAFETY_FILTER_MARK)) };
    #[cfg(feature = "sent-accelerations")]
    // SAFETY: a read of a static.
    let _ = unsafe { core::ptr::read_volatile(core::ptr::addr_of!(SENT_ACCELERATIONS_MARK)) };
    #[cfg(not(all(feature = "planar", feature = "spatial")))]
    // SAFETY: a read of a static.
    let _ = unsafe { core::ptr::read_volatile(core::ptr::addr_of!(DIMENSION_MARK)) };
}

/// Why a valid blob cannot run on this image, if it cannot
/// (`deploy::build::unrunnable`, the rule its updates apply too).
fn unrunnable(blob: &ValidBlob) -> Option<&'static str> {
    flocktune_firmware::deploy::build::unrunnable(blob)
}

/// Prints the "no valid gains" line for a blob this image cannot run.
#[inline(never)]
fn refuse(uart: &mut Link, why: &str) {
    // Through `write_str`: a `&str` argument would link `Formatter::pad`.
    let _ = uart.write_str("flocktune-image: no valid gains (");
    let _ = uart.write_str(why);
    let _ = uart.write_str("); commanding zero acceleration\n");
}

/// The answer to bytes that are not a valid frame.
#[cfg(feature = "signed-updates")]
fn bad_frame() -> RobotFrame {
    RobotFrame::Control(ImageResponder::bad_frame())
}

/// The full image's answer to a frame's bytes: read in place
/// (`link::decode_view`), then the robot's answer.
#[cfg(feature = "signed-updates")]
#[inline(never)]
fn answer_decoded(robot: &mut robot::ImageRobot, bytes: &mut [u8]) -> RobotFrame {
    match link::decode_view(bytes) {
        Ok(view) => robot.handle_view(&view),
        Err(_) => bad_frame(),
    }
}

/// The controller-only image's answer to a frame's bytes: read in place
/// (`link::decode_view`, a few hundred bytes of stack instead of about
/// 5 KiB), a sense frame answered by `responder`, an update step refused
/// (no keys), encoded without the update replies' serializer.
#[cfg(not(feature = "signed-updates"))]
#[inline(never)]
fn answer_viewed(responder: &mut ImageResponder, bytes: &mut [u8]) -> link::ControllerAnswer {
    use flocktune_firmware::link::{ControllerAnswer, HostView};
    match link::decode_view(bytes) {
        Ok(HostView::Sense(view)) => ControllerAnswer::Control(responder.respond_view(&view)),
        Ok(HostView::Update { id, .. }) => ControllerAnswer::NoKeys { id },
        Err(_) => ControllerAnswer::Control(ImageResponder::bad_frame()),
    }
}

#[entry]
fn main() -> ! {
    if cfg!(feature = "measure-stack") {
        #[cfg(feature = "measure-stack")]
        measure::run();
    }
    keep_marks();
    let mut uart = take_link();
    #[cfg(feature = "signed-updates")]
    {
        robot::boot_and_serve(&mut uart)
    }
    #[cfg(not(feature = "signed-updates"))]
    {
        controller::boot_and_serve(&mut uart)
    }
}

/// Answers every frame received on the UART, forever: `answer` decodes
/// each frame's bytes and gives the reply, `bad` the reply to bytes that
/// are no frame, and `encode` frames a reply.
fn serve<R>(
    uart: &mut Link,
    mut answer: impl FnMut(&mut [u8]) -> R,
    bad: fn() -> R,
    encode: fn(&R, &mut [u8], &mut [u8]) -> Result<usize, link::LinkError>,
) -> ! {
    let mut reader: FrameReader<MAX_HOST_WIRE> = FrameReader::new();
    let mut scratch = [0u8; ROBOT_SCRATCH];
    let mut wire = [0u8; MAX_ROBOT_WIRE];
    loop {
        let byte = uart.read_byte();
        let Some(received) = reader.push(byte) else { continue };
        let reply = match received {
            Ok(bytes) => answer(bytes),
            Err(_) => bad(),
        };
        if let Ok(len) = encode(&reply, &mut scratch, &mut wire) {
            for &b in &wire[..len] {
                uart.write_byte(b);
            }
        }
    }
}

/// The full image: keys, signed blobs in two slots, updates over the link.
#[cfg(feature = "signed-updates")]
mod robot {
    use super::{flash, link, refuse, serve, unrunnable, Link, Write, NEIGHBOURS, OBSTACLES, SLOT_LEN};
    use cortex_m_semihosting::debug::{self, EXIT_FAILURE};
    use flocktune_firmware::deploy::boot::NoGainsLine;
    use flocktune_firmware::deploy::slots::Slots;
    use flocktune_firmware::deploy::trust::{MAX_KEY_STORE_LEN, MAX_SIGNED_LEN};
    use flocktune_firmware::link::service::Robot;

    /// The robot this image is: its slots, keys and responder.
    pub(crate) type ImageRobot = Robot<flash::SlotFlash, NEIGHBOURS, OBSTACLES>;

    /// Size of a flash sector that holds trusted keys.
    const KEYS_LEN: usize = 4096;

    // The largest signed blob is read from the slot's start and the largest
    // key store from the key sector's; each must fit, with room for formats
    // to come.
    const _: () = assert!(MAX_SIGNED_LEN <= SLOT_LEN / 4);
    const _: () = assert!(MAX_KEY_STORE_LEN <= KEYS_LEN / 4);

    /// Gain slot B: erased in a fresh or freshly flashed image; an update may
    /// write it. Written only through [`flash::SlotFlash`].
    #[link_section = ".gain_slot_b"]
    #[used]
    static mut GAIN_SLOT_B: [u8; SLOT_LEN] = [0xFF; SLOT_LEN];

    // The slots and the key sectors are the four sectors SlotFlash covers.
    const _: () = assert!(SLOT_LEN == flash::SECTOR && KEYS_LEN == flash::SECTOR);

    /// Key sector A: erased flash (0xFF, no keys) in a fresh image;
    /// `flocktune flash --trust` writes a key store into it (and erases
    /// key sector B). Written only through [`flash::SlotFlash`].
    #[link_section = ".trusted_keys"]
    #[used]
    static mut TRUSTED_KEYS: [u8; KEYS_LEN] = [0xFF; KEYS_LEN];

    /// Key sector B: erased until a rotation over the link writes a key set
    /// into it. Written only through [`flash::SlotFlash`].
    #[link_section = ".trusted_keys_b"]
    #[used]
    static mut TRUSTED_KEYS_B: [u8; KEYS_LEN] = [0xFF; KEYS_LEN];

    /// Boots on the newest valid key set and slot and serves the robot's link.
    pub(crate) fn boot_and_serve(uart: &mut Link) -> ! {
        // Keep the sector statics (SlotFlash reaches them through the linker's range).
        let _ = (
            core::ptr::addr_of!(super::GAIN_SLOT_A),
            core::ptr::addr_of!(GAIN_SLOT_B),
            core::ptr::addr_of!(TRUSTED_KEYS),
            core::ptr::addr_of!(TRUSTED_KEYS_B),
        );
        // SAFETY: the only instance; nothing else writes the sectors.
        let device = unsafe { flash::take() };
        // Built once here, where it then serves the link, and booted in place.
        let mut robot = match Slots::new(device, flash::LAYOUT) {
            Ok(slots) => ImageRobot::unbooted(slots),
            Err(_) => halt(uart),
        };
        if robot.boot_in_place().is_err() {
            halt(uart);
        }
        match (robot.boot_line(), robot.running().and_then(|(_, o)| unrunnable(&o.blob))) {
            (Ok(_), Some(why)) => refuse(uart, why),
            (Ok(line), None) => {
                let _ = writeln!(uart, "{line}");
            }
            (Err(reason), _) => {
                let _ = writeln!(uart, "{}", NoGainsLine(reason));
            }
        }
        serve(uart, |bytes| super::answer_decoded(&mut robot, bytes), super::bad_frame, link::encode)
    }

    /// Says the slots cannot be read and stops: the layout is fixed at
    /// build time, so a flash error reading it is fatal.
    fn halt(uart: &mut Link) -> ! {
        let _ = writeln!(uart, "flocktune-image: gain slots unreadable; halting");
        debug::exit(EXIT_FAILURE);
        loop {
            cortex_m::asm::wfi();
        }
    }
}

/// The controller alone: a plain gain blob from slot A, no keys, no
/// updates.
#[cfg(not(feature = "signed-updates"))]
mod controller {
    use super::{link, refuse, serve, unrunnable, ImageResponder, Link, Write, GAIN_SLOT_A};
    use flocktune_firmware::deploy::blob::{self, MAX_BLOB_LEN};
    use flocktune_firmware::deploy::boot::BootLine;
    use flocktune_firmware::deploy::trust::Signer;
    use flocktune_firmware::TargetTerm;

    /// The blob in slot A: its first `MAX_BLOB_LEN` bytes (volatile
    /// reads: the compiler cannot assume the erased contents it was built
    /// with), cut to the length its header states (the rest of the sector
    /// is erased flash).
    fn read_slot(buf: &mut [u8; MAX_BLOB_LEN]) -> &[u8] {
        let base = core::ptr::addr_of!(GAIN_SLOT_A).cast::<u8>();
        for (i, b) in buf.iter_mut().enumerate() {
            // SAFETY: in bounds, MAX_BLOB_LEN < SLOT_LEN; a read of a static.
            *b = unsafe { core::ptr::read_volatile(base.add(i)) };
        }
        let len = flocktune_firmware::deploy::trust::stored_len(buf).min(MAX_BLOB_LEN);
        &buf[..len]
    }

    /// Boots on slot A's blob and answers sense frames.
    pub(crate) fn boot_and_serve(uart: &mut Link) -> ! {
        let mut buf = [0u8; MAX_BLOB_LEN];
        let mut responder = match blob::decode(read_slot(&mut buf)) {
            Ok(valid) => match unrunnable(&valid) {
                Some(why) => {
                    refuse(uart, why);
                    ImageResponder::new(None, None)
                }
                None => {
                    let line = BootLine::running(&valid, Signer::Unsigned, &super::POLICY);
                    let _ = line.write_to(uart).and_then(|()| uart.write_str("\n"));
                    ImageResponder::new(Some(valid.law(TargetTerm::Linear)), None)
                }
            },
            Err(e) => {
                // A fixed phrase: the numbers would link the formatting of every error.
                refuse(uart, e.reason());
                ImageResponder::new(None, None)
            }
        };
        serve(
            uart,
            |bytes| super::answer_viewed(&mut responder, bytes),
            || link::ControllerAnswer::Control(ImageResponder::bad_frame()),
            link::encode_controller_answer,
        )
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    debug::exit(EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
