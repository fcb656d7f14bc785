//! Gain blobs: versioned, checksummed records of tuned gains, flashed onto
//! robots and validated at boot (format: `docs/wire-format.md`).
//!
//! ```text
//! offset  size  field
//! 0       4     magic "FTGB"
//! 4       2     format version, u16 little-endian (6 or 7 is written; 1 to 7 are read)
//! 6       2     payload length L, u16 little-endian, at most MAX_PAYLOAD_LEN (394)
//! 8       L     payload: a postcard-encoded GainRecord (versions 6 and 7), GainRecordV5, V4, V3, V2 or V1
//! 8 + L   4     CRC-32/ISO-HDLC of bytes 0 .. 8 + L, u32 little-endian
//! ```
//!
//! The payload, in postcard's encoding: f32 as 4 little-endian bytes,
//! unsigned integers as LEB128 varints (a u16 in 1 to 3 bytes, a u32 in 1
//! to 5, a u64 in 1 to 10), a string as a varint byte length then its
//! UTF-8 bytes, an option as one byte 0 (none) or 1 followed by the value,
//! an enum as a varint variant index then its fields, a vector as a varint
//! length then its elements. A version-6 or -7 payload:
//!
//! ```text
//! field                                    encoding (bytes)
//! dimension                                u8 (1)
//! agents                                   varint u32 (1-5)
//! params: d r eps a b h_alpha h_beta
//!         d_obs r_obs                      9 x f32 (36)
//! gains: c1a c2a c1b c2b c1t c2t           6 x f32 (24)
//! scenario                                 string, at most 32 bytes (1-33)
//! fitness                                  f32 (4); NaN: unknown
//! seed                                     varint u64 (1-10)
//! robot: radius                            f32 (4)
//!        max_speed, max_accel, actuator_lag 3 x option f32 (1 or 5 each)
//! safety: margin, gamma                    option (1, then 2 x f32)
//! world: the sampled barriers' world       option (1, then the fields below); none: continuous barriers
//!   dt                                     f32 (4)
//!   update                                 as the conditions' below (1-6)
//!   disturbance                            as the certificate's below (10-17)
//!   cooperation: 0 shared, 1 alone + accel, varint (1), f32 (4);
//!                2 braking, 3 braking with accelerations sent (version 7)
//!   sight                                  option f32 (1 or 5)
//! certificate                              option (1, then the fields below)
//!   scenarios: one to two, the gains' own first  varint length (1), then each:
//!     scenario                             string, at most 32 bytes (1-33)
//!     scenario_facts: steps, dt, obstacles varint u32 (1-5), f32 (4), varint u16 (1-3)
//!     steps                                varint u32 (1-5)
//!     trials                               varint u32 (1-5)
//!     seed                                 varint u64 (1-10)
//!     trials_with_contacts                 varint u32 (1-5)
//!     trials_with_obstacle_entries         varint u32 (1-5)
//!     worst_separation                     f32 (4)
//!     worst_clearance                      option f32 (1 or 5)
//!   conditions: dt                         f32 (4)
//!     update: 0 paper, 1 symplectic + n,   varint (1), varint u32 (1-5)
//!             2 exact
//!     target: 0 linear, 1 bounded          varint (1)
//!     start: 0 uniform, 1 apart            varint (1)
//!   disturbance: position_noise velocity_noise  2 x f32 (8)
//!                delay                     varint u32 (1-5)
//!                loss                      f32 (4)
//!   subject                                16 bytes: the digest of what it certifies
//! ```
//!
//! The certificate's `subject` is the first 16 bytes of the SHA-512 (FIPS
//! 180-4) of [`SUBJECT_PREFIX`] followed by every byte of the payload
//! before the subject ([`payload_digest`]): the digest covers the whole
//! record, gains, parameters, robot, safety filter, flock and the rest of
//! the certificate among it. A blob whose certificate's subject is not
//! that digest decodes, as unverified ([`Uncertified::Mismatch`]).
//!
//! Version 7 is version 6 whose world may name the braking check
//! (cooperation 2, rule S14 of `docs/robot-model.md`): [`encode`] writes 7
//! for such a record and 6 for every other ([`written_version`]), so that a
//! reader of versions up to 6 refuses a blob it cannot run as a newer
//! version, not as a malformed one, and runs every other. Version-6 blobs
//! that name the check, as they were written before version 7, read too.
//!
//! Version 5 is version 6 with a certificate of one scenario: its
//! scenario, facts and steps, then the conditions and disturbance, then its
//! trials, seed, counts and worst distances, then the subject. Version 4
//! is version 5 without the world (its filter, if any, runs the continuous
//! barriers). Their certificates bind as version 6's do, and read as
//! version-6 certificates covering their one scenario. Versions 1 to 5 are
//! read with the `legacy-blobs` feature. A version-1
//! payload is the fields above up to the seed; version 2 adds the robot
//! and a version-2 certificate (scenario, steps, disturbance, trials,
//! seed, the two counts, worst separation and clearance); version 3 adds
//! the safety filter and the trial conditions after it. Their certificates
//! bind no gains: they read as unverified ([`Uncertified::OlderFormat`]),
//! a version-1 blob as the paper's robot
//! ([`RobotModel::PAPER`](flocktune_shared::RobotModel::PAPER)).
//!
//! [`decode`] checks, in this order, and reports the first failure: length
//! of the header, magic, version, payload length, total length (truncated
//! or trailing bytes), CRC, payload decoding, and the record's contents
//! (dimension, flock size, fitness, scenario name, parameters, gains,
//! robot model, safety filter, the sampled world, certificate). It never
//! allocates or panics. [`encode`] writes version 6 or 7 only.

