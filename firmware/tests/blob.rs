//! Gain blobs: the exact encodings of every version, round trips, the
//! binding of a certificate to its gains, the verification states, and
//! one test per rejection.

use flocktune_firmware::control::safety::SafetyError;
use flocktune_firmware::deploy::blob::{
    certify, decode, encode, payload_digest, subject_digest, written_version, BlobError, EncodeError,
    ValidBlob, Verification, VerificationState, MAX_BLOB_LEN, MAX_PAYLOAD_LEN, SUBJECT_PREFIX,
};
use flocktune_firmware::TargetTerm;
use flocktune_shared::barriers::{Cooperation, World};
use flocktune_shared::certificate::{
    CertificateError, CertificateV3, CertificateV5, ScenarioFacts, ScenarioTrials, SubjectDigest,
};
use flocktune_shared::conditions::{ConditionsError, StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::record::{GainRecordV1, GainRecordV2, GainRecordV3, GainRecordV5};
use flocktune_shared::robot::{Disturbance, DisturbanceError, RobotError};
use flocktune_shared::scenario::{MAX_AGENTS, MAX_STEPS};
use flocktune_shared::verdict::Uncertified;

mod golden;
use flocktune_shared::{
    Certificate, FlockParams, GainField, GainRecord, Gains, GainsError, ParamsError, RobotModel,
    SafetySettings,
};
use golden::GOLDEN_V2_CERTIFIED;

/// The record of `GOLDEN_V1`, `GOLDEN_V2`, `golden_v4()`, `golden_v5()` and
/// `golden_v6()`: the paper's robot, unverified.
fn record() -> GainRecord {
    GainRecord {
        dimension: 2,
        agents: 45,
        params: FlockParams::PAPER,
        gains: Gains::paper(45).unwrap(),
        scenario: heapless::String::try_from("paper-free").unwrap(),
        fitness: 0.25,
        seed: 1,
        robot: RobotModel::PAPER,
        safety: None,
        world: None,
        certificate: None,
    }
}

/// A small ground robot (every limit given).
const GROUND: RobotModel =
    RobotModel { radius: 0.5, max_speed: Some(60.0), max_accel: Some(100.0), actuator_lag: Some(0.05) };

/// The certificate of `GOLDEN_V2_CERTIFIED`.
fn certificate_v3() -> CertificateV3 {
    CertificateV3 {
        scenario: heapless::String::try_from("paper-obstacles").unwrap(),
        steps: 400,
        disturbance: Disturbance { position_noise: 0.05, velocity_noise: 0.05, delay: 1, loss: 0.05 },
        trials: 100,
        seed: 7,
        trials_with_contacts: 0,
        trials_with_obstacle_entries: 0,
        worst_separation: 1.25,
        worst_clearance: Some(2.5),
    }
}

/// The record of `GOLDEN_V2_CERTIFIED`, as version 2 held it.
fn v2_certified() -> GainRecordV2 {
    let r = record();
    GainRecordV2 {
        dimension: r.dimension,
        agents: r.agents,
        params: r.params,
        gains: r.gains,
        scenario: r.scenario,
        fitness: r.fitness,
        seed: r.seed,
        robot: GROUND,
        certificate: Some(certificate_v3()),
    }
}

/// The trial conditions of `filtered()`'s certificate.
const CONDITIONS: TrialConditions = TrialConditions {
    dt: 0.02,
    update: UpdateRule::Symplectic(10),
    target: TargetPull::Linear,
    start: StartRule::Apart,
};

/// 100 clean trials on the obstacle scenario.
fn obstacle_trials() -> ScenarioTrials {
    ScenarioTrials {
        scenario: heapless::String::try_from("paper-obstacles").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 2 },
        steps: 400,
        trials: 100,
        seed: 7,
        trials_with_contacts: 0,
        trials_with_obstacle_entries: 0,
        worst_separation: 1.25,
        worst_clearance: Some(2.5),
    }
}

/// 200 clean trials on the free scenario: the second that `covered()`'s
/// certificate covers.
fn free_trials() -> ScenarioTrials {
    ScenarioTrials {
        scenario: heapless::String::try_from("paper-free").unwrap(),
        scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 0 },
        steps: 400,
        trials: 200,
        seed: 8,
        trials_with_contacts: 0,
        trials_with_obstacle_entries: 0,
        worst_separation: 1.5,
        worst_clearance: None,
    }
}

/// A certificate covering `scenarios` under `CONDITIONS` and `WORLD`'s
/// disturbances, its subject not yet set (`certify` sets it).
fn covering(scenarios: &[ScenarioTrials]) -> Certificate {
    Certificate {
        scenarios: heapless::Vec::from_slice(scenarios).unwrap(),
        conditions: CONDITIONS,
        disturbance: Disturbance { position_noise: 0.05, velocity_noise: 0.05, delay: 1, loss: 0.05 },
        subject: SubjectDigest([0; 16]),
    }
}

/// A certificate of 100 clean trials on the obstacle scenario, its subject
/// not yet set.
fn certificate() -> Certificate {
    covering(&[obstacle_trials()])
}

/// The record of `golden_v4_filtered()`: the ground robot with the safety
/// filter, tuned for and certified on the obstacle scenario.
fn filtered() -> GainRecord {
    let r = GainRecord {
        robot: GROUND,
        safety: Some(SafetySettings::DEFAULT),
        scenario: heapless::String::try_from("paper-obstacles").unwrap(),
        ..record()
    };
    certify(r, certificate())
}

fn blob(r: &GainRecord) -> Vec<u8> {
    let mut slot = [0u8; MAX_BLOB_LEN];
    let len = encode(r, &mut slot).unwrap();
    slot[..len].to_vec()
}

/// Rewrites the CRC after a deliberate change, so a test reaches the check after it.
fn reseal(bytes: &mut [u8]) {
    let end = bytes.len() - 4;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bytes[..end]);
    bytes[end..].copy_from_slice(&crc.to_le_bytes());
}

/// A blob of `version` around `payload`, sealed, whatever the payload holds.
fn sealed(version: u16, payload: &[u8]) -> Vec<u8> {
    let mut b = b"FTGB".to_vec();
    b.extend_from_slice(&version.to_le_bytes());
    b.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    b.extend_from_slice(payload);
    b.extend_from_slice(&[0; 4]);
    reseal(&mut b);
    b
}

/// The version-1 record of `record`.
fn v1(r: &GainRecord) -> GainRecordV1 {
    GainRecordV1 {
        dimension: r.dimension,
        agents: r.agents,
        params: r.params,
        gains: r.gains,
        scenario: r.scenario.clone(),
        fitness: r.fitness,
        seed: r.seed,
    }
}

/// The exact bytes of `record()` as the version-1 encoder wrote them; see `docs/wire-format.md`.
#[rustfmt::skip]
const GOLDEN_V1: [u8; 90] = [
    0x46, 0x54, 0x47, 0x42,             // magic "FTGB"
    0x01, 0x00,                         // version 1
    0x4e, 0x00,                         // payload length 78
    0x02,                               // dimension 2
    0x2d,                               // agents 45 (varint)
    0x00, 0x00, 0xd0, 0x40,             // d = 6.5
    0x9a, 0x99, 0xf9, 0x40,             // r = 7.8
    0xcd, 0xcc, 0xcc, 0x3d,             // eps = 0.1
    0x00, 0x00, 0xa0, 0x40,             // a = 5
    0x00, 0x00, 0xa0, 0x40,             // b = 5
    0xcd, 0xcc, 0x4c, 0x3e,             // h_alpha = 0.2
    0x66, 0x66, 0x66, 0x3f,             // h_beta = 0.9
    0x9a, 0x99, 0x79, 0x40,             // d_obs = 3.9
    0x8f, 0xc2, 0x95, 0x40,             // r_obs = 4.68
    0x62, 0x07, 0x04, 0x42,             // c1a = 33.00721
    0x6f, 0x35, 0xc5, 0x41,             // c2a = 24.65109
    0xc5, 0x09, 0x6b, 0x44,             // c1b = 940.15267
    0x21, 0x56, 0x61, 0x42,             // c2b = 56.33411
    0x48, 0x59, 0x38, 0x42,             // c1t = 46.08719
    0x11, 0xad, 0x0a, 0x42,             // c2t = 34.66901
    0x0a,                               // scenario name length 10
    0x70, 0x61, 0x70, 0x65, 0x72, 0x2d, 0x66, 0x72, 0x65, 0x65, // "paper-free"
    0x00, 0x00, 0x80, 0x3e,             // fitness 0.25
    0x01,                               // seed 1 (varint)
    0xe7, 0xa3, 0x13, 0x0c,             // CRC-32/ISO-HDLC of the 86 bytes before
];

