//! Signed gain blobs and key stores: RFC 8032's vectors, the exact bytes of
//! a signed blob, and one test per refusal.

use flocktune_firmware::deploy::blob::{decode, BlobError, MAX_BLOB_LEN};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::trust::{
    check_key_set, open, seal, seal_key_set, stored_len, Envelope, EnvelopeError, FleetId, KeyId,
    KeySetSealError, KeyStoreError, PublicKey, SealError, Signer, TrustError, TrustedKeys, MAX_KEY_STORE_LEN,
    MAX_SIGNED_KEY_SET_LEN, MAX_SIGNED_LEN, SIGNATURE_LEN,
};
use flocktune_shared::update::KeySetRefusal;
use flocktune_shared::GainRecord;
use proptest::prelude::*;

mod common;

fn hex(text: &str) -> Vec<u8> {
    (0..text.len()).step_by(2).map(|i| u8::from_str_radix(&text[i..i + 2], 16).unwrap()).collect()
}

fn array<const N: usize>(text: &str) -> [u8; N] {
    hex(text).try_into().unwrap()
}

/// RFC 8032, section 7.1, tests 1 and 2: secret seed, public key, message, signature.
const RFC8032: [(&str, &str, &str, &str); 2] = [
    (
        "9d61b19deffd5a60ba844af492ec2cc44449c5697b326919703bac031cae7f60",
        "d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a",
        "",
        "e5564300c360ac729086e2cc806e828a84877f1eb8e5d974d873e065224901555fb8821590a33bacc61e39701cf9b46bd25bf5f0595bbe24655141438e7a100b",
    ),
    (
        "4ccd089b28ff96da9db6c346ec114e0f5b8a319f35aba624da8cf6ed4fb8a6fb",
        "3d4017c3e843895a92b70aa74d1b7ebc9c982ccf2ec4968cc0cd55f12af4660c",
        "72",
        "92a009a9f0d4cab8720e820b5f642540a2b27b5416503f8fb3762223ebdb69da085ac1e43e15996e458f3613d0f11d8c387b2eaeb4302aeeb00d291612bb0c00",
    ),
];

fn keypair(test: usize) -> salty::Keypair {
    salty::Keypair::from(&array::<32>(RFC8032[test].0))
}

fn public(test: usize) -> PublicKey {
    PublicKey(keypair(test).public.to_bytes())
}

fn record() -> GainRecord {
    common::record(1)
}

fn blob() -> Vec<u8> {
    common::encoded(&record())
}

/// `blob` signed by RFC 8032 test `test`'s key with `sequence`, for the tests' fleet.
fn signed_by(test: usize, blob: &[u8], sequence: u32) -> Vec<u8> {
    signed_for(common::fleet(), test, blob, sequence)
}

/// `blob` signed by RFC 8032 test `test`'s key with `sequence`, for `fleet`.
fn signed_for(fleet: FleetId, test: usize, blob: &[u8], sequence: u32) -> Vec<u8> {
    let pair = keypair(test);
    let mut out = [0u8; MAX_SIGNED_LEN];
    let len = seal(blob, sequence, public(test).id(), fleet, |m| pair.sign(m).to_bytes(), &mut out).unwrap();
    out[..len].to_vec()
}

fn trusting(tests: &[usize]) -> TrustedKeys {
    common::trusting_keys(&tests.iter().map(|&t| public(t)).collect::<Vec<_>>())
}

#[test]
fn the_signing_keys_and_signatures_are_rfc_8032s() {
    for (seed, public_key, message, signature) in RFC8032 {
        let pair = salty::Keypair::from(&array::<32>(seed));
        assert_eq!(pair.public.to_bytes(), array::<32>(public_key));
        let made = pair.sign(&hex(message));
        assert_eq!(made.to_bytes(), array::<64>(signature));
        assert!(pair.public.verify(&hex(message), &made).is_ok());
    }
}