use core::fmt;
use crc::{Crc, CRC_32_ISO_HDLC};
use flocktune_shared::certificate::{CertificateError, SubjectDigest, SUBJECT_DIGEST_LEN};
use flocktune_shared::conditions::ConditionsError;
use flocktune_shared::record::{
    GainRecordV1, GainRecordV2, GainRecordV3, GainRecordV4, GainRecordV5, Legacy,
};
use flocktune_shared::robot::RobotError;
use flocktune_shared::scenario::MAX_AGENTS;
use flocktune_shared::verdict::Uncertified;
use flocktune_shared::{
    Certificate, GainRecord, GainsError, ParamsError, ValidGains, ValidParams, ValidRobot,
};
use postcard::experimental::max_size::MaxSize;
use serde::de::DeserializeOwned;

use crate::control::safety::{SafetyError, SafetyFilter};
use crate::{ControlLaw, TargetTerm};

/// The first four bytes of every gain blob.
pub const MAGIC: [u8; 4] = *b"FTGB";
/// The newest format version this crate writes and reads.
pub const VERSION: u16 = 7;
/// The oldest format version whose payload is this crate's [`GainRecord`]
/// (version 7 is version 6 that may name the braking check).
pub const RECORD_VERSION: u16 = 6;
/// The oldest format version this crate reads: 1, or 6 in a build
/// without the `legacy-blobs` feature (an image that leaves the older
/// decoders out).
pub const MIN_VERSION: u16 = if cfg!(feature = "legacy-blobs") { 1 } else { RECORD_VERSION };

/// The format version [`encode`] writes `record` in: 7 where its world
/// names the braking check (rule S14), which readers of version 6 before
/// it do not know, else 6, which every reader since version 6 runs.
pub fn written_version(record: &GainRecord) -> u16 {
    let braking = record.world.is_some_and(|w| w.cooperation.braking_checked());
    if braking {
        VERSION
    } else {
        RECORD_VERSION
    }
}
/// Magic, version and payload length.
pub const HEADER_LEN: usize = 8;
/// The trailing CRC-32.
pub const CRC_LEN: usize = 4;
/// The largest payload of any version: what a version-6 [`GainRecord`]
/// can encode to (postcard's `MaxSize`), 394 bytes.
pub const MAX_PAYLOAD_LEN: usize = GainRecord::POSTCARD_MAX_SIZE;
/// The largest blob of any version (406 bytes): what a flash slot must hold.
pub const MAX_BLOB_LEN: usize = HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN;
/// What the subject digest hashes before the subject's encoding: the
/// digest's purpose and version, so that it is never that of other bytes.
pub const SUBJECT_PREFIX: &[u8] = b"flocktune certificate subject v1\0";

