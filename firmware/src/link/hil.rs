//! The robot's side of hardware-in-the-loop: answer a sense frame with a
//! control frame, running the same controller as the simulator, and the
//! same safety filter when the gains ask for it.

use crate::control::neighbour::KEEPS_SENT_ACCELERATIONS;
use crate::control::safety::sampled::Recall;
use crate::control::safety::{Outcome, SafetyFilter};
use crate::deploy::blob::ValidBlob;
use crate::deploy::build::unrunnable_barriers;
use crate::link::wire::{agent_state, control_frame, obstacle_shape};
use crate::link::{NeighbourFrame, SenseView};
use crate::{ControlLaw, Controller, TargetTerm};
use flocktune_shared::frame::{ControlFrame, ControlStatus, ObstacleFrame, SenseFrame, StateFrame};

/// Answers sense frames with a controller of capacities `N`, `K` in 2-D or
/// 3-D, its command passed through the safety filter when there is one.
/// (A build without the crate's `planar` or `spatial` feature answers that
/// dimension's frames `BadDimension`, and leaves its controller out.)
///
/// It holds one controller, of the dimension of the last frame (a robot's
/// flock has one): a frame of the other dimension replaces it with a new
/// one, which answers the same (a controller keeps nothing from one step
/// to the next but its counts of dropped neighbours and obstacles; under
/// sampled barriers the robot's recall of its commands starts afresh), so
/// the responder needs the memory of the larger controller only. Under
/// sampled barriers each answer is a command the robot is taken to apply
/// for the period, and it remembers it (rules S7 and S9) when the next
/// frame comes: a frame sent again (its answer lost) is answered as
/// before, the command remembered once.
#[derive(Clone, Debug)]
pub struct Responder<const N: usize, const K: usize> {
    law: Option<ControlLaw>,
    controller: Dimensioned<N, K>,
    filter: Option<SafetyFilter>,
    /// What the robot recalls of its commands, for the dimension of its
    /// controller (used by sampled barriers only; kept beside the
    /// controller, whose replacement it must not make larger).
    recall: (Recall<2>, Recall<3>),
    /// The last answer's frame and command, not yet remembered.
    pending: Option<(u32, [f32; 3])>,
}

/// The controller of a [`Responder`], for the dimension of its last frame.
#[derive(Clone, Debug)]
enum Dimensioned<const N: usize, const K: usize> {
    /// No frame answered yet.
    Idle,
    /// The last frame was 2-D.
    Planar(Controller<2, N, K>),
    /// The last frame was 3-D.
    Spatial(Controller<3, N, K>),
}

impl<const N: usize, const K: usize> Dimensioned<N, K> {
    /// Replaces `slot` with a new 2-D controller running `law`. Out of
    /// line: the new controller (kilobytes) is built in this frame, which
    /// is gone before the step's law and filter run, not in theirs.
    #[inline(never)]
    #[cold]
    fn planar(slot: &mut Self, law: ControlLaw) {
        *slot = Self::Planar(Controller::new(law));
    }

    /// Replaces `slot` with a new 3-D controller running `law` (out of
    /// line, as [`Self::planar`]).
    #[inline(never)]
    #[cold]
    fn spatial(slot: &mut Self, law: ControlLaw) {
        *slot = Self::Spatial(Controller::new(law));
    }
}

/// A sense frame's parts, however it was decoded: a [`SenseFrame`], or a
/// [`SenseView`] whose neighbours are read from the frame's bytes; each
/// neighbour with the acceleration it sent where the frame carries them.
struct Sensed<'a, I> {
    seq: u32,
    dimension: u8,
    own: &'a StateFrame,
    target: &'a StateFrame,
    neighbours: I,
    obstacles: &'a [ObstacleFrame],
}

/// Offers the controller one neighbour as the simulator does: one that
/// sent its acceleration with it (rule S15), where the build keeps them (a
/// build without the `sent-accelerations` feature keeps none, and runs no
/// gains that count on them).
#[inline(always)]
fn offer<const D: usize, const N: usize, const K: usize>(
    ctl: &mut Controller<D, N, K>,
    n: &impl NeighbourFrame,
) {
    let state = agent_state(&n.state());
    #[cfg(feature = "sent-accelerations")]
    if let Some(a) = n.sent() {
        ctl.sense_neighbour_sending(state, crate::Vector::<D>::from_fn(|k, _| a[k]));
        return;
    }
    ctl.sense_neighbour(state);
}

fn step<const D: usize, const N: usize, const K: usize>(
    ctl: &mut Controller<D, N, K>,
    recall: &mut Recall<D>,
    pending: &mut Option<(u32, [f32; 3])>,
    filter: Option<&SafetyFilter>,
    f: Sensed<'_, impl Iterator<Item = impl NeighbourFrame>>,
) -> ControlFrame {
    ctl.begin(agent_state(f.own));
    for n in f.neighbours {
        offer(ctl, &n);
    }
    for o in f.obstacles {
        ctl.sense_obstacle(&obstacle_shape(o));
    }
    let mut out = ctl.control(&agent_state(f.target));
    // As the simulator does: the law, then the filter on what the
    // controller kept.
    let outcome = if cfg!(feature = "safety-filter") {
        filter.and_then(|filter| {
            // Under sampled barriers the robot predicts its own state from
            // the commands it answered and remembers this one, as a
            // simulated robot does (one call either way: the filter's
            // frame is taken once on the stack).
            let sampled = filter.sampled();
            if let (Some(sampled), Some((seq, u))) = (sampled, *pending) {
                // The last answer's command, unless this frame is that one again.
                if seq != f.seq {
                    recall.remember(&crate::Vector::<D>::from_fn(|i, _| u[i]), sampled);
                }
            }
            let outcome = filter.apply_recalling(ctl, &mut out, sampled.map(|_| &*recall));
            if sampled.is_some() {
                let mut u = [0.0; 3];
                u[..D].copy_from_slice(out.u.as_slice());
                *pending = Some((f.seq, u));
            }
            outcome
        })
    } else {
        None
    };
    let mut reply = control_frame(f.seq, &out);
    match outcome {
        Some(Outcome::Modified) => reply.status = ControlStatus::Filtered,
        Some(Outcome::Infeasible) => reply.status = ControlStatus::Braking,
        Some(Outcome::Unchanged) | None => {}
    }
    reply
}