/// The signed blob of `record()` by RFC 8032 test 1's key, sequence 7,
/// for fleet `test-fleet`: header, then the blob as `encode` writes it
/// (version 6), then a signature made by another Ed25519 implementation
/// (OpenSSL's, through Python's `cryptography`) over the first 136 bytes.
const GOLDEN_SIGNED_HEADER: [u8; 36] = [
    b'F', b'T', b'S', b'B', // magic
    0x02, 0x00, // envelope version 2
    0x64, 0x00, // blob length 100
    0x07, 0x00, 0x00, 0x00, // sequence 7
    0xd7, 0x5a, 0x98, 0x01, 0x82, 0xb1, 0x0a, 0xb7, // key id: the key's first 8 bytes
    b't', b'e', b's', b't', b'-', b'f', b'l', b'e', b'e', b't', 0, 0, 0, 0, 0, 0, // fleet "test-fleet"
];
const GOLDEN_SIGNATURE: &str = "b0c146ba1198ab71c0d80c352d6bda0b710cb0edc19118f28aba988d93c4085584ed911b07afb3edb825c3bd43c38b49a7ad5fc80c34be20ea401a7f90bc6004";

#[test]
fn golden_bytes_of_a_signed_blob() {
    let blob = blob();
    assert_eq!(blob.len(), 100);
    let signed = signed_by(0, &blob, 7);
    assert_eq!(signed.len(), 36 + 100 + 64);
    assert_eq!(signed[..36], GOLDEN_SIGNED_HEADER);
    assert_eq!(signed[36..136], blob[..]);
    assert_eq!(signed[136..], hex(GOLDEN_SIGNATURE)[..]);
    let opened = open(&signed, Some(&trusting(&[1, 0]))).unwrap();
    assert_eq!(opened.signer, Signer::Verified { key: public(0).id(), sequence: 7 });
    assert_eq!(opened.blob.record(), &record());
    assert_eq!(stored_len(&[&signed[..], &[0xFF; 100]].concat()), signed.len());
    let envelope = Envelope::parse(&signed).unwrap();
    assert_eq!((envelope.sequence, envelope.key, envelope.blob), (7, public(0).id(), &blob[..]));
    assert_eq!(envelope.fleet, common::fleet());
}

#[test]
fn without_keys_plain_and_signed_blobs_are_read_and_said_which() {
    let blob = blob();
    assert_eq!(open(&blob, None).unwrap().signer, Signer::Unsigned);
    let signed = signed_by(1, &blob, 3);
    let opened = open(&signed, None).unwrap();
    assert_eq!(opened.signer, Signer::Unchecked { key: public(1).id(), sequence: 3 });
    assert_eq!(opened.signer.sequence(), Some(3));
    assert_eq!(opened.blob, decode(&blob).unwrap());
    // Without keys the signature is not checked, but the blob still is.
    let mut corrupt = signed.clone();
    corrupt[50] ^= 1;
    assert!(matches!(open(&corrupt, None), Err(TrustError::Blob(BlobError::BadCrc { .. }))));
}

