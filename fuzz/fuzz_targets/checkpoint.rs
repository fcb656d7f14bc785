//! Fuzzes the optimisation checkpoint reader: `Checkpoint::decode` on
//! arbitrary bytes never panics, and whatever it decodes re-encodes to
//! bytes that decode to an equal checkpoint (and encode to the same bytes).
//!
//! Inputs starting with the checkpoint magic are also tried with their
//! length field and CRC made right, so that the fuzzer reaches the payload
//! decoder.
#![no_main]

use crc::{Crc, CRC_32_ISO_HDLC};
use flocktune::optimize::checkpoint::Checkpoint;
use libfuzzer_sys::fuzz_target;

const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);
const HEADER_LEN: usize = 10;
const CRC_LEN: usize = 4;

fn check(bytes: &[u8]) {
    let Ok(cp) = Checkpoint::decode(bytes) else { return };
    let encoded = cp.encode();
    let back = Checkpoint::decode(&encoded).expect("a re-encoded checkpoint decodes");
    if back != cp {
        // Only a NaN (never equal to itself) may tell them apart.
        let (a, b) = (format!("{cp:?}"), format!("{back:?}"));
        assert_eq!(a, b, "re-encoded checkpoint decodes differently");
        assert!(a.contains("NaN"), "unequal checkpoints without a NaN");
        assert_eq!(back.state.rng, cp.state.rng);
    }
    assert_eq!(back.encode(), encoded, "encoding is not stable");
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.starts_with(b"FTCK") && data.len() >= HEADER_LEN + CRC_LEN {
        let mut fixed = data.to_vec();
        let end = fixed.len() - CRC_LEN;
        fixed[6..10].copy_from_slice(&((end - HEADER_LEN) as u32).to_le_bytes());
        let crc = CRC32.checksum(&fixed[..end]);
        fixed[end..].copy_from_slice(&crc.to_le_bytes());
        check(&fixed);
    }
});
