//! The tuned-gains record that a gain blob carries (see `docs/wire-format.md`).
//!
//! A version-6 blob carries a [`GainRecord`], whose certificate covers
//! each scenario its trials ran on and holds the trial conditions and a
//! digest of what it certifies, and which names the sampled world its
//! safety filter's barriers are derived for. A version-5 blob carries a
//! [`GainRecordV5`]: the same record with a certificate of one scenario
//! ([`CertificateV5`]); a version-4 blob a [`GainRecordV4`]: that record
//! without the world (the continuous barriers), its certificate still binding. Version-3, -2
//! and -1 blobs carry the older [`GainRecordV3`], [`GainRecordV2`] and
//! [`GainRecordV1`]; each of those payloads starts with exactly the bytes
//! of the version before it, and each reads as a [`GainRecord`] without a
//! certificate (a version-2 or -3 certificate binds no gains, so it
//! certifies none; [`Legacy`] says whether one was there).

use heapless::String;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::barriers::World;
use crate::certificate::{Certificate, CertificateV3, CertificateV5};
use crate::conditions::TrialConditions;
use crate::robot::{RobotModel, SafetySettings};
use crate::scenario::MAX_NAME_LEN;
use crate::{FlockParams, Gains};

/// What the optimiser found for one flock, as flashed onto its robots
/// (the payload of a version-6 gain blob).
///
/// Serialised with postcard inside a gain blob, whose header adds a magic,
/// a format version, the payload length and a CRC-32.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct GainRecord {
    /// Dimension m the gains were tuned in (2 or 3).
    pub dimension: u8,
    /// Flock size n the gains were tuned for.
    pub agents: u32,
    /// The flocking parameters the gains go with.
    pub params: FlockParams,
    /// The six gains.
    pub gains: Gains,
    /// Name of the scenario they were tuned on.
    pub scenario: String<MAX_NAME_LEN>,
    /// The fitness F (equation 7) they reached.
    pub fitness: f32,
    /// The optimiser's seed.
    pub seed: u64,
    /// The robot the gains were tuned for: its body, which decides what
    /// counts as a contact, and its actuator limits, which the firmware's
    /// control law enforces ([`RobotModel::PAPER`] for a version-1 blob).
    pub robot: RobotModel,
    /// The safety filter the robots run with these gains, or none.
    pub safety: Option<SafetySettings>,
    /// The sampled world the filter's barriers are derived for (rules S5
    /// to S13), or none: the continuous barriers (S1, S2). Only with a
    /// filter, and the world of the certificate's trials when there is one.
    /// (Without the crate's `sampled-barriers` feature a record that names
    /// one is refused as it is read.)
    #[cfg_attr(not(feature = "sampled-barriers"), serde(deserialize_with = "crate::barriers::unread_world"))]
    pub world: Option<World>,
    /// What a Monte-Carlo verification of the gains on `robot` found, and
    /// how its trials ran, or none: the gains are unverified.
    pub certificate: Option<Certificate>,
}

/// The payload of a version-5 gain blob: a version-6 record whose
/// certificate covers one scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct GainRecordV5 {
    /// Dimension m the gains were tuned in (2 or 3).
    pub dimension: u8,
    /// Flock size n the gains were tuned for.
    pub agents: u32,
    /// The flocking parameters the gains go with.
    pub params: FlockParams,
    /// The six gains.
    pub gains: Gains,
    /// Name of the scenario they were tuned on.
    pub scenario: String<MAX_NAME_LEN>,
    /// The fitness F (equation 7) they reached.
    pub fitness: f32,
    /// The optimiser's seed.
    pub seed: u64,
    /// The robot the gains were tuned for.
    pub robot: RobotModel,
    /// The safety filter the robots run with these gains, or none.
    pub safety: Option<SafetySettings>,
    /// The sampled world the filter's barriers are derived for, or none.
    #[cfg_attr(not(feature = "sampled-barriers"), serde(deserialize_with = "crate::barriers::unread_world"))]
    pub world: Option<World>,
    /// What a verification on one scenario found, or none.
    pub certificate: Option<CertificateV5>,
}

