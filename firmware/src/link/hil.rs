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
) -> crate::Sensed {
    let state = agent_state(&n.state());
    #[cfg(feature = "sent-accelerations")]
    let sensed = match n.sent() {
        Some(a) => ctl.sense_neighbour_sending(state, crate::Vector::<D>::from_fn(|k, _| a[k])),
        None => ctl.sense_neighbour(state),
    };
    #[cfg(not(feature = "sent-accelerations"))]
    let sensed = ctl.sense_neighbour(state);
    sensed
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
    conclude(ctl, recall, pending, filter, f.seq, f.target)
}

/// The end of a step whose robot, neighbours and obstacles the controller
/// has sensed: the law towards `target`, then the filter on what the
/// controller kept, with the robot's recall of its commands (rules S7 and
/// S9), as the simulator runs them.
#[inline(always)]
fn conclude<const D: usize, const N: usize, const K: usize>(
    ctl: &mut Controller<D, N, K>,
    recall: &mut Recall<D>,
    pending: &mut Option<(u32, [f32; 3])>,
    filter: Option<&SafetyFilter>,
    seq: u32,
    target: &StateFrame,
) -> ControlFrame {
    let mut out = ctl.control(&agent_state(target));
    // As the simulator does: the law, then the filter on what the
    // controller kept.
    let outcome = if cfg!(feature = "safety-filter") {
        filter.and_then(|filter| {
            // Under sampled barriers the robot predicts its own state from
            // the commands it answered and remembers this one, as a
            // simulated robot does (one call either way: the filter's
            // frame is taken once on the stack).
            let sampled = filter.sampled();
            if let (Some(sampled), Some((last, u))) = (sampled, *pending) {
                // The last answer's command, unless this frame is that one again.
                if last != seq {
                    recall.remember(&crate::Vector::<D>::from_fn(|i, _| u[i]), sampled);
                }
            }
            let outcome = filter.apply_recalling(ctl, &mut out, sampled.map(|_| &*recall));
            if sampled.is_some() {
                let mut u = [0.0; 3];
                u[..D].copy_from_slice(out.u.as_slice());
                *pending = Some((seq, u));
            }
            outcome
        })
    } else {
        None
    };
    let mut reply = control_frame(seq, &out);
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

    /// Writes a responder without gains or filter (`Self::new(None,
    /// None)`) into `slot` and returns it, field by field rather than as a
    /// value built and moved, which would take its kilobytes on the stack
    /// too ([`Stepwise::init`]).
    pub fn init(slot: &mut core::mem::MaybeUninit<Self>) -> &mut Self {
        let p = slot.as_mut_ptr();
        // SAFETY: `p` comes from `slot`, valid for writes of a `Self`;
        // each field is written once through a pointer to it, nothing is
        // read or dropped, and the value is whole once all five are.
        unsafe {
            core::ptr::addr_of_mut!((*p).law).write(None);
            core::ptr::addr_of_mut!((*p).controller).write(Dimensioned::Idle);
            core::ptr::addr_of_mut!((*p).filter).write(None);
            core::ptr::addr_of_mut!((*p).recall).write((Recall::new(), Recall::new()));
            core::ptr::addr_of_mut!((*p).pending).write(None);
            slot.assume_init_mut()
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
        let seq = frame.seq;
        if let Err(status) = self.prepare(frame.dimension) {
            return Self::zero(seq, status);
        }
        let filter = self.filter.as_ref();
        match &mut self.controller {
            Dimensioned::Planar(ctl) if frame.dimension == 2 => {
                step(ctl, &mut self.recall.0, &mut self.pending, filter, frame)
            }
            Dimensioned::Spatial(ctl) if frame.dimension == 3 => {
                step(ctl, &mut self.recall.1, &mut self.pending, filter, frame)
            }
            _ => Self::zero(seq, ControlStatus::NoGains),
        }
    }

    /// A zero command of `status`, for a step that could not run.
    fn zero(seq: u32, status: ControlStatus) -> ControlFrame {
        ControlFrame { seq, u: [0.0; 3], status, dropped_neighbours: 0, dropped_obstacles: 0 }
    }

    /// Readies the controller for a step of `dimension`: a controller of
    /// that dimension, a new one (and a fresh recall) when the last step's
    /// was of the other; or the status such a step is answered with (no
    /// gains, or a dimension this build does not serve).
    #[inline(always)]
    fn prepare(&mut self, dimension: u8) -> Result<(), ControlStatus> {
        let Some(law) = self.law else {
            return Err(if Self::serves(dimension) {
                ControlStatus::NoGains
            } else {
                ControlStatus::BadDimension
            });
        };
        match dimension {
            2 if cfg!(feature = "planar") => {
                if !matches!(self.controller, Dimensioned::Planar(_)) {
                    Dimensioned::planar(&mut self.controller, law);
                    (self.recall.0, self.pending) = (Recall::new(), None);
                }
                Ok(())
            }
            3 if cfg!(feature = "spatial") => {
                if !matches!(self.controller, Dimensioned::Spatial(_)) {
                    Dimensioned::spatial(&mut self.controller, law);
                    (self.recall.1, self.pending) = (Recall::new(), None);
                }
                Ok(())
            }
            // Not a dimension, or not one this build serves.
            _ => Err(ControlStatus::BadDimension),
        }
    }

    /// Begins a step sensed part by part rather than read from a frame,
    /// as a robot's own sensing gives it ([`Stepwise`]): the
    /// robot's own state, then [`Self::offer_neighbour`] and
    /// [`Self::offer_obstacle`] for each neighbour and obstacle it senses,
    /// then [`Self::conclude`]. The answer is the one [`Self::respond`]
    /// gives a frame of the same parts, bit for bit; of more neighbours or
    /// obstacles than the controller holds, it keeps the nearest, as from a
    /// frame. (Offers and a conclusion without a step begun act on the
    /// controller's last step, as [`Controller`]'s own do.) `Err` is the
    /// status a frame of this dimension would be answered with (no gains,
    /// or a dimension this build does not serve), and nothing is begun.
    pub(crate) fn begin(&mut self, dimension: u8, own: &StateFrame) -> Result<(), ControlStatus> {
        self.prepare(dimension)?;
        match &mut self.controller {
            Dimensioned::Planar(ctl) if dimension == 2 => ctl.begin(agent_state(own)),
            Dimensioned::Spatial(ctl) if dimension == 3 => ctl.begin(agent_state(own)),
            // `prepare` made the controller of this dimension.
            _ => return Err(ControlStatus::NoGains),
        }
        Ok(())
    }

    /// Offers the step [`Self::begin`] began a neighbour (with the
    /// acceleration it sent, where it sent one and the build keeps them:
    /// rule S15), as [`Controller::sense_neighbour`] takes it; `None`
    /// where no step was ever begun.
    pub(crate) fn offer_neighbour(&mut self, neighbour: &impl NeighbourFrame) -> Option<crate::Sensed> {
        match &mut self.controller {
            Dimensioned::Planar(ctl) => Some(offer(ctl, neighbour)),
            Dimensioned::Spatial(ctl) => Some(offer(ctl, neighbour)),
            Dimensioned::Idle => None,
        }
    }

    /// Offers the step [`Self::begin`] began an obstacle, as
    /// [`Controller::sense_obstacle`] takes it; `None` where no step was
    /// ever begun.
    pub(crate) fn offer_obstacle(&mut self, obstacle: &ObstacleFrame) -> Option<crate::Sensed> {
        match &mut self.controller {
            Dimensioned::Planar(ctl) => Some(ctl.sense_obstacle(&obstacle_shape(obstacle))),
            Dimensioned::Spatial(ctl) => Some(ctl.sense_obstacle(&obstacle_shape(obstacle))),
            Dimensioned::Idle => None,
        }
    }

    /// Ends the step [`Self::begin`] began: the command towards `target`,
    /// through the safety filter where the gains run one, answered as to a
    /// frame numbered `seq` (a step numbered as the last one answered is
    /// that one again: its command is remembered once, rule S9).
    pub(crate) fn conclude(&mut self, seq: u32, target: &StateFrame) -> ControlFrame {
        let filter = self.filter.as_ref();
        match &mut self.controller {
            Dimensioned::Planar(ctl) => {
                conclude(ctl, &mut self.recall.0, &mut self.pending, filter, seq, target)
            }
            Dimensioned::Spatial(ctl) => {
                conclude(ctl, &mut self.recall.1, &mut self.pending, filter, seq, target)
            }
            Dimensioned::Idle => Self::zero(seq, ControlStatus::NoGains),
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

/// A robot that senses for itself rather than from frames (the C
/// library's robot): each period a step begun with its own state, offered
/// every neighbour and obstacle it senses, then concluded with the
/// target's, in that order. Each begun step is a new period, whose command
/// the robot applies and recalls (rule S9); of more neighbours or
/// obstacles than it holds, the nearest are kept. Its answers are those a
/// [`Responder`] gives to frames of the same parts, numbered one after
/// another, bit for bit.
#[derive(Clone, Debug)]
pub struct Stepwise<const N: usize, const K: usize> {
    responder: Responder<N, K>,
    /// The dimension of the gains' flock (0 without gains).
    dimension: u8,
    /// The number of the step begun or last concluded.
    seq: u32,
    /// Whether a step is begun and not yet concluded.
    begun: bool,
}

/// Why a [`Stepwise`] robot's step could not go on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum StepError {
    /// An offer or a conclusion without a step begun.
    NotBegun,
    /// The robot cannot run a step: the status a frame would be answered
    /// with (no gains it can run, or a dimension the build does not serve).
    Unanswered(ControlStatus),
}

impl<const N: usize, const K: usize> Default for Stepwise<N, K> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const K: usize> Stepwise<N, K> {
    /// A robot without gains: every step is `Unanswered(NoGains)`.
    pub fn new() -> Self {
        Self { responder: Responder::new(None, None), dimension: 0, seq: 0, begun: false }
    }

    /// Writes a robot without gains ([`Self::new`]) into `slot` and
    /// returns it, field by field: a robot is kilobytes, which a value
    /// built and moved would take on the stack too (3.5 KiB more on the
    /// Cortex-M4F), and a small robot's task may not have them.
    pub fn init(slot: &mut core::mem::MaybeUninit<Self>) -> &mut Self {
        let p = slot.as_mut_ptr();
        // SAFETY: `p` comes from `slot`, valid for writes of a `Self`;
        // each field is written once through a pointer to it, nothing is
        // read or dropped, and the value is whole once all four are.
        unsafe {
            Responder::<N, K>::init(&mut *core::ptr::addr_of_mut!((*p).responder).cast());
            core::ptr::addr_of_mut!((*p).dimension).write(0);
            core::ptr::addr_of_mut!((*p).seq).write(0);
            core::ptr::addr_of_mut!((*p).begun).write(false);
            slot.assume_init_mut()
        }
    }

    /// Configures the robot in place for `blob` (as
    /// [`Responder::configure`]: a robot is kilobytes), its recall fresh
    /// and no step begun.
    #[inline(never)]
    pub fn configure(&mut self, blob: &ValidBlob) {
        self.responder.configure(Some(blob));
        self.dimension = blob.record().dimension;
        self.begun = false;
    }

    /// Begins a period with the robot's own state.
    pub fn begin(&mut self, own: &StateFrame) -> Result<(), StepError> {
        self.begun = false;
        if self.dimension == 0 {
            return Err(StepError::Unanswered(ControlStatus::NoGains));
        }
        self.responder.begin(self.dimension, own).map_err(StepError::Unanswered)?;
        self.seq = self.seq.wrapping_add(1);
        self.begun = true;
        Ok(())
    }

    /// Ends the period begun, if any, without a command: what a period
    /// whose own state could not be read leaves (its offers and its
    /// conclusion are then refused, not made to the period before).
    pub fn abandon(&mut self) {
        self.begun = false;
    }

    /// Offers the period begun a neighbour (with the acceleration it sent,
    /// if it sent one: rule S15).
    pub fn offer_neighbour(&mut self, neighbour: &impl NeighbourFrame) -> Result<crate::Sensed, StepError> {
        if !self.begun {
            return Err(StepError::NotBegun);
        }
        self.responder.offer_neighbour(neighbour).ok_or(StepError::NotBegun)
    }

    /// Offers the period begun an obstacle.
    pub fn offer_obstacle(&mut self, obstacle: &ObstacleFrame) -> Result<crate::Sensed, StepError> {
        if !self.begun {
            return Err(StepError::NotBegun);
        }
        self.responder.offer_obstacle(obstacle).ok_or(StepError::NotBegun)
    }

    /// Ends the period begun: the command towards `target`, filtered where
    /// the gains run a filter, answered as to the period's frame.
    pub fn conclude(&mut self, target: &StateFrame) -> Result<ControlFrame, StepError> {
        if !self.begun {
            return Err(StepError::NotBegun);
        }
        self.begun = false;
        Ok(self.responder.conclude(self.seq, target))
    }
}