// The newest record is the largest, so the bounds above hold for every
// version; and the payload length fits its u16 field.
const _: () = assert!(MAX_PAYLOAD_LEN >= GainRecordV1::POSTCARD_MAX_SIZE);
const _: () = assert!(MAX_PAYLOAD_LEN >= GainRecordV2::POSTCARD_MAX_SIZE);
const _: () = assert!(MAX_PAYLOAD_LEN >= GainRecordV3::POSTCARD_MAX_SIZE);
const _: () = assert!(MAX_PAYLOAD_LEN >= GainRecordV4::POSTCARD_MAX_SIZE);
const _: () = assert!(MAX_PAYLOAD_LEN >= GainRecordV5::POSTCARD_MAX_SIZE);
const _: () = assert!(MAX_PAYLOAD_LEN <= u16::MAX as usize);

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
    /// The gains are out of range.
    Gains(GainsError),
    /// The robot model is invalid.
    Robot(RobotError),
    /// The certificate is invalid (not merely unsafe: one that could not
    /// describe a verification that was run).
    Certificate(CertificateError),
    /// The safety filter's settings cannot run on the blob's robot.
    Safety(SafetyError),
    /// A version-3 blob's trial conditions are invalid.
    Conditions(ConditionsError),
    /// A version-3 blob's trial conditions without a certificate: conditions of no trials.
    ConditionsWithoutCertificate,
    /// A sampled world without a safety filter: barriers of no filter.
    WorldWithoutFilter,
    /// A sampled world, in a build without the safety filter (the
    /// crate's `safety-filter` feature), which cannot run one.
    WorldNotRead,
    /// The sampled world's period, update rule or disturbances are not
    /// those of the certificate's trials: the filter the robots would run
    /// is not the one verified.
    WorldNotCertified,
}

impl fmt::Display for BlobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { needed, found } => {
                write!(f, "truncated gain blob: {found} bytes, {needed} needed")
            }
            Self::BadMagic => f.write_str("not a gain blob (bad magic)"),
            Self::UnsupportedVersion(v) => write!(
                f,
                "gain blob format version {v} is not supported (this firmware reads versions {MIN_VERSION} to {VERSION})"
            ),
            Self::PayloadTooLong(n) => write!(f, "gain blob payload length {n} exceeds {MAX_PAYLOAD_LEN}"),
            Self::TrailingBytes(n) => write!(f, "gain blob has {n} trailing bytes after its CRC"),
            Self::BadCrc { stored, computed } => {
                write!(f, "corrupt gain blob: CRC {stored:#010x} stored, {computed:#010x} computed")
            }
            Self::Malformed => f.write_str(self.reason()),
            Self::Dimension(m) => write!(f, "gain blob: dimension {m}, must be 2 or 3"),
            Self::NoAgents => f.write_str("gain blob: flock size is zero"),
            Self::TooManyAgents(n) => write!(f, "gain blob: flock size {n} exceeds {MAX_AGENTS}"),
            Self::Fitness => {
                f.write_str("gain blob: the fitness must be unknown or a finite, non-negative F")
            }
            Self::ScenarioName => f.write_str("gain blob: the scenario name holds a control character"),
            Self::Params(e) => write!(f, "gain blob: {e}"),
            Self::Gains(e) => write!(f, "gain blob: {e}"),
            Self::Robot(e) => write!(f, "gain blob: {e}"),
            Self::Certificate(e) => write!(f, "gain blob: {e}"),
            Self::Safety(e) => write!(f, "gain blob: {e}"),
            Self::Conditions(e) => write!(f, "gain blob: {e}"),
            Self::ConditionsWithoutCertificate => {
                f.write_str("gain blob: trial conditions without a certificate")
            }
            Self::WorldWithoutFilter | Self::WorldNotRead | Self::WorldNotCertified => {
                f.write_str(self.reason())
            }
        }
    }
}

