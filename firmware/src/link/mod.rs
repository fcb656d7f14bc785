//! The robot's serial link: framing (`docs/wire-format.md`), the robot's
//! side of hardware-in-the-loop, and the whole service a robot runs on it.
//!
//! A message is postcard-encoded, a CRC-32 of those bytes appended
//! (little-endian), the whole COBS-encoded, and a 0x00 byte ends the frame
//! (this module's functions).
//!
//! - [`wire`]: conversions between the controller's types and the HIL frames;
//! - [`hil`]: the robot's side of hardware-in-the-loop (a [`hil::Responder`]);
//! - [`service`]: a robot's side of its link: boot on the newest slot, serve
//!   sense frames and updates.

pub mod hil;
pub mod service;
pub mod wire;

use core::fmt;
use crc::{Crc, CRC_32_ISO_HDLC};
use flocktune_shared::frame::{
    HostFrame, ObstacleFrame, RobotFrame, SenseFrame, SentStateFrame, StateFrame, FRAME_NEIGHBOURS,
    FRAME_OBSTACLES,
};
use flocktune_shared::update::UpdateRequest;
use heapless::Vec;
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
    frame_payload(scratch, n, out)
}

/// What an image that takes no updates answers: a control frame, or the
/// refusal `NoKeys` of an update step. Encoded by
/// [`encode_controller_answer`] to the bytes [`encode`] gives the
/// `RobotFrame` it stands for, without the update replies' serializer, so
/// such an image links none of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ControllerAnswer {
    /// `RobotFrame::Control`.
    Control(flocktune_shared::frame::ControlFrame),
    /// `RobotFrame::Update { id, reply: UpdateReply::Refused(UpdateRefusal::NoKeys) }`.
    NoKeys {
        /// The update step's id.
        id: u16,
    },
}

/// Encodes `answer` as [`encode`] encodes its `RobotFrame` (the variant
/// indices of `docs/wire-format.md`: 0 control; 1 update, the id, 2
/// refused, 5 no keys).
pub fn encode_controller_answer(
    answer: &ControllerAnswer,
    scratch: &mut [u8],
    out: &mut [u8],
) -> Result<usize, LinkError> {
    let (head, rest) = scratch.split_first_mut().ok_or(LinkError::BufferTooSmall)?;
    let n = match answer {
        ControllerAnswer::Control(c) => {
            *head = 0;
            1 + postcard::to_slice(c, rest).map_err(|_| LinkError::BufferTooSmall)?.len()
        }
        ControllerAnswer::NoKeys { id } => {
            *head = 1;
            let id_len = postcard::to_slice(id, rest).map_err(|_| LinkError::BufferTooSmall)?.len();
            let tail = rest.get_mut(id_len..id_len + 2).ok_or(LinkError::BufferTooSmall)?;
            tail.copy_from_slice(&[2, 5]);
            3 + id_len
        }
    };
    frame_payload(scratch, n, out)
}

/// Frames the `n` postcard bytes at the start of `scratch` into `out`:
/// their CRC appended, COBS, the delimiter.
fn frame_payload(scratch: &mut [u8], n: usize, out: &mut [u8]) -> Result<usize, LinkError> {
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
    match postcard::take_from_bytes::<T>(unframe(frame)?) {
        Ok((msg, [])) => Ok(msg),
        _ => Err(LinkError::Malformed),
    }
}

/// A frame's payload: its bytes COBS-decoded in place and its CRC checked.
fn unframe(frame: &mut [u8]) -> Result<&[u8], LinkError> {
    let n = cobs::decode_in_place(frame).map_err(|_| LinkError::Cobs)?;
    if n < 4 {
        return Err(LinkError::Truncated);
    }
    let (payload, crc) = frame[..n].split_at(n - 4);
    if CRC32.checksum(payload) != u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]) {
        return Err(LinkError::BadCrc);
    }
    Ok(payload)
}

/// A [`HostFrame`] read in place from a frame's bytes
/// ([`decode_view`]): a sense frame's neighbours stay in the frame.
// No allocator to box the sense view in; 304 bytes on the stack.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum HostView<'a> {
    /// [`HostFrame::Sense`], or [`HostFrame::SenseSending`]
    /// ([`SenseView::sends`] tells which).
    Sense(SenseView<'a>),
    /// [`HostFrame::Update`].
    Update {
        /// The step's id.
        id: u16,
        /// The step.
        request: UpdateRequest,
    },
}

/// A neighbour as a sense frame carries it: its state, and in a
/// [`HostFrame::SenseSending`] the acceleration it sent (rule S15).
pub trait NeighbourFrame: Copy + Sized {
    /// Its position and velocity.
    fn state(&self) -> StateFrame;
    /// The acceleration it sent, if it sent one.
    fn sent(&self) -> Option<[f32; 3]>;
    /// One from the front of `bytes` (its postcard encoding), and the rest.
    fn read(bytes: &[u8]) -> Option<(Self, &[u8])>;
}

