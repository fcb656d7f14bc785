//! Conversions between the controller's types and the hardware-in-the-loop
//! frames of [`flocktune_shared::frame`], in both directions: the host
//! builds a robot's sense frame with them, and the robot reads it back into
//! the same `f32` values, so both run the controller on identical input.
//!
//! Frames carry three coordinates whatever the dimension; in 2-D the third
//! is 0 and is ignored on reading.

use crate::{AgentState, Control, Controller, Neighbour, ObstacleShape, Status, Vector};
use flocktune_shared::frame::{
    ControlFrame, ControlStatus, HostFrame, ObstacleFrame, SenseFrame, SentStateFrame, StateFrame,
    FRAME_NEIGHBOURS, FRAME_OBSTACLES,
};
use heapless::Vec;

/// The first `D` coordinates of a wire vector.
fn vector<const D: usize>(a: &[f32; 3]) -> Vector<D> {
    Vector::<D>::from_fn(|k, _| a[k])
}

/// A vector on the wire: its `D` coordinates, then zeros.
fn coords<const D: usize>(v: &Vector<D>) -> [f32; 3] {
    let mut a = [0.0; 3];
    a[..D].copy_from_slice(v.as_slice());
    a
}

/// A state on the wire.
///
/// ```
/// use flocktune_firmware::{link::wire, AgentState, Vector};
/// let s = AgentState { q: Vector::<2>::new(1.0, 2.0), p: Vector::<2>::new(3.0, 4.0) };
/// let f = wire::state_frame(&s);
/// assert_eq!((f.q, f.p), ([1.0, 2.0, 0.0], [3.0, 4.0, 0.0]));
/// assert_eq!(wire::agent_state::<2>(&f), s);
/// ```
pub fn state_frame<const D: usize>(s: &AgentState<D>) -> StateFrame {
    StateFrame { q: coords(&s.q), p: coords(&s.p) }
}

/// A wire state as the controller's `D`-dimensional state (the first `D` coordinates).
pub fn agent_state<const D: usize>(s: &StateFrame) -> AgentState<D> {
    AgentState { q: vector(&s.q), p: vector(&s.p) }
}

/// An obstacle on the wire.
pub fn obstacle_frame<const D: usize>(shape: &ObstacleShape<D>) -> ObstacleFrame {
    match shape {
        ObstacleShape::Sphere { centre, radius } => {
            ObstacleFrame::Sphere { centre: coords(centre), radius: *radius }
        }
        ObstacleShape::Wall { point, normal } => {
            ObstacleFrame::Wall { point: coords(point), normal: coords(normal) }
        }
    }
}

/// A wire obstacle as the controller's `D`-dimensional shape.
pub fn obstacle_shape<const D: usize>(o: &ObstacleFrame) -> ObstacleShape<D> {
    match o {
        ObstacleFrame::Sphere { centre, radius } => {
            ObstacleShape::Sphere { centre: vector(centre), radius: *radius }
        }
        ObstacleFrame::Wall { point, normal } => {
            ObstacleShape::Wall { point: vector(point), normal: vector(normal) }
        }
    }
}

/// The sense frame of a robot whose controller has sensed its neighbours
/// this step: its own state, the target's, the neighbours the controller
/// kept (nearest first) and `obstacles`.
///
/// A controller keeps at most `N` neighbours; `N` must not exceed what a
/// frame carries ([`FRAME_NEIGHBOURS`]), which is checked at compile time.
pub fn sense_frame<const D: usize, const N: usize, const K: usize>(
    seq: u32,
    controller: &mut Controller<D, N, K>,
    target: &AgentState<D>,
    obstacles: &Vec<ObstacleShape<D>, FRAME_OBSTACLES>,
) -> SenseFrame {
    frame_of(seq, controller, target, obstacles, |n, _| StateFrame { q: coords(&n.q), p: coords(&n.p) })
}

/// [`sense_frame`] with each neighbour's acceleration as it sent it (rule
/// S15), where it sent one.
pub fn sending_sense_frame<const D: usize, const N: usize, const K: usize>(
    seq: u32,
    controller: &mut Controller<D, N, K>,
    target: &AgentState<D>,
    obstacles: &Vec<ObstacleShape<D>, FRAME_OBSTACLES>,
) -> SenseFrame<SentStateFrame> {
    frame_of(seq, controller, target, obstacles, |n, sent| SentStateFrame {
        state: StateFrame { q: coords(&n.q), p: coords(&n.p) },
        sent: sent.map(coords),
    })
}

/// The frame a host sends a robot: a [`HostFrame::SenseSending`] where
/// some kept neighbour sent its acceleration (rule S15), a
/// [`HostFrame::Sense`] otherwise (a robot answers the two alike when none
/// did).
pub fn host_sense_frame<const D: usize, const N: usize, const K: usize>(
    seq: u32,
    controller: &mut Controller<D, N, K>,
    target: &AgentState<D>,
    obstacles: &Vec<ObstacleShape<D>, FRAME_OBSTACLES>,
) -> HostFrame {
    if controller.neighbours_sent().any(|(_, sent)| sent.is_some()) {
        HostFrame::SenseSending(sending_sense_frame(seq, controller, target, obstacles))
    } else {
        HostFrame::Sense(sense_frame(seq, controller, target, obstacles))
    }
}

/// A sense frame of the controller's state, its kept neighbours (nearest
/// first) each as `neighbour` writes it.
fn frame_of<F, const D: usize, const N: usize, const K: usize>(
    seq: u32,
    controller: &mut Controller<D, N, K>,
    target: &AgentState<D>,
    obstacles: &Vec<ObstacleShape<D>, FRAME_OBSTACLES>,
    neighbour: impl Fn(&Neighbour<D>, Option<&Vector<D>>) -> F,
) -> SenseFrame<F> {
    const { assert!(N <= FRAME_NEIGHBOURS, "a sense frame must carry every neighbour a controller keeps") };
    let mut neighbours = Vec::new();
    for (n, sent) in controller.neighbours_sent() {
        // Cannot fail: at most N <= FRAME_NEIGHBOURS neighbours are kept.
        let _ = neighbours.push(neighbour(n, sent));
    }
    SenseFrame {
        seq,
        dimension: D as u8,
        own: state_frame(controller.own()),
        target: state_frame(target),
        neighbours,
        obstacles: obstacles.iter().map(obstacle_frame).collect(),
    }
}

/// The control frame answering sense frame `seq` with the controller's output.
pub fn control_frame<const D: usize>(seq: u32, out: &Control<D>) -> ControlFrame {
    ControlFrame {
        seq,
        u: coords(&out.u),
        status: match out.status {
            Status::Ok => ControlStatus::Ok,
            Status::NonFiniteInput => ControlStatus::NonFiniteInput,
            Status::Overflow => ControlStatus::Overflow,
        },
        dropped_neighbours: out.dropped_neighbours,
        dropped_obstacles: out.dropped_obstacles,
    }
}

/// The commanded acceleration of a control frame, in `D` dimensions.
pub fn control_u<const D: usize>(reply: &ControlFrame) -> Vector<D> {
    vector(&reply.u)
}
