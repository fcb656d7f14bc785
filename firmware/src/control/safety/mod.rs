//! An on-board safety filter: the command u_i changed as little as possible
//! so that every sensed neighbour stays at least 2 x radius + margin away
//! and every sensed obstacle surface at least radius + margin, within the
//! robot's acceleration limit (`docs/robot-model.md`, rules S1 to S4).
//!
//! Each neighbour and each beta-agent gives one linear constraint on u_i
//! (its safety barrier certificate, [`barrier`]); the acceleration limit
//! gives the faces of a polygon inscribed in the limit's disc (an octagon
//! in 2-D, a cube in 3-D). The filtered command is the feasible point
//! nearest the controller's, found exactly ([`qp`]). Derived for a
//! sampled world ([`SafetyFilter::in_world`]), the barriers are those of
//! [`sampled`] instead: held at the next sample under the world's update
//! rule, lag, delay and noise (rules S5 to S9); under the braking check
//! ([`shield`], rule S14) a command is taken only if braking to rest stays
//! safe after it, so that braking is a fallback safe by design. Bounded
//! time and memory, no allocation: at most [`MAX_CONSTRAINTS`] constraints
//! on the stack.
//!
//! ```
//! use flocktune_firmware::control::safety::{Outcome, SafetyFilter};
//! use flocktune_firmware::{AgentState, ControlLaw, Controller, TargetTerm, Vector};
//! use flocktune_shared::{FlockParams, Gains, RobotModel};
//! let robot = RobotModel { max_accel: Some(100.0), ..RobotModel::PAPER }.validate().unwrap();
//! let filter = SafetyFilter::new(robot, 0.2, 1.0).unwrap();
//! let law = ControlLaw::new(
//!     FlockParams::PAPER.validate().unwrap(),
//!     Gains::paper(20).unwrap().validate().unwrap(),
//!     TargetTerm::Linear,
//! )
//! .for_robot(robot);
//! let mut ctl: Controller<2, 8, 2> = Controller::new(law);
//! // A neighbour 1.5 ahead closing at 10: the filter brakes.
//! ctl.begin(AgentState { q: Vector::<2>::new(0.0, 0.0), p: Vector::<2>::new(5.0, 0.0) });
//! ctl.sense_neighbour(AgentState { q: Vector::<2>::new(1.5, 0.0), p: Vector::<2>::new(-5.0, 0.0) });
//! let out = filter.filter(&mut ctl, Vector::<2>::new(50.0, 0.0));
//! assert_eq!(out.outcome, Outcome::Modified);
//! assert!(out.u.x < 0.0);
//! ```

pub mod barrier;
pub mod memory;
pub mod qp;
pub mod sampled;
pub mod shield;

use crate::{Control, Controller, Status, Vector};
use core::fmt;
use flocktune_shared::frame::{FRAME_NEIGHBOURS, FRAME_OBSTACLES};
use flocktune_shared::robot::ValidRobot;
use qp::HalfSpace;

/// Faces of the acceleration polygon, at most (the 2-D octagon).
const POLYGON_FACES: usize = 8;
/// The most neighbours remembered but not heard that one filtering takes
/// (rule S13), in the room the heard ones leave.
pub const REMEMBERED: usize = 16;
/// The most constraints one filtering takes: a full frame's neighbours and
/// obstacles (remembered neighbours share the neighbours' room), the
/// acceleration polygon and the sight (rule S12).
pub const MAX_CONSTRAINTS: usize = FRAME_NEIGHBOURS + FRAME_OBSTACLES + POLYGON_FACES + 1;

/// What the filter did to a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The command met every constraint and passed unchanged.
    Unchanged,
    /// The command was moved to the nearest one that meets them all.
    Modified,
    /// No command meets them all: the robot brakes as hard as its polygon
    /// allows, against its own velocity (rule S4).
    Infeasible,
}

/// A filtered command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filtered<const D: usize> {
    /// The command to apply.
    pub u: Vector<D>,
    /// What the filter did.
    pub outcome: Outcome,
}