impl<const N: usize, const K: usize> Responder<N, K> {
    /// Whether this build serves frames of `dimension` (2 with the crate's
    /// `planar` feature, 3 with `spatial`).
    pub const fn serves(dimension: u8) -> bool {
        crate::deploy::build::serves(dimension)
    }

    /// A responder running `law`, or answering `NoGains` when there is
    /// none, with `filter` applied to every command when given. (In a
    /// build without the crate's `safety-filter` feature a responder given
    /// a filter answers `NoGains`: it never runs gains unfiltered that
    /// were verified with the filter.)
    pub fn new(law: Option<ControlLaw>, filter: Option<SafetyFilter>) -> Self {
        let law = law.filter(|_| filter.is_none() || cfg!(feature = "safety-filter"));
        Self {
            law,
            controller: Dimensioned::Idle,
            filter,
            recall: (Recall::new(), Recall::new()),
            pending: None,
        }
    }

    /// The responder a valid gain blob configures, as the image runs it:
    /// the blob's law (the paper's linear target term, limited to its
    /// robot) and the safety filter the blob asks for, if any.
    pub fn for_blob(blob: &ValidBlob) -> Self {
        let mut responder = Self::new(None, None);
        responder.configure(Some(blob));
        responder
    }

    /// Configures the responder in place for `blob` ([`Self::for_blob`]),
    /// or for no gains: a responder is kilobytes (its controller's
    /// buffers), which a robot keeps once rather than building anew on its
    /// stack.
    // Out of line: deriving a filter's barriers is not on a frame's path.
    #[inline(never)]
    pub fn configure(&mut self, blob: Option<&ValidBlob>) {
        let Some(blob) = blob else {
            (self.law, self.filter, self.pending) = (None, None, None);
            self.controller = Dimensioned::Idle;
            return;
        };
        // A build without the filter only needs to know there is one
        // (and answers `NoGains`): it leaves the sampled barriers' derivation out.
        let filter = if cfg!(feature = "safety-filter") {
            blob.safety_filter()
        } else {
            blob.record().safety.and_then(|s| SafetyFilter::new(blob.robot(), s.margin, s.gamma).ok())
        };
        let law = Some(blob.law(TargetTerm::Linear)).filter(|_| {
            unrunnable_barriers(blob.record().world.as_ref(), KEEPS_SENT_ACCELERATIONS).is_none()
        });
        self.law = law.filter(|_| filter.is_none() || cfg!(feature = "safety-filter"));
        self.filter = filter;
        self.controller = Dimensioned::Idle;
        self.pending = None;
    }

    /// The answer to one sense frame (a [`SenseFrame`], or one whose
    /// neighbours sent their accelerations, rule S15).
    pub fn respond<F: NeighbourFrame>(&mut self, frame: &SenseFrame<F>) -> ControlFrame {
        self.respond_to(Sensed {
            seq: frame.seq,
            dimension: frame.dimension,
            own: &frame.own,
            target: &frame.target,
            neighbours: frame.neighbours.iter().copied(),
            obstacles: &frame.obstacles,
        })
    }

    /// The answer to one sense frame read in place
    /// ([`crate::link::decode_view`]): the same as [`Responder::respond`]
    /// gives for the frame itself, bit for bit.
    pub fn respond_view(&mut self, view: &SenseView<'_>) -> ControlFrame {
        self.respond_to(Sensed {
            seq: view.seq,
            dimension: view.dimension,
            own: &view.own,
            target: &view.target,
            neighbours: view.neighbours(),
            obstacles: &view.obstacles,
        })
    }

    fn respond_to(&mut self, frame: Sensed<'_, impl Iterator<Item = impl NeighbourFrame>>) -> ControlFrame {
        let zero = |status| ControlFrame {
            seq: frame.seq,
            u: [0.0; 3],
            status,
            dropped_neighbours: 0,
            dropped_obstacles: 0,
        };
        let filter = self.filter.as_ref();
        let Some(law) = self.law else {
            return zero(if Self::serves(frame.dimension) {
                ControlStatus::NoGains
            } else {
                ControlStatus::BadDimension
            });
        };
        match frame.dimension {
            2 if cfg!(feature = "planar") => {
                if !matches!(self.controller, Dimensioned::Planar(_)) {
                    Dimensioned::planar(&mut self.controller, law);
                    (self.recall.0, self.pending) = (Recall::new(), None);
                }
                match &mut self.controller {
                    Dimensioned::Planar(ctl) => {
                        step(ctl, &mut self.recall.0, &mut self.pending, filter, frame)
                    }
                    _ => zero(ControlStatus::NoGains),
                }
            }
            3 if cfg!(feature = "spatial") => {
                if !matches!(self.controller, Dimensioned::Spatial(_)) {
                    Dimensioned::spatial(&mut self.controller, law);
                    (self.recall.1, self.pending) = (Recall::new(), None);
                }
                match &mut self.controller {
                    Dimensioned::Spatial(ctl) => {
                        step(ctl, &mut self.recall.1, &mut self.pending, filter, frame)
                    }
                    _ => zero(ControlStatus::NoGains),
                }
            }
            // Not a dimension, or not one this build serves.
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
