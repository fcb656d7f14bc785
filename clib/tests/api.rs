//! The C functions on bad input: a code naming each defect, a message
//! cut to the caller's buffer, never a read of a struct no function
//! initialised, never a panic.

use core::ffi::CStr;
use flocktune_c::*;
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_shared::RobotModel;
use std::ptr::{null, null_mut};

mod common;
use common::signed;

use flocktune_status as S;

fn blob() -> Vec<u8> {
    common::encoded(&common::record(2, RobotModel::PAPER))
}

fn store(seed: u8) -> Vec<u8> {
    common::store_of(&common::trusting(seed, "lab", GainPolicy::DEFAULT))
}

/// Zeroed storage for one of the library's structs, as C's static
/// storage starts.
fn zeroed<T>() -> Box<T> {
    // The structs are arrays of words: all zeros is a value of each.
    unsafe { Box::new(core::mem::zeroed()) }
}

fn read_keys(bytes: &[u8]) -> (Box<flocktune_keys>, flocktune_status, String) {
    let mut keys = zeroed::<flocktune_keys>();
    let mut message = [0 as core::ffi::c_char; 200];
    let s = unsafe {
        flocktune_keys_read(&mut *keys, bytes.as_ptr(), bytes.len(), message.as_mut_ptr(), message.len())
    };
    (keys, s, unsafe { CStr::from_ptr(message.as_ptr()) }.to_string_lossy().into_owned())
}

fn open(blob: &[u8], keys: Option<&flocktune_keys>) -> (Box<flocktune_gains>, flocktune_status, String) {
    let mut gains = zeroed::<flocktune_gains>();
    let mut message = [0 as core::ffi::c_char; 200];
    let keys = keys.map_or(null(), |k| k as *const _);
    let s = unsafe {
        flocktune_gains_open(
            &mut *gains,
            blob.as_ptr(),
            blob.len(),
            keys,
            message.as_mut_ptr(),
            message.len(),
        )
    };
    (gains, s, unsafe { CStr::from_ptr(message.as_ptr()) }.to_string_lossy().into_owned())
}

#[test]
fn every_code_is_named_by_its_own_name() {
    // Every status code the header declares, by its number.
    let header =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/include/flocktune.h")).unwrap();
    let body = &header[header.find("enum flocktune_status").unwrap()..];
    let body = &body[..body.find("};").unwrap()];
    let mut declared = 0;
    for line in body.lines() {
        let Some((name, number)) = line.trim().trim_end_matches(',').split_once(" = ") else { continue };
        let number: i32 = number.parse().unwrap();
        let named = unsafe { CStr::from_ptr(flocktune_status_name(number)) }.to_str().unwrap();
        assert_eq!(named, name, "code {number}");
        declared += 1;
    }
    assert!(declared >= 60, "{declared} codes in the header");
    for (status, name) in [
        (0u8, "FLOCKTUNE_COMPUTED"),
        (2, "FLOCKTUNE_BRAKING"),
        (4, "FLOCKTUNE_OVERFLOW"),
        (5, "FLOCKTUNE_UNKNOWN"),
    ] {
        assert_eq!(unsafe { CStr::from_ptr(flocktune_command_status_name(status)) }.to_str().unwrap(), name);
    }
    let cases = [
        S::FLOCKTUNE_OK,
        S::FLOCKTUNE_NOT_BEGUN,
        S::FLOCKTUNE_KEYS_DUPLICATE_KEY,
        S::FLOCKTUNE_BAD_SIGNATURE,
        S::FLOCKTUNE_ENVELOPE_TRAILING_BYTES,
        S::FLOCKTUNE_BLOB_WORLD_NOT_CERTIFIED,
        S::FLOCKTUNE_BLOB_INVALID,
    ];
    for code in cases {
        let name = unsafe { CStr::from_ptr(flocktune_status_name(code as i32)) }.to_str().unwrap();
        assert_eq!(name, format!("{code:?}"));
    }
    for unknown in [-1, 14, 19, 100, i32::MAX, i32::MIN] {
        let name = unsafe { CStr::from_ptr(flocktune_status_name(unknown)) }.to_str().unwrap();
        assert_eq!(name, "FLOCKTUNE_UNKNOWN", "{unknown}");
    }
}

