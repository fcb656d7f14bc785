//! Gain blobs: versioned, checksummed records of tuned gains, flashed onto
//! robots and validated at boot (format: `docs/wire-format.md`).
//!
//! ```text
//! offset  size  field
//! 0       4     magic "FTGB"
//! 4       2     format version, u16 little-endian (1)
//! 6       2     payload length L, u16 little-endian
//! 8       L     payload: a postcard-encoded GainRecord
//! 8 + L   4     CRC-32/ISO-HDLC of bytes 0 .. 8 + L, u32 little-endian
//! ```
//!
//! [`decode`] checks, in this order, and reports the first failure: length
//! of the header, magic, version, payload length, total length (truncated
//! or trailing bytes), CRC, payload decoding, and the record's contents
//! (dimension, flock size, parameters, gains). It never allocates or panics.

use core::fmt;
use crc::{Crc, CRC_32_ISO_HDLC};
use flocktune_shared::scenario::MAX_AGENTS;
use flocktune_shared::{GainRecord, GainsError, ParamsError, ValidGains, ValidParams};
use postcard::experimental::max_size::MaxSize;

use crate::{ControlLaw, TargetTerm};

/// The first four bytes of every gain blob.
pub const MAGIC: [u8; 4] = *b"FTGB";
/// The format version this crate writes and reads.
pub const VERSION: u16 = 1;
/// Magic, version and payload length.
pub const HEADER_LEN: usize = 8;
/// The trailing CRC-32.
pub const CRC_LEN: usize = 4;
/// The largest payload a [`GainRecord`] can encode to (postcard's `MaxSize`).
pub const MAX_PAYLOAD_LEN: usize = GainRecord::POSTCARD_MAX_SIZE;
/// The largest blob: the size of the flash slot that holds one.
pub const MAX_BLOB_LEN: usize = HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN;

const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// Why a blob was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum BlobError {
    /// Fewer bytes than the header or its payload length call for.
    Truncated {
        /// Bytes the blob needs.
        needed: usize,
        /// Bytes there are.
        found: usize,
    },
    /// The first four bytes are not "FTGB": not a gain blob.
    BadMagic,
    /// A format version this firmware does not know.
    UnsupportedVersion(u16),
    /// The payload length exceeds [`MAX_PAYLOAD_LEN`].
    PayloadTooLong(u16),
    /// Bytes after the CRC.
    TrailingBytes(usize),
    /// The CRC does not match: the blob is corrupt.
    BadCrc {
        /// CRC stored in the blob.
        stored: u32,
        /// CRC of the bytes it covers.
        computed: u32,
    },
    /// The payload is not a well-formed record of its stated length.
    Malformed,
    /// The dimension is neither 2 nor 3.
    Dimension(u8),
    /// The flock size is zero.
    NoAgents,
    /// The flock size exceeds [`flocktune_shared::scenario::MAX_AGENTS`].
    TooManyAgents(u32),
    /// The fitness is neither unknown (NaN) nor a finite, non-negative F.
    Fitness,
    /// The scenario name holds a control character.
    ScenarioName,
    /// The flocking parameters are invalid.
    Params(ParamsError),
    /// The gains are out of range or unordered.
    Gains(GainsError),
}

impl fmt::Display for BlobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { needed, found } => {
                write!(f, "truncated gain blob: {found} bytes, {needed} needed")
            }
            Self::BadMagic => f.write_str("not a gain blob (bad magic)"),
            Self::UnsupportedVersion(v) => {
                write!(f, "gain blob format version {v} is not supported (this is {VERSION})")
            }
            Self::PayloadTooLong(n) => write!(f, "gain blob payload length {n} exceeds {MAX_PAYLOAD_LEN}"),
            Self::TrailingBytes(n) => write!(f, "gain blob has {n} trailing bytes after its CRC"),
            Self::BadCrc { stored, computed } => {
                write!(f, "corrupt gain blob: CRC {stored:#010x} stored, {computed:#010x} computed")
            }
            Self::Malformed => f.write_str("gain blob payload is malformed"),
            Self::Dimension(m) => write!(f, "gain blob: dimension {m}, must be 2 or 3"),
            Self::NoAgents => f.write_str("gain blob: flock size is zero"),
            Self::TooManyAgents(n) => write!(f, "gain blob: flock size {n} exceeds {MAX_AGENTS}"),
            Self::Fitness => {
                f.write_str("gain blob: the fitness must be unknown or a finite, non-negative F")
            }
            Self::ScenarioName => f.write_str("gain blob: the scenario name holds a control character"),
            Self::Params(e) => write!(f, "gain blob: {e}"),
            Self::Gains(e) => write!(f, "gain blob: {e}"),
        }
    }
}

impl core::error::Error for BlobError {}

/// Why [`encode`] could not write a blob.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum EncodeError {
    /// The output buffer is smaller than the blob.
    BufferTooSmall {
        /// Bytes the blob needs at most ([`MAX_BLOB_LEN`]).
        needed: usize,
    },
    /// The record would not pass [`decode`]'s checks.
    Invalid(BlobError),
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BufferTooSmall { needed } => {
                write!(f, "output buffer too small for a gain blob ({needed} bytes)")
            }
            Self::Invalid(e) => write!(f, "refusing to write an invalid record: {e}"),
        }
    }
}

impl core::error::Error for EncodeError {}

