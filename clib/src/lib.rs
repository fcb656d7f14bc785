//! The flocktune controller and its safety filter as a C library.
//!
//! A robot whose firmware is written in C (a FreeRTOS task, a ChibiOS
//! thread, a Zephyr or PX4 module) links `libflocktune_c.a` and includes
//! `include/flocktune.h`, which cbindgen generates from this crate (a test
//! fails when the checked-in header is stale). The library runs the same
//! code as the Rust firmware image: [`flocktune_firmware::link::hil::Responder`]
//! for the step (controller, safety filter, the robot's recall of its
//! commands), [`flocktune_firmware::deploy::trust::open`] for the gain
//! blob (plain, or signed and checked against the robot's trusted keys),
//! [`flocktune_firmware::deploy::build::unrunnable`] for gains the
//! library cannot run, and the firmware's boot line.
//!
//! Memory is the caller's: [`flocktune_keys`], [`flocktune_gains`] and
//! [`flocktune_robot`] are opaque structs whose sizes the header names
//! ([`FLOCKTUNE_KEYS_WORDS`], [`FLOCKTUNE_GAINS_WORDS`],
//! [`FLOCKTUNE_ROBOT_WORDS`] 64-bit words), declared statically or on the
//! caller's stack. Nothing allocates, and no function panics: every
//! pointer is checked for null, every struct for having been initialised
//! by its own function, and every defect is a [`flocktune_status`] code
//! (with its message written into a buffer the caller may pass).
//!
//! A control period, as a robot runs it (`docs/c-library.md` has a whole
//! control loop):
//!
//! ```text
//! flocktune_begin(&robot, own_q, own_p);
//! for each neighbour sensed: flocktune_offer_neighbour(&robot, q, p, NULL);
//! for each obstacle sensed: flocktune_offer_sphere(&robot, centre, radius);
//! flocktune_compute(&robot, target_q, target_p, &command);
//! actuate(command.u);
//! ```
//!
//! Vectors are `float[3]` in every dimension; in 2-D the third component
//! is ignored.
#![no_std]
#![deny(missing_docs)]
// The C names the header declares (`flocktune_robot`, ...).
#![allow(non_camel_case_types)]

// On a hosted target the library is linked into a program with Rust's
// standard library (its panic handler, never reached); on a bare-metal
// one it brings its own.
#[cfg(not(target_os = "none"))]
extern crate std;

#[cfg(target_os = "none")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {
        core::hint::spin_loop();
    }
}

mod status;

pub use status::{
    flocktune_command_status, flocktune_command_status_name, flocktune_status, flocktune_status_name,
};

use core::fmt::Write as _;
use core::mem::{align_of, size_of, MaybeUninit};
use flocktune_firmware::deploy::blob::ValidBlob;
use flocktune_firmware::deploy::boot::{self, BootLine};
use flocktune_firmware::deploy::build::unrunnable;
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::trust::{self, Signer, TrustedKeys};
use flocktune_firmware::link::hil::{StepError, Stepwise};
use flocktune_firmware::Sensed;
use flocktune_shared::frame::{ControlStatus, ObstacleFrame, SentStateFrame, StateFrame};
use status::{key_store_status, trust_status};

/// Neighbours the controller holds in a step; of more offered, the nearest
/// are kept and the rest counted (`flocktune_command::dropped_neighbours`).
#[cfg(not(feature = "capacity-32-8"))]
pub const FLOCKTUNE_NEIGHBOURS: usize = 64;
/// Neighbours the controller holds in a step (the library built with
/// feature `capacity-32-8`; define `FLOCKTUNE_CAPACITY_32_8` before
/// including the header to use it).
#[cfg(feature = "capacity-32-8")]
pub const FLOCKTUNE_NEIGHBOURS: usize = 32;
/// Obstacles the controller holds in a step (the nearest kept, as for
/// neighbours).
pub const FLOCKTUNE_OBSTACLES: usize = 8;
/// The size of a `flocktune_keys`, in 64-bit words.
pub const FLOCKTUNE_KEYS_WORDS: usize = 22;
/// The size of a `flocktune_gains`, in 64-bit words.
pub const FLOCKTUNE_GAINS_WORDS: usize = 72;
/// The size of a `flocktune_robot`, in 64-bit words.
#[cfg(not(feature = "capacity-32-8"))]
pub const FLOCKTUNE_ROBOT_WORDS: usize = 486;
/// The size of a `flocktune_robot`, in 64-bit words (capacity 32/8).
#[cfg(feature = "capacity-32-8")]
pub const FLOCKTUNE_ROBOT_WORDS: usize = 306;
/// Bytes of a boot line buffer that hold any boot line
/// (`flocktune_gains_describe`).
pub const FLOCKTUNE_LINE_LEN: usize = 512;