impl core::error::Error for BlobError {}

impl BlobError {
    /// The defect in a fixed phrase, without the numbers [`fmt::Display`]
    /// gives: what an image too small for the formatting code prints.
    pub const fn reason(&self) -> &'static str {
        match self {
            Self::Truncated { .. } => "truncated gain blob",
            Self::BadMagic => "not a gain blob (bad magic)",
            Self::UnsupportedVersion(_) => "a gain blob format version this firmware does not read",
            Self::PayloadTooLong(_) => "gain blob payload too long",
            Self::TrailingBytes(_) => "gain blob has bytes after its CRC",
            Self::BadCrc { .. } => "corrupt gain blob (CRC does not match)",
            // Without the filter, a blob naming sampled barriers fails to read.
            Self::Malformed if !cfg!(feature = "safety-filter") => {
                "gain blob payload is malformed, or names sampled barriers, which this build (no safety filter) does not read"
            }
            Self::Malformed => "gain blob payload is malformed",
            Self::Dimension(_) => "gain blob: dimension must be 2 or 3",
            Self::NoAgents => "gain blob: flock size is zero",
            Self::TooManyAgents(_) => "gain blob: flock size too large",
            Self::Fitness => "gain blob: the fitness must be unknown or a finite, non-negative F",
            Self::ScenarioName => "gain blob: the scenario name holds a control character",
            Self::Params(_) => "gain blob: invalid flocking parameters",
            Self::Gains(_) => "gain blob: gains out of range",
            Self::Robot(_) => "gain blob: invalid robot model",
            Self::Certificate(_) => "gain blob: invalid certificate",
            Self::Safety(_) => "gain blob: the safety filter cannot run on its robot",
            Self::Conditions(_) => "gain blob: invalid trial conditions",
            Self::ConditionsWithoutCertificate => "gain blob: trial conditions without a certificate",
            Self::WorldWithoutFilter => "gain blob: a sampled barriers' world without a safety filter",
            Self::WorldNotRead => "gain blob: sampled barriers, which this build (no safety filter) does not run",
            Self::WorldNotCertified => {
                "gain blob: the sampled barriers' period, update rule or disturbances are not those of its certificate's trials"
            }
        }
    }
}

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

/// How a blob's gains were verified, before any policy: whether its
/// certificate binds them, and what it records.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verification<'a> {
    /// No certificate binds the gains: none, one of an older format, or
    /// one whose digest is not theirs.
    Unverified(Uncertified),
    /// A certificate of these gains records no contact and no obstacle entry in any trial.
    Certified(&'a Certificate),
    /// A certificate of these gains records contacts or obstacle entries.
    Unsafe(&'a Certificate),
}

impl<'a> Verification<'a> {
    /// The certificate that binds the gains, if there is one.
    pub const fn certificate(&self) -> Option<&'a Certificate> {
        match self {
            Self::Unverified(_) => None,
            Self::Certified(c) | Self::Unsafe(c) => Some(c),
        }
    }

    /// Which of the three it is, without the certificate.
    pub const fn state(&self) -> VerificationState {
        match self {
            Self::Unverified(_) => VerificationState::Unverified,
            Self::Certified(_) => VerificationState::Certified,
            Self::Unsafe(_) => VerificationState::Unsafe,
        }
    }
}

/// [`Verification`], or a policy's verdict, without the certificate: what a boot line reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VerificationState {
    /// No certificate, or one the policy does not accept.
    Unverified,
    /// A certificate recording no contact and no obstacle entry (that the policy accepts).
    Certified,
    /// A certificate recording contacts or obstacle entries.
    Unsafe,
}