/// The exact bytes of `record()` as version 2 wrote it: the version-1
/// payload, then the paper's robot and no certificate.
#[rustfmt::skip]
const GOLDEN_V2: [u8; 98] = [
    0x46, 0x54, 0x47, 0x42,             // magic "FTGB"
    0x02, 0x00,                         // version 2
    0x56, 0x00,                         // payload length 86
    0x02,                               // dimension 2
    0x2d,                               // agents 45 (varint)
    0x00, 0x00, 0xd0, 0x40,             // d = 6.5
    0x9a, 0x99, 0xf9, 0x40,             // r = 7.8
    0xcd, 0xcc, 0xcc, 0x3d,             // eps = 0.1
    0x00, 0x00, 0xa0, 0x40,             // a = 5
    0x00, 0x00, 0xa0, 0x40,             // b = 5
    0xcd, 0xcc, 0x4c, 0x3e,             // h_alpha = 0.2
    0x66, 0x66, 0x66, 0x3f,             // h_beta = 0.9
    0x9a, 0x99, 0x79, 0x40,             // d_obs = 3.9
    0x8f, 0xc2, 0x95, 0x40,             // r_obs = 4.68
    0x62, 0x07, 0x04, 0x42,             // c1a = 33.00721
    0x6f, 0x35, 0xc5, 0x41,             // c2a = 24.65109
    0xc5, 0x09, 0x6b, 0x44,             // c1b = 940.15267
    0x21, 0x56, 0x61, 0x42,             // c2b = 56.33411
    0x48, 0x59, 0x38, 0x42,             // c1t = 46.08719
    0x11, 0xad, 0x0a, 0x42,             // c2t = 34.66901
    0x0a,                               // scenario name length 10
    0x70, 0x61, 0x70, 0x65, 0x72, 0x2d, 0x66, 0x72, 0x65, 0x65, // "paper-free"
    0x00, 0x00, 0x80, 0x3e,             // fitness 0.25
    0x01,                               // seed 1 (varint)
    0x00, 0x00, 0x00, 0x3f,             // robot radius 0.5
    0x00,                               // max_speed none
    0x00,                               // max_accel none
    0x00,                               // actuator_lag none
    0x00,                               // certificate none: unverified
    0x1d, 0x0f, 0x75, 0xa8,             // CRC-32/ISO-HDLC of the 94 bytes before
];

/// The exact bytes of `record()` as version 4 writes it: `GOLDEN_V2`'s
/// payload with no safety filter (one byte) before no certificate.
#[rustfmt::skip]
const GOLDEN_V4_TAIL: [u8; 6] = [
    0x00,                               // safety none
    0x00,                               // certificate none: unverified
    CRC_V4[0], CRC_V4[1], CRC_V4[2], CRC_V4[3], // CRC-32/ISO-HDLC of the 95 bytes before
];
/// The CRC of `golden_v4()`, computed independently (Python's zlib.crc32).
const CRC_V4: [u8; 4] = [0x4c, 0xe8, 0xd4, 0x39];

/// The version-4 blob of `record()`: `GOLDEN_V2`'s bytes up to its
/// certificate, with version 4 and payload length 87, then `GOLDEN_V4_TAIL`.
fn golden_v4() -> Vec<u8> {
    let mut b = GOLDEN_V2[..GOLDEN_V2.len() - 5].to_vec();
    b[4] = 0x04;
    b[6] = 0x57;
    b.extend_from_slice(&GOLDEN_V4_TAIL);
    b
}

/// The end of `filtered()`'s version-4 blob, after the robot: the filter
/// and the certificate, its subject computed independently (Python's
/// hashlib.sha512 of the prefix and the payload before it), then the CRC.
#[rustfmt::skip]
const GOLDEN_V4_FILTERED_TAIL: [u8; 89] = [
    0x01,                               // safety Some
    0xcd, 0xcc, 0x4c, 0x3e,             //   margin 0.2
    0x00, 0x00, 0x80, 0x3f,             //   gamma 1
    0x01,                               // certificate Some
    0x0f,                               //   scenario name length 15
    0x70, 0x61, 0x70, 0x65, 0x72, 0x2d, 0x6f, 0x62,
    0x73, 0x74, 0x61, 0x63, 0x6c, 0x65, 0x73, //   "paper-obstacles"
    0x90, 0x03,                         //   scenario facts: steps 400 (varint)
    0x0a, 0xd7, 0xa3, 0x3c,             //     dt 0.02
    0x02,                               //     obstacles 2 (varint)
    0x90, 0x03,                         //   steps 400 (varint)
    0x0a, 0xd7, 0xa3, 0x3c,             //   conditions: dt 0.02
    0x01, 0x0a,                         //     update: symplectic, 10 sub-steps
    0x00,                               //     target: linear
    0x01,                               //     start: apart
    0xcd, 0xcc, 0x4c, 0x3d,             //   position_noise 0.05
    0xcd, 0xcc, 0x4c, 0x3d,             //   velocity_noise 0.05
    0x01,                               //   delay 1 (varint)
    0xcd, 0xcc, 0x4c, 0x3d,             //   loss 0.05
    0x64,                               //   trials 100 (varint)
    0x07,                               //   seed 7 (varint)
    0x00,                               //   trials_with_contacts 0
    0x00,                               //   trials_with_obstacle_entries 0
    0x00, 0x00, 0xa0, 0x3f,             //   worst_separation 1.25
    0x01, 0x00, 0x00, 0x20, 0x40,       //   worst_clearance Some(2.5)
    0x72, 0x91, 0x75, 0xbf, 0x22, 0x8f, 0xb0, 0x11,
    0x80, 0x5c, 0x62, 0xd5, 0xe8, 0xef, 0xe8, 0xb0, //   subject
    0x64, 0x18, 0xa6, 0xa7,             // CRC-32/ISO-HDLC of the 195 bytes before
];

/// The fields of `filtered()`'s version-4 blob before its tail: the
/// version-1 payload with the obstacle scenario's name, then the ground robot.
fn golden_v4_filtered_head() -> Vec<u8> {
    let mut payload = postcard::to_allocvec(&v1(&filtered())).unwrap();
    payload.extend_from_slice(&[
        0x00, 0x00, 0x00, 0x3f, // robot radius 0.5
        0x01, 0x00, 0x00, 0x70, 0x42, // max_speed Some(60)
        0x01, 0x00, 0x00, 0xc8, 0x42, // max_accel Some(100)
        0x01, 0xcd, 0xcc, 0x4c, 0x3d, // actuator_lag Some(0.05)
    ]);
    payload
}

