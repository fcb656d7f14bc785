//! Gain updates over the link: the messages a host sends to put a new
//! signed blob onto a robot, in chunks, and the robot's answers (format:
//! `docs/wire-format.md`).
//!
//! An update is a signed blob (new gains) or a signed key set (the keys
//! the robot trusts, rotated or with one revoked). The host begins an
//! update with its length, sends it in
//! chunks of at most [`UPDATE_CHUNK`] bytes in order (each in its own
//! CRC-checked frame), and commits. The robot answers each message with its
//! progress: how many bytes it holds in order. A chunk lost or damaged on
//! the way is sent again from there; a chunk the robot already holds is
//! acknowledged again if its bytes are the same. At the commit the robot
//! checks the whole blob (signature, fleet, CRC, contents, that it is
//! certified under its policy, made for its flock and robot, and newer
//! than what it runs), writes it into its inactive slot, reads it back,
//! and only then runs it; a key set it checks against the keys it trusts
//! (the same fleet, a higher epoch, signed by enough of its current keys
//! and of the new ones) and writes into its inactive key sector.

use heapless::Vec;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::verdict::Uncertified;

/// Most bytes one chunk carries.
pub const UPDATE_CHUNK: usize = 64;

/// Host to robot: one step of an update.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum UpdateRequest {
    /// Start an update of a signed blob of `len` bytes (dropping any
    /// update in progress).
    Begin {
        /// Length of the signed blob.
        len: u16,
    },
    /// The bytes of the signed blob from `offset` on.
    Chunk {
        /// Where the bytes go in the signed blob.
        offset: u16,
        /// At most [`UPDATE_CHUNK`] bytes.
        data: Vec<u8, UPDATE_CHUNK>,
    },
    /// Ask how far the update is.
    Status,
    /// Check the whole blob and install it.
    Commit,
}

/// Robot to host: the answer to an [`UpdateRequest`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum UpdateReply {
    /// The robot holds the first `received` of `len` bytes of the update
    /// in progress (0 of 0: none in progress).
    Progress {
        /// Bytes held, in order.
        received: u16,
        /// Length of the update (0: none in progress).
        len: u16,
    },
    /// The update was written into `slot` (0 is A, 1 is B), read back and
    /// checked: the robot runs it from now on, and boots on it.
    Installed {
        /// The slot it went to.
        slot: u8,
        /// Its sequence number.
        sequence: u32,
    },
    /// The message was refused; the update in progress (if any) is kept
    /// unless the refusal says otherwise.
    Refused(UpdateRefusal),
    /// A key set was written into key sector `sector` (0 is A, 1 is B),
    /// read back and checked: the robot trusts its keys from now on, and
    /// boots with them.
    KeysInstalled {
        /// The key sector it went to.
        sector: u8,
        /// The key set's epoch.
        epoch: u32,
        /// Whether the robot runs gains under the new keys: the newest
        /// slot they verify, as a reboot would (false: every slot was
        /// signed by a key the new set leaves out, and the robot runs none
        /// until gains signed by a trusted key arrive).
        gains_kept: bool,
    },
}

/// Why a robot refused an update message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum UpdateRefusal {
    /// A chunk or commit without a begun update.
    NotBegun,
    /// The length begun exceeds the longest signed blob, or a chunk
    /// reaches past the length begun.
    TooLong {
        /// The most bytes allowed.
        max: u16,
    },
    /// A chunk beyond the bytes held: a chunk before it was lost or the
    /// chunks came out of order.
    OutOfOrder {
        /// The offset the robot expects next.
        expected: u16,
    },
    /// A chunk over bytes already held, with other bytes.
    Conflict {
        /// Where the first differing byte is.
        at: u16,
    },
    /// A commit before all bytes arrived.
    Incomplete {
        /// Bytes held.
        received: u16,
        /// Bytes begun.
        len: u16,
    },
    /// The robot trusts no keys, so it takes no updates over the link.
    NoKeys,
    /// The bytes are not a well-framed signed blob (a plain gain blob
    /// among them: updates must be signed).
    NotSigned,
    /// Signed by a key the robot does not trust.
    UntrustedKey,
    /// The signature does not verify.
    BadSignature,
    /// The signature verifies, but the gain blob inside is invalid.
    InvalidBlob,
    /// The gains are not certified under the robot's policy (why).
    NotCertified(Uncertified),
    /// The sequence number is not above the running gains': an old blob
    /// replayed, or the same one again.
    Rollback {
        /// The running gains' sequence number.
        running: u32,
        /// The update's.
        offered: u32,
    },
    /// Made for another flock or robot than the running gains.
    Incompatible(Mismatch),
    /// Writing the slot failed, or it read back wrong: the running gains
    /// are kept.
    Flash,
    /// Signed for another fleet (deployment) than the robot's.
    OtherFleet,
    /// A key set the robot refuses (why).
    KeySet(KeySetRefusal),
    /// Gains the robot's image cannot run (a dimension, safety filter or
    /// barriers it is built without): the running gains are kept.
    Unrunnable,
    /// The signature verifies, but the gain blob inside is of a format
    /// version the robot's firmware does not read (a newer one, or one
    /// its build leaves out): the running gains are kept.
    UnsupportedVersion {
        /// The blob's format version.
        version: u16,
    },
}