#[test]
fn key_stores_each_defect_its_code() {
    let good = store(1);
    assert_eq!(read_keys(&good).1, S::FLOCKTUNE_OK);
    let (_, s, message) = read_keys(&[0xFF; 64]);
    assert_eq!((s, message.as_str()), (S::FLOCKTUNE_NO_KEYS, "the key store is erased: no keys"));
    let (_, s, message) = read_keys(&good[..20]);
    assert_eq!(s, S::FLOCKTUNE_KEYS_TRUNCATED);
    assert!(message.contains("20"), "{message}");
    let mut crc = good.clone();
    *crc.last_mut().unwrap() ^= 1;
    assert_eq!(read_keys(&crc).1, S::FLOCKTUNE_KEYS_BAD_CRC);
    assert_eq!(
        read_keys(b"NOPE and more bytes than a header holds, to be sure of it").1,
        S::FLOCKTUNE_KEYS_BAD_MAGIC
    );
    assert_eq!(read_keys(&[]).1, S::FLOCKTUNE_KEYS_TRUNCATED);
    // Null pointers.
    let mut keys = zeroed::<flocktune_keys>();
    assert_eq!(
        unsafe { flocktune_keys_read(null_mut(), good.as_ptr(), good.len(), null_mut(), 0) },
        S::FLOCKTUNE_NULL_POINTER
    );
    assert_eq!(
        unsafe { flocktune_keys_read(&mut *keys, null(), 10, null_mut(), 0) },
        S::FLOCKTUNE_NULL_POINTER
    );
    // A length no object has is refused, and a message buffer of one is none.
    assert_eq!(
        unsafe { flocktune_keys_read(&mut *keys, good.as_ptr(), usize::MAX, null_mut(), 0) },
        S::FLOCKTUNE_BAD_LENGTH
    );
    let mut one = [0x55 as core::ffi::c_char; 4];
    let s = unsafe { flocktune_keys_read(&mut *keys, good.as_ptr(), 20, one.as_mut_ptr(), usize::MAX) };
    assert_eq!((s, one), (S::FLOCKTUNE_KEYS_TRUNCATED, [0x55; 4]));
}

#[test]
fn blobs_each_defect_its_code_and_nothing_is_kept_of_a_refused_one() {
    let (keys, s, _) = read_keys(&store(1));
    assert_eq!(s, S::FLOCKTUNE_OK);
    let plain = blob();
    assert_eq!(open(&plain, None).1, S::FLOCKTUNE_OK);
    let good = signed(&plain, 1, "lab");
    assert_eq!(open(&good, Some(&keys)).1, S::FLOCKTUNE_OK);
    let (_, s, message) = open(&good, None);
    assert_eq!(s, S::FLOCKTUNE_SIGNED_WITHOUT_KEYS);
    assert!(message.contains("trusted keys"), "{message}");
    // Refused as signed, not decoded: a changed blob inside says nothing.
    let mut inner = good.clone();
    inner[60] ^= 1;
    assert_eq!(open(&inner, None).1, S::FLOCKTUNE_SIGNED_WITHOUT_KEYS);
    let (_, s, message) = open(&plain, Some(&keys));
    assert_eq!(s, S::FLOCKTUNE_UNSIGNED);
    assert!(message.contains("unsigned gains"), "{message}");
    assert_eq!(open(&signed(&plain, 2, "lab"), Some(&keys)).1, S::FLOCKTUNE_UNTRUSTED_KEY);
    assert_eq!(open(&signed(&plain, 1, "other"), Some(&keys)).1, S::FLOCKTUNE_OTHER_FLEET);
    let mut tampered = good.clone();
    tampered[60] ^= 1;
    assert_eq!(open(&tampered, Some(&keys)).1, S::FLOCKTUNE_BAD_SIGNATURE);
    assert_eq!(open(&good[..good.len() - 1], Some(&keys)).1, S::FLOCKTUNE_ENVELOPE_TRUNCATED);
    let mut crc = plain.clone();
    *crc.last_mut().unwrap() ^= 1;
    assert_eq!(open(&crc, None).1, S::FLOCKTUNE_BLOB_BAD_CRC);
    assert_eq!(open(&plain[..10], None).1, S::FLOCKTUNE_BLOB_TRUNCATED);
    assert_eq!(
        open(b"not a blob at all, but long enough to have a header", None).1,
        S::FLOCKTUNE_BLOB_BAD_MAGIC
    );
    // A struct a refused blob was opened into is no gains: a robot
    // refuses it rather than run what was there before.
    let mut gains = zeroed::<flocktune_gains>();
    let ok = unsafe { flocktune_gains_open(&mut *gains, plain.as_ptr(), plain.len(), null(), null_mut(), 0) };
    assert_eq!(ok, S::FLOCKTUNE_OK);
    let refused =
        unsafe { flocktune_gains_open(&mut *gains, crc.as_ptr(), crc.len(), null(), null_mut(), 0) };
    assert_eq!(refused, S::FLOCKTUNE_BLOB_BAD_CRC);
    let mut robot = zeroed::<flocktune_robot>();
    assert_eq!(
        unsafe { flocktune_robot_init(&mut *robot, &*gains, null_mut(), 0) },
        S::FLOCKTUNE_NOT_INITIALISED
    );
    // Keys no function read are no keys.
    let unread = zeroed::<flocktune_keys>();
    assert_eq!(open(&good, Some(&unread)).1, S::FLOCKTUNE_NOT_INITIALISED);
}