impl VerificationState {
    /// `"unverified"`, `"certified"` or `"unsafe"`.
    ///
    /// ```
    /// use flocktune_firmware::deploy::blob::VerificationState;
    /// assert_eq!(VerificationState::Unsafe.name(), "unsafe");
    /// ```
    pub const fn name(self) -> &'static str {
        match self {
            Self::Unverified => "unverified",
            Self::Certified => "certified",
            Self::Unsafe => "unsafe",
        }
    }

    /// The state of a policy's verdict.
    pub const fn of<T>(verdict: &Result<T, Uncertified>) -> Self {
        match verdict {
            Ok(_) => Self::Certified,
            Err(Uncertified::Unsafe { .. }) => Self::Unsafe,
            Err(_) => Self::Unverified,
        }
    }
}

/// A blob that passed every check of [`decode`].
#[derive(Clone, Debug, PartialEq)]
pub struct ValidBlob {
    record: GainRecord,
    params: ValidParams,
    gains: ValidGains,
    robot: ValidRobot,
    version: u16,
    /// Why no certificate binds the gains, where none does.
    unbound: Option<Uncertified>,
}

impl ValidBlob {
    /// Checks a record from elsewhere (a TOML twin) exactly as [`decode`]
    /// checks a blob's contents; its [`version`](Self::version) is the one
    /// [`encode`] writes it in ([`written_version`]).
    pub fn from_record(record: GainRecord) -> Result<Self, BlobError> {
        let digest = subject_digest(&record);
        let version = written_version(&record);
        Self::checked(record, version, Legacy::Uncertified, digest)
    }

    /// `record` checked; `digest` is the digest its certificate must carry.
    fn checked(
        record: GainRecord,
        version: u16,
        legacy: Legacy,
        digest: Option<SubjectDigest>,
    ) -> Result<Self, BlobError> {
        let (params, gains, robot) = check_record(&record)?;
        let unbound = match (&record.certificate, legacy) {
            (None, Legacy::CertificateDropped) => Some(Uncertified::OlderFormat { version }),
            (None, Legacy::Uncertified) => Some(Uncertified::NoCertificate),
            (Some(c), _) if Some(c.subject) != digest => Some(Uncertified::Mismatch),
            (Some(_), _) => None,
        };
        Ok(Self { record, params, gains, robot, version, unbound })
    }

    /// The record (a version-1 blob's with the paper's robot; an older
    /// blob's without its certificate, which binds no gains).
    pub fn record(&self) -> &GainRecord {
        &self.record
    }

    /// The format version the blob was decoded from.
    pub fn version(&self) -> u16 {
        self.version
    }

    /// The validated flocking parameters.
    pub fn params(&self) -> ValidParams {
        self.params
    }

    /// The validated gains.
    pub fn gains(&self) -> ValidGains {
        self.gains
    }

    /// The validated robot model the gains were made for.
    pub fn robot(&self) -> ValidRobot {
        self.robot
    }

    /// How the gains were verified: whether a certificate binds them, and
    /// whether it is safe (what it claims is a policy's question:
    /// `deploy::policy`).
    pub fn verification(&self) -> Verification<'_> {
        match (self.unbound, &self.record.certificate) {
            (None, Some(c)) if c.is_safe() => Verification::Certified(c),
            (None, Some(c)) => Verification::Unsafe(c),
            (Some(why), _) => Verification::Unverified(why),
            (None, None) => Verification::Unverified(Uncertified::NoCertificate),
        }
    }

    /// The safety filter the blob asks its robots to run, if any (checked
    /// against the robot when the blob was).
    pub fn safety_filter(&self) -> Option<SafetyFilter> {
        let s = self.record.safety?;
        let filter = SafetyFilter::new(self.robot, s.margin, s.gamma).ok()?;
        match self.record.world {
            Some(world) => filter.in_world(world).ok(),
            None => Some(filter),
        }
    }

    /// The control law the blob configures, its command limited to the
    /// robot's acceleration ([`ControlLaw::for_robot`]).
    pub fn law(&self, target: TargetTerm) -> ControlLaw {
        ControlLaw::new(self.params, self.gains, target).for_robot(self.robot)
    }
}