/// Why a safety filter cannot be made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SafetyError {
    /// The robot has no acceleration limit: the barriers need the braking
    /// the robot can count on.
    NoAccelLimit,
    /// The margin is not a finite number in [0, 10^6].
    Margin,
    /// The barrier gain gamma is not a finite number in (0, 10^6].
    Gamma,
    /// The sampled world's period, sub-steps or disturbances are out of range.
    World,
    /// The bound on an uncooperative neighbour's acceleration
    /// ([`sampled::Cooperation::Alone`]) is not a finite number at least 0
    /// and below the braking a 3-D robot counts on in every direction,
    /// max-accel / sqrt(3).
    NeighbourAccel,
    /// The sight (rule S12) is not a finite number in (0, 10^6].
    Sight,
    /// The braking check ([`sampled::Cooperation::Braking`], rule S14) is
    /// derived for the exact motion alone.
    BrakingMotion,
}

impl fmt::Display for SafetyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoAccelLimit => {
                f.write_str("a safety filter needs the robot's acceleration limit (max-accel)")
            }
            Self::Margin => f.write_str("safety margin must be a finite number between 0 and 1000000"),
            Self::Gamma => f.write_str("safety barrier gain must be a finite number in (0, 1000000]"),
            Self::World => f.write_str(
                "a sampled safety filter needs a period and sub-steps in their ranges and valid disturbances",
            ),
            Self::Sight => f.write_str("a safety filter's sight must be a finite distance in (0, 1000000]"),
            Self::BrakingMotion => f.write_str(
                "the braking check (rule S14) is derived for the exact motion (update rule exact)",
            ),
            Self::NeighbourAccel => f.write_str(
                "an uncooperative neighbour's acceleration must be at least 0 and below max-accel / sqrt(3), the braking a 3-D robot counts on in every direction (0.577 x max-accel; a neighbour that pulls as hard as the robot brakes can close any closing gap)",
            ),
        }
    }
}

impl core::error::Error for SafetyError {}

/// The filter of one robot: its body, its braking, the margin, the
/// barrier gain gamma and, where it is known, the sampled world it runs in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyFilter {
    radius: f32,
    margin: f32,
    max_accel: f32,
    gamma: f32,
    lag: Option<f32>,
    speed_limited: bool,
    max_speed: Option<f32>,
    sampled: Option<sampled::Sampled>,
}

/// cos(pi / 8): the octagon's faces' distance from the centre, per unit radius.
const OCTAGON_APOTHEM: f32 = 0.923_879_5;
/// 1 / sqrt(3): the cube's.
const CUBE_APOTHEM: f32 = 0.577_350_26;

impl SafetyFilter {
    /// A filter for `robot` (which must have an acceleration limit), keeping
    /// `margin` beyond contact, with barrier gain `gamma`.
    pub fn new(robot: ValidRobot, margin: f32, gamma: f32) -> Result<Self, SafetyError> {
        let r = robot.get();
        let max_accel = r.max_accel.ok_or(SafetyError::NoAccelLimit)?;
        if !(margin.is_finite() && (0.0..=1e6).contains(&margin)) {
            return Err(SafetyError::Margin);
        }
        if !(gamma.is_finite() && gamma > 0.0 && gamma <= 1e6) {
            return Err(SafetyError::Gamma);
        }
        Ok(Self {
            radius: r.radius,
            margin,
            max_accel,
            gamma,
            sampled: None,
            lag: r.actuator_lag,
            speed_limited: r.max_speed.is_some(),
            max_speed: r.max_speed,
        })
    }

    /// The same filter derived for the sampled world `world` (rules S5 to
    /// S9): its barriers hold at the next sample under the world's update
    /// rule, the robot's lag and the world's sensing delay and noise,
    /// instead of in continuous time on exact states (S1, S2; gamma then
    /// plays no part), sharing each pair's constraint with cooperating
    /// neighbours or taking it whole (S11).
    pub fn in_world(self, world: sampled::World) -> Result<Self, SafetyError> {
        self.check_world(&world)?;
        let sampled = sampled::Sampled::new(world, self.max_accel, self.lag, self.max_speed);
        Ok(Self { sampled: Some(sampled), ..self })
    }

    /// Whether this filter can run in `world` ([`Self::in_world`]'s checks,
    /// without deriving its barriers).
    pub fn check_world(&self, world: &sampled::World) -> Result<(), SafetyError> {
        if !flocktune_shared::scenario::period_in_range(world.dt)
            || world.update.validate().is_err()
            || world.disturbance.validate().is_err()
        {
            return Err(SafetyError::World);
        }
        if let sampled::Cooperation::Alone { neighbour_accel } = world.cooperation {
            // S11 needs braking left over the neighbour's pull in every dimension.
            if !(neighbour_accel.is_finite()
                && neighbour_accel >= 0.0
                && neighbour_accel < self.max_accel * CUBE_APOTHEM)
            {
                return Err(SafetyError::NeighbourAccel);
            }
        }
        if world.sight.is_some_and(|s| !(s.is_finite() && s > 0.0 && s <= 1e6)) {
            return Err(SafetyError::Sight);
        }
        if world.cooperation.braking_checked()
            && world.update != flocktune_shared::conditions::UpdateRule::Exact
        {
            return Err(SafetyError::BrakingMotion);
        }
        Ok(())
    }

