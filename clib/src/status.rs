//! The library's codes: one per defect, each with its name.

use flocktune_firmware::deploy::blob::BlobError;
use flocktune_firmware::deploy::trust::{EnvelopeError, KeyStoreError, TrustError};

/// What a call did: `FLOCKTUNE_OK`, or the defect that stopped it (a
/// sensing outcome for the offers). Stable numbers: a code keeps its
/// value, new ones are added.
#[repr(i32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum flocktune_status {
    /// Done (an offer: the controller keeps what was offered).
    FLOCKTUNE_OK = 0,
    /// A pointer that must not be null is.
    FLOCKTUNE_NULL_POINTER = 1,
    /// A struct no function initialised (zeroed, as static storage
    /// starts) or whose initialisation failed.
    FLOCKTUNE_NOT_INITIALISED = 2,
    /// An offer or a computation without a period begun
    /// (`flocktune_begin`).
    FLOCKTUNE_NOT_BEGUN = 3,
    /// The gains' flock is of a dimension the library does not serve.
    FLOCKTUNE_BAD_DIMENSION = 4,
    /// The robot has no gains it can run.
    FLOCKTUNE_NO_GAINS = 5,
    /// The offered neighbour or obstacle is beyond the sensing range (or
    /// a robot is at a sphere's centre): not kept.
    FLOCKTUNE_OUT_OF_RANGE = 6,
    /// The offered state is not finite: the period's command is zero (or,
    /// under gains with the braking check, rules S14 and S15, braking).
    FLOCKTUNE_NOT_FINITE = 7,
    /// The key store is erased: no keys.
    FLOCKTUNE_NO_KEYS = 8,
    /// Gains the library cannot run (the message says why).
    FLOCKTUNE_UNRUNNABLE_GAINS = 9,
    /// A signed blob opened without keys to check it with.
    FLOCKTUNE_SIGNED_WITHOUT_KEYS = 10,
    /// The boot line was cut to the buffer.
    FLOCKTUNE_LINE_TOO_SHORT = 11,
    /// The robot refused the period for another reason (a status of the
    /// firmware's that this library does not name yet).
    FLOCKTUNE_STEP_REFUSED = 12,
    /// A length larger than any object can be.
    FLOCKTUNE_BAD_LENGTH = 13,

    /// Key store: fewer bytes than its header or key count call for.
    FLOCKTUNE_KEYS_TRUNCATED = 20,
    /// Key store: not a key store (bad magic).
    FLOCKTUNE_KEYS_BAD_MAGIC = 21,
    /// Key store: a format version the library does not read.
    FLOCKTUNE_KEYS_UNSUPPORTED_VERSION = 22,
    /// Key store: no keys, or more than it can hold.
    FLOCKTUNE_KEYS_KEY_COUNT = 23,
    /// Key store: a threshold of zero or above the key count.
    FLOCKTUNE_KEYS_THRESHOLD = 24,
    /// Key store: a reserved byte is not zero.
    FLOCKTUNE_KEYS_RESERVED = 25,
    /// Key store: the fleet id is not a fleet's name.
    FLOCKTUNE_KEYS_FLEET = 26,
    /// Key store: its policy asks for zero trials.
    FLOCKTUNE_KEYS_MIN_TRIALS = 27,
    /// Key store: its CRC does not match (corrupt).
    FLOCKTUNE_KEYS_BAD_CRC = 28,
    /// Key store: a key is not a valid Ed25519 public key.
    FLOCKTUNE_KEYS_INVALID_KEY = 29,
    /// Key store: a key repeats another.
    FLOCKTUNE_KEYS_DUPLICATE_KEY = 30,
    /// Key store: another defect (the message names it).
    FLOCKTUNE_KEYS_INVALID = 39,

    /// An unsigned blob, where the robot runs only signed gains.
    FLOCKTUNE_UNSIGNED = 40,
    /// Signed by a key the robot does not trust.
    FLOCKTUNE_UNTRUSTED_KEY = 41,
    /// The signature ends in erased flash: a write cut short.
    FLOCKTUNE_MISSING_SIGNATURE = 42,
    /// The signature's scalar is not reduced (RFC 8032).
    FLOCKTUNE_NON_CANONICAL_SIGNATURE = 43,
    /// The signature does not verify: changed after signing, or signed by
    /// another key.
    FLOCKTUNE_BAD_SIGNATURE = 44,
    /// Signed for another fleet than the keys'.
    FLOCKTUNE_OTHER_FLEET = 45,
    /// The keys given are corrupt.
    FLOCKTUNE_KEY_STORE = 46,
    /// Refused for another reason of trust (the message names it).
    FLOCKTUNE_UNTRUSTED = 49,

    /// Signed blob: fewer bytes than its header or blob length call for.
    FLOCKTUNE_ENVELOPE_TRUNCATED = 50,
    /// Signed blob: bad magic.
    FLOCKTUNE_ENVELOPE_BAD_MAGIC = 51,
    /// Signed blob: an envelope version the library does not read.
    FLOCKTUNE_ENVELOPE_UNSUPPORTED_VERSION = 52,
    /// Signed blob: its blob is longer than any gain blob.
    FLOCKTUNE_ENVELOPE_BLOB_TOO_LONG = 53,
    /// Signed blob: the fleet id is not a fleet's name.
    FLOCKTUNE_ENVELOPE_FLEET = 54,
    /// Signed blob: bytes after the signature.
    FLOCKTUNE_ENVELOPE_TRAILING_BYTES = 55,
    /// Signed blob: another defect of its framing (the message names it).
    FLOCKTUNE_ENVELOPE_INVALID = 59,

    /// Gain blob: fewer bytes than its header or payload call for.
    FLOCKTUNE_BLOB_TRUNCATED = 60,
    /// Gain blob: not a gain blob (bad magic).
    FLOCKTUNE_BLOB_BAD_MAGIC = 61,
    /// Gain blob: a format version the library does not read.
    FLOCKTUNE_BLOB_UNSUPPORTED_VERSION = 62,
    /// Gain blob: its payload is longer than any blob's.
    FLOCKTUNE_BLOB_PAYLOAD_TOO_LONG = 63,
    /// Gain blob: bytes after its payload.
    FLOCKTUNE_BLOB_TRAILING_BYTES = 64,
    /// Gain blob: its CRC does not match (corrupt).
    FLOCKTUNE_BLOB_BAD_CRC = 65,
    /// Gain blob: the payload does not decode.
    FLOCKTUNE_BLOB_MALFORMED = 66,
    /// Gain blob: a flock of neither 2 nor 3 dimensions.
    FLOCKTUNE_BLOB_DIMENSION = 67,
    /// Gain blob: a flock of no robots.
    FLOCKTUNE_BLOB_NO_AGENTS = 68,
    /// Gain blob: more robots than a flock may have.
    FLOCKTUNE_BLOB_TOO_MANY_AGENTS = 69,
    /// Gain blob: a fitness that is not a number.
    FLOCKTUNE_BLOB_FITNESS = 70,
    /// Gain blob: a scenario name that is not one.
    FLOCKTUNE_BLOB_SCENARIO_NAME = 71,
    /// Gain blob: invalid flocking parameters.
    FLOCKTUNE_BLOB_PARAMS = 72,
    /// Gain blob: invalid gains.
    FLOCKTUNE_BLOB_GAINS = 73,
    /// Gain blob: an invalid robot model.
    FLOCKTUNE_BLOB_ROBOT = 74,
    /// Gain blob: an invalid certificate.
    FLOCKTUNE_BLOB_CERTIFICATE = 75,
    /// Gain blob: invalid safety filter settings.
    FLOCKTUNE_BLOB_SAFETY = 76,
    /// Gain blob: invalid conditions of verification.
    FLOCKTUNE_BLOB_CONDITIONS = 77,
    /// Gain blob: conditions without the certificate they belong to.
    FLOCKTUNE_BLOB_CONDITIONS_WITHOUT_CERTIFICATE = 78,
    /// Gain blob: a world of sampled barriers without the filter.
    FLOCKTUNE_BLOB_WORLD_WITHOUT_FILTER = 79,
    /// Gain blob: a world this build does not read.
    FLOCKTUNE_BLOB_WORLD_NOT_READ = 80,
    /// Gain blob: a world its certificate does not cover.
    FLOCKTUNE_BLOB_WORLD_NOT_CERTIFIED = 81,
    /// Gain blob: another defect (the message names it).
    FLOCKTUNE_BLOB_INVALID = 99,
}