fn check_record(record: &GainRecord) -> Result<(ValidParams, ValidGains, ValidRobot), BlobError> {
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
    let robot = record.robot.validate().map_err(BlobError::Robot)?;
    match (record.safety, record.world) {
        // A build without the filter reads no world (its decoder refuses one).
        (_, Some(_)) if !cfg!(feature = "safety-filter") => return Err(BlobError::WorldNotRead),
        (Some(s), world) => {
            let filter = SafetyFilter::new(robot, s.margin, s.gamma).map_err(BlobError::Safety)?;
            if let Some(w) = &world {
                filter.check_world(w).map_err(BlobError::Safety)?;
            }
        }
        (None, Some(_)) => return Err(BlobError::WorldWithoutFilter),
        (None, None) => {}
    }
    if let (Some(w), Some(c)) = (record.world, &record.certificate) {
        if w.dt != c.conditions.dt || w.update != c.conditions.update || w.disturbance != c.disturbance {
            return Err(BlobError::WorldNotCertified);
        }
    }
    if let Some(certificate) = &record.certificate {
        certificate.validate().map_err(BlobError::Certificate)?;
        certificate.check_for(&record.robot).map_err(BlobError::Certificate)?;
    }
    Ok((params, gains, robot))
}

/// The digest a blob's certificate must carry, from the blob's version-4 to -7
/// `payload` (its record with the certificate, which ends in the 16-byte
/// subject): the first 16 bytes of the SHA-512 of [`SUBJECT_PREFIX`] and
/// every payload byte before the subject. `None` for a payload too short
/// to hold one.
pub fn payload_digest(payload: &[u8]) -> Option<SubjectDigest> {
    let covered = payload.len().checked_sub(SUBJECT_DIGEST_LEN)?;
    let mut hasher = salty::Sha512::new();
    hasher.update(SUBJECT_PREFIX);
    hasher.update(&payload[..covered]);
    let hash = hasher.finalize();
    let mut out = [0u8; SUBJECT_DIGEST_LEN];
    out.copy_from_slice(&hash[..SUBJECT_DIGEST_LEN]);
    Some(SubjectDigest(out))
}

/// The digest `record`'s certificate must carry ([`payload_digest`] of
/// its encoding; its own subject is ignored), or `None` when it has no
/// certificate or does not encode.
pub fn subject_digest(record: &GainRecord) -> Option<SubjectDigest> {
    record.certificate.as_ref()?;
    let mut payload = [0u8; MAX_PAYLOAD_LEN];
    let encoded = postcard::to_slice(record, &mut payload).ok()?;
    payload_digest(encoded)
}

/// `record` with `certificate` bound to it: the certificate's subject set
/// to the record's digest ([`subject_digest`]).
pub fn certify(mut record: GainRecord, certificate: Certificate) -> GainRecord {
    record.certificate = Some(certificate);
    if let (Some(digest), Some(c)) = (subject_digest(&record), record.certificate.as_mut()) {
        c.subject = digest;
    }
    record
}

/// Writes `record` as a blob of [`written_version`] (6, or 7 where it
/// names the braking check) into `out`; returns the blob's length.
///
/// ```
/// use flocktune_firmware::deploy::blob::{decode, encode, VerificationState, MAX_BLOB_LEN, RECORD_VERSION};
/// use flocktune_shared::{FlockParams, GainRecord, Gains, RobotModel};
/// let record = GainRecord {
///     dimension: 2,
///     agents: 45,
///     params: FlockParams::PAPER,
///     gains: Gains::paper(45).unwrap(),
///     scenario: heapless::String::try_from("paper-free").unwrap(),
///     fitness: 0.16,
///     seed: 1,
///     robot: RobotModel::PAPER,
///     safety: None,
///     world: None,
///     certificate: None,
/// };
/// let mut slot = [0u8; MAX_BLOB_LEN];
/// let len = encode(&record, &mut slot).unwrap();
/// let valid = decode(&slot[..len]).unwrap();
/// assert_eq!(valid.record(), &record);
/// assert_eq!(valid.version(), RECORD_VERSION);
/// assert_eq!(valid.verification().state(), VerificationState::Unverified);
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
    out[4..6].copy_from_slice(&written_version(record).to_le_bytes());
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
    if !(MIN_VERSION..=VERSION).contains(&version) {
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
    // Each version's reader checks the record it reads: the record is on
    // the stack in its frame alone, not also in this one beneath it.
    match version {
        #[cfg(feature = "legacy-blobs")]
        1..=3 => older_record(version, payload),
        #[cfg(feature = "legacy-blobs")]
        4 => version_4_record(payload),
        #[cfg(feature = "legacy-blobs")]
        5 => version_5_record(payload),
        _ => current_record(version, payload),
    }
}

