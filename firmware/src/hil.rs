//! The robot's side of hardware-in-the-loop: answer a sense frame with a
//! control frame, running the same controller as the simulator, and the
//! same safety filter when the gains ask for it.

use crate::blob::ValidBlob;
use crate::safety::{Outcome, SafetyFilter};
use crate::wire::{agent_state, control_frame, obstacle_shape};
use crate::{ControlLaw, Controller, TargetTerm};
use flocktune_shared::frame::{ControlFrame, ControlStatus, SenseFrame};

/// Answers sense frames with a controller of capacities `N`, `K` in 2-D or
/// 3-D, its command passed through the safety filter when there is one.
#[derive(Clone, Debug)]
pub struct Responder<const N: usize, const K: usize> {
    planar: Option<Controller<2, N, K>>,
    spatial: Option<Controller<3, N, K>>,
    filter: Option<SafetyFilter>,
}

fn step<const D: usize, const N: usize, const K: usize>(
    ctl: &mut Controller<D, N, K>,
    filter: Option<&SafetyFilter>,
    f: &SenseFrame,
) -> ControlFrame {
    ctl.begin(agent_state(&f.own));
    for n in &f.neighbours {
        ctl.sense_neighbour(agent_state(n));
    }
    for o in &f.obstacles {
        ctl.sense_obstacle(&obstacle_shape(o));
    }
    let mut out = ctl.control(&agent_state(&f.target));
    // As the simulator does: the law, then the filter on what the
    // controller kept.
    let outcome = filter.and_then(|filter| filter.apply(ctl, &mut out));
    let mut reply = control_frame(f.seq, &out);
    match outcome {
        Some(Outcome::Modified) => reply.status = ControlStatus::Filtered,
        Some(Outcome::Infeasible) => reply.status = ControlStatus::Braking,
        Some(Outcome::Unchanged) | None => {}
    }
    reply
}

impl<const N: usize, const K: usize> Responder<N, K> {
    /// A responder running `law`, or answering `NoGains` when there is
    /// none, with `filter` applied to every command when given.
    pub fn new(law: Option<ControlLaw>, filter: Option<SafetyFilter>) -> Self {
        Self { planar: law.map(Controller::new), spatial: law.map(Controller::new), filter }
    }

    /// The responder a valid gain blob configures, as the image runs it:
    /// the blob's law (the paper's linear target term, limited to its
    /// robot) and the safety filter the blob asks for, if any.
    pub fn for_blob(blob: &ValidBlob) -> Self {
        Self::new(Some(blob.law(TargetTerm::Linear)), blob.safety_filter())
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
        let filter = self.filter.as_ref();
        match (frame.dimension, &mut self.planar, &mut self.spatial) {
            (2 | 3, None, _) | (2 | 3, _, None) => zero(ControlStatus::NoGains),
            (2, Some(ctl), _) => step(ctl, filter, frame),
            (3, _, Some(ctl)) => step(ctl, filter, frame),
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