/// The robot of the library's capacities.
type Robot = Stepwise<FLOCKTUNE_NEIGHBOURS, FLOCKTUNE_OBSTACLES>;

/// The keys a robot trusts, read from a key store
/// (`flocktune_keys_read`). Opaque; the caller's memory.
#[repr(C)]
pub struct flocktune_keys {
    opaque: [u64; FLOCKTUNE_KEYS_WORDS],
}

/// A checked gain blob (`flocktune_gains_open`). Opaque; the caller's
/// memory.
#[repr(C)]
pub struct flocktune_gains {
    opaque: [u64; FLOCKTUNE_GAINS_WORDS],
}

/// One robot's controller, safety filter and recall of its commands
/// (`flocktune_robot_init`). Opaque; the caller's memory.
#[repr(C)]
pub struct flocktune_robot {
    opaque: [u64; FLOCKTUNE_ROBOT_WORDS],
}

/// The command of one step (`flocktune_compute`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct flocktune_command {
    /// The commanded acceleration u_i (zero where `status` says it could
    /// not be computed; in 2-D, `u[2]` is zero).
    pub u: [f32; 3],
    /// How it was computed.
    pub status: flocktune_command_status,
    /// Neighbours in range that did not fit the controller this step.
    pub dropped_neighbours: u16,
    /// Obstacles in range that did not fit the controller this step.
    pub dropped_obstacles: u16,
}

/// What a `flocktune_keys` holds: a tag, then the keys.
#[repr(C)]
struct KeysCell {
    tag: u64,
    keys: TrustedKeys,
}

/// What a `flocktune_gains` holds: a tag, then the blob and its signer.
#[repr(C)]
struct GainsCell {
    tag: u64,
    blob: ValidBlob,
    signer: Signer,
}

/// What a `flocktune_robot` holds: a tag, then the robot.
#[repr(C)]
struct RobotCell {
    tag: u64,
    robot: Robot,
}

// What each struct is tagged with once its function initialised it.
const KEYS_TAG: u64 = u64::from_le_bytes(*b"FTKEYS01");
const GAINS_TAG: u64 = u64::from_le_bytes(*b"FTGAIN01");
const ROBOT_TAG: u64 = u64::from_le_bytes(*b"FTROBO01");

// The header's sizes hold what the library keeps in them.
const _: () =
    assert!(size_of::<KeysCell>() <= 8 * FLOCKTUNE_KEYS_WORDS && align_of::<KeysCell>() <= align_of::<u64>());
const _: () = assert!(
    size_of::<GainsCell>() <= 8 * FLOCKTUNE_GAINS_WORDS && align_of::<GainsCell>() <= align_of::<u64>()
);
const _: () = assert!(
    size_of::<RobotCell>() <= 8 * FLOCKTUNE_ROBOT_WORDS && align_of::<RobotCell>() <= align_of::<u64>()
);
// ... and no more, on the 64-bit hosts where the header is generated (a
// 32-bit target's structs are no larger).
#[cfg(target_pointer_width = "64")]
const _: () = assert!(
    size_of::<KeysCell>().div_ceil(8) == FLOCKTUNE_KEYS_WORDS
        && size_of::<GainsCell>().div_ceil(8) == FLOCKTUNE_GAINS_WORDS
        && size_of::<RobotCell>().div_ceil(8) == FLOCKTUNE_ROBOT_WORDS
);

/// The struct behind `ptr`, if it is not null and its function
/// initialised it.
///
/// # Safety
/// `ptr` is null or points to a `Storage` the caller owns, of which `Cell`
/// (tag first) fits the start (asserted above).
unsafe fn cell<'a, Storage, Cell>(ptr: *const Storage, tag: u64) -> Result<&'a Cell, flocktune_status> {
    if ptr.is_null() {
        return Err(flocktune_status::FLOCKTUNE_NULL_POINTER);
    }
    // The tag is a plain word at the start of the caller's storage.
    if unsafe { ptr.cast::<u64>().read() } != tag {
        return Err(flocktune_status::FLOCKTUNE_NOT_INITIALISED);
    }
    Ok(unsafe { &*ptr.cast::<Cell>() })
}

