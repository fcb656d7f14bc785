//! Gain updates over the link: the messages a host sends to put a new
//! signed blob onto a robot, in chunks, and the robot's answers (format:
//! `docs/wire-format.md`).
//!
//! The host begins an update with the signed blob's length, sends it in
//! chunks of at most [`UPDATE_CHUNK`] bytes in order (each in its own
//! CRC-checked frame), and commits. The robot answers each message with its
//! progress: how many bytes it holds in order. A chunk lost or damaged on
//! the way is sent again from there; a chunk the robot already holds is
//! acknowledged again if its bytes are the same. At the commit the robot
//! checks the whole blob (signature, CRC, contents, that it is certified,
//! made for its flock and robot, and newer than what it runs), writes it
//! into its inactive slot, reads it back, and only then runs it.

use heapless::Vec;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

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
    /// The gains carry no certificate, or one recording contacts or
    /// obstacle entries.
    NotCertified,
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
            Self::NotCertified => f.write_str("the gains are not certified safe"),
            Self::Rollback { running, offered } => write!(
                f,
                "sequence {offered} is not above the running gains' {running} (an old or repeated blob)"
            ),
            Self::Incompatible(m) => write!(f, "made for another {m} than the running gains"),
            Self::Flash => f.write_str("writing the slot failed; the robot keeps its gains"),
        }
    }
}