impl NeighbourFrame for StateFrame {
    #[inline]
    fn state(&self) -> StateFrame {
        *self
    }

    #[inline]
    fn sent(&self) -> Option<[f32; 3]> {
        None
    }

    /// Six f32, little-endian ([`STATE_LEN`] bytes).
    #[inline]
    fn read(bytes: &[u8]) -> Option<(Self, &[u8])> {
        let (head, rest) = bytes.split_first_chunk::<STATE_LEN>()?;
        let f =
            |k: usize| f32::from_le_bytes([head[4 * k], head[4 * k + 1], head[4 * k + 2], head[4 * k + 3]]);
        Some((StateFrame { q: [f(0), f(1), f(2)], p: [f(3), f(4), f(5)] }, rest))
    }
}

impl NeighbourFrame for SentStateFrame {
    #[inline]
    fn state(&self) -> StateFrame {
        self.state
    }

    #[inline]
    fn sent(&self) -> Option<[f32; 3]> {
        self.sent
    }

    /// Its state, then postcard's `Option`: a 0 byte (none), or a 1 byte
    /// and three f32 little-endian (read by hand, as a [`StateFrame`] is,
    /// so an image links none of serde's machinery for it).
    #[inline]
    fn read(bytes: &[u8]) -> Option<(Self, &[u8])> {
        let (state, rest) = StateFrame::read(bytes)?;
        let (&tag, rest) = rest.split_first()?;
        match tag {
            0 => Some((SentStateFrame { state, sent: None }, rest)),
            1 => {
                let (a, rest) = rest.split_first_chunk::<12>()?;
                let f = |k: usize| f32::from_le_bytes([a[4 * k], a[4 * k + 1], a[4 * k + 2], a[4 * k + 3]]);
                Some((SentStateFrame { state, sent: Some([f(0), f(1), f(2)]) }, rest))
            }
            _ => None,
        }
    }
}

/// A [`SenseFrame`] whose neighbours are read from the frame's bytes as
/// they are used: decoding a whole [`HostFrame`] takes about 5 KiB of stack
/// on the image (postcard builds the 1.8 KiB frame and moves it out), this
/// a few hundred bytes (`docs/memory.md`).
#[derive(Clone, Debug, PartialEq)]
pub struct SenseView<'a> {
    /// [`SenseFrame::seq`].
    pub seq: u32,
    /// [`SenseFrame::dimension`].
    pub dimension: u8,
    /// [`SenseFrame::own`].
    pub own: StateFrame,
    /// [`SenseFrame::target`].
    pub target: StateFrame,
    /// The neighbours' encodings, each read once when the view was made.
    neighbours: &'a [u8],
    /// How many.
    count: usize,
    /// Whether each carries the acceleration it sent (a
    /// [`HostFrame::SenseSending`]).
    sends: bool,
    /// [`SenseFrame::obstacles`].
    pub obstacles: Vec<ObstacleFrame, FRAME_OBSTACLES>,
}

/// Bytes of a [`StateFrame`]'s postcard encoding: six f32, little-endian.
pub const STATE_LEN: usize = 24;

impl<'a> SenseView<'a> {
    /// The neighbours, in the frame's order, each with the acceleration
    /// it sent where the frame carries them (none in a
    /// [`HostFrame::Sense`]).
    pub fn neighbours(&self) -> Neighbours<'a> {
        Neighbours { bytes: self.neighbours, left: self.count, sends: self.sends }
    }

    /// Whether the frame is a [`HostFrame::SenseSending`].
    pub const fn sends(&self) -> bool {
        self.sends
    }

    /// The frame's [`SenseFrame`], the neighbours' states without what
    /// they sent (what [`decode`] gives for a [`HostFrame::Sense`]).
    pub fn to_frame(&self) -> SenseFrame {
        self.frame_of(self.neighbours().map(|n| n.state).collect())
    }

    /// The frame's [`SenseFrame`] with what each neighbour sent (what
    /// [`decode`] gives for a [`HostFrame::SenseSending`]).
    pub fn to_sending_frame(&self) -> SenseFrame<SentStateFrame> {
        self.frame_of(self.neighbours().collect())
    }

    fn frame_of<N>(&self, neighbours: Vec<N, FRAME_NEIGHBOURS>) -> SenseFrame<N> {
        SenseFrame {
            seq: self.seq,
            dimension: self.dimension,
            own: self.own,
            target: self.target,
            neighbours,
            obstacles: self.obstacles.clone(),
        }
    }
}

/// The neighbours of a [`SenseView`], read from the frame's bytes.
#[derive(Clone, Debug)]
pub struct Neighbours<'a> {
    bytes: &'a [u8],
    left: usize,
    sends: bool,
}