/// The exact bytes of `record()` as version 5 writes it: `GOLDEN_V2`'s
/// payload with no safety filter and no sampled world (one byte each)
/// before no certificate.
#[rustfmt::skip]
const GOLDEN_V5_TAIL: [u8; 7] = [
    0x00,                               // safety none
    0x00,                               // world none: continuous barriers
    0x00,                               // certificate none: unverified
    0xad, 0x39, 0x30, 0x0c,             // CRC-32/ISO-HDLC of the 96 bytes before (Python's zlib.crc32)
];

/// The version-5 blob of `record()`: `GOLDEN_V2`'s bytes up to its
/// certificate, with version 5 and payload length 88, then `GOLDEN_V5_TAIL`.
fn golden_v5() -> Vec<u8> {
    let mut b = GOLDEN_V2[..GOLDEN_V2.len() - 5].to_vec();
    b[4] = 0x05;
    b[6] = 0x58;
    b.extend_from_slice(&GOLDEN_V5_TAIL);
    b
}

/// The CRC of `golden_v6()`, computed independently (Python's zlib.crc32).
const CRC_V6: [u8; 4] = [0xfe, 0x5c, 0x1e, 0x3c];

/// The exact bytes of `record()` as version 6 writes it: without a
/// certificate its payload is version 5's, so `golden_v5()` with version 6
/// and `CRC_V6`.
fn golden_v6() -> Vec<u8> {
    let mut b = golden_v5();
    b[4] = 0x06;
    let n = b.len();
    b[n - 4..].copy_from_slice(&CRC_V6);
    b
}

/// `r` as a version-5 record: its certificate's one scenario (the first)
/// in the version-5 layout, bound to the version-5 payload (its subject
/// the `payload_digest` of that payload).
fn v5(r: &GainRecord) -> GainRecordV5 {
    let certificate = r.certificate.as_ref().map(|c| {
        let s = &c.scenarios[0];
        CertificateV5 {
            scenario: s.scenario.clone(),
            scenario_facts: s.scenario_facts,
            steps: s.steps,
            conditions: c.conditions,
            disturbance: c.disturbance,
            trials: s.trials,
            seed: s.seed,
            trials_with_contacts: s.trials_with_contacts,
            trials_with_obstacle_entries: s.trials_with_obstacle_entries,
            worst_separation: s.worst_separation,
            worst_clearance: s.worst_clearance,
            subject: SubjectDigest([0; 16]),
        }
    });
    let mut old = GainRecordV5 {
        dimension: r.dimension,
        agents: r.agents,
        params: r.params,
        gains: r.gains,
        scenario: r.scenario.clone(),
        fitness: r.fitness,
        seed: r.seed,
        robot: r.robot,
        safety: r.safety,
        world: r.world,
        certificate,
    };
    let payload = postcard::to_allocvec(&old).unwrap();
    if let Some(c) = old.certificate.as_mut() {
        c.subject = payload_digest(&payload).unwrap();
    }
    old
}

/// The sampled world of `sampled()`: the certificate's period, update
/// rule and disturbances, neighbours not counted on, kept within r.
const WORLD: World = World {
    dt: 0.02,
    update: UpdateRule::Symplectic(10),
    disturbance: Disturbance { position_noise: 0.05, velocity_noise: 0.05, delay: 1, loss: 0.05 },
    cooperation: Cooperation::Alone { neighbour_accel: 10.0 },
    sight: Some(7.8),
};

/// `filtered()` with its barriers sampled in `WORLD`, certified.
fn sampled() -> GainRecord {
    certify(GainRecord { world: Some(WORLD), certificate: None, ..filtered() }, certificate())
}

/// `sampled()` certified on the obstacle scenario it was tuned on and on
/// the free one.
fn covered() -> GainRecord {
    certify(GainRecord { certificate: None, ..sampled() }, covering(&[obstacle_trials(), free_trials()]))
}

/// The end of `sampled()`'s version-5 blob, after the robot: the filter,
/// the world, the certificate, its subject computed independently
/// (Python's hashlib.sha512 of the prefix and the payload before it), then
/// the CRC (Python's zlib.crc32).
#[rustfmt::skip]
const GOLDEN_V5_SAMPLED_TAIL: [u8; 119] = [
    0x01,                               // safety Some
    0xcd, 0xcc, 0x4c, 0x3e,             //   margin 0.2
    0x00, 0x00, 0x80, 0x3f,             //   gamma 1
    0x01,                               // world Some
    0x0a, 0xd7, 0xa3, 0x3c,             //   dt 0.02
    0x01, 0x0a,                         //   update: symplectic, 10 sub-steps
    0xcd, 0xcc, 0x4c, 0x3d,             //   position_noise 0.05
    0xcd, 0xcc, 0x4c, 0x3d,             //   velocity_noise 0.05
    0x01,                               //   delay 1 (varint)
    0xcd, 0xcc, 0x4c, 0x3d,             //   loss 0.05
    0x01, 0x00, 0x00, 0x20, 0x41,       //   cooperation: alone, neighbour_accel 10
    0x01, 0x9a, 0x99, 0xf9, 0x40,       //   sight Some(7.8)
    0x01,                               // certificate Some
    0x0f,                               //   scenario name length 15
    0x70, 0x61, 0x70, 0x65, 0x72, 0x2d, 0x6f, 0x62,
    0x73, 0x74, 0x61, 0x63, 0x6c, 0x65, 0x73, //   "paper-obstacles"
    0x90, 0x03,                         //   scenario facts: steps 400 (varint)
    0x0a, 0xd7, 0xa3, 0x3c,             //     dt 0.02
    0x02,                               //     obstacles 2 (varint)
    0x90, 0x03,                         //   steps 400 (varint)
    0x0a, 0xd7, 0xa3, 0x3c,             //   conditions: dt 0.02
    0x01, 0x0a,                         //     update: symplectic, 10 sub-steps
    0x00,                               //     target: linear
    0x01,                               //     start: apart
    0xcd, 0xcc, 0x4c, 0x3d,             //   position_noise 0.05
    0xcd, 0xcc, 0x4c, 0x3d,             //   velocity_noise 0.05
    0x01,                               //   delay 1 (varint)
    0xcd, 0xcc, 0x4c, 0x3d,             //   loss 0.05
    0x64,                               //   trials 100 (varint)
    0x07,                               //   seed 7 (varint)
    0x00,                               //   trials_with_contacts 0
    0x00,                               //   trials_with_obstacle_entries 0
    0x00, 0x00, 0xa0, 0x3f,             //   worst_separation 1.25
    0x01, 0x00, 0x00, 0x20, 0x40,       //   worst_clearance Some(2.5)
    0xa9, 0xa3, 0x77, 0xe3, 0x6b, 0x4e, 0xbf, 0x9c,
    0xfe, 0x7a, 0x01, 0x28, 0x58, 0xdc, 0x52, 0x9c, //   subject
    0x50, 0x6b, 0x3d, 0x28,             // CRC-32/ISO-HDLC of the 225 bytes before
];