/// `cell`, mutable.
///
/// # Safety
/// As `cell`, and nothing else refers to the storage.
unsafe fn cell_mut<'a, Storage, Cell>(ptr: *mut Storage, tag: u64) -> Result<&'a mut Cell, flocktune_status> {
    unsafe { cell::<Storage, Cell>(ptr, tag)? };
    Ok(unsafe { &mut *ptr.cast::<Cell>() })
}

/// Writes `value` into the caller's storage behind `ptr` (not null) and
/// tags it.
///
/// # Safety
/// `ptr` points to a `Storage` the caller owns, of which `Cell` fits the
/// start.
unsafe fn install<Storage, Cell>(ptr: *mut Storage, value: Cell) {
    unsafe { ptr.cast::<MaybeUninit<Cell>>().write(MaybeUninit::new(value)) };
}

/// Clears the tag of the storage behind `ptr` (not null): what an
/// initialisation that failed leaves, so that no stale struct is used.
///
/// # Safety
/// `ptr` points to storage of at least 8 bytes, 8-aligned, the caller owns.
unsafe fn untag<Storage>(ptr: *mut Storage) {
    unsafe { ptr.cast::<u64>().write(0) };
}

/// The `len` bytes at `ptr` (none where `len` is 0).
///
/// # Safety
/// `ptr` is null or points to `len` readable bytes.
unsafe fn bytes<'a>(ptr: *const u8, len: usize) -> Result<&'a [u8], flocktune_status> {
    match (ptr.is_null(), len) {
        (_, 0) => Ok(&[]),
        (true, _) => Err(flocktune_status::FLOCKTUNE_NULL_POINTER),
        // No object is that large.
        (false, n) if n > isize::MAX as usize => Err(flocktune_status::FLOCKTUNE_BAD_LENGTH),
        (false, _) => Ok(unsafe { core::slice::from_raw_parts(ptr, len) }),
    }
}

/// The three floats at `ptr`.
///
/// # Safety
/// `ptr` is null or points to three readable floats.
unsafe fn vector(ptr: *const f32) -> Result<[f32; 3], flocktune_status> {
    if ptr.is_null() {
        return Err(flocktune_status::FLOCKTUNE_NULL_POINTER);
    }
    Ok(unsafe { ptr.cast::<[f32; 3]>().read_unaligned() })
}

/// A message buffer of the caller's: `len` bytes at `ptr`, or none.
struct Message<'a> {
    out: &'a mut [u8],
    at: usize,
    /// Whether text was dropped for want of room.
    cut: bool,
}

impl<'a> Message<'a> {
    /// The buffer of `len` bytes at `ptr` (none where it is null or `len`
    /// is 0), emptied.
    ///
    /// # Safety
    /// `ptr` is null or points to `len` writable bytes, which nothing else
    /// refers to while the message lives.
    unsafe fn new(ptr: *mut core::ffi::c_char, len: usize) -> Self {
        // No object is larger than isize::MAX bytes: such a length is no buffer.
        let out: &mut [u8] = if ptr.is_null() || len == 0 || len > isize::MAX as usize {
            &mut []
        } else {
            unsafe { core::slice::from_raw_parts_mut(ptr.cast(), len) }
        };
        if let Some(first) = out.first_mut() {
            *first = 0;
        }
        Self { out, at: 0, cut: false }
    }

    /// Writes `what` as the message, cut to the buffer, NUL-terminated.
    fn say(mut self, what: impl core::fmt::Display) {
        let _ = write!(self, "{what}");
    }
}

impl core::fmt::Write for Message<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        // Room for the text and its terminating NUL.
        let room = self.out.len().saturating_sub(self.at + 1);
        let n = s.len().min(room);
        self.out[self.at..self.at + n].copy_from_slice(&s.as_bytes()[..n]);
        self.at += n;
        self.cut |= n < s.len();
        if let Some(end) = self.out.get_mut(self.at) {
            *end = 0;
        }
        Ok(())
    }
}

/// Text written on to `out` but for its first `skip` bytes.
struct Skipping<'a, W> {
    skip: usize,
    out: &'a mut W,
}

impl<W: core::fmt::Write> core::fmt::Write for Skipping<'_, W> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let n = self.skip.min(s.len());
        self.skip -= n;
        // `skip` is the length of an ASCII prefix, so `n` is a boundary.
        self.out.write_str(s.get(n..).unwrap_or(""))
    }
}

