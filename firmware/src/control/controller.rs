//! One robot's controller: fixed-capacity sensing buffers and the control law
//! of equation (4) (`docs/equations.md`).

#[cfg(feature = "sent-accelerations")]
use crate::control::buffer::Placed;
use crate::control::buffer::{NearestBuffer, Ranked};
use crate::control::neighbour::Neighbour;
#[cfg(feature = "sent-accelerations")]
use crate::control::neighbour::SentAccelerations;
use crate::control::obstacle::{BetaAgent, ObstacleShape};
use crate::{AgentState, ControlLaw, Vector};

/// What happened to one sensed item.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sensed {
    /// It is in range and now in the buffer (possibly displacing a farther one).
    Kept,
    /// It is out of range (||q_j - q_i|| >= r, or ||qhat - q_i|| >= r'), or
    /// has no beta-agent (a robot exactly at a sphere's centre).
    OutOfRange,
    /// It contains NaN or infinity; the step's output will be zero.
    NotFinite,
}

/// Whether the step's input could be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// u was computed from the sensed state.
    Ok,
    /// Some input was NaN or infinite; u is zero.
    NonFiniteInput,
    /// Finite input overflowed f32 on the way to u (e.g. coordinates near
    /// f32::MAX); u is zero.
    Overflow,
}

/// The result of one control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Control<const D: usize> {
    /// The commanded acceleration u_i.
    pub u: Vector<D>,
    /// Whether u was computed or zeroed.
    pub status: Status,
    /// Neighbours in range that did not fit the buffer this step.
    pub dropped_neighbours: u16,
    /// Obstacles in range that did not fit the buffer this step.
    pub dropped_obstacles: u16,
    /// Whether u was scaled back to the robot's acceleration limit.
    pub saturated: bool,
}

/// The flocking controller of one robot, with room for `N` neighbours and
/// `K` obstacles (beta-agents).
///
/// Each control step is `begin` (own state), any number of
/// `sense_neighbour` / `sense_obstacle` calls, then `control` (target
/// state). When more neighbours or obstacles are in range than fit, the
/// nearest are kept (ties broken by a total order on their state, so the
/// result does not depend on the sensing order) and the rest are counted.
/// Nothing here allocates or panics.
///
/// ```
/// use flocktune_firmware::{AgentState, ControlLaw, Controller, Status, TargetTerm, Vector};
/// use flocktune_shared::{FlockParams, Gains};
/// let law = ControlLaw::new(
///     FlockParams::PAPER.validate().unwrap(),
///     Gains::paper(20).unwrap().validate().unwrap(),
///     TargetTerm::Linear,
/// );
/// let mut robot: Controller<2, 8, 2> = Controller::new(law);
/// robot.begin(AgentState { q: Vector::<2>::new(0.0, 0.0), p: Vector::<2>::zeros() });
/// robot.sense_neighbour(AgentState { q: Vector::<2>::new(6.5, 0.0), p: Vector::<2>::zeros() });
/// let target = AgentState { q: Vector::<2>::new(1.0, 0.0), p: Vector::<2>::zeros() };
/// let out = robot.control(&target);
/// assert_eq!(out.status, Status::Ok);
/// // At the lattice distance the neighbour exerts no force: only the target pulls.
/// assert!((out.u.x - law.gains().c1t).abs() < 1e-3);
/// ```
#[derive(Clone, Debug)]
pub struct Controller<const D: usize, const N: usize, const K: usize> {
    law: ControlLaw,
    own: AgentState<D>,
    neighbours: NearestBuffer<Neighbour<D>, N>,
    /// What the kept neighbours sent (rule S15), by buffer index.
    #[cfg(feature = "sent-accelerations")]
    sent: SentAccelerations<D, N>,
    obstacles: NearestBuffer<BetaAgent<D>, K>,
    dropped_neighbours: u16,
    dropped_obstacles: u16,
    non_finite: bool,
    total_dropped_neighbours: u32,
    total_dropped_obstacles: u32,
}

/// The sums of equation (4) over a robot's neighbours and beta-agents,
/// before the gains weigh them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Sums<const D: usize> {
    /// sum_j phi_alpha(||q_j - q_i||_s) n_ij.
    pub(crate) gradient: Vector<D>,
    /// sum_j a_ij (p_j - p_i).
    pub(crate) consensus: Vector<D>,
    /// sum_k phi_beta(||qhat_ik - q_i||_s) nhat_ik.
    pub(crate) repulsion: Vector<D>,
    /// sum_k b_ik (phat_ik - p_i).
    pub(crate) damping: Vector<D>,
}