/// The end of `covered()`'s version-6 blob, after the robot: the filter,
/// the world, the certificate of two scenarios, its subject computed
/// independently (Python's hashlib.sha512 of the prefix and the payload
/// before it), then the CRC (Python's zlib.crc32).
#[rustfmt::skip]
const GOLDEN_V6_COVERED_TAIL: [u8; 150] = [
    0x01,                               // safety Some
    0xcd, 0xcc, 0x4c, 0x3e,             //   margin 0.2
    0x00, 0x00, 0x80, 0x3f,             //   gamma 1
    0x01,                               // world Some
    0x0a, 0xd7, 0xa3, 0x3c,             //   dt 0.02
    0x01, 0x0a,                         //   update: symplectic, 10 sub-steps
    0xcd, 0xcc, 0x4c, 0x3d,             //   position_noise 0.05
    0xcd, 0xcc, 0x4c, 0x3d,             //   velocity_noise 0.05
    0x01,                               //   delay 1 (varint)
    0xcd, 0xcc, 0x4c, 0x3d,             //   loss 0.05
    0x01, 0x00, 0x00, 0x20, 0x41,       //   cooperation: alone, neighbour_accel 10
    0x01, 0x9a, 0x99, 0xf9, 0x40,       //   sight Some(7.8)
    0x01,                               // certificate Some
    0x02,                               //   scenarios: 2 (varint length)
    0x0f,                               //   1: scenario name length 15
    0x70, 0x61, 0x70, 0x65, 0x72, 0x2d, 0x6f, 0x62,
    0x73, 0x74, 0x61, 0x63, 0x6c, 0x65, 0x73, //     "paper-obstacles"
    0x90, 0x03,                         //     scenario facts: steps 400 (varint)
    0x0a, 0xd7, 0xa3, 0x3c,             //       dt 0.02
    0x02,                               //       obstacles 2 (varint)
    0x90, 0x03,                         //     steps 400 (varint)
    0x64,                               //     trials 100 (varint)
    0x07,                               //     seed 7 (varint)
    0x00,                               //     trials_with_contacts 0
    0x00,                               //     trials_with_obstacle_entries 0
    0x00, 0x00, 0xa0, 0x3f,             //     worst_separation 1.25
    0x01, 0x00, 0x00, 0x20, 0x40,       //     worst_clearance Some(2.5)
    0x0a,                               //   2: scenario name length 10
    0x70, 0x61, 0x70, 0x65, 0x72, 0x2d, 0x66, 0x72,
    0x65, 0x65,                         //     "paper-free"
    0x90, 0x03,                         //     scenario facts: steps 400 (varint)
    0x0a, 0xd7, 0xa3, 0x3c,             //       dt 0.02
    0x00,                               //       obstacles 0 (varint)
    0x90, 0x03,                         //     steps 400 (varint)
    0xc8, 0x01,                         //     trials 200 (varint)
    0x08,                               //     seed 8 (varint)
    0x00,                               //     trials_with_contacts 0
    0x00,                               //     trials_with_obstacle_entries 0
    0x00, 0x00, 0xc0, 0x3f,             //     worst_separation 1.5
    0x00,                               //     worst_clearance none
    0x0a, 0xd7, 0xa3, 0x3c,             //   conditions: dt 0.02
    0x01, 0x0a,                         //     update: symplectic, 10 sub-steps
    0x00,                               //     target: linear
    0x01,                               //     start: apart
    0xcd, 0xcc, 0x4c, 0x3d,             //   position_noise 0.05
    0xcd, 0xcc, 0x4c, 0x3d,             //   velocity_noise 0.05
    0x01,                               //   delay 1 (varint)
    0xcd, 0xcc, 0x4c, 0x3d,             //   loss 0.05
    0x3a, 0x3f, 0xab, 0x3d, 0xac, 0xaf, 0xb4, 0x3f,
    0x82, 0xb6, 0x49, 0x25, 0x98, 0x31, 0x90, 0x1a, //   subject
    0x58, 0x46, 0x93, 0xa6,             // CRC-32/ISO-HDLC of the 256 bytes before
];

/// A blob of `version` as that version wrote it: the header, the head
/// (`golden_v4_filtered_head()`), then `tail` (which ends in the CRC).
fn golden_with_head(version: u16, tail: &[u8]) -> Vec<u8> {
    let head = golden_v4_filtered_head();
    let mut b = b"FTGB".to_vec();
    b.extend_from_slice(&version.to_le_bytes());
    b.extend_from_slice(&((head.len() + tail.len() - 4) as u16).to_le_bytes());
    b.extend_from_slice(&head);
    b.extend_from_slice(tail);
    b
}

/// `filtered()`'s version-4 blob, as version 4 wrote it: the header, the
/// head, `GOLDEN_V4_FILTERED_TAIL`.
fn golden_v4_filtered() -> Vec<u8> {
    golden_with_head(4, &GOLDEN_V4_FILTERED_TAIL)
}

/// `sampled()`'s version-5 blob, as version 5 wrote it: the header, the
/// head, `GOLDEN_V5_SAMPLED_TAIL`.
fn golden_v5_sampled() -> Vec<u8> {
    golden_with_head(5, &GOLDEN_V5_SAMPLED_TAIL)
}

/// `covered()`'s version-6 blob: the header, the head, `GOLDEN_V6_COVERED_TAIL`.
fn golden_v6_covered() -> Vec<u8> {
    golden_with_head(6, &GOLDEN_V6_COVERED_TAIL)
}

#[test]
fn golden_bytes_of_version_4_read_with_their_certificates_bound() {
    let valid = decode(&golden_v4()).unwrap();
    assert_eq!((valid.record(), valid.version()), (&record(), 4));
    assert_eq!(valid.safety_filter(), None);
    assert_eq!(valid.verification(), Verification::Unverified(Uncertified::NoCertificate));
    let valid = decode(&golden_v4_filtered()).unwrap();
    assert_eq!(valid.version(), 4);
    // Its certificate binds the version-4 bytes: the subject they carry.
    let subject = &GOLDEN_V4_FILTERED_TAIL[GOLDEN_V4_FILTERED_TAIL.len() - 20..][..16];
    let mut expected = filtered();
    expected.certificate.as_mut().unwrap().subject = SubjectDigest(subject.try_into().unwrap());
    assert_eq!(valid.record(), &expected);
    assert_eq!(valid.record().world, None, "a version-4 filter runs the continuous barriers");
    assert_eq!(valid.safety_filter().map(|f| f.world().copied()), Some(None));
    assert_eq!(valid.verification().state(), VerificationState::Certified);
}

#[test]
fn golden_bytes_of_version_5_read_covering_their_one_scenario() {
    let valid = decode(&golden_v5()).unwrap();
    assert_eq!((valid.record(), valid.version()), (&record(), 5));
    assert_eq!(valid.safety_filter(), None);
    assert_eq!(valid.verification(), Verification::Unverified(Uncertified::NoCertificate));
    assert_eq!(sealed(5, &postcard::to_allocvec(&v5(&record())).unwrap()), golden_v5());
    // The version-5 record of `sampled()`, bound to its own payload, is those bytes.
    let bytes = golden_v5_sampled();
    assert_eq!(sealed(5, &postcard::to_allocvec(&v5(&sampled())).unwrap()), bytes);
    let valid = decode(&bytes).unwrap();
    assert_eq!(valid.version(), 5);
    // It reads as a version-6 record whose certificate covers its one
    // scenario, still bound: the subject the version-5 bytes carry.
    let subject = &GOLDEN_V5_SAMPLED_TAIL[GOLDEN_V5_SAMPLED_TAIL.len() - 20..][..16];
    let mut expected = sampled();
    expected.certificate.as_mut().unwrap().subject = SubjectDigest(subject.try_into().unwrap());
    assert_ne!(expected, sampled(), "the version-5 payload's digest is not the version-6 one's");
    assert_eq!(valid.record(), &expected);
    let c = valid.record().certificate.as_ref().unwrap();
    assert_eq!(c.scenarios.len(), 1);
    assert_eq!(c.primary(), Some(&obstacle_trials()));
    assert_eq!(valid.safety_filter().and_then(|f| f.world().copied()), Some(WORLD));
    assert_eq!(valid.verification(), Verification::Certified(c));
    assert_eq!(valid.verification().state(), VerificationState::Certified);
    // Written again it is a version-6 blob, which that subject does not bind.
    let again = decode(&blob(valid.record())).unwrap();
    assert_eq!(again.version(), 6);
    assert_eq!(again.verification(), Verification::Unverified(Uncertified::Mismatch));
}