/// How a command was computed. An overflow under gains with the safety
/// filter, and a non-finite input under gains with its braking check
/// (rules S14 and S15), are answered by the filter's fallback, braking
/// (`FLOCKTUNE_BRAKING`), not by zero.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum flocktune_command_status {
    /// By the control law, and the safety filter let it through unchanged
    /// (or the gains run none).
    FLOCKTUNE_COMPUTED = 0,
    /// The safety filter changed it.
    FLOCKTUNE_FILTERED = 1,
    /// No command met every constraint: the robot brakes (the filter's
    /// fallback, safe by its design).
    FLOCKTUNE_BRAKING = 2,
    /// An input was not finite: zero (but braking under the braking check).
    FLOCKTUNE_NON_FINITE_INPUT = 3,
    /// Finite input overflowed on the way to u: zero (but braking under
    /// the safety filter).
    FLOCKTUNE_OVERFLOW = 4,
}

/// The name of a command status (`"FLOCKTUNE_BRAKING"`), a static
/// NUL-terminated string; `"FLOCKTUNE_UNKNOWN"` for a number that is none.
#[no_mangle]
pub extern "C" fn flocktune_command_status_name(status: u8) -> *const core::ffi::c_char {
    use flocktune_command_status as C;
    const NAMES: &[(flocktune_command_status, &core::ffi::CStr)] = &[
        (C::FLOCKTUNE_COMPUTED, c"FLOCKTUNE_COMPUTED"),
        (C::FLOCKTUNE_FILTERED, c"FLOCKTUNE_FILTERED"),
        (C::FLOCKTUNE_BRAKING, c"FLOCKTUNE_BRAKING"),
        (C::FLOCKTUNE_NON_FINITE_INPUT, c"FLOCKTUNE_NON_FINITE_INPUT"),
        (C::FLOCKTUNE_OVERFLOW, c"FLOCKTUNE_OVERFLOW"),
    ];
    NAMES
        .iter()
        .find(|(code, _)| *code as u8 == status)
        .map_or(c"FLOCKTUNE_UNKNOWN", |(_, name)| name)
        .as_ptr()
}