#[test]
fn an_image_with_keys_refuses_each_untrusted_blob_with_its_reason() {
    let keys = trusting(&[0]);
    let blob = blob();
    assert_eq!(open(&blob, Some(&keys)), Err(TrustError::Unsigned { keys: 1 }));
    assert_eq!(open(&signed_by(1, &blob, 1), Some(&keys)), Err(TrustError::UntrustedKey(public(1).id())));
    let good = signed_by(0, &blob, 5);
    assert!(open(&good, Some(&keys)).is_ok());
    // Any byte changed after signing, in the header, the blob (its
    // certificate, its CRC) or the signature, breaks the signature.
    for at in [8, 11, 36, 60, 132, 135, 136, 151, 171, 198] {
        let mut tampered = good.clone();
        tampered[at] ^= 0x10;
        assert_eq!(
            open(&tampered, Some(&keys)),
            Err(TrustError::BadSignature(public(0).id())),
            "byte {at} changed"
        );
    }
    // Another key's id on this key's signature: that key does not verify it.
    let both = trusting(&[0, 1]);
    let mut renamed = good.clone();
    renamed[12..20].copy_from_slice(&public(1).id().0);
    assert_eq!(open(&renamed, Some(&both)), Err(TrustError::BadSignature(public(1).id())));
    // Another fleet's name put in the header breaks the signature; a blob
    // signed for another fleet by a trusted key is that fleet's.
    let mut moved = good.clone();
    moved[20..24].copy_from_slice(b"best");
    assert_eq!(open(&moved, Some(&keys)), Err(TrustError::BadSignature(public(0).id())));
    let other = FleetId::new("other-fleet").unwrap();
    assert_eq!(
        open(&signed_for(other, 0, &blob, 5), Some(&keys)),
        Err(TrustError::OtherFleet { blob: other, image: common::fleet() })
    );
    // A fleet id that is no fleet's name is refused as framing.
    let mut garbled = good.clone();
    garbled[34] = b'x';
    assert_eq!(open(&garbled, Some(&keys)), Err(TrustError::Envelope(EnvelopeError::Fleet)));
    // A valid signature over an invalid blob: the blob's own error.
    let mut bad_blob = blob.clone();
    bad_blob[0] = b'X';
    let pair = keypair(0);
    let mut forged = good.clone();
    forged[36..136].copy_from_slice(&bad_blob);
    let signature = pair.sign(&forged[..136]).to_bytes();
    forged[136..].copy_from_slice(&signature);
    assert_eq!(open(&forged, Some(&keys)), Err(TrustError::Blob(BlobError::BadMagic)));
}

#[test]
fn a_signature_re_encoded_with_s_plus_l_is_refused_though_the_equation_holds() {
    let keys = trusting(&[0]);
    let good = signed_by(0, &blob(), 5);
    // S + L, little-endian: the same point, a second encoding.
    const L: [u8; 32] = [
        0xed, 0xd3, 0xf5, 0x5c, 0x1a, 0x63, 0x12, 0x58, 0xd6, 0x9c, 0xf7, 0xa2, 0xde, 0xf9, 0xde, 0x14, 0, 0,
        0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x10,
    ];
    let mut malleated = good.clone();
    let mut carry = 0u16;
    for (i, l) in L.iter().enumerate() {
        let sum = u16::from(malleated[168 + i]) + u16::from(*l) + carry;
        malleated[168 + i] = sum as u8;
        carry = sum >> 8;
    }
    assert_eq!(carry, 0);
    // The verification equation alone accepts it ...
    let signature = salty::Signature::from(&<[u8; 64]>::try_from(&malleated[136..]).unwrap());
    assert!(keypair(0).public.verify(&malleated[..136], &signature).is_ok());
    // ... and the envelope's check does not.
    assert_eq!(open(&malleated, Some(&keys)), Err(TrustError::NonCanonicalSignature(public(0).id())));
}

#[test]
fn envelopes_with_bad_framing_are_refused_before_any_signature_check() {
    let keys = trusting(&[0]);
    let good = signed_by(0, &blob(), 5);
    let framing = |bytes: &[u8]| match open(bytes, Some(&keys)) {
        Err(TrustError::Envelope(e)) => e,
        other => panic!("{other:?}"),
    };
    assert_eq!(framing(&good[..10]), EnvelopeError::Truncated { needed: 36, found: 10 });
    assert_eq!(framing(&good[..199]), EnvelopeError::Truncated { needed: 200, found: 199 });
    assert_eq!(framing(&[&good[..], &[0]].concat()), EnvelopeError::TrailingBytes(1));
    for v in [1, 3] {
        let mut version = good.clone();
        version[4] = v;
        assert_eq!(framing(&version), EnvelopeError::UnsupportedVersion(u16::from(v)));
    }
    assert!(EnvelopeError::UnsupportedVersion(1).to_string().contains("names no fleet"));
    let mut long = good.clone();
    long[6..8].copy_from_slice(&407u16.to_le_bytes());
    assert_eq!(framing(&long), EnvelopeError::BlobTooLong(407));
    assert_eq!(Envelope::parse(&blob()), Err(EnvelopeError::BadMagic));
    assert_eq!(Envelope::parse(b"FT"), Err(EnvelopeError::Truncated { needed: 36, found: 2 }));
    // A write cut short leaves erased flash where the signature, or its end, should be.
    for from in [136, 168, 176, 199] {
        let mut cut = good.clone();
        cut[from..].fill(0xFF);
        assert_eq!(open(&cut, Some(&keys)), Err(TrustError::MissingSignature(public(0).id())), "from {from}");
    }
    // An erased slot is not a blob at all.
    assert_eq!(open(&[0xFF; 64], Some(&keys)), Err(TrustError::Blob(BlobError::BadMagic)));
    assert_eq!(stored_len(&[0xFF; 64]), 64);
}

