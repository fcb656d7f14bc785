//! The tuned-gains record that a gain blob carries (see `docs/wire-format.md`).
//!
//! A version-2 blob carries a [`GainRecord`]; a version-1 blob carries the
//! older [`GainRecordV1`], read as a [`GainRecord`] for the paper's robot
//! without a certificate. A version-2 payload starts with exactly the
//! bytes of the version-1 one.

use heapless::String;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::certificate::Certificate;
use crate::robot::RobotModel;
use crate::scenario::MAX_NAME_LEN;
use crate::{FlockParams, Gains};

/// What the optimiser found for one flock, as flashed onto its robots
/// (the payload of a version-2 gain blob).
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
    /// What a Monte-Carlo verification of the gains on `robot` found, or
    /// none: the gains are unverified (always so in a version-1 blob).
    pub certificate: Option<Certificate>,
}

/// The payload of a version-1 gain blob: a [`GainRecord`] without its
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

impl From<GainRecordV1> for GainRecord {
    /// The version-1 record as a current one: for the paper's robot, unverified.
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
        let new = GainRecord::from(old.clone());
        assert_eq!((new.robot, new.certificate.is_none()), (RobotModel::PAPER, true));
        let a = postcard::to_allocvec(&old).unwrap();
        let b = postcard::to_allocvec(&new).unwrap();
        assert_eq!(b[..a.len()], a[..]);
        // The paper's robot (7 bytes) and no certificate (1 byte).
        assert_eq!(b[a.len()..], [0, 0, 0, 0x3f, 0, 0, 0, 0]);
    }

    #[test]
    fn the_largest_payloads() {
        assert_eq!(GainRecordV1::POSTCARD_MAX_SIZE, 113);
        assert_eq!(Certificate::POSTCARD_MAX_SIZE, 89);
        assert_eq!(GainRecord::POSTCARD_MAX_SIZE, 113 + RobotModel::POSTCARD_MAX_SIZE + 1 + 89);
    }
}