#[test]
fn messages_are_cut_to_the_buffer_and_always_terminated() {
    let mut crc = blob();
    *crc.last_mut().unwrap() ^= 1;
    for len in [1usize, 2, 7, 40] {
        // A guard byte after the buffer the library is given.
        let mut buffer = vec![0x55 as core::ffi::c_char; len + 1];
        let mut gains = zeroed::<flocktune_gains>();
        let s = unsafe {
            flocktune_gains_open(&mut *gains, crc.as_ptr(), crc.len(), null(), buffer.as_mut_ptr(), len)
        };
        assert_eq!(s, S::FLOCKTUNE_BLOB_BAD_CRC);
        assert_eq!(buffer[len], 0x55, "written past a buffer of {len}");
        let text = unsafe { CStr::from_ptr(buffer.as_ptr()) }.to_bytes().len();
        assert_eq!(text, len - 1, "a buffer of {len} holds {text} bytes and its NUL");
    }
    // The boot line: whole in FLOCKTUNE_LINE_LEN, cut (and said so) in less.
    let (gains, s, _) = open(&blob(), None);
    assert_eq!(s, S::FLOCKTUNE_OK);
    let mut line = vec![0 as core::ffi::c_char; FLOCKTUNE_LINE_LEN];
    assert_eq!(
        unsafe { flocktune_gains_describe(&*gains, null(), line.as_mut_ptr(), line.len()) },
        S::FLOCKTUNE_OK
    );
    let whole = unsafe { CStr::from_ptr(line.as_ptr()) }.to_string_lossy().into_owned();
    assert!(whole.starts_with("gains ok: 45 robots, 2-D"), "{whole}");
    let mut short = vec![0 as core::ffi::c_char; 10];
    assert_eq!(
        unsafe { flocktune_gains_describe(&*gains, null(), short.as_mut_ptr(), short.len()) },
        S::FLOCKTUNE_LINE_TOO_SHORT
    );
    assert_eq!(unsafe { CStr::from_ptr(short.as_ptr()) }.to_bytes(), &whole.as_bytes()[..9]);
    // Exactly room for the line and its NUL: whole.
    let mut exact = vec![0 as core::ffi::c_char; whole.len() + 1];
    assert_eq!(
        unsafe { flocktune_gains_describe(&*gains, null(), exact.as_mut_ptr(), exact.len()) },
        S::FLOCKTUNE_OK
    );
}