/// Reads a key store (the bytes `flocktune` writes into an image's key
/// sector) into `keys`: the Ed25519 keys the robot trusts, their fleet and
/// the policy updates are held to.
///
/// `FLOCKTUNE_NO_KEYS` where the store is erased flash; a key store code
/// naming its first defect otherwise, its message in `message` (up to
/// `message_len` bytes with the NUL; `message` may be null).
///
/// # Safety
/// `keys` is null or points to a `flocktune_keys`; `store` is null or
/// points to `len` bytes; `message` is null or points to `message_len`
/// writable bytes that overlap neither.
#[no_mangle]
pub unsafe extern "C" fn flocktune_keys_read(
    keys: *mut flocktune_keys,
    store: *const u8,
    len: usize,
    message: *mut core::ffi::c_char,
    message_len: usize,
) -> flocktune_status {
    let message = unsafe { Message::new(message, message_len) };
    if keys.is_null() {
        return flocktune_status::FLOCKTUNE_NULL_POINTER;
    }
    unsafe { untag(keys) };
    let store = match unsafe { bytes(store, len) } {
        Ok(s) => s,
        Err(e) => return e,
    };
    match TrustedKeys::read(store) {
        Ok(Some(read)) => {
            unsafe { install(keys, KeysCell { tag: KEYS_TAG, keys: read }) };
            flocktune_status::FLOCKTUNE_OK
        }
        Ok(None) => {
            message.say("the key store is erased: no keys");
            flocktune_status::FLOCKTUNE_NO_KEYS
        }
        Err(e) => {
            let status = key_store_status(&e);
            message.say(e);
            status
        }
    }
}

/// Checks a gain blob (its exact bytes: trailing ones are refused) and
/// keeps a copy in `gains`.
///
/// With `keys` (a `flocktune_keys` read by `flocktune_keys_read`), only
/// a signed blob whose signature one of them verifies, signed for their
/// fleet, gets through, and nothing in it is decoded before its signature
/// is checked, as the firmware image boots; with `keys` null, only a plain
/// blob (a signed one is refused, undecoded: `FLOCKTUNE_SIGNED_WITHOUT_KEYS`).
/// Every other defect has its own code, its message in `message` (may be
/// null). This is the check of gains a robot boots on, not of an update:
/// whether new gains may replace running ones (the certificate policy, the
/// same flock and robot, a higher sequence number) is the caller's to
/// decide. A refused blob leaves `gains` uninitialised: open an update
/// into a struct of its own, not the one the robot runs.
///
/// # Safety
/// `gains` is null or points to a `flocktune_gains`; `blob` is null or
/// points to `len` bytes; `keys` is null or points to a `flocktune_keys`;
/// `message` is null or points to `message_len` writable bytes that
/// overlap none of the others.
#[no_mangle]
pub unsafe extern "C" fn flocktune_gains_open(
    gains: *mut flocktune_gains,
    blob: *const u8,
    len: usize,
    keys: *const flocktune_keys,
    message: *mut core::ffi::c_char,
    message_len: usize,
) -> flocktune_status {
    let message = unsafe { Message::new(message, message_len) };
    if gains.is_null() {
        return flocktune_status::FLOCKTUNE_NULL_POINTER;
    }
    unsafe { untag(gains) };
    let blob = match unsafe { bytes(blob, len) } {
        Ok(b) => b,
        Err(e) => return e,
    };
    let keys = if keys.is_null() {
        None
    } else {
        match unsafe { cell::<flocktune_keys, KeysCell>(keys, KEYS_TAG) } {
            Ok(k) => Some(&k.keys),
            Err(e) => return e,
        }
    };
    if keys.is_none() && blob.starts_with(&trust::SIGNED_MAGIC) {
        // Nothing in a signed blob is decoded before its signature is checked.
        message.say("a signed blob: pass the robot's trusted keys to check its signature");
        return flocktune_status::FLOCKTUNE_SIGNED_WITHOUT_KEYS;
    }
    match trust::open(blob, keys) {
        Ok(opened) => {
            unsafe { install(gains, GainsCell { tag: GAINS_TAG, blob: opened.blob, signer: opened.signer }) };
            flocktune_status::FLOCKTUNE_OK
        }
        Err(e) => {
            let status = trust_status(&e);
            message.say(e);
            status
        }
    }
}

