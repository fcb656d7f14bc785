//! The frames on a robot's link (format: `docs/wire-format.md`): what the
//! host sends a robot each control step and what the robot answers, and
//! the gain updates that share the link ([`HostFrame`], [`RobotFrame`]).
//!
//! Vectors are three f32 whatever the dimension; in 2-D the third is 0.

use heapless::Vec;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::update::{UpdateReply, UpdateRequest};

/// Host to robot: every message a robot takes on its link.
// No allocator to box the sense frame in: a frame is decoded into one
// value the size of the largest, whichever it is.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub enum HostFrame {
    /// A control step's sensing, answered by a [`RobotFrame::Control`].
    Sense(SenseFrame),
    /// A step of a gain update, answered by a [`RobotFrame::Update`] with
    /// the same `id`.
    Update {
        /// Chosen by the host, echoed in the answer: an answer that comes
        /// late (to a step sent again) is not taken for another's.
        id: u16,
        /// The step.
        request: UpdateRequest,
    },
    /// A control step's sensing in a flock whose robots send with their
    /// states the accelerations their actuators applied (rule S15),
    /// answered as [`HostFrame::Sense`] is.
    SenseSending(SenseFrame<SentStateFrame>),
}

/// Robot to host: every message a robot sends on its link after its boot line.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub enum RobotFrame {
    /// The answer to a sense frame, or to bytes that were no valid frame
    /// (status `BadFrame`).
    Control(ControlFrame),
    /// The answer to an update step.
    Update {
        /// The step's `id`.
        id: u16,
        /// The answer.
        reply: UpdateReply,
    },
}

/// Most neighbours a sense frame carries (the nearest, as the host keeps them).
pub const FRAME_NEIGHBOURS: usize = 64;
/// Most obstacles a sense frame carries.
pub const FRAME_OBSTACLES: usize = 8;

/// Position and velocity of a robot or of the target.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct StateFrame {
    /// Position q.
    pub q: [f32; 3],
    /// Velocity p.
    pub p: [f32; 3],
}

/// A neighbour's state and the acceleration its actuators applied, as it
/// sent them (rule S15; none from a robot that sent none, a dead one).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct SentStateFrame {
    /// Position and velocity.
    pub state: StateFrame,
    /// The applied acceleration it sent, if it sent one.
    pub sent: Option<[f32; 3]>,
}

/// An obstacle as the robot senses it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub enum ObstacleFrame {
    /// A circle or sphere.
    Sphere {
        /// Centre.
        centre: [f32; 3],
        /// Radius.
        radius: f32,
    },
    /// A wall through `point` with normal `normal`.
    Wall {
        /// A point on the wall.
        point: [f32; 3],
        /// Its normal.
        normal: [f32; 3],
    },
}

/// Host to robot: everything the robot senses in one control step, each
/// neighbour a `N`: its [`StateFrame`], or in a [`HostFrame::SenseSending`]
/// a [`SentStateFrame`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct SenseFrame<N = StateFrame> {
    /// Sequence number, echoed in the answer.
    pub seq: u32,
    /// Dimension of the vectors, 2 or 3.
    pub dimension: u8,
    /// The robot's own state.
    pub own: StateFrame,
    /// The target's state.
    pub target: StateFrame,
    /// Other robots within range.
    pub neighbours: Vec<N, FRAME_NEIGHBOURS>,
    /// Obstacles within range.
    pub obstacles: Vec<ObstacleFrame, FRAME_OBSTACLES>,
}

/// How the robot handled a sense frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum ControlStatus {
    /// u was computed.
    Ok,
    /// The frame held NaN or infinity; u is zero.
    NonFiniteInput,
    /// The computation overflowed; u is zero.
    Overflow,
    /// The robot has no valid gains; u is zero.
    NoGains,
    /// The frame's dimension is not 2 or 3; u is zero.
    BadDimension,
    /// The bytes received were not a valid frame (bad COBS, CRC or
    /// contents); u is zero and `seq` is 0.
    BadFrame,
    /// u was computed and the robot's safety filter changed it (to the
    /// nearest command that keeps every sensed neighbour and obstacle at
    /// its distance).
    Filtered,
    /// u was computed, but no command kept every sensed neighbour and
    /// obstacle at its distance: the safety filter brakes against the
    /// robot's velocity instead.
    Braking,
}

/// Robot to host: the commanded acceleration for one sense frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct ControlFrame {
    /// The sense frame's sequence number (0 for `BadFrame`).
    pub seq: u32,
    /// The commanded acceleration u_i.
    pub u: [f32; 3],
    /// How the frame was handled.
    pub status: ControlStatus,
    /// Neighbours in range that did not fit the robot's buffer.
    pub dropped_neighbours: u16,
    /// Obstacles in range that did not fit the robot's buffer.
    pub dropped_obstacles: u16,
}