/// Why a robot refused a new key set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum KeySetRefusal {
    /// Not a well-framed signed key set.
    Malformed,
    /// The key store inside is invalid (its keys, count, threshold or policy).
    InvalidStore,
    /// The key set is for another fleet than the robot's.
    OtherFleet,
    /// Its epoch is not above the robot's current key set's.
    NotNewer {
        /// The current key set's epoch.
        running: u32,
        /// The offered one's.
        offered: u32,
    },
    /// Too few of the keys the robot trusts signed it.
    TooFewSignatures {
        /// Current keys whose signatures verify.
        valid: u8,
        /// The current key set's threshold.
        required: u8,
    },
    /// Too few of the new keys signed it (each new key set must be signed
    /// by its own threshold of keys, so that its holders can sign).
    NewKeysUnproven {
        /// New keys whose signatures verify.
        valid: u8,
        /// The new key set's threshold.
        required: u8,
    },
    /// A signature by a trusted key does not verify.
    BadSignature,
}

impl core::fmt::Display for KeySetRefusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Malformed => f.write_str("not a well-framed signed key set"),
            Self::InvalidStore => f.write_str("the key store in it is invalid"),
            Self::OtherFleet => f.write_str("a key set for another fleet"),
            Self::NotNewer { running, offered } => {
                write!(f, "key set epoch {offered} is not above the robot's {running}")
            }
            Self::TooFewSignatures { valid, required } => write!(
                f,
                "signed by {valid} of the keys the robot trusts, fewer than its threshold of {required}"
            ),
            Self::NewKeysUnproven { valid, required } => {
                write!(f, "signed by {valid} of its own keys, fewer than its threshold of {required}")
            }
            Self::BadSignature => f.write_str("a signature by a trusted key does not verify"),
        }
    }
}

/// What differs between an update and the running gains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Mismatch {
    /// The flock size.
    Agents,
    /// The dimension.
    Dimension,
    /// The flocking parameters.
    Params,
    /// The robot model.
    Robot,
}

impl core::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Agents => "flock size",
            Self::Dimension => "dimension",
            Self::Params => "flocking parameters",
            Self::Robot => "robot model",
        })
    }
}

impl core::fmt::Display for UpdateRefusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NotBegun => f.write_str("no update begun"),
            Self::TooLong { max } => write!(f, "longer than {max} bytes"),
            Self::OutOfOrder { expected } => {
                write!(f, "a chunk out of order (the robot expects offset {expected})")
            }
            Self::Conflict { at } => {
                write!(f, "a chunk over bytes already received, with other bytes (at {at})")
            }
            Self::Incomplete { received, len } => write!(f, "committed after {received} of {len} bytes"),
            Self::NoKeys => f.write_str("the robot trusts no keys, so it takes no updates over the link"),
            Self::NotSigned => f.write_str("not a signed blob (updates must be signed)"),
            Self::UntrustedKey => f.write_str("signed by a key the robot does not trust"),
            Self::BadSignature => f.write_str("the signature does not verify"),
            Self::InvalidBlob => f.write_str("the gain blob inside is invalid"),
            Self::NotCertified(why) => {
                write!(f, "the gains are not certified under the robot's policy: {why}")
            }
            Self::Rollback { running, offered } => write!(
                f,
                "sequence {offered} is not above the running gains' {running} (an old or repeated blob)"
            ),
            Self::Incompatible(m) => write!(f, "made for another {m} than the running gains"),
            Self::Flash => f.write_str("writing the slot failed; the robot keeps its gains"),
            Self::OtherFleet => f.write_str("signed for another fleet than the robot's"),
            Self::KeySet(r) => write!(f, "the key set: {r}"),
            Self::Unrunnable => f.write_str(
                "the robot's image cannot run these gains (a dimension, safety filter or barriers it is built without); it keeps its gains",
            ),
            Self::UnsupportedVersion { version } => write!(
                f,
                "the gain blob inside is of format version {version}, which the robot's firmware does not read; it keeps its gains"
            ),
        }
    }
}