/// Writes the boot line the firmware image prints for `gains` (without
/// the image's name before it) into `line`
/// (up to `line_len` bytes with the NUL; `FLOCKTUNE_LINE_LEN` hold any):
/// the flock, the filter, the certificate as the policy of `keys` judges
/// it (or the default policy where `keys` is null), its risk bound and its
/// signer. `FLOCKTUNE_LINE_TOO_SHORT` where it was cut.
///
/// # Safety
/// `gains` is null or points to a `flocktune_gains`; `keys` is null or
/// points to a `flocktune_keys`; `line` points to `line_len` writable
/// bytes (it is null only with `line_len` 0) that overlap neither.
#[no_mangle]
pub unsafe extern "C" fn flocktune_gains_describe(
    gains: *const flocktune_gains,
    keys: *const flocktune_keys,
    line: *mut core::ffi::c_char,
    line_len: usize,
) -> flocktune_status {
    let mut out = unsafe { Message::new(line, line_len) };
    let gains = match unsafe { cell::<flocktune_gains, GainsCell>(gains, GAINS_TAG) } {
        Ok(g) => g,
        Err(e) => return e,
    };
    let policy = if keys.is_null() {
        GainPolicy::DEFAULT
    } else {
        match unsafe { cell::<flocktune_keys, KeysCell>(keys, KEYS_TAG) } {
            Ok(k) => k.keys.policy(),
            Err(e) => return e,
        }
    };
    // The image's line, less the image's name before it.
    let _ = BootLine::running(&gains.blob, gains.signer, &policy)
        .write_to(&mut Skipping { skip: boot::SOURCE.len(), out: &mut out });
    if out.cut {
        return flocktune_status::FLOCKTUNE_LINE_TOO_SHORT;
    }
    flocktune_status::FLOCKTUNE_OK
}

/// Readies `robot` to run `gains`: the controller for their flock's
/// dimension, the safety filter they were verified with (if any), and a
/// fresh recall of its commands. `FLOCKTUNE_UNRUNNABLE_GAINS` (its reason
/// in `message`) for gains the library cannot run: barriers that remember
/// lost messages by neighbour identity (rule S13), which it does not take.
///
/// # Safety
/// `robot` is null or points to a `flocktune_robot`; `gains` is null or
/// points to a `flocktune_gains`; `message` is null or points to
/// `message_len` writable bytes that overlap neither.
#[cfg(not(feature = "capacity-32-8"))]
#[no_mangle]
pub unsafe extern "C" fn flocktune_robot_init(
    robot: *mut flocktune_robot,
    gains: *const flocktune_gains,
    message: *mut core::ffi::c_char,
    message_len: usize,
) -> flocktune_status {
    unsafe { robot_init(robot, gains, message, message_len) }
}

/// `flocktune_robot_init` of the library built at capacity 32/8, under a
/// name of its own: the header maps `flocktune_robot_init` onto it where
/// `FLOCKTUNE_CAPACITY_32_8` is defined, so that a program whose header
/// and library disagree on the size of a `flocktune_robot` does not link.
///
/// # Safety
/// As `flocktune_robot_init`.
#[cfg(feature = "capacity-32-8")]
#[export_name = "flocktune_robot_init_32_8"]
pub unsafe extern "C" fn flocktune_robot_init(
    robot: *mut flocktune_robot,
    gains: *const flocktune_gains,
    message: *mut core::ffi::c_char,
    message_len: usize,
) -> flocktune_status {
    unsafe { robot_init(robot, gains, message, message_len) }
}

/// `flocktune_robot_init`, under either name.
///
/// # Safety
/// As `flocktune_robot_init`.
unsafe fn robot_init(
    robot: *mut flocktune_robot,
    gains: *const flocktune_gains,
    message: *mut core::ffi::c_char,
    message_len: usize,
) -> flocktune_status {
    let message = unsafe { Message::new(message, message_len) };
    if robot.is_null() {
        return flocktune_status::FLOCKTUNE_NULL_POINTER;
    }
    unsafe { untag(robot) };
    let gains = match unsafe { cell::<flocktune_gains, GainsCell>(gains, GAINS_TAG) } {
        Ok(g) => g,
        Err(e) => return e,
    };
    if let Some(why) = unrunnable(&gains.blob) {
        message.say(why);
        return flocktune_status::FLOCKTUNE_UNRUNNABLE_GAINS;
    }
    // Built in the caller's storage, not on the stack (kilobytes): an
    // idle robot written there, then configured in place, the tag last.
    let cell = robot.cast::<RobotCell>();
    unsafe {
        Robot::init(&mut *core::ptr::addr_of_mut!((*cell).robot).cast::<MaybeUninit<Robot>>())
            .configure(&gains.blob);
        core::ptr::addr_of_mut!((*cell).tag).write(ROBOT_TAG);
    }
    flocktune_status::FLOCKTUNE_OK
}

