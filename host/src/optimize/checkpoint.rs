//! The saved state of an interrupted optimisation: what the run was (its
//! [`Fingerprint`]) and where the search stopped ([`SearchState`]), bit-exact.
//!
//! ```text
//! offset  size  field
//! 0       4     magic "FTCK"
//! 4       2     format version, u16 little-endian (7)
//! 6       4     payload length L, u32 little-endian
//! 10      L     payload: the postcard-encoded Checkpoint
//! 10 + L  4     CRC-32/ISO-HDLC of bytes 0 .. 10 + L, u32 little-endian
//! ```
//!
//! A binary encoding keeps every float exactly (a resumed run ends bit for
//! bit as an uninterrupted one); the CRC catches a file damaged by a
//! killed job or a full disk.

use super::operators::Ordering;
use super::search::Algorithm;
use super::state::{SearchConfig, SearchState};
use super::Objective;
use crate::limits::MAX_CHECKPOINT_BYTES;
use crate::metrics::Thresholds;
use crate::sim::Integrator;
use crc::{Crc, CRC_32_ISO_HDLC};
use flocktune_firmware::TargetTerm;
use flocktune_shared::robot::{Disturbance, RobotModel};
use flocktune_shared::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::fmt;

const MAGIC: [u8; 4] = *b"FTCK";
/// The checkpoint format version this build writes and reads: 7 since a
/// run names the other scenarios it tunes on (rule O7; 6 since tracking by
/// robots with limits is judged by rule O6): an older checkpoint is
/// refused rather than resumed into a mix.
pub const VERSION: u16 = 7;
const HEADER_LEN: usize = 10;
const CRC_LEN: usize = 4;
const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// Everything that determines a run's result; a checkpoint is resumed only
/// by a run with the same fingerprint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fingerprint {
    /// The scenario.
    pub scenario: Scenario,
    /// Flock size.
    pub agents: usize,
    /// Iterations per simulation.
    pub steps: u32,
    /// Controller period.
    pub dt: f64,
    /// Integrator, with its sub-steps.
    pub integrator: Integrator,
    /// Target term.
    pub target_term: TargetTerm,
    /// The robot model.
    pub robot: RobotModel,
    /// The sensing disturbances.
    pub disturbance: Disturbance,
    /// The safety filter the robots run.
    pub safety: Option<flocktune_shared::SafetySettings>,
    /// The sampled world its barriers are derived for, if they are sampled.
    pub world: Option<flocktune_shared::barriers::World>,
    /// The run's seed.
    pub seed: u64,
    /// Layouts per string and scenario.
    pub layouts: usize,
    /// The other scenarios every string is scored on (rule O7).
    pub others: Vec<Scenario>,
    /// Acceptance thresholds.
    pub thresholds: Thresholds,
    /// Whether safety is required.
    pub require_safe: bool,
    /// The search's counts and draws.
    pub config: SearchConfig,
    /// The optimiser, with its own constants.
    pub algorithm: Algorithm,
    /// How a string's layouts are combined.
    pub objective: Objective,
    /// The ordering strings must obey.
    pub ordering: Ordering,
}

impl Fingerprint {
    /// The fingerprint of tuning `problem` with `config` and `algorithm`
    /// from the run's `seed`.
    pub fn of(
        problem: &super::fitness::Problem,
        config: &SearchConfig,
        algorithm: Algorithm,
        seed: u64,
    ) -> Self {
        let t = &problem.template;
        Self {
            scenario: t.scenario.clone(),
            agents: t.agents,
            steps: t.steps,
            dt: t.dt,
            integrator: t.integrator,
            target_term: t.target_term,
            robot: *t.robot.get(),
            disturbance: t.disturbance,
            safety: t.safety,
            world: t.world(),
            seed,
            layouts: problem.layout_seeds.len(),
            others: problem.others.iter().map(|o| o.scenario.clone()).collect(),
            thresholds: problem.thresholds,
            require_safe: problem.require_safe,
            config: config.clone(),
            algorithm,
            objective: problem.objective,
            ordering: problem.ordering,
        }
    }
}

/// A saved run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// What the run is.
    pub fingerprint: Fingerprint,
    /// Where it stopped.
    pub state: SearchState,
}

/// Why a checkpoint could not be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CheckpointError {
    /// Fewer bytes than the header or its payload length call for.
    Truncated,
    /// Not a flocktune checkpoint (bad magic).
    BadMagic,
    /// A format version this build does not read.
    UnsupportedVersion(u16),
    /// Larger than [`MAX_CHECKPOINT_BYTES`].
    TooLarge,
    /// Bytes after the CRC.
    TrailingBytes,
    /// The CRC does not match: the file is damaged.
    BadCrc,
    /// The payload is not a checkpoint.
    Malformed,
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated => f.write_str("truncated checkpoint"),
            Self::BadMagic => f.write_str("not a flocktune checkpoint"),
            Self::UnsupportedVersion(v) => {
                write!(f, "checkpoint format version {v} is not supported (this is {VERSION})")
            }
            Self::TooLarge => write!(f, "checkpoint larger than {MAX_CHECKPOINT_BYTES} bytes"),
            Self::TrailingBytes => f.write_str("checkpoint has bytes after its CRC"),
            Self::BadCrc => f.write_str("damaged checkpoint (CRC mismatch)"),
            Self::Malformed => f.write_str("checkpoint payload is malformed"),
        }
    }
}

impl std::error::Error for CheckpointError {}

impl Checkpoint {
    /// The checkpoint's bytes.
    pub fn encode(&self) -> Vec<u8> {
        // A checkpoint holds only numbers, strings and sequences: postcard
        // encodes it whatever it contains.
        let payload = postcard::to_stdvec(self).unwrap_or_default();
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len() + CRC_LEN);
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
        out.extend_from_slice(&payload);
        let crc = CRC32.checksum(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// Reads a checkpoint, checking magic, version, length and CRC first.
    pub fn decode(bytes: &[u8]) -> Result<Self, CheckpointError> {
        if bytes.len() > MAX_CHECKPOINT_BYTES {
            return Err(CheckpointError::TooLarge);
        }
        if bytes.len() >= 4 && bytes[..4] != MAGIC {
            return Err(CheckpointError::BadMagic);
        }
        let Some((header, rest)) = bytes.split_first_chunk::<HEADER_LEN>() else {
            return Err(CheckpointError::Truncated);
        };
        if header[..4] != MAGIC {
            return Err(CheckpointError::BadMagic);
        }
        let version = u16::from_le_bytes([header[4], header[5]]);
        if version != VERSION {
            return Err(CheckpointError::UnsupportedVersion(version));
        }
        let len = u32::from_le_bytes([header[6], header[7], header[8], header[9]]) as usize;
        match rest.len().checked_sub(CRC_LEN) {
            Some(n) if n == len => {}
            Some(n) if n > len => return Err(CheckpointError::TrailingBytes),
            _ => return Err(CheckpointError::Truncated),
        }
        let (payload, crc) = rest.split_at(len);
        let stored = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        if CRC32.checksum(&bytes[..HEADER_LEN + len]) != stored {
            return Err(CheckpointError::BadCrc);
        }
        match postcard::take_from_bytes::<Self>(payload) {
            Ok((cp, [])) => Ok(cp),
            _ => Err(CheckpointError::Malformed),
        }
    }
}