/// The code of a key store's defect.
pub(crate) fn key_store_status(e: &KeyStoreError) -> flocktune_status {
    use flocktune_status as S;
    match e {
        KeyStoreError::Truncated { .. } => S::FLOCKTUNE_KEYS_TRUNCATED,
        KeyStoreError::BadMagic => S::FLOCKTUNE_KEYS_BAD_MAGIC,
        KeyStoreError::UnsupportedVersion(_) => S::FLOCKTUNE_KEYS_UNSUPPORTED_VERSION,
        KeyStoreError::KeyCount(_) => S::FLOCKTUNE_KEYS_KEY_COUNT,
        KeyStoreError::Threshold(_) => S::FLOCKTUNE_KEYS_THRESHOLD,
        KeyStoreError::Reserved => S::FLOCKTUNE_KEYS_RESERVED,
        KeyStoreError::Fleet => S::FLOCKTUNE_KEYS_FLEET,
        KeyStoreError::MinTrials => S::FLOCKTUNE_KEYS_MIN_TRIALS,
        KeyStoreError::BadCrc => S::FLOCKTUNE_KEYS_BAD_CRC,
        KeyStoreError::InvalidKey(_) => S::FLOCKTUNE_KEYS_INVALID_KEY,
        KeyStoreError::DuplicateKey(_) => S::FLOCKTUNE_KEYS_DUPLICATE_KEY,
        _ => S::FLOCKTUNE_KEYS_INVALID,
    }
}

/// The code of a blob's refusal.
pub(crate) fn trust_status(e: &TrustError) -> flocktune_status {
    use flocktune_status as S;
    match e {
        TrustError::KeyStore(_) => S::FLOCKTUNE_KEY_STORE,
        TrustError::Envelope(e) => envelope_status(e),
        TrustError::Unsigned { .. } => S::FLOCKTUNE_UNSIGNED,
        TrustError::UntrustedKey(_) => S::FLOCKTUNE_UNTRUSTED_KEY,
        TrustError::MissingSignature(_) => S::FLOCKTUNE_MISSING_SIGNATURE,
        TrustError::NonCanonicalSignature(_) => S::FLOCKTUNE_NON_CANONICAL_SIGNATURE,
        TrustError::BadSignature(_) => S::FLOCKTUNE_BAD_SIGNATURE,
        TrustError::OtherFleet { .. } => S::FLOCKTUNE_OTHER_FLEET,
        TrustError::NoKeys => S::FLOCKTUNE_NO_KEYS,
        TrustError::Blob(e) => blob_status(e),
        _ => S::FLOCKTUNE_UNTRUSTED,
    }
}

