//! Fuzzes the firmware's gain-blob decoder: any input is either refused with
//! an error or decodes to a record whose re-encoding (version 6, or 7 for
//! a record under the braking check) decodes to the same record and robot
//! (and, from a version-6 or -7 input, the same verification), and encodes to the same bytes again. A
//! version-1 input reads as the paper's robot without a certificate;
//! version-1 and version-2 inputs as running no safety filter; inputs
//! older than version 4 as carrying no certificate, older than version 5
//! as carrying no sampled world, older than version 6 as a certificate of
//! at most one scenario; a version-4 to -7 certificate counts
//! (certified or unsafe) only where its digest is that of the payload's
//! bytes before it.
#![no_main]

use flocktune_firmware::deploy::blob::{
    decode, encode, payload_digest, subject_digest, written_version, Verification, MAX_BLOB_LEN, MIN_VERSION,
    RECORD_VERSION, VERSION,
};
use flocktune_shared::{GainRecord, RobotModel};
use libfuzzer_sys::fuzz_target;

/// Equal records, the fitness compared by its bits (NaN is unknown).
fn same(a: &GainRecord, b: &GainRecord) -> bool {
    let rest = |r: &GainRecord| GainRecord { fitness: 0.0, ..r.clone() };
    a.fitness.to_bits() == b.fitness.to_bits() && rest(a) == rest(b)
}

fuzz_target!(|data: &[u8]| {
    if let Ok(valid) = decode(data) {
        assert!((MIN_VERSION..=VERSION).contains(&valid.version()));
        if valid.version() == 1 {
            assert_eq!(valid.record().robot, RobotModel::PAPER);
            assert!(valid.record().certificate.is_none());
        }
        if valid.version() < 3 {
            assert!(valid.record().safety.is_none());
        }
        if valid.version() < 4 {
            assert!(valid.record().certificate.is_none());
        }
        if valid.version() < 5 {
            assert!(valid.record().world.is_none());
        }
        if valid.version() < 6 {
            assert!(valid.record().certificate.as_ref().is_none_or(|c| c.scenarios.len() == 1));
        }
        // A certificate counts only where it binds the payload it came in.
        if let Verification::Certified(c) | Verification::Unsafe(c) = valid.verification() {
            assert_eq!(payload_digest(&data[8..data.len() - 4]), Some(c.subject));
            if valid.version() >= RECORD_VERSION {
                assert_eq!(subject_digest(valid.record()), Some(c.subject));
            }
        }
        // A filter only for a robot with an acceleration limit.
        assert_eq!(valid.safety_filter().is_some(), valid.record().safety.is_some());
        assert_eq!(*valid.robot().get(), valid.record().robot);
        let mut slot = [0u8; MAX_BLOB_LEN];
        let len = encode(valid.record(), &mut slot).expect("a decoded record encodes");
        assert!(len <= MAX_BLOB_LEN);
        let again = decode(&slot[..len]).expect("a re-encoded record decodes");
        // In the version its record needs: 7 only for the braking check.
        assert_eq!(again.version(), written_version(valid.record()));
        assert!(same(again.record(), valid.record()), "{:?} re-read as {:?}", valid.record(), again.record());
        if valid.version() >= RECORD_VERSION {
            assert_eq!(again.verification().state(), valid.verification().state());
        }
        let mut slot2 = [0u8; MAX_BLOB_LEN];
        let len2 = encode(again.record(), &mut slot2).expect("encodes again");
        assert_eq!(&slot[..len], &slot2[..len2]);
    }
});