/// `record`, read from a blob of `version` whose payload is `payload`,
/// checked: a version-4 to -7 record with a certificate ends in its
/// subject, which must be the digest of the rest.
fn finish(record: GainRecord, legacy: Legacy, version: u16, payload: &[u8]) -> Result<ValidBlob, BlobError> {
    let digest = if version >= 4 { payload_digest(payload) } else { None };
    ValidBlob::checked(record, version, legacy, digest)
}

/// A version-1, -2 or -3 payload's record as a current one (out of line, as below).
#[cfg(feature = "legacy-blobs")]
#[inline(never)]
fn older_record(version: u16, payload: &[u8]) -> Result<ValidBlob, BlobError> {
    let (record, legacy) = match version {
        1 => GainRecordV3::from(exactly::<GainRecordV1>(payload)?).upgrade(),
        2 => legacy_record(GainRecordV3::from(exactly::<GainRecordV2>(payload)?))?,
        _ => legacy_record(exactly::<GainRecordV3>(payload)?)?,
    };
    finish(record, legacy, version, payload)
}

/// An older record as a current one, its certificate and conditions
/// checked as they were (a blob that was invalid stays invalid) and then dropped.
#[cfg(feature = "legacy-blobs")]
fn legacy_record(old: GainRecordV3) -> Result<(GainRecord, Legacy), BlobError> {
    if let Some(c) = &old.certificate {
        c.validate().map_err(BlobError::Certificate)?;
        c.check_for(&old.robot).map_err(BlobError::Certificate)?;
    }
    if let Some(c) = &old.conditions {
        if old.certificate.is_none() {
            return Err(BlobError::ConditionsWithoutCertificate);
        }
        c.validate().map_err(BlobError::Conditions)?;
    }
    Ok(old.upgrade())
}

/// A version-4 payload's record as a version-6 one, checked (out of line:
/// its decoding's frame is not the caller's).
#[cfg(feature = "legacy-blobs")]
#[inline(never)]
fn version_4_record(payload: &[u8]) -> Result<ValidBlob, BlobError> {
    finish(exactly::<GainRecordV4>(payload)?.into(), Legacy::Uncertified, 4, payload)
}

/// A version-6 or -7 payload's record, checked (out of line, as the others).
#[inline(never)]
fn current_record(version: u16, payload: &[u8]) -> Result<ValidBlob, BlobError> {
    let record = exactly::<GainRecord>(payload)?;
    // Accelerations sent (rule S15) came with version 7: no version-6 blob names them.
    if version < VERSION && record.world.is_some_and(|w| w.cooperation.sends_accelerations()) {
        return Err(BlobError::Malformed);
    }
    finish(record, Legacy::Uncertified, version, payload)
}

/// A version-5 payload's record as a version-6 one, checked (out of line, as above).
#[cfg(feature = "legacy-blobs")]
#[inline(never)]
fn version_5_record(payload: &[u8]) -> Result<ValidBlob, BlobError> {
    let record: GainRecord = exactly::<GainRecordV5>(payload)?.into();
    // The braking check came with version 6: no version-5 blob names it.
    if record.world.is_some_and(|w| w.cooperation.braking_checked()) {
        return Err(BlobError::Malformed);
    }
    finish(record, Legacy::Uncertified, 5, payload)
}

/// A `T` that takes up all of `payload`.
fn exactly<T: DeserializeOwned>(payload: &[u8]) -> Result<T, BlobError> {
    match postcard::take_from_bytes::<T>(payload) {
        Ok((value, [])) => Ok(value),
        _ => Err(BlobError::Malformed),
    }
}