#[test]
fn golden_bytes_of_version_6_with_two_scenarios_covered() {
    let plain = blob(&record());
    assert_eq!(plain, golden_v6());
    let valid = decode(&plain).unwrap();
    assert_eq!((valid.record(), valid.version()), (&record(), 6));
    assert_eq!(valid.safety_filter(), None);
    let bytes = blob(&covered());
    let head = golden_v4_filtered_head();
    assert_eq!(&bytes[..4], b"FTGB");
    assert_eq!(bytes[4..6], [0x06, 0x00], "version 6");
    assert_eq!(usize::from(u16::from_le_bytes([bytes[6], bytes[7]])), bytes.len() - 12);
    assert_eq!(&bytes[8..8 + head.len()], &head[..]);
    assert_eq!(bytes[8 + head.len()..], GOLDEN_V6_COVERED_TAIL);
    assert_eq!(bytes, golden_v6_covered());
    let valid = decode(&bytes).unwrap();
    assert_eq!((valid.record(), valid.version()), (&covered(), 6));
    let c = valid.record().certificate.as_ref().unwrap();
    assert_eq!(c.scenarios[..], [obstacle_trials(), free_trials()]);
    assert_eq!(c.primary().map(|s| s.scenario.as_str()), Some("paper-obstacles"));
    assert_eq!(c.covering("paper-free"), Some(&free_trials()));
    assert_eq!(valid.safety_filter().and_then(|f| f.world().copied()), Some(WORLD));
    assert_eq!(valid.verification(), Verification::Certified(c));
    // One scenario covered: `sampled()`, 30 bytes shorter (the free scenario's part).
    let one = blob(&sampled());
    assert_eq!(one.len(), bytes.len() - 30);
    let valid = decode(&one).unwrap();
    assert_eq!(valid.record(), &sampled());
    assert_eq!(valid.safety_filter().and_then(|f| f.world().copied()), Some(WORLD));
    assert_eq!(valid.verification().state(), VerificationState::Certified);
    // The continuous filter's blob: no world, the same certificate's fields.
    let continuous = decode(&blob(&filtered())).unwrap();
    assert_eq!(continuous.safety_filter().map(|f| f.world().copied()), Some(None));
    assert_eq!(continuous.verification().state(), VerificationState::Certified);
}

#[test]
fn a_sampled_world_needs_a_filter_and_the_certificate_s_own_world() {
    let mut slot = [0u8; MAX_BLOB_LEN];
    let no_filter = GainRecord { safety: None, ..sampled() };
    assert_eq!(encode(&no_filter, &mut slot), Err(EncodeError::Invalid(BlobError::WorldWithoutFilter)));
    for other in [
        World { dt: 0.01, ..WORLD },
        World { update: UpdateRule::Exact, ..WORLD },
        World { disturbance: Disturbance { delay: 2, ..WORLD.disturbance }, ..WORLD },
    ] {
        let r = GainRecord { world: Some(other), ..sampled() };
        assert_eq!(encode(&r, &mut slot), Err(EncodeError::Invalid(BlobError::WorldNotCertified)));
        // Uncertified, any valid world goes.
        let plain = GainRecord { certificate: None, ..r };
        assert!(encode(&plain, &mut slot).is_ok());
    }
    // A world the filter cannot run in is the filter's error.
    let pull = World { cooperation: Cooperation::Alone { neighbour_accel: 90.0 }, ..WORLD };
    let r = GainRecord { world: Some(pull), ..sampled() };
    assert_eq!(
        encode(&r, &mut slot),
        Err(EncodeError::Invalid(BlobError::Safety(SafetyError::NeighbourAccel)))
    );
    let blind = World { sight: Some(-1.0), ..WORLD };
    let r = GainRecord { world: Some(blind), ..sampled() };
    assert_eq!(encode(&r, &mut slot), Err(EncodeError::Invalid(BlobError::Safety(SafetyError::Sight))));
    // The same bytes decoded: the same errors.
    let mut b = blob(&sampled());
    let world_at = 8 + golden_v4_filtered_head().len() + 9;
    assert_eq!(b[world_at], 0x01);
    b[world_at + 1..world_at + 5].copy_from_slice(&0.01f32.to_le_bytes());
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::WorldNotCertified));
}

#[test]
fn the_subject_digest_is_the_sha512_of_the_prefix_and_the_payload_before_it() {
    assert_eq!(SUBJECT_PREFIX, b"flocktune certificate subject v1\0");
    let bytes = blob(&filtered());
    let payload = &bytes[8..bytes.len() - 4];
    let digest = payload_digest(payload).unwrap();
    assert_eq!(&payload[payload.len() - 16..], &digest.0, "the subject is the payload's last 16 bytes");
    assert_eq!(subject_digest(&filtered()), Some(digest));
    // What the record's certificate claims is irrelevant to its digest.
    let mut claimed = filtered();
    claimed.certificate.as_mut().unwrap().subject = SubjectDigest([0xAB; 16]);
    assert_eq!(subject_digest(&claimed), Some(digest));
    assert_eq!(subject_digest(&record()), None, "no certificate, no digest");
    assert_eq!(payload_digest(&[0; 15]), None);
}

#[test]
fn a_certificate_is_bound_to_every_field_of_its_record() {
    let good = filtered();
    assert!(matches!(decode(&blob(&good)).unwrap().verification(), Verification::Certified(_)));
    let gains = good.gains;
    let cert = good.certificate.clone().unwrap();
    // The certificate with its first scenario's trials edited.
    let part = |edit: fn(&mut ScenarioTrials)| {
        let mut c = cert.clone();
        edit(&mut c.scenarios[0]);
        Some(c)
    };
    // `covered()`'s, edited.
    let two = covered();
    let covered_edited = |edit: fn(&mut Certificate)| {
        let mut c = two.certificate.clone().unwrap();
        edit(&mut c);
        GainRecord { certificate: Some(c), ..two.clone() }
    };
    let edited = [
        GainRecord { gains: Gains { c1a: 5000.0, ..gains }, ..good.clone() },
        GainRecord { gains: Gains { c2t: gains.c2t * 1.0001, ..gains }, ..good.clone() },
        GainRecord { params: FlockParams { d: 7.0, ..good.params }, ..good.clone() },
        GainRecord { robot: RobotModel { max_accel: Some(200.0), ..GROUND }, ..good.clone() },
        GainRecord { safety: None, ..good.clone() },
        GainRecord {
            safety: Some(SafetySettings { margin: 0.1, ..SafetySettings::DEFAULT }),
            ..good.clone()
        },
        GainRecord { agents: 46, ..good.clone() },
        GainRecord { dimension: 3, ..good.clone() },
        GainRecord { fitness: 0.5, ..good.clone() },
        GainRecord { seed: 2, ..good.clone() },
        GainRecord { certificate: part(|s| s.trials = 1000), ..good.clone() },
        GainRecord { certificate: part(|s| s.seed = 8), ..good.clone() },
        GainRecord {
            certificate: Some(Certificate {
                conditions: TrialConditions { dt: 0.01, ..CONDITIONS },
                ..cert.clone()
            }),
            ..good.clone()
        },
        // A scenario claimed that the trials did not cover, one dropped,
        // the two in the other order, the second's trials edited.
        GainRecord {
            certificate: Some(Certificate {
                scenarios: heapless::Vec::from_slice(&[obstacle_trials(), free_trials()]).unwrap(),
                ..cert.clone()
            }),
            ..good.clone()
        },
        covered_edited(|c| c.scenarios.truncate(1)),
        covered_edited(|c| c.scenarios.reverse()),
        covered_edited(|c| c.scenarios[1].trials = 2000),
        covered_edited(|c| c.scenarios[1].worst_separation = 1.75),
    ];
    assert!(matches!(decode(&blob(&two)).unwrap().verification(), Verification::Certified(_)));
    for (i, r) in edited.iter().enumerate() {
        let valid = decode(&blob(r)).unwrap();
        assert_eq!(valid.verification(), Verification::Unverified(Uncertified::Mismatch), "edit {i}");
        assert_eq!(valid.verification().state(), VerificationState::Unverified);
        // Certified again, it is bound to the edited record.
        let mut again = r.clone();
        let c = again.certificate.take().unwrap();
        let again = certify(again, c);
        assert!(
            matches!(decode(&blob(&again)).unwrap().verification(), Verification::Certified(_)),
            "edit {i}"
        );
    }
}

