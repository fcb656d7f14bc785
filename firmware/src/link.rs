//! Framing on the serial link (`docs/wire-format.md`): a message is
//! postcard-encoded, a CRC-32 of those bytes appended (little-endian), the
//! whole COBS-encoded, and a 0x00 byte ends the frame.

use core::fmt;
use crc::{Crc, CRC_32_ISO_HDLC};
use flocktune_shared::frame::{HostFrame, RobotFrame};
use postcard::experimental::max_size::MaxSize;
use serde::{de::DeserializeOwned, Serialize};

const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// Bytes on the wire of a message whose postcard encoding is at most `payload` bytes.
pub const fn wire_len(payload: usize) -> usize {
    cobs::max_encoding_length(payload + 4) + 1
}

/// Longest host frame (a full sense frame) on the wire, delimiter included.
pub const MAX_HOST_WIRE: usize = wire_len(HostFrame::POSTCARD_MAX_SIZE);
/// Longest robot frame on the wire, delimiter included.
pub const MAX_ROBOT_WIRE: usize = wire_len(RobotFrame::POSTCARD_MAX_SIZE);
/// Scratch space a host frame needs to be encoded or decoded.
pub const HOST_SCRATCH: usize = HostFrame::POSTCARD_MAX_SIZE + 4;
/// Scratch space a robot frame needs to be encoded or decoded.
pub const ROBOT_SCRATCH: usize = RobotFrame::POSTCARD_MAX_SIZE + 4;

/// Why a frame could not be encoded or decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum LinkError {
    /// An output or scratch buffer is too small for the encoded frame.
    BufferTooSmall,
    /// A received frame was longer than the [`FrameReader`]'s buffer; its
    /// bytes up to the delimiter were discarded.
    FrameTooLong,
    /// The bytes are not valid COBS.
    Cobs,
    /// Fewer than the 4 CRC bytes after decoding.
    Truncated,
    /// The CRC does not match.
    BadCrc,
    /// The payload is not a well-formed message of the expected type.
    Malformed,
}

impl fmt::Display for LinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::BufferTooSmall => "frame buffer too small",
            Self::FrameTooLong => "received frame longer than the reader's buffer",
            Self::Cobs => "frame is not valid COBS",
            Self::Truncated => "frame too short for its CRC",
            Self::BadCrc => "frame CRC does not match",
            Self::Malformed => "frame payload is malformed",
        })
    }
}

impl core::error::Error for LinkError {}

/// Encodes `msg` into `out` (delimiter included), using `scratch` for the
/// unframed bytes; returns the frame's length.
pub fn encode<T: Serialize>(msg: &T, scratch: &mut [u8], out: &mut [u8]) -> Result<usize, LinkError> {
    let n = postcard::to_slice(msg, scratch).map_err(|_| LinkError::BufferTooSmall)?.len();
    if scratch.len() < n + 4 {
        return Err(LinkError::BufferTooSmall);
    }
    let crc = CRC32.checksum(&scratch[..n]);
    scratch[n..n + 4].copy_from_slice(&crc.to_le_bytes());
    let len = cobs::try_encode(&scratch[..n + 4], out).map_err(|_| LinkError::BufferTooSmall)?;
    if out.len() < len + 1 {
        return Err(LinkError::BufferTooSmall);
    }
    out[len] = 0;
    Ok(len + 1)
}

/// Decodes one frame's bytes (without the 0x00 delimiter) in place.
pub fn decode<T: DeserializeOwned>(frame: &mut [u8]) -> Result<T, LinkError> {
    let n = cobs::decode_in_place(frame).map_err(|_| LinkError::Cobs)?;
    if n < 4 {
        return Err(LinkError::Truncated);
    }
    let (payload, crc) = frame[..n].split_at(n - 4);
    if CRC32.checksum(payload) != u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]) {
        return Err(LinkError::BadCrc);
    }
    match postcard::take_from_bytes::<T>(payload) {
        Ok((msg, [])) => Ok(msg),
        _ => Err(LinkError::Malformed),
    }
}

/// Collects received bytes into frames: feed bytes one at a time; a
/// complete frame (its bytes without the delimiter) comes back when the
/// 0x00 delimiter arrives. A frame longer than the buffer is discarded up
/// to its delimiter and reported as `Err(FrameTooLong)`.
pub struct FrameReader<const CAP: usize> {
    buf: [u8; CAP],
    len: usize,
    overflowed: bool,
}

impl<const CAP: usize> FrameReader<CAP> {
    /// An empty reader; `const` so it can live in a `static`.
    pub const fn new() -> Self {
        Self { buf: [0; CAP], len: 0, overflowed: false }
    }

    /// Takes one byte; at a delimiter returns the frame received since the last one.
    pub fn push(&mut self, byte: u8) -> Option<Result<&mut [u8], LinkError>> {
        if byte == 0 {
            let (len, overflowed) = (self.len, self.overflowed);
            self.len = 0;
            self.overflowed = false;
            return Some(if overflowed { Err(LinkError::FrameTooLong) } else { Ok(&mut self.buf[..len]) });
        }
        if self.len < CAP {
            self.buf[self.len] = byte;
            self.len += 1;
        } else {
            self.overflowed = true;
        }
        None
    }
}

impl<const CAP: usize> Default for FrameReader<CAP> {
    fn default() -> Self {
        Self::new()
    }
}