impl From<GainRecordV5> for GainRecord {
    /// The version-5 record as a version-6 one: its certificate covering
    /// its one scenario (it binds the version-5 payload's bytes).
    fn from(v5: GainRecordV5) -> Self {
        Self {
            dimension: v5.dimension,
            agents: v5.agents,
            params: v5.params,
            gains: v5.gains,
            scenario: v5.scenario,
            fitness: v5.fitness,
            seed: v5.seed,
            robot: v5.robot,
            safety: v5.safety,
            world: v5.world,
            certificate: v5.certificate.map(Certificate::from),
        }
    }
}

/// The payload of a version-4 gain blob: a version-5 record without the
/// sampled world (its filter, if any, runs the continuous barriers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct GainRecordV4 {
    /// Dimension m the gains were tuned in (2 or 3).
    pub dimension: u8,
    /// Flock size n the gains were tuned for.
    pub agents: u32,
    /// The flocking parameters the gains go with.
    pub params: FlockParams,
    /// The six gains.
    pub gains: Gains,
    /// Name of the scenario they were tuned on.
    pub scenario: String<MAX_NAME_LEN>,
    /// The fitness F (equation 7) they reached.
    pub fitness: f32,
    /// The optimiser's seed.
    pub seed: u64,
    /// The robot the gains were tuned for.
    pub robot: RobotModel,
    /// The safety filter the robots run with these gains, or none.
    pub safety: Option<SafetySettings>,
    /// What a verification found, or none.
    pub certificate: Option<CertificateV5>,
}

impl From<GainRecordV4> for GainRecord {
    /// The version-4 record as a version-6 one: continuous barriers, its
    /// certificate kept (it binds the version-4 payload's bytes).
    fn from(v4: GainRecordV4) -> Self {
        Self {
            dimension: v4.dimension,
            agents: v4.agents,
            params: v4.params,
            gains: v4.gains,
            scenario: v4.scenario,
            fitness: v4.fitness,
            seed: v4.seed,
            robot: v4.robot,
            safety: v4.safety,
            world: None,
            certificate: v4.certificate.map(Certificate::from),
        }
    }
}

/// Whether an older record carried a certificate, which a version-4
/// record cannot take over (it binds no gains).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Legacy {
    /// No certificate.
    Uncertified,
    /// A version-2 or -3 certificate, dropped.
    CertificateDropped,
}

/// The payload of a version-3 gain blob: the version-2 record, then the
/// safety filter and the trial conditions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct GainRecordV3 {
    /// Dimension m the gains were tuned in (2 or 3).
    pub dimension: u8,
    /// Flock size n the gains were tuned for.
    pub agents: u32,
    /// The flocking parameters the gains go with.
    pub params: FlockParams,
    /// The six gains.
    pub gains: Gains,
    /// Name of the scenario they were tuned on.
    pub scenario: String<MAX_NAME_LEN>,
    /// The fitness F (equation 7) they reached.
    pub fitness: f32,
    /// The optimiser's seed.
    pub seed: u64,
    /// The robot the gains were tuned for.
    pub robot: RobotModel,
    /// What a verification found, or none.
    pub certificate: Option<CertificateV3>,
    /// The safety filter the robots run with these gains, or none.
    pub safety: Option<SafetySettings>,
    /// How the certificate's trials were simulated, or none (the defaults).
    pub conditions: Option<TrialConditions>,
}