#[test]
fn sealing_refuses_what_it_should_not_sign() {
    let pair = keypair(0);
    let sign = |m: &[u8]| pair.sign(m).to_bytes();
    let mut out = [0u8; MAX_SIGNED_LEN];
    let signed = signed_by(0, &blob(), 1);
    let fleet = common::fleet();
    assert_eq!(seal(&signed, 2, public(0).id(), fleet, sign, &mut out), Err(SealError::AlreadySigned));
    assert_eq!(
        seal(&blob()[..50], 2, public(0).id(), fleet, sign, &mut out),
        Err(SealError::Blob(BlobError::Truncated { needed: 100, found: 50 }))
    );
    assert_eq!(
        seal(&blob(), 2, public(0).id(), fleet, sign, &mut out[..199]),
        Err(SealError::BufferTooSmall { needed: 200 })
    );
    assert_eq!(SIGNATURE_LEN, 64);
    // The longest signed blob is the longest gain blob in an envelope.
    assert_eq!((MAX_BLOB_LEN, MAX_SIGNED_LEN), (406, 506));
}

/// Rewrites a key store's CRC after a deliberate change.
fn reseal_store(store: &mut [u8], len: usize) {
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&store[..len - 4]);
    store[len - 4..len].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn key_stores_round_trip_and_each_defect_is_named() {
    let keys = trusting(&[0, 1]);
    let mut sector = [0xFF; 4096];
    let len = keys.write(&mut sector).unwrap();
    assert_eq!(len, 32 + 64 + 4);
    assert_eq!(&sector[..8], b"FTKS\x02\x02\x01\x00", "version 2, 2 keys, threshold 1");
    assert_eq!(&sector[8..24], b"test-fleet\0\0\0\0\0\0");
    assert_eq!(sector[24..32], [1, 0, 0, 0, 100, 0, 0, 0], "epoch 1, 100 trials");
    assert_eq!(TrustedKeys::read(&sector), Ok(Some(keys.clone())));
    assert_eq!(keys.find(public(1).id()), Some(&public(1)));
    assert_eq!(keys.find(KeyId([0; 8])), None);
    assert_eq!((keys.fleet(), keys.epoch(), keys.threshold()), (common::fleet(), 1, 1));
    assert_eq!(keys.policy(), GainPolicy::DEFAULT);
    assert_eq!(TrustedKeys::read(&[0xFF; 6]), Ok(None));
    assert_eq!(TrustedKeys::read(&[0xFF; 3]), Err(KeyStoreError::Truncated { needed: 32, found: 3 }));
    let defect = |edit: &dyn Fn(&mut [u8]), reseal: bool| {
        let mut s = sector;
        edit(&mut s);
        if reseal {
            reseal_store(&mut s, len);
        }
        TrustedKeys::read(&s).unwrap_err()
    };
    assert_eq!(defect(&|s| s[0] = b'X', false), KeyStoreError::BadMagic);
    assert_eq!(defect(&|s| s[4] = 1, false), KeyStoreError::UnsupportedVersion(1));
    assert_eq!(defect(&|s| s[4] = 3, false), KeyStoreError::UnsupportedVersion(3));
    assert_eq!(defect(&|s| s[5] = 0, false), KeyStoreError::KeyCount(0));
    assert_eq!(defect(&|s| s[5] = 5, false), KeyStoreError::KeyCount(5));
    assert_eq!(defect(&|s| s[40] ^= 1, false), KeyStoreError::BadCrc);
    assert_eq!(defect(&|s| s[6] = 0, true), KeyStoreError::Threshold(0));
    assert_eq!(defect(&|s| s[6] = 3, true), KeyStoreError::Threshold(3));
    assert_eq!(defect(&|s| s[7] = 1, true), KeyStoreError::Reserved);
    assert_eq!(defect(&|s| s[8] = b'T', true), KeyStoreError::Fleet);
    assert_eq!(defect(&|s| s[8..24].fill(0), true), KeyStoreError::Fleet);
    assert_eq!(defect(&|s| s[23] = b'x', true), KeyStoreError::Fleet);
    assert_eq!(defect(&|s| s[28..32].fill(0), true), KeyStoreError::MinTrials);
    assert_eq!(
        TrustedKeys::read(&sector[..len - 1]),
        Err(KeyStoreError::Truncated { needed: 100, found: 99 })
    );
    // Bytes that are no point of the curve, with a good CRC.
    let not_a_point = (0u8..=255)
        .map(|b| {
            let mut k = [0u8; 32];
            k[0] = b;
            k[1] = 0xA5;
            PublicKey(k)
        })
        .find(|k| !k.is_valid())
        .unwrap();
    let new = |keys: &[PublicKey], threshold| {
        TrustedKeys::new(keys, common::fleet(), 1, threshold, GainPolicy::DEFAULT)
    };
    assert_eq!(new(&[public(0), not_a_point], 1), Err(KeyStoreError::InvalidKey(1)));
    let mut same_id = public(0);
    same_id.0[31] ^= 0x01;
    let duplicate = if same_id.is_valid() { same_id } else { public(0) };
    assert_eq!(new(&[public(0), duplicate], 1), Err(KeyStoreError::DuplicateKey(1)));
    assert_eq!(new(&[], 1), Err(KeyStoreError::KeyCount(0)));
    assert_eq!(new(&[public(0); 5], 1), Err(KeyStoreError::KeyCount(5)));
    assert_eq!(new(&[public(0)], 0), Err(KeyStoreError::Threshold(0)));
    assert_eq!(new(&[public(0)], 2), Err(KeyStoreError::Threshold(2)));
    let mut short = [0u8; 20];
    assert_eq!(keys.write(&mut short), Err(KeyStoreError::Truncated { needed: 100, found: 20 }));
    assert_eq!(MAX_KEY_STORE_LEN, 164);
    // A corrupt store is reported through open's caller as trusting nothing.
    assert!(TrustError::KeyStore(KeyStoreError::BadCrc).to_string().contains("trusting no gains"));
    assert!(KeyStoreError::UnsupportedVersion(1).to_string().contains("provision the image again"));
}