/// The code of a signed blob's framing defect.
fn envelope_status(e: &EnvelopeError) -> flocktune_status {
    use flocktune_status as S;
    match e {
        EnvelopeError::Truncated { .. } => S::FLOCKTUNE_ENVELOPE_TRUNCATED,
        EnvelopeError::BadMagic => S::FLOCKTUNE_ENVELOPE_BAD_MAGIC,
        EnvelopeError::UnsupportedVersion(_) => S::FLOCKTUNE_ENVELOPE_UNSUPPORTED_VERSION,
        EnvelopeError::BlobTooLong(_) => S::FLOCKTUNE_ENVELOPE_BLOB_TOO_LONG,
        EnvelopeError::Fleet => S::FLOCKTUNE_ENVELOPE_FLEET,
        EnvelopeError::TrailingBytes(_) => S::FLOCKTUNE_ENVELOPE_TRAILING_BYTES,
        _ => S::FLOCKTUNE_ENVELOPE_INVALID,
    }
}

/// The code of a gain blob's defect.
fn blob_status(e: &BlobError) -> flocktune_status {
    use flocktune_status as S;
    match e {
        BlobError::Truncated { .. } => S::FLOCKTUNE_BLOB_TRUNCATED,
        BlobError::BadMagic => S::FLOCKTUNE_BLOB_BAD_MAGIC,
        BlobError::UnsupportedVersion(_) => S::FLOCKTUNE_BLOB_UNSUPPORTED_VERSION,
        BlobError::PayloadTooLong(_) => S::FLOCKTUNE_BLOB_PAYLOAD_TOO_LONG,
        BlobError::TrailingBytes(_) => S::FLOCKTUNE_BLOB_TRAILING_BYTES,
        BlobError::BadCrc { .. } => S::FLOCKTUNE_BLOB_BAD_CRC,
        BlobError::Malformed => S::FLOCKTUNE_BLOB_MALFORMED,
        BlobError::Dimension(_) => S::FLOCKTUNE_BLOB_DIMENSION,
        BlobError::NoAgents => S::FLOCKTUNE_BLOB_NO_AGENTS,
        BlobError::TooManyAgents(_) => S::FLOCKTUNE_BLOB_TOO_MANY_AGENTS,
        BlobError::Fitness => S::FLOCKTUNE_BLOB_FITNESS,
        BlobError::ScenarioName => S::FLOCKTUNE_BLOB_SCENARIO_NAME,
        BlobError::Params(_) => S::FLOCKTUNE_BLOB_PARAMS,
        BlobError::Gains(_) => S::FLOCKTUNE_BLOB_GAINS,
        BlobError::Robot(_) => S::FLOCKTUNE_BLOB_ROBOT,
        BlobError::Certificate(_) => S::FLOCKTUNE_BLOB_CERTIFICATE,
        BlobError::Safety(_) => S::FLOCKTUNE_BLOB_SAFETY,
        BlobError::Conditions(_) => S::FLOCKTUNE_BLOB_CONDITIONS,
        BlobError::ConditionsWithoutCertificate => S::FLOCKTUNE_BLOB_CONDITIONS_WITHOUT_CERTIFICATE,
        BlobError::WorldWithoutFilter => S::FLOCKTUNE_BLOB_WORLD_WITHOUT_FILTER,
        BlobError::WorldNotRead => S::FLOCKTUNE_BLOB_WORLD_NOT_READ,
        BlobError::WorldNotCertified => S::FLOCKTUNE_BLOB_WORLD_NOT_CERTIFIED,
        _ => S::FLOCKTUNE_BLOB_INVALID,
    }
}

