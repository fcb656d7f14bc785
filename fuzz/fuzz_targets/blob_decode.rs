//! Fuzzes the firmware's gain-blob decoder: any input is either refused with
//! an error or decodes to a record whose re-encoding decodes to the same bytes.
#![no_main]

use flocktune_firmware::blob::{decode, encode, MAX_BLOB_LEN};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(valid) = decode(data) {
        let mut slot = [0u8; MAX_BLOB_LEN];
        let len = encode(valid.record(), &mut slot).expect("a decoded record encodes");
        let again = decode(&slot[..len]).expect("a re-encoded record decodes");
        let mut slot2 = [0u8; MAX_BLOB_LEN];
        let len2 = encode(again.record(), &mut slot2).expect("encodes again");
        assert_eq!(&slot[..len], &slot2[..len2]);
        assert!(len <= MAX_BLOB_LEN);
    }
});