impl GainRecordV3 {
    /// The record as a current one, without its certificate, and whether it had one.
    pub fn upgrade(self) -> (GainRecord, Legacy) {
        let legacy =
            if self.certificate.is_some() { Legacy::CertificateDropped } else { Legacy::Uncertified };
        let record = GainRecord {
            dimension: self.dimension,
            agents: self.agents,
            params: self.params,
            gains: self.gains,
            scenario: self.scenario,
            fitness: self.fitness,
            seed: self.seed,
            robot: self.robot,
            safety: self.safety,
            world: None,
            certificate: None,
        };
        (record, legacy)
    }
}

/// The payload of a version-2 gain blob: a version-3 record without the
/// safety filter and the trial conditions, field for field in the same order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct GainRecordV2 {
    /// Dimension m the gains were tuned in (2 or 3).
    pub dimension: u8,
    /// Flock size n the gains were tuned for.
    pub agents: u32,
    /// The flocking parameters the gains go with.
    pub params: FlockParams,
    /// The six gains.
    pub gains: Gains,
    /// Name of the scenario they were tuned on.
    pub scenario: String<MAX_NAME_LEN>,
    /// The fitness F (equation 7) they reached.
    pub fitness: f32,
    /// The optimiser's seed.
    pub seed: u64,
    /// The robot the gains were tuned for.
    pub robot: RobotModel,
    /// What a verification found, or none.
    pub certificate: Option<CertificateV3>,
}

impl From<GainRecordV2> for GainRecordV3 {
    /// The version-2 record as a version-3 one: no safety filter, the default trial conditions.
    fn from(v2: GainRecordV2) -> Self {
        Self {
            dimension: v2.dimension,
            agents: v2.agents,
            params: v2.params,
            gains: v2.gains,
            scenario: v2.scenario,
            fitness: v2.fitness,
            seed: v2.seed,
            robot: v2.robot,
            certificate: v2.certificate,
            safety: None,
            conditions: None,
        }
    }
}

/// The payload of a version-1 gain blob: a version-2 record without its
/// robot model and certificate, field for field in the same order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct GainRecordV1 {
    /// Dimension m the gains were tuned in (2 or 3).
    pub dimension: u8,
    /// Flock size n the gains were tuned for.
    pub agents: u32,
    /// The flocking parameters the gains go with.
    pub params: FlockParams,
    /// The six gains.
    pub gains: Gains,
    /// Name of the scenario they were tuned on.
    pub scenario: String<MAX_NAME_LEN>,
    /// The fitness F (equation 7) they reached.
    pub fitness: f32,
    /// The optimiser's seed.
    pub seed: u64,
}