/// The name of a status code (`"FLOCKTUNE_BAD_SIGNATURE"`), a static
/// NUL-terminated string; `"FLOCKTUNE_UNKNOWN"` for a number that is no
/// code.
#[no_mangle]
pub extern "C" fn flocktune_status_name(status: i32) -> *const core::ffi::c_char {
    use flocktune_status as S;
    // Every code, in order: each name is the code's own.
    const NAMES: &[(flocktune_status, &core::ffi::CStr)] = &[
        (S::FLOCKTUNE_OK, c"FLOCKTUNE_OK"),
        (S::FLOCKTUNE_NULL_POINTER, c"FLOCKTUNE_NULL_POINTER"),
        (S::FLOCKTUNE_NOT_INITIALISED, c"FLOCKTUNE_NOT_INITIALISED"),
        (S::FLOCKTUNE_NOT_BEGUN, c"FLOCKTUNE_NOT_BEGUN"),
        (S::FLOCKTUNE_BAD_DIMENSION, c"FLOCKTUNE_BAD_DIMENSION"),
        (S::FLOCKTUNE_NO_GAINS, c"FLOCKTUNE_NO_GAINS"),
        (S::FLOCKTUNE_OUT_OF_RANGE, c"FLOCKTUNE_OUT_OF_RANGE"),
        (S::FLOCKTUNE_NOT_FINITE, c"FLOCKTUNE_NOT_FINITE"),
        (S::FLOCKTUNE_NO_KEYS, c"FLOCKTUNE_NO_KEYS"),
        (S::FLOCKTUNE_UNRUNNABLE_GAINS, c"FLOCKTUNE_UNRUNNABLE_GAINS"),
        (S::FLOCKTUNE_SIGNED_WITHOUT_KEYS, c"FLOCKTUNE_SIGNED_WITHOUT_KEYS"),
        (S::FLOCKTUNE_LINE_TOO_SHORT, c"FLOCKTUNE_LINE_TOO_SHORT"),
        (S::FLOCKTUNE_STEP_REFUSED, c"FLOCKTUNE_STEP_REFUSED"),
        (S::FLOCKTUNE_BAD_LENGTH, c"FLOCKTUNE_BAD_LENGTH"),
        (S::FLOCKTUNE_KEYS_TRUNCATED, c"FLOCKTUNE_KEYS_TRUNCATED"),
        (S::FLOCKTUNE_KEYS_BAD_MAGIC, c"FLOCKTUNE_KEYS_BAD_MAGIC"),
        (S::FLOCKTUNE_KEYS_UNSUPPORTED_VERSION, c"FLOCKTUNE_KEYS_UNSUPPORTED_VERSION"),
        (S::FLOCKTUNE_KEYS_KEY_COUNT, c"FLOCKTUNE_KEYS_KEY_COUNT"),
        (S::FLOCKTUNE_KEYS_THRESHOLD, c"FLOCKTUNE_KEYS_THRESHOLD"),
        (S::FLOCKTUNE_KEYS_RESERVED, c"FLOCKTUNE_KEYS_RESERVED"),
        (S::FLOCKTUNE_KEYS_FLEET, c"FLOCKTUNE_KEYS_FLEET"),
        (S::FLOCKTUNE_KEYS_MIN_TRIALS, c"FLOCKTUNE_KEYS_MIN_TRIALS"),
        (S::FLOCKTUNE_KEYS_BAD_CRC, c"FLOCKTUNE_KEYS_BAD_CRC"),
        (S::FLOCKTUNE_KEYS_INVALID_KEY, c"FLOCKTUNE_KEYS_INVALID_KEY"),
        (S::FLOCKTUNE_KEYS_DUPLICATE_KEY, c"FLOCKTUNE_KEYS_DUPLICATE_KEY"),
        (S::FLOCKTUNE_KEYS_INVALID, c"FLOCKTUNE_KEYS_INVALID"),
        (S::FLOCKTUNE_UNSIGNED, c"FLOCKTUNE_UNSIGNED"),
        (S::FLOCKTUNE_UNTRUSTED_KEY, c"FLOCKTUNE_UNTRUSTED_KEY"),
        (S::FLOCKTUNE_MISSING_SIGNATURE, c"FLOCKTUNE_MISSING_SIGNATURE"),
        (S::FLOCKTUNE_NON_CANONICAL_SIGNATURE, c"FLOCKTUNE_NON_CANONICAL_SIGNATURE"),
        (S::FLOCKTUNE_BAD_SIGNATURE, c"FLOCKTUNE_BAD_SIGNATURE"),
        (S::FLOCKTUNE_OTHER_FLEET, c"FLOCKTUNE_OTHER_FLEET"),
        (S::FLOCKTUNE_KEY_STORE, c"FLOCKTUNE_KEY_STORE"),
        (S::FLOCKTUNE_UNTRUSTED, c"FLOCKTUNE_UNTRUSTED"),
        (S::FLOCKTUNE_ENVELOPE_TRUNCATED, c"FLOCKTUNE_ENVELOPE_TRUNCATED"),
        (S::FLOCKTUNE_ENVELOPE_BAD_MAGIC, c"FLOCKTUNE_ENVELOPE_BAD_MAGIC"),
        (S::FLOCKTUNE_ENVELOPE_UNSUPPORTED_VERSION, c"FLOCKTUNE_ENVELOPE_UNSUPPORTED_VERSION"),
        (S::FLOCKTUNE_ENVELOPE_BLOB_TOO_LONG, c"FLOCKTUNE_ENVELOPE_BLOB_TOO_LONG"),
        (S::FLOCKTUNE_ENVELOPE_FLEET, c"FLOCKTUNE_ENVELOPE_FLEET"),
        (S::FLOCKTUNE_ENVELOPE_TRAILING_BYTES, c"FLOCKTUNE_ENVELOPE_TRAILING_BYTES"),
        (S::FLOCKTUNE_ENVELOPE_INVALID, c"FLOCKTUNE_ENVELOPE_INVALID"),
        (S::FLOCKTUNE_BLOB_TRUNCATED, c"FLOCKTUNE_BLOB_TRUNCATED"),
        (S::FLOCKTUNE_BLOB_BAD_MAGIC, c"FLOCKTUNE_BLOB_BAD_MAGIC"),
        (S::FLOCKTUNE_BLOB_UNSUPPORTED_VERSION, c"FLOCKTUNE_BLOB_UNSUPPORTED_VERSION"),
        (S::FLOCKTUNE_BLOB_PAYLOAD_TOO_LONG, c"FLOCKTUNE_BLOB_PAYLOAD_TOO_LONG"),
        (S::FLOCKTUNE_BLOB_TRAILING_BYTES, c"FLOCKTUNE_BLOB_TRAILING_BYTES"),
        (S::FLOCKTUNE_BLOB_BAD_CRC, c"FLOCKTUNE_BLOB_BAD_CRC"),
        (S::FLOCKTUNE_BLOB_MALFORMED, c"FLOCKTUNE_BLOB_MALFORMED"),
        (S::FLOCKTUNE_BLOB_DIMENSION, c"FLOCKTUNE_BLOB_DIMENSION"),
        (S::FLOCKTUNE_BLOB_NO_AGENTS, c"FLOCKTUNE_BLOB_NO_AGENTS"),
        (S::FLOCKTUNE_BLOB_TOO_MANY_AGENTS, c"FLOCKTUNE_BLOB_TOO_MANY_AGENTS"),
        (S::FLOCKTUNE_BLOB_FITNESS, c"FLOCKTUNE_BLOB_FITNESS"),
        (S::FLOCKTUNE_BLOB_SCENARIO_NAME, c"FLOCKTUNE_BLOB_SCENARIO_NAME"),
        (S::FLOCKTUNE_BLOB_PARAMS, c"FLOCKTUNE_BLOB_PARAMS"),
        (S::FLOCKTUNE_BLOB_GAINS, c"FLOCKTUNE_BLOB_GAINS"),
        (S::FLOCKTUNE_BLOB_ROBOT, c"FLOCKTUNE_BLOB_ROBOT"),
        (S::FLOCKTUNE_BLOB_CERTIFICATE, c"FLOCKTUNE_BLOB_CERTIFICATE"),
        (S::FLOCKTUNE_BLOB_SAFETY, c"FLOCKTUNE_BLOB_SAFETY"),
        (S::FLOCKTUNE_BLOB_CONDITIONS, c"FLOCKTUNE_BLOB_CONDITIONS"),
        (S::FLOCKTUNE_BLOB_CONDITIONS_WITHOUT_CERTIFICATE, c"FLOCKTUNE_BLOB_CONDITIONS_WITHOUT_CERTIFICATE"),
        (S::FLOCKTUNE_BLOB_WORLD_WITHOUT_FILTER, c"FLOCKTUNE_BLOB_WORLD_WITHOUT_FILTER"),
        (S::FLOCKTUNE_BLOB_WORLD_NOT_READ, c"FLOCKTUNE_BLOB_WORLD_NOT_READ"),
        (S::FLOCKTUNE_BLOB_WORLD_NOT_CERTIFIED, c"FLOCKTUNE_BLOB_WORLD_NOT_CERTIFIED"),
        (S::FLOCKTUNE_BLOB_INVALID, c"FLOCKTUNE_BLOB_INVALID"),
    ];
    NAMES
        .iter()
        .find(|(code, _)| *code as i32 == status)
        .map_or(c"FLOCKTUNE_UNKNOWN", |(_, name)| name)
        .as_ptr()
}