#[test]
fn older_blobs_read_unverified_their_certificates_bind_no_gains() {
    let valid = decode(&GOLDEN_V1).unwrap();
    assert_eq!(valid.record(), &record());
    assert_eq!(valid.version(), 1);
    assert_eq!(*valid.robot().get(), RobotModel::PAPER);
    assert_eq!(valid.verification(), Verification::Unverified(Uncertified::NoCertificate));
    assert_eq!(sealed(1, &postcard::to_allocvec(&v1(&record())).unwrap()), GOLDEN_V1);

    let valid = decode(&GOLDEN_V2).unwrap();
    assert_eq!((valid.record(), valid.version()), (&record(), 2));
    assert_eq!(valid.verification(), Verification::Unverified(Uncertified::NoCertificate));
    // The same record from either version: the same law.
    let old = decode(&GOLDEN_V1).unwrap();
    assert_eq!(valid.law(TargetTerm::Linear), old.law(TargetTerm::Linear));
    assert_eq!(valid.law(TargetTerm::Linear).max_accel(), None);

    let valid = decode(&GOLDEN_V2_CERTIFIED).unwrap();
    assert_eq!(valid.version(), 2);
    assert_eq!(*valid.robot().get(), GROUND);
    assert_eq!(valid.record().certificate, None);
    assert_eq!(valid.verification(), Verification::Unverified(Uncertified::OlderFormat { version: 2 }));
    assert_eq!(valid.law(TargetTerm::Linear).max_accel(), Some(100.0));
    assert_eq!(sealed(2, &postcard::to_allocvec(&v2_certified()).unwrap()), GOLDEN_V2_CERTIFIED);

    // Version 3: version 2's payload, then the filter and the conditions.
    let v3 = GainRecordV3 {
        safety: Some(SafetySettings::DEFAULT),
        conditions: Some(CONDITIONS),
        ..GainRecordV3::from(v2_certified())
    };
    let valid = decode(&sealed(3, &postcard::to_allocvec(&v3).unwrap())).unwrap();
    assert_eq!(valid.version(), 3);
    assert_eq!(valid.verification(), Verification::Unverified(Uncertified::OlderFormat { version: 3 }));
    assert!(valid.safety_filter().is_some());
    let v3_plain = GainRecordV3::from(GainRecordV2 { certificate: None, ..v2_certified() });
    let valid = decode(&sealed(3, &postcard::to_allocvec(&v3_plain).unwrap())).unwrap();
    assert_eq!(valid.verification(), Verification::Unverified(Uncertified::NoCertificate));
    // An older blob that was invalid stays invalid.
    let bad = GainRecordV3 { conditions: Some(CONDITIONS), ..v3_plain.clone() };
    assert_eq!(
        decode(&sealed(3, &postcard::to_allocvec(&bad).unwrap())),
        Err(BlobError::ConditionsWithoutCertificate)
    );
    let bad = GainRecordV3 { conditions: Some(TrialConditions { dt: 0.0, ..CONDITIONS }), ..v3.clone() };
    assert_eq!(
        decode(&sealed(3, &postcard::to_allocvec(&bad).unwrap())),
        Err(BlobError::Conditions(ConditionsError::Dt))
    );
    let low = CertificateV3 { worst_separation: 0.1, ..certificate_v3() };
    let bad = GainRecordV3 { certificate: Some(low), ..v3 };
    assert_eq!(
        decode(&sealed(3, &postcard::to_allocvec(&bad).unwrap())),
        Err(BlobError::Certificate(CertificateError::SeparationBelowContact))
    );
}

#[test]
fn a_certificate_with_contacts_or_obstacle_entries_is_unsafe() {
    let contacts = covering(&[ScenarioTrials { trials_with_contacts: 3, ..obstacle_trials() }]);
    let entries = covering(&[ScenarioTrials { trials_with_obstacle_entries: 100, ..obstacle_trials() }]);
    // On the second scenario covered too.
    let second = covering(&[obstacle_trials(), ScenarioTrials { trials_with_contacts: 1, ..free_trials() }]);
    for c in [contacts, entries, second] {
        let r = certify(GainRecord { certificate: None, ..filtered() }, c);
        let valid = decode(&blob(&r)).unwrap();
        let c = r.certificate.as_ref().unwrap();
        assert_eq!(valid.verification(), Verification::Unsafe(c));
        assert_eq!(valid.verification().state(), VerificationState::Unsafe);
        assert_eq!(valid.verification().certificate(), Some(c));
    }
}

#[test]
fn round_trips_in_both_dimensions_and_at_the_largest_size() {
    for dimension in [2, 3] {
        let r = certify(GainRecord { dimension, certificate: None, ..filtered() }, certificate());
        assert_eq!(decode(&blob(&r)).unwrap().record(), &r);
    }
    // The longest names, the most scenarios and largest valid varints:
    // the blob must still fit the slot, which postcard's MaxSize sizes for
    // any u32 (5 varint bytes) and u16 (3); the largest valid flock size
    // and steps, 10^6, take 3, the largest delay, 100, takes 1, 64
    // obstacles 1.
    let name = |c: &str| heapless::String::<32>::try_from(c.repeat(32).as_str()).unwrap();
    let largest = |scenario| ScenarioTrials {
        scenario,
        scenario_facts: ScenarioFacts { steps: MAX_STEPS, dt: 0.02, obstacles: 64 },
        steps: MAX_STEPS,
        trials: u32::MAX,
        seed: u64::MAX,
        trials_with_contacts: u32::MAX,
        trials_with_obstacle_entries: u32::MAX,
        ..obstacle_trials()
    };
    let big = certify(
        GainRecord {
            agents: MAX_AGENTS,
            seed: u64::MAX,
            scenario: name("x"),
            world: Some(World {
                update: UpdateRule::Symplectic(10_000),
                disturbance: Disturbance { delay: Disturbance::MAX_DELAY, ..WORLD.disturbance },
                ..WORLD
            }),
            certificate: None,
            ..filtered()
        },
        Certificate {
            conditions: TrialConditions { update: UpdateRule::Symplectic(10_000), ..CONDITIONS },
            disturbance: Disturbance { delay: Disturbance::MAX_DELAY, ..certificate().disturbance },
            ..covering(&[largest(name("x")), largest(name("y"))])
        },
    );
    let bytes = blob(&big);
    // 2 bytes short of the agents' varint; on each scenario 2 of each
    // step count's and 2 of the obstacles'; 3 of the sub-steps', 4 of the
    // delay's, and the world's sub-steps and delay again.
    assert_eq!(bytes.len(), MAX_BLOB_LEN - 2 - 2 * (2 + 2 + 2) - 3 - 4 - 3 - 4);
    assert_eq!(decode(&bytes).unwrap().record(), &big);
    let mut slot = [0u8; MAX_BLOB_LEN];
    let too_many = GainRecord { agents: MAX_AGENTS + 1, ..big };
    assert_eq!(
        encode(&too_many, &mut slot),
        Err(EncodeError::Invalid(BlobError::TooManyAgents(MAX_AGENTS + 1)))
    );
}

