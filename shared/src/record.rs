//! The tuned-gains record that a gain blob carries (see `docs/wire-format.md`).

use heapless::String;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::scenario::MAX_NAME_LEN;
use crate::{FlockParams, Gains};

/// What the optimiser found for one flock, as flashed onto its robots.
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
}