/// One neighbour from the front of `bytes` as a frame that `sends` or does
/// not carries it, and the rest.
#[inline]
fn read_neighbour(bytes: &[u8], sends: bool) -> Option<(SentStateFrame, &[u8])> {
    if sends {
        SentStateFrame::read(bytes)
    } else {
        StateFrame::read(bytes).map(|(state, rest)| (SentStateFrame { state, sent: None }, rest))
    }
}

impl Iterator for Neighbours<'_> {
    type Item = SentStateFrame;

    #[inline]
    fn next(&mut self) -> Option<SentStateFrame> {
        self.left = self.left.checked_sub(1)?;
        // Every one was read when the view was made, so this never stops short.
        let (n, rest) = read_neighbour(self.bytes, self.sends)?;
        self.bytes = rest;
        Some(n)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        (self.left, Some(self.left))
    }
}

impl ExactSizeIterator for Neighbours<'_> {}

/// Decodes one frame's bytes (without the 0x00 delimiter) in place as a
/// [`HostFrame`] would be, accepting and refusing exactly the same bytes,
/// but leaving a sense frame's neighbours in the frame.
///
/// ```
/// use flocktune_firmware::link::{decode, decode_view, encode, HostView, HOST_SCRATCH, MAX_HOST_WIRE};
/// use flocktune_shared::frame::{HostFrame, SenseFrame, StateFrame};
/// let state = |x: f32| StateFrame { q: [x, 0.0, 0.0], p: [0.0; 3] };
/// let sense = SenseFrame {
///     seq: 7,
///     dimension: 2,
///     own: state(0.0),
///     target: state(9.0),
///     neighbours: [state(1.0), state(2.0)].into_iter().collect(),
///     obstacles: heapless::Vec::new(),
/// };
/// let (mut scratch, mut wire) = ([0u8; HOST_SCRATCH], [0u8; MAX_HOST_WIRE]);
/// let n = encode(&HostFrame::Sense(sense.clone()), &mut scratch, &mut wire).unwrap();
/// let Ok(HostView::Sense(view)) = decode_view(&mut wire[..n - 1]) else { panic!() };
/// assert_eq!(view.neighbours().len(), 2);
/// assert_eq!(view.to_frame(), sense);
/// ```
pub fn decode_view(frame: &mut [u8]) -> Result<HostView<'_>, LinkError> {
    let payload = unframe(frame)?;
    // postcard: an enum's variant index as a varint, then its fields.
    let (variant, rest) = take::<u32>(payload)?;
    match variant {
        0 => sense_view(rest, false).map(HostView::Sense),
        1 => match take::<(u16, UpdateRequest)>(rest)? {
            ((id, request), []) => Ok(HostView::Update { id, request }),
            _ => Err(LinkError::Malformed),
        },
        2 => sense_view(rest, true).map(HostView::Sense),
        _ => Err(LinkError::Malformed),
    }
}

/// A [`SenseFrame`]'s fields in their postcard order: a struct is its
/// fields one after another, a sequence a varint length and its items
/// (each read once here, so that [`SenseView::neighbours`] reads them all).
fn sense_view(bytes: &[u8], sends: bool) -> Result<SenseView<'_>, LinkError> {
    let (seq, rest) = take::<u32>(bytes)?;
    let (dimension, rest) = take::<u8>(rest)?;
    let (own, rest) = take::<StateFrame>(rest)?;
    let (target, rest) = take::<StateFrame>(rest)?;
    let (SeqLen(count), start) = take::<SeqLen>(rest)?;
    if count > FRAME_NEIGHBOURS {
        return Err(LinkError::Malformed);
    }
    let mut rest = start;
    for _ in 0..count {
        (_, rest) = read_neighbour(rest, sends).ok_or(LinkError::Malformed)?;
    }
    let neighbours = &start[..start.len() - rest.len()];
    match take::<Vec<ObstacleFrame, FRAME_OBSTACLES>>(rest)? {
        (obstacles, []) => Ok(SenseView { seq, dimension, own, target, neighbours, count, sends, obstacles }),
        _ => Err(LinkError::Malformed),
    }
}

/// A sequence's length prefix, read by postcard's own sequence decoder
/// (so it accepts exactly the prefixes a `Vec` would), its items left
/// unread.
struct SeqLen(usize);

impl<'de> serde::Deserialize<'de> for SeqLen {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Len;
        impl<'de> serde::de::Visitor<'de> for Len {
            type Value = SeqLen;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a sequence")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<SeqLen, A::Error> {
                seq.size_hint().map(SeqLen).ok_or_else(|| serde::de::Error::custom("no length"))
            }
        }
        d.deserialize_seq(Len)
    }
}

/// One postcard value from the front of `bytes`, and the rest.
fn take<T: DeserializeOwned>(bytes: &[u8]) -> Result<(T, &[u8]), LinkError> {
    postcard::take_from_bytes(bytes).map_err(|_| LinkError::Malformed)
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