#[test]
fn a_period_runs_in_order_on_a_robot_its_function_readied() {
    let (gains, s, _) = open(&blob(), None);
    assert_eq!(s, S::FLOCKTUNE_OK);
    let v = [0.0f32; 3];
    let far = [100.0f32, 0.0, 0.0];
    let mut command = flocktune_command {
        u: [9.0; 3],
        status: flocktune_command_status::FLOCKTUNE_COMPUTED,
        dropped_neighbours: 0,
        dropped_obstacles: 0,
    };
    let mut robot = zeroed::<flocktune_robot>();
    unsafe {
        // Not readied: refused, never read.
        assert_eq!(flocktune_begin(&mut *robot, v.as_ptr(), v.as_ptr()), S::FLOCKTUNE_NOT_INITIALISED);
        assert_eq!(flocktune_robot_init(null_mut(), &*gains, null_mut(), 0), S::FLOCKTUNE_NULL_POINTER);
        assert_eq!(flocktune_robot_init(&mut *robot, null(), null_mut(), 0), S::FLOCKTUNE_NULL_POINTER);
        assert_eq!(flocktune_robot_init(&mut *robot, &*gains, null_mut(), 0), S::FLOCKTUNE_OK);
        // Out of order: refused.
        assert_eq!(
            flocktune_offer_neighbour(&mut *robot, v.as_ptr(), v.as_ptr(), null()),
            S::FLOCKTUNE_NOT_BEGUN
        );
        assert_eq!(
            flocktune_compute(&mut *robot, v.as_ptr(), v.as_ptr(), &mut command),
            S::FLOCKTUNE_NOT_BEGUN
        );
        assert_eq!(command.u, [9.0; 3], "nothing written on an error");
        assert_eq!(flocktune_begin(&mut *robot, null(), v.as_ptr()), S::FLOCKTUNE_NULL_POINTER);
        assert_eq!(flocktune_begin(&mut *robot, v.as_ptr(), v.as_ptr()), S::FLOCKTUNE_OK);
        let near = [6.5f32, 0.0, 0.0];
        assert_eq!(
            flocktune_offer_neighbour(&mut *robot, near.as_ptr(), v.as_ptr(), null()),
            S::FLOCKTUNE_OK
        );
        assert_eq!(
            flocktune_offer_neighbour(&mut *robot, far.as_ptr(), v.as_ptr(), null()),
            S::FLOCKTUNE_OUT_OF_RANGE
        );
        assert_eq!(
            flocktune_offer_neighbour(&mut *robot, near.as_ptr(), null(), null()),
            S::FLOCKTUNE_NULL_POINTER
        );
        assert_eq!(flocktune_offer_sphere(&mut *robot, far.as_ptr(), 1.0), S::FLOCKTUNE_OUT_OF_RANGE);
        let wall = [0.0f32, 1.0, 0.0];
        assert_eq!(flocktune_offer_wall(&mut *robot, far.as_ptr(), null()), S::FLOCKTUNE_NULL_POINTER);
        let beyond = [0.0f32, 100.0, 0.0];
        assert_eq!(
            flocktune_offer_wall(&mut *robot, beyond.as_ptr(), wall.as_ptr()),
            S::FLOCKTUNE_OUT_OF_RANGE
        );
        assert_eq!(
            flocktune_compute(&mut *robot, far.as_ptr(), v.as_ptr(), null_mut()),
            S::FLOCKTUNE_NULL_POINTER
        );
        assert_eq!(flocktune_compute(&mut *robot, far.as_ptr(), v.as_ptr(), &mut command), S::FLOCKTUNE_OK);
        assert_eq!(command.status, flocktune_command_status::FLOCKTUNE_COMPUTED);
        assert!(command.u[0] > 0.0 && command.u[2] == 0.0, "{:?}", command.u);
        // One computation per period.
        assert_eq!(
            flocktune_compute(&mut *robot, far.as_ptr(), v.as_ptr(), &mut command),
            S::FLOCKTUNE_NOT_BEGUN
        );
        // A non-finite neighbour zeroes the period's command.
        assert_eq!(flocktune_begin(&mut *robot, v.as_ptr(), v.as_ptr()), S::FLOCKTUNE_OK);
        let nan = [f32::NAN, 0.0, 0.0];
        assert_eq!(
            flocktune_offer_neighbour(&mut *robot, nan.as_ptr(), v.as_ptr(), null()),
            S::FLOCKTUNE_NOT_FINITE
        );
        assert_eq!(flocktune_compute(&mut *robot, far.as_ptr(), v.as_ptr(), &mut command), S::FLOCKTUNE_OK);
        assert_eq!(
            (command.status, command.u),
            (flocktune_command_status::FLOCKTUNE_NON_FINITE_INPUT, [0.0; 3])
        );
        // A period whose own state cannot be read is not begun: the last
        // one's offers are not taken for it.
        assert_eq!(flocktune_begin(&mut *robot, v.as_ptr(), v.as_ptr()), S::FLOCKTUNE_OK);
        assert_eq!(
            flocktune_offer_neighbour(&mut *robot, near.as_ptr(), v.as_ptr(), null()),
            S::FLOCKTUNE_OK
        );
        assert_eq!(flocktune_begin(&mut *robot, null(), v.as_ptr()), S::FLOCKTUNE_NULL_POINTER);
        assert_eq!(
            flocktune_offer_neighbour(&mut *robot, near.as_ptr(), v.as_ptr(), null()),
            S::FLOCKTUNE_NOT_BEGUN
        );
        assert_eq!(
            flocktune_compute(&mut *robot, far.as_ptr(), v.as_ptr(), &mut command),
            S::FLOCKTUNE_NOT_BEGUN
        );
        // A failed readying leaves no robot behind.
        let unread = zeroed::<flocktune_gains>();
        assert_eq!(flocktune_robot_init(&mut *robot, &*unread, null_mut(), 0), S::FLOCKTUNE_NOT_INITIALISED);
        assert_eq!(flocktune_begin(&mut *robot, v.as_ptr(), v.as_ptr()), S::FLOCKTUNE_NOT_INITIALISED);
    }
}