/// A blob that passed every check of [`decode`].
#[derive(Clone, Debug, PartialEq)]
pub struct ValidBlob {
    record: GainRecord,
    params: ValidParams,
    gains: ValidGains,
}

impl ValidBlob {
    /// Checks a record from elsewhere (a TOML twin) exactly as [`decode`]
    /// checks a blob's contents.
    pub fn from_record(record: GainRecord) -> Result<Self, BlobError> {
        let (params, gains) = check_record(&record)?;
        Ok(Self { record, params, gains })
    }

    /// The record.
    pub fn record(&self) -> &GainRecord {
        &self.record
    }

    /// The validated flocking parameters.
    pub fn params(&self) -> ValidParams {
        self.params
    }

    /// The validated gains.
    pub fn gains(&self) -> ValidGains {
        self.gains
    }

    /// The control law the blob configures.
    pub fn law(&self, target: TargetTerm) -> ControlLaw {
        ControlLaw::new(self.params, self.gains, target)
    }
}

fn check_record(record: &GainRecord) -> Result<(ValidParams, ValidGains), BlobError> {
    if record.dimension != 2 && record.dimension != 3 {
        return Err(BlobError::Dimension(record.dimension));
    }
    if record.agents == 0 {
        return Err(BlobError::NoAgents);
    }
    if record.agents > MAX_AGENTS {
        return Err(BlobError::TooManyAgents(record.agents));
    }
    if !(record.fitness.is_nan() || (record.fitness.is_finite() && record.fitness >= 0.0)) {
        return Err(BlobError::Fitness);
    }
    if record.scenario.chars().any(char::is_control) {
        return Err(BlobError::ScenarioName);
    }
    let params = record.params.validate().map_err(BlobError::Params)?;
    let gains = record.gains.validate().map_err(BlobError::Gains)?;
    Ok((params, gains))
}

/// Writes `record` as a blob into `out`; returns the blob's length.
///
/// ```
/// use flocktune_firmware::blob::{decode, encode, MAX_BLOB_LEN};
/// use flocktune_shared::{FlockParams, GainRecord, Gains};
/// let record = GainRecord {
///     dimension: 2,
///     agents: 45,
///     params: FlockParams::PAPER,
///     gains: Gains::paper(45).unwrap(),
///     scenario: heapless::String::try_from("paper-free").unwrap(),
///     fitness: 0.16,
///     seed: 1,
/// };
/// let mut slot = [0u8; MAX_BLOB_LEN];
/// let len = encode(&record, &mut slot).unwrap();
/// assert_eq!(decode(&slot[..len]).unwrap().record(), &record);
/// ```
pub fn encode(record: &GainRecord, out: &mut [u8]) -> Result<usize, EncodeError> {
    check_record(record).map_err(EncodeError::Invalid)?;
    let too_small = EncodeError::BufferTooSmall { needed: MAX_BLOB_LEN };
    if out.len() < HEADER_LEN + CRC_LEN {
        return Err(too_small);
    }
    let payload_room = out.len() - HEADER_LEN - CRC_LEN;
    let payload_len = postcard::to_slice(record, &mut out[HEADER_LEN..HEADER_LEN + payload_room])
        .map_err(|_| too_small)?
        .len();
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&VERSION.to_le_bytes());
    // payload_len <= MAX_PAYLOAD_LEN, far below u16::MAX.
    out[6..8].copy_from_slice(&(payload_len as u16).to_le_bytes());
    let end = HEADER_LEN + payload_len;
    let crc = CRC32.checksum(&out[..end]);
    out[end..end + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    Ok(end + CRC_LEN)
}

/// Reads and validates a blob.
pub fn decode(bytes: &[u8]) -> Result<ValidBlob, BlobError> {
    let truncated = |needed| BlobError::Truncated { needed, found: bytes.len() };
    let Some((header, rest)) = bytes.split_first_chunk::<HEADER_LEN>() else {
        return Err(if bytes.len() >= 4 && bytes[..4] != MAGIC {
            BlobError::BadMagic
        } else {
            truncated(HEADER_LEN)
        });
    };
    if header[..4] != MAGIC {
        return Err(BlobError::BadMagic);
    }
    let version = u16::from_le_bytes([header[4], header[5]]);
    if version != VERSION {
        return Err(BlobError::UnsupportedVersion(version));
    }
    let stated = u16::from_le_bytes([header[6], header[7]]);
    let payload_len = usize::from(stated);
    if payload_len > MAX_PAYLOAD_LEN {
        return Err(BlobError::PayloadTooLong(stated));
    }
    let total = HEADER_LEN + payload_len + CRC_LEN;
    if bytes.len() < total {
        return Err(truncated(total));
    }
    if bytes.len() > total {
        return Err(BlobError::TrailingBytes(bytes.len() - total));
    }
    let (payload, crc) = rest.split_at(payload_len);
    let stored = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
    let computed = CRC32.checksum(&bytes[..HEADER_LEN + payload_len]);
    if stored != computed {
        return Err(BlobError::BadCrc { stored, computed });
    }
    let record = match postcard::take_from_bytes::<GainRecord>(payload) {
        Ok((record, [])) => record,
        _ => return Err(BlobError::Malformed),
    };
    let (params, gains) = check_record(&record)?;
    Ok(ValidBlob { record, params, gains })
}