#[test]
fn fleet_names_are_short_lowercase_words() {
    for good in ["a", "lab", "warehouse-a", "fleet_2.east", "0123456789abcdef"] {
        let fleet = FleetId::new(good).unwrap();
        assert_eq!(fleet.name(), good);
        assert_eq!(fleet.to_string(), good);
        assert_eq!(FleetId::from_bytes(fleet.to_bytes()), Some(fleet));
    }
    for bad in ["", "Lab", "lab one", "lab/one", "0123456789abcdefg", "caf\u{e9}"] {
        assert_eq!(FleetId::new(bad), None, "{bad:?}");
    }
    let mut gap = *b"ab\0c\0\0\0\0\0\0\0\0\0\0\0\0";
    assert_eq!(FleetId::from_bytes(gap), None, "a byte after the name's end");
    gap[2] = b'x';
    assert_eq!(FleetId::from_bytes(gap).map(|f| f.to_string()), Some("abxc".to_owned()));
    assert_eq!(FleetId::from_bytes([0; 16]), None);
}

/// A key set of `keys`, epoch `epoch`, threshold `threshold`, for `fleet`.
fn key_set(keys: &[usize], epoch: u32, threshold: u8, fleet: &str) -> TrustedKeys {
    let keys: Vec<PublicKey> = keys.iter().map(|&k| public(k)).collect();
    TrustedKeys::new(&keys, FleetId::new(fleet).unwrap(), epoch, threshold, GainPolicy::DEFAULT).unwrap()
}