#[allow(clippy::eq_op)] // c - c on purpose: it is NaN for a non-finite c.
fn finite<const D: usize>(v: &Vector<D>) -> bool {
    // x - x is +0 for every finite x and NaN for an infinity or a NaN, so
    // the sum is 0 exactly when every coordinate is finite: one subtraction
    // and one addition each, no branch (is_finite's compare and branch per
    // coordinate cost the image about 1,000 instructions per frame).
    v.iter().fold(0.0f32, |sum, &c| sum + (c - c)) == 0.0
}

impl<const D: usize, const N: usize, const K: usize> Controller<D, N, K> {
    /// Neighbour capacity `N`.
    pub const NEIGHBOUR_CAPACITY: usize = N;
    /// Obstacle capacity `K`.
    pub const OBSTACLE_CAPACITY: usize = K;

    /// A controller with empty buffers; `const` so it can live in a `static`.
    pub const fn new(law: ControlLaw) -> Self {
        Self {
            law,
            own: AgentState { q: crate::zero_vector(), p: crate::zero_vector() },
            neighbours: NearestBuffer::new(),
            #[cfg(feature = "sent-accelerations")]
            sent: SentAccelerations::new(),
            obstacles: NearestBuffer::new(),
            dropped_neighbours: 0,
            dropped_obstacles: 0,
            non_finite: false,
            total_dropped_neighbours: 0,
            total_dropped_obstacles: 0,
        }
    }

    /// The control law in use.
    pub const fn law(&self) -> &ControlLaw {
        &self.law
    }

    /// Starts a control step from the robot's own state; empties the buffers.
    pub fn begin(&mut self, own: AgentState<D>) {
        self.own = own;
        self.neighbours.clear();
        #[cfg(feature = "sent-accelerations")]
        self.sent.clear();
        self.obstacles.clear();
        self.dropped_neighbours = 0;
        self.dropped_obstacles = 0;
        self.non_finite = !(finite(&own.q) && finite(&own.p));
    }

    /// Senses another robot; it counts as a neighbour while ||q_j - q_i|| < r.
    ///
    /// Inlined into the caller's scan on hosted targets (a simulation
    /// offers every robot's neighbours through it).
    #[cfg_attr(not(target_os = "none"), inline(always))]
    #[cfg_attr(target_os = "none", inline)]
    pub fn sense_neighbour(&mut self, other: AgentState<D>) -> Sensed {
        if !(finite(&other.q) && finite(&other.p)) {
            self.non_finite = true;
            return Sensed::NotFinite;
        }
        let dist2 = self.distance_squared(&other.q);
        if dist2 >= self.law.r2 {
            return Sensed::OutOfRange;
        }
        let kept = Neighbour { q: other.q, p: other.p, dist2 };
        // One offer either way (until some neighbour sends an acceleration,
        // none is recorded): two would have the buffer's offer out of line.
        #[cfg(feature = "sent-accelerations")]
        return self.keep_sent(kept, None);
        #[cfg(not(feature = "sent-accelerations"))]
        self.keep(kept)
    }

    /// [`Controller::sense_neighbour`] for a robot that sent the acceleration
    /// its actuators applied with its state (rule S15), which the braking
    /// check takes as known.
    #[cfg(feature = "sent-accelerations")]
    #[cfg_attr(not(target_os = "none"), inline(always))]
    pub fn sense_neighbour_sending(&mut self, other: AgentState<D>, applied: Vector<D>) -> Sensed {
        if !(finite(&other.q) && finite(&other.p) && finite(&applied)) {
            self.non_finite = true;
            return Sensed::NotFinite;
        }
        let dist2 = self.distance_squared(&other.q);
        if dist2 >= self.law.r2 {
            return Sensed::OutOfRange;
        }
        self.keep_sent(Neighbour { q: other.q, p: other.p, dist2 }, Some(applied))
    }

