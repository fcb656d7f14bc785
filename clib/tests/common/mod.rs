//! What the library's tests share: gain records, blobs, signed blobs and
//! key stores, made as `flocktune` makes them.
#![allow(dead_code)]

use flocktune_firmware::deploy::blob::{encode, MAX_BLOB_LEN};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::trust::{
    seal, FleetId, PublicKey, TrustedKeys, MAX_KEY_STORE_LEN, MAX_SIGNED_LEN,
};
use flocktune_shared::{FlockParams, GainRecord, Gains, RobotModel};

/// The paper's 45-robot gains on `paper-free` for `robot`, unverified.
pub fn record(dimension: u8, robot: RobotModel) -> GainRecord {
    GainRecord {
        dimension,
        agents: 45,
        params: FlockParams::PAPER,
        gains: Gains::paper(45).unwrap(),
        scenario: heapless::String::try_from("paper-free").unwrap(),
        fitness: 0.25,
        seed: 1,
        robot,
        safety: None,
        world: None,
        certificate: None,
    }
}

/// `record` as a gain blob.
pub fn encoded(record: &GainRecord) -> Vec<u8> {
    let mut out = [0u8; MAX_BLOB_LEN];
    let n = encode(record, &mut out).unwrap();
    out[..n].to_vec()
}

/// The key pair of secret key `[seed; 32]`.
pub fn pair(seed: u8) -> salty::Keypair {
    salty::Keypair::from(&[seed; 32])
}

/// `blob` signed, sequence 1, by the key of `seed` for `fleet`.
pub fn signed(blob: &[u8], seed: u8, fleet: &str) -> Vec<u8> {
    let pair = pair(seed);
    let key = PublicKey(pair.public.to_bytes()).id();
    let mut out = [0u8; MAX_SIGNED_LEN];
    let n = seal(blob, 1, key, FleetId::new(fleet).unwrap(), |m| pair.sign(m).to_bytes(), &mut out).unwrap();
    out[..n].to_vec()
}

/// The key of `seed` trusted for `fleet`, epoch 1, threshold 1, under `policy`.
pub fn trusting(seed: u8, fleet: &str, policy: GainPolicy) -> TrustedKeys {
    TrustedKeys::new(&[PublicKey(pair(seed).public.to_bytes())], FleetId::new(fleet).unwrap(), 1, 1, policy)
        .unwrap()
}

/// `keys` as a key store's bytes.
pub fn store_of(keys: &TrustedKeys) -> Vec<u8> {
    let mut out = [0u8; MAX_KEY_STORE_LEN];
    let n = keys.write(&mut out).unwrap();
    out[..n].to_vec()
}