/// `set` signed by the RFC 8032 keys `by`.
fn rotation(set: &TrustedKeys, by: &[usize]) -> Vec<u8> {
    let pairs: Vec<salty::Keypair> = by.iter().map(|&k| keypair(k)).collect();
    let ids: Vec<KeyId> = by.iter().map(|&k| public(k).id()).collect();
    let mut out = [0u8; MAX_SIGNED_KEY_SET_LEN];
    let len = seal_key_set(set, &ids, |i, m| pairs[i].sign(m).to_bytes(), &mut out).unwrap();
    out[..len].to_vec()
}

#[test]
fn a_key_set_signed_by_the_current_and_the_new_keys_replaces_them() {
    let current = key_set(&[0], 1, 1, "test-fleet");
    // Rotate from key 0 to key 1: signed by both.
    let next = key_set(&[1], 2, 1, "test-fleet");
    assert_eq!(check_key_set(&current, &rotation(&next, &[0, 1])), Ok(next.clone()));
    // Revoke key 1 of two, keeping key 0: signed by key 0, which is both.
    let both = key_set(&[0, 1], 2, 1, "test-fleet");
    let revoked = key_set(&[0], 3, 1, "test-fleet");
    assert_eq!(check_key_set(&both, &rotation(&revoked, &[0])), Ok(revoked));
    assert_eq!(MAX_SIGNED_KEY_SET_LEN, 8 + 164 + 1 + 8 * 72);
}

#[test]
fn each_key_set_a_robot_must_not_take_is_refused_with_its_reason() {
    let current = key_set(&[0], 1, 1, "test-fleet");
    let next = key_set(&[1], 2, 1, "test-fleet");
    let refused = |bytes: &[u8]| check_key_set(&current, bytes).unwrap_err();
    // Not signed by a current key (the new key alone): a key set anyone could make.
    assert_eq!(refused(&rotation(&next, &[1])), KeySetRefusal::TooFewSignatures { valid: 0, required: 1 });
    // Not signed by the new keys: their holders may not be able to sign.
    assert_eq!(refused(&rotation(&next, &[0])), KeySetRefusal::NewKeysUnproven { valid: 0, required: 1 });
    // Replayed or not newer.
    let same_epoch = key_set(&[1], 1, 1, "test-fleet");
    assert_eq!(refused(&rotation(&same_epoch, &[0, 1])), KeySetRefusal::NotNewer { running: 1, offered: 1 });
    // Another fleet's.
    let other = key_set(&[1], 2, 1, "other-fleet");
    assert_eq!(refused(&rotation(&other, &[0, 1])), KeySetRefusal::OtherFleet);
    // A signature by a trusted key over other bytes.
    let mut tampered = rotation(&next, &[0, 1]);
    tampered[40] ^= 1;
    // The store's CRC breaks first.
    assert_eq!(refused(&tampered), KeySetRefusal::InvalidStore);
    let mut sig = rotation(&next, &[0, 1]);
    let at = sig.len() - 10;
    sig[at] ^= 1;
    assert_eq!(refused(&sig), KeySetRefusal::BadSignature);
    // Framing: truncated, trailing, no signatures, a signer twice.
    let good = rotation(&next, &[0, 1]);
    assert_eq!(refused(&good[..good.len() - 1]), KeySetRefusal::Malformed);
    assert_eq!(refused(&[&good[..], &[0]].concat()), KeySetRefusal::Malformed);
    assert_eq!(refused(b"FTKR"), KeySetRefusal::Malformed);
    let mut twice = good.clone();
    // The first signature entry: after the header, the one-key store (68 bytes) and the count.
    let first = 8 + 68 + 1;
    let (a, b) = (first, first + 72);
    let entry: Vec<u8> = twice[a..a + 72].to_vec();
    twice[b..b + 72].copy_from_slice(&entry);
    assert_eq!(refused(&twice), KeySetRefusal::Malformed);
    // A threshold of two current keys: one signature is not enough.
    let pair = key_set(&[0, 1], 1, 2, "test-fleet");
    let third = key_set(&[0, 1], 2, 1, "test-fleet");
    assert_eq!(
        check_key_set(&pair, &rotation(&third, &[0])),
        Err(KeySetRefusal::TooFewSignatures { valid: 1, required: 2 })
    );
    assert_eq!(check_key_set(&pair, &rotation(&third, &[0, 1])), Ok(third));
    // Sealing refuses no signers and a signer twice.
    let mut out = [0u8; MAX_SIGNED_KEY_SET_LEN];
    let pair0 = keypair(0);
    let sign = |_: usize, m: &[u8]| pair0.sign(m).to_bytes();
    assert_eq!(seal_key_set(&next, &[], sign, &mut out), Err(KeySetSealError::Signers(0)));
    let twice = [public(0).id(), public(0).id()];
    assert_eq!(seal_key_set(&next, &twice, sign, &mut out), Err(KeySetSealError::DuplicateSigner));
}