/// Begins a control period: the robot's own position `q` and velocity `p`
/// (three floats each) as it sensed them. Then offer what it senses, and
/// compute (`flocktune_compute`).
///
/// # Safety
/// `robot` is null or points to a `flocktune_robot`; `q` and `p` are null
/// or point to three floats each.
#[no_mangle]
pub unsafe extern "C" fn flocktune_begin(
    robot: *mut flocktune_robot,
    q: *const f32,
    p: *const f32,
) -> flocktune_status {
    let robot = match unsafe { cell_mut::<flocktune_robot, RobotCell>(robot, ROBOT_TAG) } {
        Ok(r) => r,
        Err(e) => return e,
    };
    let own = match unsafe { (vector(q), vector(p)) } {
        (Ok(q), Ok(p)) => StateFrame { q, p },
        (Err(e), _) | (_, Err(e)) => {
            // No period begun: the last one's offers are not taken for this one's.
            robot.robot.abandon();
            return e;
        }
    };
    match robot.robot.begin(&own) {
        Ok(()) => flocktune_status::FLOCKTUNE_OK,
        Err(e) => flocktune_status::of_step(e),
    }
}

/// What an offer's outcome is reported as.
fn sensed(outcome: Result<Sensed, StepError>) -> flocktune_status {
    match outcome {
        Ok(Sensed::Kept) => flocktune_status::FLOCKTUNE_OK,
        Ok(Sensed::OutOfRange) => flocktune_status::FLOCKTUNE_OUT_OF_RANGE,
        Ok(Sensed::NotFinite) => flocktune_status::FLOCKTUNE_NOT_FINITE,
        Err(e) => flocktune_status::of_step(e),
    }
}

/// The robot behind `robot`.
///
/// # Safety
/// As `cell_mut`.
unsafe fn robot_at<'a>(robot: *mut flocktune_robot) -> Result<&'a mut Robot, flocktune_status> {
    Ok(&mut unsafe { cell_mut::<flocktune_robot, RobotCell>(robot, ROBOT_TAG)? }.robot)
}

/// Offers the period begun a neighbour's position `q` and velocity `p`,
/// and the acceleration it sent with them (`sent`, three floats; null
/// where it sent none: rule S15). `FLOCKTUNE_OK` where the controller
/// keeps it (a nearer one may displace it later), `FLOCKTUNE_OUT_OF_RANGE`
/// where it is beyond the sensing range, `FLOCKTUNE_NOT_FINITE` where its
/// state or what it sent is not finite (the period's command is then zero,
/// or, under gains with the braking check, rules S14 and S15, braking).
///
/// # Safety
/// `robot` is null or points to a `flocktune_robot`; `q` and `p` are null
/// or point to three floats each; `sent` is null or points to three floats.
#[no_mangle]
pub unsafe extern "C" fn flocktune_offer_neighbour(
    robot: *mut flocktune_robot,
    q: *const f32,
    p: *const f32,
    sent: *const f32,
) -> flocktune_status {
    let robot = match unsafe { robot_at(robot) } {
        Ok(r) => r,
        Err(e) => return e,
    };
    let state = match unsafe { (vector(q), vector(p)) } {
        (Ok(q), Ok(p)) => StateFrame { q, p },
        (Err(e), _) | (_, Err(e)) => return e,
    };
    let sent = if sent.is_null() { None } else { unsafe { vector(sent) }.ok() };
    sensed(robot.offer_neighbour(&SentStateFrame { state, sent }))
}

/// Offers the period begun an obstacle: a circle (2-D) or sphere (3-D)
/// with `centre` (three floats) and `radius`. Outcomes as for neighbours.
///
/// # Safety
/// `robot` is null or points to a `flocktune_robot`; `centre` is null or
/// points to three floats.
#[no_mangle]
pub unsafe extern "C" fn flocktune_offer_sphere(
    robot: *mut flocktune_robot,
    centre: *const f32,
    radius: f32,
) -> flocktune_status {
    let robot = match unsafe { robot_at(robot) } {
        Ok(r) => r,
        Err(e) => return e,
    };
    let centre = match unsafe { vector(centre) } {
        Ok(c) => c,
        Err(e) => return e,
    };
    sensed(robot.offer_obstacle(&ObstacleFrame::Sphere { centre, radius }))
}

