//! The robot's side of hardware-in-the-loop: answer a sense frame with a
//! control frame, running the same controller as the simulator.

use crate::{AgentState, ControlLaw, Controller, ObstacleShape, Status, Vector};
use flocktune_shared::frame::{ControlFrame, ControlStatus, ObstacleFrame, SenseFrame, StateFrame};

/// Answers sense frames with a controller of capacities `N`, `K` in 2-D or 3-D.
pub struct Responder<const N: usize, const K: usize> {
    planar: Option<Controller<2, N, K>>,
    spatial: Option<Controller<3, N, K>>,
}

/// A wire state as the controller's `D`-dimensional state (the first `D` coordinates).
pub fn agent_state<const D: usize>(s: &StateFrame) -> AgentState<D> {
    AgentState { q: Vector::<D>::from_fn(|k, _| s.q[k]), p: Vector::<D>::from_fn(|k, _| s.p[k]) }
}

/// A wire obstacle as the controller's `D`-dimensional shape.
pub fn obstacle_shape<const D: usize>(o: &ObstacleFrame) -> ObstacleShape<D> {
    let v = |a: &[f32; 3]| Vector::<D>::from_fn(|k, _| a[k]);
    match o {
        ObstacleFrame::Sphere { centre, radius } => {
            ObstacleShape::Sphere { centre: v(centre), radius: *radius }
        }
        ObstacleFrame::Wall { point, normal } => ObstacleShape::Wall { point: v(point), normal: v(normal) },
    }
}

fn step<const D: usize, const N: usize, const K: usize>(
    ctl: &mut Controller<D, N, K>,
    f: &SenseFrame,
) -> ControlFrame {
    ctl.begin(agent_state(&f.own));
    for n in &f.neighbours {
        ctl.sense_neighbour(agent_state(n));
    }
    for o in &f.obstacles {
        ctl.sense_obstacle(&obstacle_shape(o));
    }
    let out = ctl.control(&agent_state(&f.target));
    let mut u = [0.0; 3];
    u[..D].copy_from_slice(out.u.as_slice());
    ControlFrame {
        seq: f.seq,
        u,
        status: match out.status {
            Status::Ok => ControlStatus::Ok,
            Status::NonFiniteInput => ControlStatus::NonFiniteInput,
            Status::Overflow => ControlStatus::Overflow,
        },
        dropped_neighbours: out.dropped_neighbours,
        dropped_obstacles: out.dropped_obstacles,
    }
}

impl<const N: usize, const K: usize> Responder<N, K> {
    /// A responder running `law`, or answering `NoGains` when there is none.
    pub fn new(law: Option<ControlLaw>) -> Self {
        Self { planar: law.map(Controller::new), spatial: law.map(Controller::new) }
    }

    /// The answer to one sense frame.
    pub fn respond(&mut self, frame: &SenseFrame) -> ControlFrame {
        let zero = |status| ControlFrame {
            seq: frame.seq,
            u: [0.0; 3],
            status,
            dropped_neighbours: 0,
            dropped_obstacles: 0,
        };
        match (frame.dimension, &mut self.planar, &mut self.spatial) {
            (2 | 3, None, _) | (2 | 3, _, None) => zero(ControlStatus::NoGains),
            (2, Some(ctl), _) => step(ctl, frame),
            (3, _, Some(ctl)) => step(ctl, frame),
            _ => zero(ControlStatus::BadDimension),
        }
    }

    /// The answer to bytes that were not a valid frame.
    pub fn bad_frame() -> ControlFrame {
        ControlFrame {
            seq: 0,
            u: [0.0; 3],
            status: ControlStatus::BadFrame,
            dropped_neighbours: 0,
            dropped_obstacles: 0,
        }
    }
}