    /// [`Controller::keep`], recording what the neighbour sent beside it.
    #[cfg(feature = "sent-accelerations")]
    #[inline]
    fn keep_sent(&mut self, kept: Neighbour<D>, sent: Option<Vector<D>>) -> Sensed {
        match self.neighbours.offer_placed(kept) {
            Placed::Kept(at) => self.sent.record(at, sent),
            Placed::Displaced(at, _) => {
                self.sent.record(at, sent);
                self.count_dropped_neighbour();
            }
            Placed::Refused(_) => self.count_dropped_neighbour(),
        }
        Sensed::Kept
    }

    /// Counts a neighbour in range dropped for lack of room.
    #[inline]
    fn count_dropped_neighbour(&mut self) {
        self.dropped_neighbours = self.dropped_neighbours.saturating_add(1);
        self.total_dropped_neighbours = self.total_dropped_neighbours.saturating_add(1);
    }

    /// Offers an in-range neighbour to the buffer, counting it dropped where
    /// nearer ones fill it.
    #[cfg(not(feature = "sent-accelerations"))]
    #[inline]
    fn keep(&mut self, kept: Neighbour<D>) -> Sensed {
        if self.neighbours.offer(kept).is_err() {
            self.count_dropped_neighbour();
        }
        Sensed::Kept
    }

    /// ||q - q_i||^2 from the robot's own position, as
    /// [`Controller::sense_neighbour`] computes it.
    #[inline]
    pub fn distance_squared(&self, q: &Vector<D>) -> f32 {
        (q - self.own.q).norm_squared()
    }

    /// Whether a robot at `q` with a finite state would be out of range:
    /// [`Controller::sense_neighbour`] would return
    /// [`Sensed::OutOfRange`] and change nothing, so a caller that knows
    /// the state is finite may skip the call.
    #[inline]
    pub fn out_of_range(&self, q: &Vector<D>) -> bool {
        self.distance_squared(q) >= self.law.r2
    }

    /// Senses an obstacle; its beta-agent counts while ||qhat_ik - q_i|| < r'.
    pub fn sense_obstacle(&mut self, shape: &ObstacleShape<D>) -> Sensed {
        let shape_finite = match shape {
            ObstacleShape::Sphere { centre, radius } => finite(centre) && radius.is_finite(),
            ObstacleShape::Wall { point, normal } => finite(point) && finite(normal),
        };
        if !shape_finite {
            self.non_finite = true;
            return Sensed::NotFinite;
        }
        let Some(beta) = BetaAgent::of(&self.own, shape) else {
            return Sensed::OutOfRange;
        };
        if beta.dist2 >= self.law.r_obs2 {
            return Sensed::OutOfRange;
        }
        if self.obstacles.offer(beta).is_err() {
            self.dropped_obstacles = self.dropped_obstacles.saturating_add(1);
            self.total_dropped_obstacles = self.total_dropped_obstacles.saturating_add(1);
        }
        Sensed::Kept
    }

    /// Computes u_i (equation 4) from the sensed state and the target's state.
    ///
    /// Neighbours and beta-agents are summed nearest first, so the same
    /// sensed set gives bit-identical output on every target.
    pub fn control(&mut self, target: &AgentState<D>) -> Control<D> {
        let mut out = self.zeroed(Status::Ok);
        if !self.input_finite(target) {
            out.status = Status::NonFiniteInput;
            return out;
        }
        let law = &self.law;
        let eps = law.params.eps;
        let own = &self.own;
        let mut gradient = Vector::<D>::zeros();
        let mut consensus = Vector::<D>::zeros();
        for nb in self.neighbours.ranked() {
            let w = law.alpha.weights(nb.dist2, eps);
            gradient += (nb.q - own.q) * w.gradient;
            consensus += (nb.p - own.p) * w.adjacency;
        }
        let mut repulsion = Vector::<D>::zeros();
        let mut damping = Vector::<D>::zeros();
        for beta in self.obstacles.ranked() {
            let w = law.beta.weights(beta.dist2, eps);
            repulsion += (beta.q - own.q) * w.gradient;
            damping += (beta.p - own.p) * w.adjacency;
        }
        let u = equation_4(law, own, Sums { gradient, consensus, repulsion, damping }, target);
        settle(&mut out, u, law.max_accel);
        out
    }