    /// The sampled world the filter was derived for, if any.
    pub fn world(&self) -> Option<&sampled::World> {
        self.sampled.as_ref().map(sampled::Sampled::world)
    }

    /// The sampled world with its derived motion, if any: what a robot's
    /// [`sampled::Recall`] is updated with.
    pub fn sampled(&self) -> Option<&sampled::Sampled> {
        self.sampled.as_ref()
    }

    /// The braking the robot can count on in every direction (rule S3): the
    /// apothem of the polygon inscribed in its acceleration limit.
    pub fn brake<const D: usize>(&self) -> f32 {
        self.max_accel * if D == 2 { OCTAGON_APOTHEM } else { CUBE_APOTHEM }
    }

    /// The largest speed rule S12 keeps a robot to, where its world keeps
    /// it within sight s: sqrt(2 brake (s - 2 radius - margin)), the speed
    /// it stops from at its braking (rule S3) before a robot at rest at s
    /// (the margins of S5 to S9 keep it lower still); `None` without sight.
    pub fn sight_speed<const D: usize>(&self) -> Option<f32> {
        let sight = self.world()?.sight?;
        let room = (sight - 2.0 * self.radius - self.margin).max(0.0);
        Some(crate::control::math::sqrt(2.0 * self.brake::<D>() * room))
    }

    /// The faces of the acceleration polygon (rule S3).
    fn polygon<const D: usize>(&self, out: &mut heapless::Vec<HalfSpace, MAX_CONSTRAINTS>) {
        let b = self.brake::<D>();
        if D == 2 {
            // Unit normals at multiples of 45 degrees.
            const S: f32 = core::f32::consts::FRAC_1_SQRT_2;
            let normals =
                [(1.0, 0.0), (S, S), (0.0, 1.0), (-S, S), (-1.0, 0.0), (-S, -S), (0.0, -1.0), (S, -S)];
            for (x, y) in normals {
                let _ = out.push(HalfSpace { a: [x, y, 0.0], b });
            }
        } else {
            for k in 0..3 {
                for sign in [1.0, -1.0] {
                    let mut a = [0.0; 3];
                    a[k] = sign;
                    let _ = out.push(HalfSpace { a, b });
                }
            }
        }
    }

    /// Filters the control step `out` that robot `ctl` just computed, in
    /// place: what the simulator and the image both run. A command the
    /// controller zeroed for non-finite input stays zero (no barrier can be
    /// built from such a state), and the outcome is `None`; one zeroed for
    /// overflow (a finite state too large for the law's sums) becomes
    /// braking against the robot's velocity, `Infeasible`, rather than
    /// coasting.
    pub fn apply<const D: usize, const N: usize, const K: usize>(
        &self,
        ctl: &mut Controller<D, N, K>,
        out: &mut Control<D>,
    ) -> Option<Outcome> {
        self.apply_recalling(ctl, out, None)
    }

    /// [`Self::apply`] with what the robot remembers of its commands
    /// ([`Self::filter_recalling`]).
    pub fn apply_recalling<const D: usize, const N: usize, const K: usize>(
        &self,
        ctl: &mut Controller<D, N, K>,
        out: &mut Control<D>,
        recall: Option<&sampled::Recall<D>>,
    ) -> Option<Outcome> {
        self.apply_remembering(ctl, out, recall, core::iter::empty())
    }