/// Offers the period begun an obstacle: a wall (a line in 2-D, a plane in
/// 3-D) through `point` with `normal` (three floats each; the normal need
/// not be of unit length, but one longer than about 1.8e19 or shorter
/// than about 1.1e-19, whose squared length f32 cannot hold exactly, is
/// no wall: `FLOCKTUNE_OUT_OF_RANGE`). Outcomes as for neighbours.
///
/// # Safety
/// `robot` is null or points to a `flocktune_robot`; `point` and `normal`
/// are null or point to three floats each.
#[no_mangle]
pub unsafe extern "C" fn flocktune_offer_wall(
    robot: *mut flocktune_robot,
    point: *const f32,
    normal: *const f32,
) -> flocktune_status {
    let robot = match unsafe { robot_at(robot) } {
        Ok(r) => r,
        Err(e) => return e,
    };
    let (point, normal) = match unsafe { (vector(point), vector(normal)) } {
        (Ok(a), Ok(n)) => (a, n),
        (Err(e), _) | (_, Err(e)) => return e,
    };
    sensed(robot.offer_obstacle(&ObstacleFrame::Wall { point, normal }))
}

/// Ends the period begun: the command u_i towards the target at `q` with
/// velocity `p` (three floats each), through the safety filter where the
/// gains run one, written into `command`. The robot takes it to be applied
/// over the period (the filter's recall, rule S9). `FLOCKTUNE_OK` with the
/// command's own status in `command->status`; nothing is written on an
/// error.
///
/// # Safety
/// `robot` is null or points to a `flocktune_robot`; `q` and `p` are null
/// or point to three floats each; `command` is null or points to a
/// `flocktune_command`.
#[no_mangle]
pub unsafe extern "C" fn flocktune_compute(
    robot: *mut flocktune_robot,
    q: *const f32,
    p: *const f32,
    command: *mut flocktune_command,
) -> flocktune_status {
    let robot = match unsafe { robot_at(robot) } {
        Ok(r) => r,
        Err(e) => return e,
    };
    let target = match unsafe { (vector(q), vector(p)) } {
        (Ok(q), Ok(p)) => StateFrame { q, p },
        (Err(e), _) | (_, Err(e)) => return e,
    };
    if command.is_null() {
        return flocktune_status::FLOCKTUNE_NULL_POINTER;
    }
    let answer = match robot.conclude(&target) {
        Ok(a) => a,
        Err(e) => return flocktune_status::of_step(e),
    };
    let Some(status) = flocktune_command_status::of(answer.status) else {
        return flocktune_status::of_step(StepError::Unanswered(answer.status));
    };
    let out = flocktune_command {
        u: answer.u,
        status,
        dropped_neighbours: answer.dropped_neighbours,
        dropped_obstacles: answer.dropped_obstacles,
    };
    unsafe { command.write_unaligned(out) };
    flocktune_status::FLOCKTUNE_OK
}

impl flocktune_status {
    /// The code for a step that could not go on.
    fn of_step(e: StepError) -> Self {
        match e {
            StepError::NotBegun => Self::FLOCKTUNE_NOT_BEGUN,
            StepError::Unanswered(ControlStatus::BadDimension) => Self::FLOCKTUNE_BAD_DIMENSION,
            StepError::Unanswered(ControlStatus::NoGains) => Self::FLOCKTUNE_NO_GAINS,
            _ => Self::FLOCKTUNE_STEP_REFUSED,
        }
    }
}

impl flocktune_command_status {
    /// The command status of an answer's, if it carries a command.
    fn of(status: ControlStatus) -> Option<Self> {
        Some(match status {
            ControlStatus::Ok => Self::FLOCKTUNE_COMPUTED,
            ControlStatus::Filtered => Self::FLOCKTUNE_FILTERED,
            ControlStatus::Braking => Self::FLOCKTUNE_BRAKING,
            ControlStatus::NonFiniteInput => Self::FLOCKTUNE_NON_FINITE_INPUT,
            ControlStatus::Overflow => Self::FLOCKTUNE_OVERFLOW,
            _ => return None,
        })
    }
}