    /// Whether this step's own state, sensed items and `target` are all
    /// finite; where not, [`Controller::control`] outputs zero.
    #[inline(always)]
    pub(crate) fn input_finite(&self, target: &AgentState<D>) -> bool {
        !self.non_finite && finite(&target.q) && finite(&target.p)
    }

    /// The step's output with u zero and `status`.
    #[inline(always)]
    pub(crate) fn zeroed(&self, status: Status) -> Control<D> {
        Control {
            u: Vector::<D>::zeros(),
            status,
            dropped_neighbours: self.dropped_neighbours,
            dropped_obstacles: self.dropped_obstacles,
            saturated: false,
        }
    }

    /// The items this step sums, nearest first: neighbours and beta-agents.
    #[cfg_attr(not(target_os = "none"), inline(always))]
    #[cfg_attr(target_os = "none", inline)]
    pub(crate) fn sensed(&mut self) -> (Ranked<'_, Neighbour<D>>, Ranked<'_, BetaAgent<D>>) {
        (self.neighbours.ranked(), self.obstacles.ranked())
    }

    /// The robot's own state, as given to [`Controller::begin`].
    pub const fn own(&self) -> &AgentState<D> {
        &self.own
    }

    /// Neighbours kept this step, nearest first.
    pub fn neighbours(&mut self) -> Ranked<'_, Neighbour<D>> {
        self.neighbours.ranked()
    }

    /// Neighbours kept this step, nearest first, each with the acceleration
    /// it sent (rule S15), where it sent one (none in a build without the
    /// `sent-accelerations` feature).
    pub fn neighbours_sent(&mut self) -> impl Iterator<Item = (&Neighbour<D>, Option<&Vector<D>>)> {
        #[cfg(feature = "sent-accelerations")]
        {
            let sent = &self.sent;
            self.neighbours.ranked().indexed().map(move |(at, nb)| (nb, sent.get(at)))
        }
        #[cfg(not(feature = "sent-accelerations"))]
        self.neighbours.ranked().map(|nb| (nb, None))
    }

    /// Beta-agents kept this step, nearest first.
    pub fn beta_agents(&mut self) -> Ranked<'_, BetaAgent<D>> {
        self.obstacles.ranked()
    }

    /// Neighbours dropped for lack of room this step.
    pub const fn dropped_neighbours(&self) -> u16 {
        self.dropped_neighbours
    }

    /// Obstacles dropped for lack of room this step.
    pub const fn dropped_obstacles(&self) -> u16 {
        self.dropped_obstacles
    }

    /// Neighbours dropped for lack of room since this controller was made.
    pub const fn total_dropped_neighbours(&self) -> u32 {
        self.total_dropped_neighbours
    }

    /// Obstacles dropped for lack of room since this controller was made.
    pub const fn total_dropped_obstacles(&self) -> u32 {
        self.total_dropped_obstacles
    }
}

/// u_i of equation (4) from its sums over neighbours and beta-agents and
/// the target term, for a robot at `own` under `law` (before rule R1's limit).
#[inline(always)]
pub(crate) fn equation_4<const D: usize>(
    law: &ControlLaw,
    own: &AgentState<D>,
    sums: Sums<D>,
    target: &AgentState<D>,
) -> Vector<D> {
    let g = &law.gains;
    let gamma = law.target.feedback(own, target);
    sums.gradient * g.c1a + sums.consensus * g.c2a + sums.repulsion * g.c1b + sums.damping * g.c2b
        - gamma.position * g.c1t
        - gamma.velocity * g.c2t
}

/// A step's output from its u: limited to the robot's acceleration
/// (rule R1), or zero with [`Status::Overflow`] where u overflowed.
#[inline(always)]
pub(crate) fn settle<const D: usize>(out: &mut Control<D>, u: Vector<D>, max_accel: f32) {
    if finite(&u) {
        (out.u, out.saturated) = limit_norm(u, max_accel);
    } else {
        out.status = Status::Overflow;
    }
}