    /// [`Self::apply`] with what the robot remembers of its commands and of
    /// the neighbours it did not hear this period
    /// ([`Self::filter_remembering`]).
    pub fn apply_remembering<'a, const D: usize, const N: usize, const K: usize>(
        &self,
        ctl: &mut Controller<D, N, K>,
        out: &mut Control<D>,
        recall: Option<&sampled::Recall<D>>,
        unheard: impl IntoIterator<Item = memory::Unheard<'a, D>>,
    ) -> Option<Outcome> {
        match out.status {
            Status::Ok => {
                let f = self.filter_remembering(ctl, out.u, recall, unheard);
                out.u = f.u;
                Some(f.outcome)
            }
            Status::Overflow => {
                out.u = self.braking_fallback(ctl, recall);
                Some(Outcome::Infeasible)
            }
            // Under the braking check a robot that cannot trust its frame
            // still brakes to rest, as its neighbours' checks take it to.
            Status::NonFiniteInput if self.braking_checked() => {
                out.u = self.braking_fallback(ctl, recall);
                Some(Outcome::Infeasible)
            }
            Status::NonFiniteInput => None,
        }
    }

    /// Whether the filter runs the braking check (rule S14).
    fn braking_checked(&self) -> bool {
        self.sampled.as_ref().is_some_and(|w| w.world().cooperation.braking_checked())
    }

    /// The command braking when no filtered one is taken: under the braking
    /// check z = p + tau a to rest (rule S14, from the robot's predicted
    /// state where it recalls its commands), else against its velocity
    /// (rule S4); zero where that state is not finite.
    fn braking_fallback<const D: usize, const N: usize, const K: usize>(
        &self,
        ctl: &Controller<D, N, K>,
        recall: Option<&sampled::Recall<D>>,
    ) -> Vector<D> {
        let own = ctl.own();
        match self.sampled.as_ref().filter(|_| self.braking_checked()) {
            Some(world) => {
                let (_, _, p, applied) = world.own_state(self.brake::<D>(), &own.q, &own.p, recall);
                shield::braking_to_rest(world, &p, applied.as_ref(), self.brake::<D>())
            }
            None => braking(&own.p, self.brake::<D>()),
        }
    }

    /// Filters robot `ctl`'s command `u` against what it sensed this step
    /// (its kept neighbours and beta-agents; call after the sensing, before
    /// or after [`Controller::control`]).
    pub fn filter<const D: usize, const N: usize, const K: usize>(
        &self,
        ctl: &mut Controller<D, N, K>,
        u: Vector<D>,
    ) -> Filtered<D> {
        self.filter_recalling(ctl, u, None)
    }

    /// [`Self::filter`] for a robot that keeps what it commanded (`recall`,
    /// which the caller updates with the command it applies): under sampled
    /// barriers it predicts its own state from its commands and knows its
    /// actuators' acceleration (rules S7 and S9).
    pub fn filter_recalling<const D: usize, const N: usize, const K: usize>(
        &self,
        ctl: &mut Controller<D, N, K>,
        u: Vector<D>,
        recall: Option<&sampled::Recall<D>>,
    ) -> Filtered<D> {
        self.filter_remembering(ctl, u, recall, core::iter::empty())
    }

    /// [`Self::filter_recalling`] for a robot that also remembers its
    /// neighbours' last messages (rule S13; [`memory::NeighbourMemory`]):
    /// under sampled barriers each neighbour it did not hear this period,
    /// given with its last state, what it sent with it (rule S15) and its
    /// age in periods, gives the constraint of its state aged by that many
    /// more periods of delay (at
    /// most [`REMEMBERED`] of them, in the room the heard neighbours leave;
    /// the continuous barriers take none).
    pub fn filter_remembering<'a, const D: usize, const N: usize, const K: usize>(
        &self,
        ctl: &mut Controller<D, N, K>,
        u: Vector<D>,
        recall: Option<&sampled::Recall<D>>,
        unheard: impl IntoIterator<Item = memory::Unheard<'a, D>>,
    ) -> Filtered<D> {
        const {
            assert!(
                N + K + POLYGON_FACES < MAX_CONSTRAINTS,
                "more sensing slots than the filter's constraints"
            )
        };
        let own = *ctl.own();
        let brake = self.brake::<D>();
        let mut constraints = heapless::Vec::<HalfSpace, MAX_CONSTRAINTS>::new();
        self.polygon::<D>(&mut constraints);
        let obstacle_distance = self.radius + self.margin;
        let neighbour_distance = 2.0 * self.radius + self.margin;
        if let Some(world) = &self.sampled {
            return self.filter_sampled(world, ctl, u, recall, unheard, &mut constraints);
        }
        for beta in ctl.beta_agents() {
            if let Some(c) =
                barrier::obstacle_barrier(&own.q, &own.p, &beta.q, obstacle_distance, brake, self.gamma)
            {
                let _ = constraints.push(c);
            }
        }
        for nb in ctl.neighbours() {
            let c = barrier::neighbour_barrier(
                &own.q,
                &own.p,
                &nb.q,
                &nb.p,
                neighbour_distance,
                brake,
                self.gamma,
            );
            if let Some(c) = c {
                let _ = constraints.push(c);
            }
        }
        nearest(u, &constraints, &own.p, brake)
    }

    /// The sampled barriers' constraints (rules S5 to S13) added to the
    /// polygon's in `constraints`, and the command nearest `u` within them
    /// (S10); apart, so that the continuous barriers' path does not carry
    /// its frame.
    #[inline(never)]
    fn filter_sampled<'a, const D: usize, const N: usize, const K: usize>(
        &self,
        world: &sampled::Sampled,
        ctl: &mut Controller<D, N, K>,
        u: Vector<D>,
        recall: Option<&sampled::Recall<D>>,
        unheard: impl IntoIterator<Item = memory::Unheard<'a, D>>,
        constraints: &mut heapless::Vec<HalfSpace, MAX_CONSTRAINTS>,
    ) -> Filtered<D> {
        let own = *ctl.own();
        let obstacle_distance = self.radius + self.margin;
        let neighbour_distance = 2.0 * self.radius + self.margin;
        let (margins, q, p, applied) = world.own_state(self.brake::<D>(), &own.q, &own.p, recall);
        for beta in ctl.beta_agents() {
            let c = world.obstacle(&margins, &own.q, (&q, &p), &beta.q, applied.as_ref(), obstacle_distance);
            if let Some(c) = c {
                let _ = constraints.push(c);
            }
        }
        for nb in ctl.neighbours() {
            let c = world.neighbour(
                &margins,
                Some(&own.q),
                (&q, &p),
                (&nb.q, &nb.p),
                applied.as_ref(),
                neighbour_distance,
            );
            if let Some(c) = c {
                let _ = constraints.push(c);
            }
        }
        // S13: the neighbours remembered but not heard, aged, in the room
        // the heard ones leave (one place kept for the sight).
        let room = (MAX_CONSTRAINTS - 1).saturating_sub(constraints.len()).min(REMEMBERED);
        let mut remembered = unheard.into_iter();
        let unheard: heapless::Vec<memory::Unheard<'_, D>, REMEMBERED> =
            remembered.by_ref().take(room).collect();
        // Whether some remembered neighbour found no room (the braking
        // check then cannot check every pair).
        let cut = remembered.next().is_some();
        for &memory::Unheard { state: nb, age, .. } in &unheard {
            let aged = world.aged(&margins, age);
            // Its state is older than the robot's own: the predicted offset's normal.
            let c =
                world.neighbour(&aged, None, (&q, &p), (&nb.q, &nb.p), applied.as_ref(), neighbour_distance);
            if let Some(c) = c {
                let _ = constraints.push(c);
            }
        }
        // S12, kept last: the first dropped where the rest leave no room.
        if let Some(c) = world.sight(&margins, &own.q, (&q, &p), applied.as_ref(), neighbour_distance) {
            let _ = constraints.push(c);
        }
        let candidate = nearest_or_most(u, constraints);
        if !world.world().cooperation.braking_checked() {
            return candidate;
        }
        // S14: the candidate, or the nearest blend of it with braking to
        // rest that the braking check passes, else braking to rest.
        let stop = shield::braking_to_rest(world, &p, applied.as_ref(), self.brake::<D>());
        let q_now = q + p * margins.own_ahead;
        // Its own state is exact where it predicted it from its commands and
        // the prediction stayed within its speed limit.
        let exact = margins.predicted && self.max_speed.is_none_or(|v| margins.fastest <= v);
        let own_at =
            |u: Option<&Vector<D>>| shield::Own::at(world, &margins, &q_now, &p, applied.as_ref(), u, exact);
        let check = shield::Check {
            world,
            margins: &margins,
            now: own_at(None),
            stopped: own_at(Some(&stop)),
            q_now,
            sensed: own.q,
            neighbour_distance,
            obstacle_distance,
            // Without its commands recalled a robot counts no periods: no
            // warm-up, and one lead direction.
            period: recall.map_or(u32::MAX, sampled::Recall::periods),
        };
        // The first periods brake, so that every neighbour in range is
        // heard (and remembered) before the robot moves; so does a robot
        // that could not keep every neighbour it sensed or remembers.
        if check.period < shield::WARM_UP
            || cut
            || ctl.dropped_neighbours() > 0
            || ctl.dropped_obstacles() > 0
        {
            return Filtered { u: stop, outcome: Outcome::Infeasible };
        }
        let mut blocking = heapless::Vec::<Vector<D>, { shield::BLOCKING }>::new();
        if check.passes(ctl, &unheard, &own_at(Some(&candidate.u)), Some(&mut blocking)) {
            return candidate;
        }
        // Then the candidate slid past the pairs it failed: along each of
        // their normals it closes no faster than braking (twice round,
        // within the braking), then its blends with braking.
        let mut slid = candidate.u;
        for _ in 0..2 {
            for n in &blocking {
                let short = n.dot(&stop) - n.dot(&slid);
                if short > 0.0 {
                    slid += n * short;
                }
            }
        }
        let length = crate::control::math::sqrt(slid.norm_squared());
        let brake = self.brake::<D>();
        if length > brake {
            slid *= brake / length;
        }
        for share in [1.0f32, 0.5, 0.25] {
            let blend = stop + (slid - stop) * share;
            if check.passes(ctl, &unheard, &own_at(Some(&blend)), None) {
                return Filtered { u: blend, outcome: Outcome::Modified };
            }
        }
        Filtered { u: stop, outcome: Outcome::Infeasible }
    }
}