#[test]
fn slot_size_is_postcards_max_size_plus_header_and_crc() {
    // Version 1's largest payload, the robot model, an optional filter,
    // an optional world and an optional certificate: a length byte, two
    // scenarios' trials (name 33, facts 5 + 4 + 3, steps 5, trials 5, seed
    // 10, counts 10, separation 4, clearance 5), conditions 12,
    // disturbance 17 and digest 16.
    let scenario = 33 + 12 + 5 + 5 + 10 + 10 + 4 + 5;
    assert_eq!(scenario, 84);
    assert_eq!(MAX_PAYLOAD_LEN, 113 + 19 + 1 + 8 + 1 + 37 + 1 + (1 + 2 * scenario + 12 + 17 + 16));
    assert_eq!(MAX_BLOB_LEN, 8 + 394 + 4);
}

#[test]
fn every_rejection_has_its_own_error() {
    for good in [
        GOLDEN_V1.to_vec(),
        GOLDEN_V2.to_vec(),
        golden_v4(),
        golden_v5(),
        golden_v5_sampled(),
        golden_v6(),
        blob(&sampled()),
        golden_v6_covered(),
    ] {
        let n = good.len();
        assert_eq!(decode(&good[..5]), Err(BlobError::Truncated { needed: 8, found: 5 }));
        assert_eq!(decode(&good[..n - 1]), Err(BlobError::Truncated { needed: n, found: n - 1 }));
        assert_eq!(decode(&[]), Err(BlobError::Truncated { needed: 8, found: 0 }));

        let mut b = good.clone();
        b[0] = b'X';
        assert_eq!(decode(&b), Err(BlobError::BadMagic));

        for version in [0, 8, 0x0100] {
            let mut b = good.clone();
            b[4..6].copy_from_slice(&u16::to_le_bytes(version));
            assert_eq!(decode(&b), Err(BlobError::UnsupportedVersion(version)));
        }

        let mut b = good.clone();
        b[6..8].copy_from_slice(&395u16.to_le_bytes());
        assert_eq!(decode(&b), Err(BlobError::PayloadTooLong(395)));

        let mut b = good.clone();
        b.push(0);
        assert_eq!(decode(&b), Err(BlobError::TrailingBytes(1)));

        let mut b = good.clone();
        b[20] ^= 0x01;
        assert!(matches!(decode(&b), Err(BlobError::BadCrc { .. })));

        // A payload whose name length runs past its end, CRC made right.
        let mut b = good.clone();
        b[8 + 2 + 36 + 24] = 60;
        reseal(&mut b);
        assert_eq!(decode(&b), Err(BlobError::Malformed));
    }
    // Each version's payload under the other's number: too long for
    // version 1, cut short for version 2 and 4, one byte long for 4; a
    // certificate of one layout read as the other's.
    let mut b = GOLDEN_V2.to_vec();
    b[4] = 1;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));
    let mut b = GOLDEN_V1.to_vec();
    b[4] = 2;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));
    let mut b = GOLDEN_V2.to_vec();
    b[4] = 4;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));
    let mut b = golden_v5();
    b[4] = 4;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));
    let mut b = golden_v4();
    b[4] = 5;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));
    let mut b = golden_v5_sampled();
    b[4] = 6;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));
    let mut b = golden_v6_covered();
    b[4] = 5;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));
    // More scenarios than a certificate covers.
    let mut b = golden_v6_covered();
    let count_at = 8 + golden_v4_filtered_head().len() + 9 + 30 + 1;
    assert_eq!(b[count_at], 0x02, "the scenarios' count");
    b[count_at] = 3;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));
    // An option tag other than 0 or 1 (max_speed's).
    let mut b = GOLDEN_V2.to_vec();
    b[8 + 78 + 4] = 2;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));

    // Encoding refuses invalid records, so build the blob by hand.
    let with = |r: GainRecord| decode(&sealed(6, &postcard::to_allocvec(&r).unwrap()));
    assert_eq!(with(GainRecord { dimension: 4, ..record() }), Err(BlobError::Dimension(4)));
    assert_eq!(with(GainRecord { agents: 0, ..record() }), Err(BlobError::NoAgents));
    assert_eq!(with(GainRecord { agents: u32::MAX, ..record() }), Err(BlobError::TooManyAgents(u32::MAX)));
    for fitness in [f32::INFINITY, -5.0, -0.001] {
        assert_eq!(with(GainRecord { fitness, ..record() }), Err(BlobError::Fitness), "{fitness}");
    }
    assert!(with(GainRecord { fitness: f32::NAN, ..record() }).is_ok(), "NaN: fitness unknown");
    let name = heapless::String::try_from("a\u{1b}[2Jb").unwrap();
    assert_eq!(with(GainRecord { scenario: name, ..record() }), Err(BlobError::ScenarioName));
    let gains = record().gains;
    assert_eq!(
        with(GainRecord { gains: Gains { c1a: f32::NAN, ..gains }, ..record() }),
        Err(BlobError::Gains(GainsError::NotFinite(GainField::C1a)))
    );
    assert_eq!(
        with(GainRecord { gains: Gains { c2b: -1.0, ..gains }, ..record() }),
        Err(BlobError::Gains(GainsError::NotPositive(GainField::C2b)))
    );
    assert_eq!(
        with(GainRecord { gains: Gains { c1t: 2e6, ..gains }, ..record() }),
        Err(BlobError::Gains(GainsError::TooLarge(GainField::C1t)))
    );
    // Outside the paper's ordering (c1t above c1b): physically meaningful, so accepted.
    let unordered = GainRecord { gains: Gains { c1t: 2000.0, ..gains }, ..record() };
    assert_eq!(with(unordered.clone()).map(|b| b.record().clone()), Ok(unordered));
    assert_eq!(
        with(GainRecord { params: FlockParams { r: 1.0, ..FlockParams::PAPER }, ..record() }),
        Err(BlobError::Params(ParamsError::RangeNotAboveDistance))
    );

    // The robot model.
    let robot = |robot: RobotModel| with(GainRecord { robot, ..filtered() });
    assert_eq!(robot(RobotModel { radius: -1.0, ..GROUND }), Err(BlobError::Robot(RobotError::Radius)));
    assert_eq!(
        robot(RobotModel { max_speed: Some(0.0), ..GROUND }),
        Err(BlobError::Robot(RobotError::MaxSpeed))
    );
    assert_eq!(
        robot(RobotModel { max_accel: Some(f32::NAN), ..GROUND }),
        Err(BlobError::Robot(RobotError::MaxAccel))
    );
    assert_eq!(
        robot(RobotModel { actuator_lag: Some(-0.1), ..GROUND }),
        Err(BlobError::Robot(RobotError::ActuatorLag))
    );

    // The certificate: each of its defects, through the blob.
    let cert = |c: Certificate| with(GainRecord { certificate: Some(c), ..filtered() });
    let part = |s: ScenarioTrials| cert(covering(&[s]));
    let bad = |e| Err(BlobError::Certificate(e));
    let c = certificate();
    let s = obstacle_trials();
    let control = heapless::String::try_from("a\tb").unwrap();
    assert_eq!(part(ScenarioTrials { scenario: control, ..s.clone() }), bad(CertificateError::ScenarioName));
    let facts = ScenarioFacts { steps: 400, dt: 0.02, obstacles: 2 };
    assert_eq!(
        part(ScenarioTrials { scenario_facts: ScenarioFacts { steps: 0, ..facts }, ..s.clone() }),
        bad(CertificateError::ScenarioSteps(0))
    );
    assert_eq!(
        part(ScenarioTrials { scenario_facts: ScenarioFacts { dt: 1e-30, ..facts }, ..s.clone() }),
        bad(CertificateError::ScenarioDt)
    );
    assert_eq!(
        part(ScenarioTrials { scenario_facts: ScenarioFacts { obstacles: 65, ..facts }, ..s.clone() }),
        bad(CertificateError::ScenarioObstacles(65))
    );
    assert_eq!(part(ScenarioTrials { steps: 0, ..s.clone() }), bad(CertificateError::NoSteps));
    assert_eq!(
        part(ScenarioTrials { steps: MAX_STEPS + 1, ..s.clone() }),
        bad(CertificateError::TooManySteps(MAX_STEPS + 1))
    );
    for dt in [f32::NAN, 0.0, 1e-30] {
        assert_eq!(
            cert(Certificate { conditions: TrialConditions { dt, ..CONDITIONS }, ..c.clone() }),
            bad(CertificateError::Conditions(ConditionsError::Dt)),
            "{dt}"
        );
    }
    assert_eq!(
        cert(Certificate {
            conditions: TrialConditions { update: UpdateRule::Symplectic(0), ..CONDITIONS },
            ..c.clone()
        }),
        bad(CertificateError::Conditions(ConditionsError::Substeps(0)))
    );
    assert_eq!(
        cert(Certificate { disturbance: Disturbance { delay: 101, ..c.disturbance }, ..c.clone() }),
        bad(CertificateError::Disturbance(DisturbanceError::Delay(101)))
    );
    assert_eq!(part(ScenarioTrials { trials: 0, ..s.clone() }), bad(CertificateError::NoTrials));
    assert_eq!(
        part(ScenarioTrials { trials_with_contacts: 101, ..s.clone() }),
        bad(CertificateError::ContactsAboveTrials(101))
    );
    assert_eq!(
        part(ScenarioTrials { trials_with_obstacle_entries: 101, ..s.clone() }),
        bad(CertificateError::ObstacleEntriesAboveTrials(101))
    );
    assert_eq!(
        part(ScenarioTrials { worst_separation: -1.0, ..s.clone() }),
        bad(CertificateError::WorstSeparation)
    );
    assert_eq!(
        part(ScenarioTrials { worst_clearance: Some(f32::NAN), ..s.clone() }),
        bad(CertificateError::WorstClearance)
    );
    // A negative clearance (a robot inside an obstacle) is a finding, not a defect.
    assert!(part(ScenarioTrials {
        worst_clearance: Some(-2.0),
        trials_with_obstacle_entries: 1,
        ..s.clone()
    })
    .is_ok());
    // No scenario, one covered twice, and a defect of the second scenario's.
    assert_eq!(cert(covering(&[])), bad(CertificateError::NoScenarios));
    assert_eq!(cert(covering(&[s.clone(), s.clone()])), bad(CertificateError::RepeatedScenario));
    assert_eq!(
        cert(covering(&[s.clone(), ScenarioTrials { trials: 0, ..free_trials() }])),
        bad(CertificateError::NoTrials)
    );
    assert_eq!(
        cert(covering(&[s.clone(), ScenarioTrials { worst_separation: 0.5, ..free_trials() }])),
        bad(CertificateError::SeparationBelowContact)
    );
    assert!(cert(covering(&[s, free_trials()])).is_ok());

    // The safety filter.
    let safety =
        |s: SafetySettings, robot: RobotModel| with(GainRecord { safety: Some(s), robot, ..filtered() });
    let d = SafetySettings::DEFAULT;
    assert_eq!(safety(d, RobotModel::PAPER), Err(BlobError::Safety(SafetyError::NoAccelLimit)));
    assert_eq!(
        safety(SafetySettings { margin: -1.0, ..d }, GROUND),
        Err(BlobError::Safety(SafetyError::Margin))
    );
    assert_eq!(
        safety(SafetySettings { gamma: 0.0, ..d }, GROUND),
        Err(BlobError::Safety(SafetyError::Gamma))
    );
    // An enum variant index past the last (the start rule's).
    let mut b = blob(&filtered());
    // After the filter (9 bytes), no world (1), the certificate's tag and
    // count (2), its one scenario's trials (38) and the conditions' dt,
    // update and target (7).
    let start = 8 + golden_v4_filtered_head().len() + 9 + 1 + 2 + 38 + 7;
    assert_eq!(b[start], 0x01, "the start rule");
    b[start] = 2;
    reseal(&mut b);
    assert_eq!(decode(&b), Err(BlobError::Malformed));
}