/// u scaled back to norm `limit` if it is longer (rule R1), and whether it was.
///
/// The norm of the result is `limit` to within a few ulps (the square root
/// is micromath's refined by Newton steps, [`crate::control::math::inv_sqrt`]).
#[inline]
pub fn limit_norm<const D: usize>(u: Vector<D>, limit: f32) -> (Vector<D>, bool) {
    let n2 = u.norm_squared();
    if n2 <= limit * limit {
        return (u, false);
    }
    if n2.is_finite() {
        return (u * (limit * crate::control::math::inv_sqrt(n2)), true);
    }
    // ||u||^2 overflows f32: scale by the largest component first (finite, non-zero).
    let v = u / u.amax();
    (v * (limit * crate::control::math::inv_sqrt(v.norm_squared())), true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finite_is_every_coordinate_finite() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let specials = [
            0.0,
            -0.0,
            f32::MIN_POSITIVE / 2.0,
            f32::MAX,
            -f32::MAX,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        for _ in 0..100_000 {
            let mut pick = || {
                if rng.gen_bool(0.3) {
                    specials[rng.gen_range(0..specials.len())]
                } else {
                    f32::from_bits(rng.gen())
                }
            };
            let v = Vector::<3>::new(pick(), pick(), pick());
            assert_eq!(finite(&v), v.iter().all(|c| c.is_finite()), "{v:?}");
        }
    }

    /// Rule S15's bookkeeping: each kept neighbour reads back what it sent
    /// (its acceleration, or none), whatever the order of the offers and
    /// however many displaced others, in full buffers too; a new step
    /// forgets every acceleration.
    #[cfg(feature = "sent-accelerations")]
    #[test]
    fn each_kept_neighbour_reads_back_what_it_sent() {
        use crate::ControlLaw;
        use flocktune_shared::{FlockParams, Gains};
        use rand::{Rng, SeedableRng};
        let law = ControlLaw::new(
            FlockParams::PAPER.validate().unwrap(),
            Gains::paper(20).unwrap().validate().unwrap(),
            crate::TargetTerm::Linear,
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
        let mut ctl: Controller<2, 8, 2> = Controller::new(law);
        for case in 0..2_000 {
            let own = AgentState { q: Vector::<2>::zeros(), p: Vector::<2>::zeros() };
            ctl.begin(own);
            let n = rng.gen_range(0..20);
            let mut offered = heapless::Vec::<(AgentState<2>, Option<Vector<2>>), 20>::new();
            // Sometimes a step whose robots send nothing at all.
            let sending = rng.gen_bool(0.8);
            for j in 0..n {
                // Distinct distances within r (8.4): the ranking is strict.
                let d = 0.3 * (j as f32 + 1.0);
                let angle: f32 = rng.gen_range(0.0..core::f32::consts::TAU);
                let other = AgentState {
                    q: Vector::<2>::new(d * micromath::F32Ext::cos(angle), d * micromath::F32Ext::sin(angle)),
                    p: Vector::<2>::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)),
                };
                let sent = (sending && rng.gen_bool(0.5))
                    .then(|| Vector::<2>::new(rng.gen_range(-9.0..9.0), rng.gen_range(-9.0..9.0)));
                let _ = offered.push((other, sent));
            }
            // Offered in a random order.
            for i in (1..offered.len()).rev() {
                offered.swap(i, rng.gen_range(0..=i));
            }
            for &(other, sent) in &offered {
                let got = match sent {
                    Some(a) => ctl.sense_neighbour_sending(other, a),
                    None => ctl.sense_neighbour(other),
                };
                assert_eq!(got, Sensed::Kept, "case {case}");
            }
            let kept: heapless::Vec<(Neighbour<2>, Option<Vector<2>>), 8> =
                ctl.neighbours_sent().map(|(nb, a)| (*nb, a.copied())).collect();
            assert_eq!(kept.len(), offered.len().min(8), "case {case}");
            assert_eq!(usize::from(ctl.dropped_neighbours()), offered.len().saturating_sub(8), "case {case}");
            for (nb, a) in &kept {
                let Some(&(_, sent)) = offered.iter().find(|(o, _)| o.q == nb.q && o.p == nb.p) else {
                    panic!("case {case}: a neighbour that was not offered");
                };
                assert_eq!(*a, sent, "case {case}: {nb:?}");
            }
        }
        // A new step forgets them.
        ctl.begin(AgentState { q: Vector::<2>::zeros(), p: Vector::<2>::zeros() });
        ctl.sense_neighbour(AgentState { q: Vector::<2>::new(1.0, 0.0), p: Vector::<2>::zeros() });
        assert!(ctl.neighbours_sent().all(|(_, a)| a.is_none()));
    }
}