impl From<GainRecordV1> for GainRecordV3 {
    /// The version-1 record as a version-3 one: for the paper's robot, unverified.
    fn from(v1: GainRecordV1) -> Self {
        Self {
            dimension: v1.dimension,
            agents: v1.agents,
            params: v1.params,
            gains: v1.gains,
            scenario: v1.scenario,
            fitness: v1.fitness,
            seed: v1.seed,
            robot: RobotModel::PAPER,
            certificate: None,
            safety: None,
            conditions: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v1() -> GainRecordV1 {
        GainRecordV1 {
            dimension: 2,
            agents: 45,
            params: FlockParams::PAPER,
            gains: Gains::paper(45).unwrap(),
            scenario: String::try_from("paper-free").unwrap(),
            fitness: 0.25,
            seed: 1,
        }
    }

    #[test]
    fn a_version_2_payload_extends_the_version_1_one() {
        let old = v1();
        let new = GainRecordV3::from(old.clone());
        assert_eq!((new.robot, new.certificate.is_none()), (RobotModel::PAPER, true));
        let a = postcard::to_allocvec(&old).unwrap();
        let b = postcard::to_allocvec(&new).unwrap();
        assert_eq!(b[..a.len()], a[..]);
        // The paper's robot (7 bytes) and no certificate (1 byte), then
        // version 3's absent filter and conditions (1 byte each).
        assert_eq!(b[a.len()..], [0, 0, 0, 0x3f, 0, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn a_version_3_payload_extends_the_version_2_one() {
        let old = GainRecordV2 {
            dimension: 2,
            agents: 45,
            params: FlockParams::PAPER,
            gains: Gains::paper(45).unwrap(),
            scenario: String::try_from("paper-free").unwrap(),
            fitness: 0.25,
            seed: 1,
            robot: RobotModel::PAPER,
            certificate: None,
        };
        let new = GainRecordV3::from(old.clone());
        assert_eq!((new.safety, new.conditions), (None, None));
        let a = postcard::to_allocvec(&old).unwrap();
        let b = postcard::to_allocvec(&new).unwrap();
        assert_eq!(b[..a.len()], a[..]);
        // No filter, no conditions: one byte each.
        assert_eq!(b[a.len()..], [0, 0]);
    }

    #[test]
    fn a_version_4_payload_shares_version_2s_first_fields() {
        let v3 = GainRecordV3::from(v1());
        let (v4, legacy) = v3.clone().upgrade();
        assert_eq!(legacy, Legacy::Uncertified);
        let a = postcard::to_allocvec(&v1()).unwrap();
        let b = postcard::to_allocvec(&v4).unwrap();
        // The version-1 fields and the robot, then no filter, no world and
        // no certificate.
        assert_eq!(b[..a.len()], a[..]);
        assert_eq!(b[a.len()..], [0, 0, 0, 0x3f, 0, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn a_version_5_payload_is_a_version_4_one_with_the_world_before_the_certificate() {
        let (v5, _) = GainRecordV3::from(v1()).upgrade();
        let v4 = GainRecordV4 {
            dimension: v5.dimension,
            agents: v5.agents,
            params: v5.params,
            gains: v5.gains,
            scenario: v5.scenario.clone(),
            fitness: v5.fitness,
            seed: v5.seed,
            robot: v5.robot,
            safety: v5.safety,
            certificate: None,
        };
        assert_eq!(GainRecord::from(v4.clone()), v5);
        let a = postcard::to_allocvec(&v4).unwrap();
        let b = postcard::to_allocvec(&v5).unwrap();
        // Up to the filter alike; then the absent world's byte.
        assert_eq!(b[..a.len() - 1], a[..a.len() - 1]);
        assert_eq!(b[a.len() - 1..], [0, 0]);
    }

    #[test]
    fn the_largest_payloads() {
        assert_eq!(GainRecordV1::POSTCARD_MAX_SIZE, 113);
        assert_eq!(CertificateV3::POSTCARD_MAX_SIZE, 89);
        assert_eq!(GainRecordV2::POSTCARD_MAX_SIZE, 113 + RobotModel::POSTCARD_MAX_SIZE + 1 + 89);
        // dt (4), the update rule (1 + 5), the target term (1), the start rule (1).
        assert_eq!(TrialConditions::POSTCARD_MAX_SIZE, 12);
        assert_eq!(
            GainRecordV3::POSTCARD_MAX_SIZE,
            GainRecordV2::POSTCARD_MAX_SIZE + 1 + SafetySettings::POSTCARD_MAX_SIZE + 1 + 12
        );
        assert_eq!(
            GainRecordV4::POSTCARD_MAX_SIZE,
            113 + RobotModel::POSTCARD_MAX_SIZE
                + 1
                + SafetySettings::POSTCARD_MAX_SIZE
                + 1
                + CertificateV5::POSTCARD_MAX_SIZE
        );
        assert_eq!(
            GainRecordV5::POSTCARD_MAX_SIZE,
            GainRecordV4::POSTCARD_MAX_SIZE + 1 + World::POSTCARD_MAX_SIZE
        );
        assert_eq!(
            GainRecord::POSTCARD_MAX_SIZE,
            GainRecordV5::POSTCARD_MAX_SIZE - CertificateV5::POSTCARD_MAX_SIZE
                + Certificate::POSTCARD_MAX_SIZE
        );
    }
}