#[test]
fn small_order_and_non_canonical_keys_are_refused() {
    // The identity verifies R = B, S = 1 for every message: a key anyone
    // could sign for.
    let mut identity = [0u8; 32];
    identity[0] = 1;
    let mut anyone = [0u8; 64];
    anyone[..32].copy_from_slice(&salty::EdwardsPoint::basepoint().compressed().0);
    anyone[32] = 1;
    let key = salty::PublicKey::try_from(&identity).unwrap();
    assert!(key.verify(b"any message at all", &salty::Signature::from(&anyone)).is_ok());
    let mut minus_one = [0xFFu8; 32]; // y = -1: order 2
    minus_one[0] = 0xEC;
    minus_one[31] = 0x7F;
    // An order-8 point ("Taming the many EdDSAs", Chalkias et al. 2020).
    let order8: [u8; 32] = array("c7176a703d4dd84fba3c0b760d10670f2a2053fa2c39ccc64ec7fd7792ac037a");
    // y = 1 + p: the identity, not canonically encoded.
    let mut non_canonical = [0xFFu8; 32];
    non_canonical[0] = 0xEE;
    non_canonical[31] = 0x7F;
    for (name, bytes) in
        [("identity", identity), ("order 2", minus_one), ("order 8", order8), ("y = 1 + p", non_canonical)]
    {
        assert!(!PublicKey(bytes).is_valid(), "{name}");
        assert_eq!(
            TrustedKeys::new(&[public(0), PublicKey(bytes)], common::fleet(), 1, 1, GainPolicy::DEFAULT),
            Err(KeyStoreError::InvalidKey(1)),
            "{name}"
        );
    }
    for seed in 0u8..20 {
        assert!(PublicKey(salty::Keypair::from(&[seed; 32]).public.to_bytes()).is_valid());
    }
}

#[test]
fn with_keys_an_unsigned_blob_is_refused_without_being_decoded() {
    let keys = trusting(&[0]);
    let mut corrupt = blob();
    corrupt[30] ^= 1; // its CRC no longer matches: decoding would say so
    assert_eq!(open(&corrupt, Some(&keys)), Err(TrustError::Unsigned { keys: 1 }));
    assert_eq!(open(b"hello, robot", Some(&keys)), Err(TrustError::Blob(BlobError::BadMagic)));
    assert!(matches!(open(&corrupt, None), Err(TrustError::Blob(BlobError::BadCrc { .. }))));
}

proptest! {
    /// Whatever bytes of a signed blob are changed, an image that trusts
    /// its key refuses it (and never panics).
    #[test]
    fn any_change_to_a_signed_blob_is_refused(
        edits in proptest::collection::vec((0usize..200, 1u8..=255), 1..4),
        cut in 0usize..210,
    ) {
        let keys = trusting(&[0]);
        let good = signed_by(0, &blob(), 9);
        let mut changed = good.clone();
        for (at, flip) in edits {
            changed[at] ^= flip;
        }
        if changed != good {
            prop_assert!(open(&changed, Some(&keys)).is_err());
        }
        let truncated = &good[..cut.min(good.len() - 1)];
        prop_assert!(open(truncated, Some(&keys)).is_err());
    }
}