#[test]
fn the_braking_check_is_written_as_version_7_every_other_record_as_version_6() {
    // A world naming the braking check (rule S14): version 7, which a
    // reader of versions up to 6 refuses as a version it does not read.
    let world = World { cooperation: Cooperation::Braking, update: UpdateRule::Exact, ..WORLD };
    let braking = GainRecord { world: Some(world), certificate: None, ..filtered() };
    assert_eq!(written_version(&braking), 7);
    let b = blob(&braking);
    assert_eq!(b[4..6], 7u16.to_le_bytes());
    let valid = decode(&b).unwrap();
    assert_eq!((valid.version(), valid.record()), (7, &braking));
    assert_eq!(ValidBlob::from_record(braking.clone()).unwrap().version(), 7);
    // Every other record, with or without a world: version 6, as before.
    for other in [filtered(), sampled(), covered()] {
        let b = blob(&other);
        assert_eq!(b[4..6], 6u16.to_le_bytes());
        assert_eq!(decode(&b).unwrap().version(), 6);
    }
    // The same payload labelled version 6, as flocktune wrote it before
    // version 7: read, as version 6.
    let mut six = b.clone();
    six[4..6].copy_from_slice(&6u16.to_le_bytes());
    reseal(&mut six);
    let valid = decode(&six).unwrap();
    assert_eq!((valid.version(), valid.record()), (6, &braking));
    // No version-5 blob names the check, which came with version 6.
    let five = sealed(5, &postcard::to_allocvec(&v5(&braking)).unwrap());
    assert_eq!(decode(&five), Err(BlobError::Malformed));
    let shared = GainRecord { world: Some(World { cooperation: Cooperation::Shared, ..world }), ..braking };
    assert!(decode(&sealed(5, &postcard::to_allocvec(&v5(&shared)).unwrap())).is_ok());
}

#[test]
fn errors_name_the_versions_read() {
    assert_eq!(
        BlobError::UnsupportedVersion(8).to_string(),
        "gain blob format version 8 is not supported (this firmware reads versions 1 to 7)"
    );
    assert_eq!(
        BlobError::Certificate(CertificateError::NoTrials).to_string(),
        "gain blob: certificate: no trials were run"
    );
}

#[test]
fn encoding_refuses_invalid_records_and_small_buffers() {
    let bad = GainRecord { gains: Gains { c1t: 0.0, ..record().gains }, ..record() };
    let mut slot = [0u8; MAX_BLOB_LEN];
    assert_eq!(
        encode(&bad, &mut slot),
        Err(EncodeError::Invalid(BlobError::Gains(GainsError::NotPositive(GainField::C1t))))
    );
    let none = covering(&[ScenarioTrials { trials: 0, ..obstacle_trials() }]);
    let bad = GainRecord { certificate: Some(none), ..filtered() };
    assert_eq!(
        encode(&bad, &mut slot),
        Err(EncodeError::Invalid(BlobError::Certificate(CertificateError::NoTrials)))
    );
    let mut small = [0u8; 40];
    assert_eq!(encode(&record(), &mut small), Err(EncodeError::BufferTooSmall { needed: MAX_BLOB_LEN }));
    // Room for the version-6 blob of `record()` and not a byte more: it fits.
    let mut exact = [0u8; 100];
    assert_eq!(encode(&record(), &mut exact), Ok(100));
    assert_eq!(exact[..], golden_v6()[..]);
    let mut short = [0u8; 99];
    assert_eq!(encode(&record(), &mut short), Err(EncodeError::BufferTooSmall { needed: MAX_BLOB_LEN }));
}