/// The command nearest `u` that meets `constraints` (rule S4); where none
/// meets them all, the one nearest `u` that meets the most a greedy pass
/// in their order keeps (the acceleration polygon first, then obstacles,
/// then neighbours nearest first: rule S10), `Infeasible`.
fn nearest_or_most<const D: usize>(u: Vector<D>, constraints: &mut [HalfSpace]) -> Filtered<D> {
    let mut target = [0.0; 3];
    for (t, x) in target.iter_mut().zip(u.iter()) {
        *t = *x;
    }
    let met = constraints.iter().all(|c| c.a[0] * target[0] + c.a[1] * target[1] + c.a[2] * target[2] <= c.b);
    if met {
        return Filtered { u, outcome: Outcome::Unchanged };
    }
    let (x, kept) = qp::nearest_keeping_most(D, &target, constraints);
    let outcome = if kept == constraints.len() { Outcome::Modified } else { Outcome::Infeasible };
    Filtered { u: Vector::<D>::from_fn(|k, _| x[k]), outcome }
}

/// The command nearest `u` that meets `constraints` (rule S4): `u` itself
/// when it meets them, braking at `brake` against `p` when none does.
fn nearest<const D: usize>(
    u: Vector<D>,
    constraints: &[HalfSpace],
    p: &Vector<D>,
    brake: f32,
) -> Filtered<D> {
    let mut target = [0.0; 3];
    for (t, x) in target.iter_mut().zip(u.iter()) {
        *t = *x;
    }
    let met = constraints.iter().all(|c| c.a[0] * target[0] + c.a[1] * target[1] + c.a[2] * target[2] <= c.b);
    if met {
        return Filtered { u, outcome: Outcome::Unchanged };
    }
    match qp::nearest_feasible(D, &target, constraints) {
        // Extreme (finite) states can overflow the constraints in f32;
        // a command that is not finite is no command.
        Some(x) if x[..D].iter().all(|c| c.is_finite()) => {
            Filtered { u: Vector::<D>::from_fn(|k, _| x[k]), outcome: Outcome::Modified }
        }
        _ => Filtered { u: braking(p, brake), outcome: Outcome::Infeasible },
    }
}

/// The command braking at `brake` against velocity `p` (rule S4), zero at
/// rest, of length `brake` for every other finite `p` (a speed whose
/// square overflows f32, or is too small for `inv_sqrt` to converge on,
/// is scaled first).
fn braking<const D: usize>(p: &Vector<D>, brake: f32) -> Vector<D> {
    /// Below this squared speed `inv_sqrt`'s first guess is too far off.
    const SMALLEST_SPEED2: f32 = 1e-30;
    if !p.iter().all(|x| x.is_finite()) {
        return Vector::<D>::zeros();
    }
    let speed2 = p.norm_squared();
    if speed2.is_finite() && speed2 >= SMALLEST_SPEED2 {
        return p * (-brake * crate::control::math::inv_sqrt(speed2));
    }
    let largest = p.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    if largest == 0.0 {
        return Vector::<D>::zeros();
    }
    let unit = p / largest;
    unit * (-brake * crate::control::math::inv_sqrt(unit.norm_squared()))
}
