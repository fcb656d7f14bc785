//! The braking check (`docs/robot-model.md`, rule S14): a command is taken
//! only if, whatever a neighbour commands over the coming period within its
//! limit, both robots braking to rest from the next sample on stay apart;
//! otherwise the robot brakes to rest. Braking is then a fallback that is
//! safe by the check's own design, with any number of neighbours: the
//! backup-controller construction of Gurriet, Mote, Singletary, Nilsson,
//! Feron and Ames ("A scalable safety critical control framework for
//! nonlinear systems", IEEE Access 2020) and of Chen, Jankovic, Santillo and
//! Ames ("Backup control barrier functions: formulation and comparative
//! study", CDC 2021), with the one-step check of model predictive shielding
//! (Bastani, "Safe reinforcement learning with nonlinear dynamics via model
//! predictive shielding", ACC 2021).
//!
//! Braking to rest here moves z = p + tau a, the velocity the robot settles
//! at once its lag has (tau the lag's time constant, 0 without one), in a
//! straight line to 0: under the exact motion z' = u, so the command
//! -B z / |z| (at most |z| / dt, so that z stops at a sample) brakes z at
//! B; a dead robot of rule F1 brakes so. The position then follows in
//! closed form, and along a fixed normal n a robot's displacement from the
//! next sample is (n . z1) (f(t) + tau min(1, B t / |z1|)) plus tau^2
//! n . (a(t) - a1), with f(t) = t - B t^2 / (2 |z1|) up to the stop and
//! |z1| / (2 B) after it; a(t) stays between a1, the braking command and 0.

use super::sampled::{Margins, Sampled, NOISE_SIGMAS};
use crate::control::math::sqrt;
use crate::Vector;

/// One corner of what a robot's state may be along the pair's normal:
/// c = n . z and the bound on tau^2 n . a(t) while it brakes,
/// tau^2 (alpha + k min(1, t / T)): a(t) = u_b + (a1 - u_b) exp(-t / tau)
/// moves from the applied acceleration a1 towards the braking command u_b
/// until z stops, then decays to 0.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Corner {
    /// n . z.
    pub c: f32,
    /// tau^2 n . a1.
    pub lag0: f32,
    /// tau^2 k.
    pub lag_k: f32,
    /// T, the ramp's length.
    pub lag_t: f32,
}

/// What one robot of a pair may do along the pair's normal n from a sample
/// on, braking z to rest (rule S14): its displacement along +n from
/// w = q + tau p, the position its lag settles at, is
/// c (f(t) + tau min(1, B t / |z|) - tau) + tau^2 n . a(t) for c = n . z,
/// bounded over the corners of what its state may be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Side {
    /// The corners (the first `count`).
    pub corners: [Corner; 4],
    /// How many.
    pub count: usize,
    /// |z|.
    pub speed: f32,
    /// How far |z| may be from `speed`.
    pub spread: f32,
    /// The least and the most deceleration the robot brakes z at.
    pub decel: (f32, f32),
    /// What braking in held periods adds: the last period's deceleration is
    /// below the braking's (B dt^2 / 8 of z's path, tau B dt / 4 of z).
    pub tail: f32,
}

/// The most pairs a candidate the braking check fails slides past (rule
/// S14, [`Check::passes`]).
pub const BLOCKING: usize = 8;

/// The periods a robot under the braking check brakes for when it starts,
/// so that it has most probably heard every neighbour in range (and
/// remembers it, rule S13) before it moves: a neighbour whose messages are
/// each lost with probability p goes unheard that long with probability
/// p^8.
pub const WARM_UP: u32 = super::memory::MEMORY_PERIODS;

/// The lag's time constant of the motion (0 without lag).
fn tau(world: &Sampled) -> f32 {
    world.motion().lag_tail
}

/// f(t) = t - b t^2 / (2 s) until t = s / b, s / (2 b) after; 0 for s = 0.
fn path(t: f32, s: f32, b: f32) -> f32 {
    if s <= 0.0 || b <= 0.0 {
        return 0.0;
    }
    if t < s / b {
        t - b * t * t / (2.0 * s)
    } else {
        s / (2.0 * b)
    }
}

/// min(1, b t / s), 0 at t = 0 and 1 after for s = 0.
fn settled(t: f32, s: f32, b: f32) -> f32 {
    if t <= 0.0 {
        return 0.0;
    }
    if s <= 0.0 || b <= 0.0 {
        return 1.0;
    }
    (b * t / s).min(1.0)
}

/// One term of a pair's gap bound: k f(t; s, b), or k tau min(1, b t / s).
#[derive(Clone, Copy, Debug)]
struct Term {
    k: f32,
    s: f32,
    b: f32,
    settles: bool,
    tau: f32,
}

impl Term {
    const NONE: Self = Self { k: 0.0, s: 0.0, b: 0.0, settles: false, tau: 0.0 };

    fn at(&self, t: f32) -> f32 {
        if self.settles {
            self.k * self.tau * settled(t, self.s, self.b)
        } else {
            self.k * path(t, self.s, self.b)
        }
    }

    /// Where the term's piece changes (its stop).
    fn breakpoint(&self) -> f32 {
        if self.s <= 0.0 || self.b <= 0.0 {
            0.0
        } else {
            self.s / self.b
        }
    }

    /// The term's quadratic and linear coefficients on the piece holding `t`.
    fn coefficients(&self, t: f32) -> (f32, f32) {
        if t >= self.breakpoint() {
            (0.0, 0.0)
        } else if self.settles {
            (0.0, self.k * self.tau * self.b / self.s)
        } else {
            (-self.k * self.b / (2.0 * self.s), self.k)
        }
    }
}

impl Side {
    /// The terms of c (f + tau min(1, .)) and of the lag's k min(1, t /
    /// T), the speed and deceleration taken at their worst for the bound
    /// wanted: the displacement's least (`low`) or its most.
    fn terms(&self, corner: &Corner, low: bool, tau: f32) -> [Term; 3] {
        let c = corner.c;
        // |z| >= |n . z|.
        let (s_lo, s_hi) = ((self.speed - self.spread).max(c.abs()), self.speed + self.spread);
        let (b_lo, b_hi) = self.decel;
        // f grows with the speed and falls with the deceleration; the lag's
        // settling grows with the deceleration and falls with the speed:
        // g at its largest where c g is to be largest, else its least.
        let most = (c >= 0.0) != low;
        let (fs, fb, hs, hb) = if most { (s_hi, b_lo, s_lo, b_hi) } else { (s_lo, b_hi, s_hi, b_lo) };
        [
            Term { k: c, s: fs, b: fb, settles: false, tau },
            Term { k: c, s: hs, b: hb, settles: true, tau },
            Term { k: corner.lag_k, s: corner.lag_t, b: 1.0, settles: true, tau: 1.0 },
        ]
    }
}

/// The least over t >= 0 of the gap x (between the robots' settled
/// positions w, beyond every margin) plus the robot's displacement along +n
/// less the other's, each at its bound over its corners: the gap along a
/// fixed normal while both brake to rest (rule S14). `other` is `None` for
/// a static obstacle.
pub fn least_gap(x: f32, own: &Side, other: Option<&Side>, tau: f32) -> f32 {
    let mut least = f32::INFINITY;
    let none = [Corner::default()];
    let theirs = other.map_or(&none[..], |o| &o.corners[..o.count.min(4)]);
    for mine in &own.corners[..own.count.min(4)] {
        for corner in theirs {
            let gap = least_gap_at(x, own, mine, other.map(|o| (o, corner)), tau);
            if gap.is_nan() {
                return f32::NEG_INFINITY;
            }
            least = least.min(gap);
        }
    }
    least
}

/// [`least_gap`] for one corner of each side.
#[inline(never)]
fn least_gap_at(x: f32, own: &Side, mine: &Corner, other: Option<(&Side, &Corner)>, tau: f32) -> f32 {
    let mut terms = [Term::NONE; 6];
    terms[..3].copy_from_slice(&own.terms(mine, true, tau));
    let mut constant = x - mine.c * tau + mine.lag0 - own.tail;
    if let Some((other, corner)) = other {
        for (t, term) in terms[3..].iter_mut().zip(other.terms(corner, false, tau)) {
            *t = Term { k: -term.k, ..term };
        }
        constant -= -corner.c * tau + corner.lag0 + other.tail;
    }
    // A gap that is not a number at some time is no gap (min would drop it).
    let gap = |t: f32| {
        let g = constant + terms.iter().map(|term| term.at(t)).sum::<f32>();
        if g.is_nan() {
            f32::NEG_INFINITY
        } else {
            g
        }
    };
    // Quadratic between the breakpoints, constant after the last.
    let mut points = [0.0f32; 7];
    for (p, term) in points[1..].iter_mut().zip(terms.iter()) {
        *p = term.breakpoint();
    }
    points.sort_unstable_by(f32::total_cmp);
    let mut least = gap(0.0);
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        least = least.min(gap(b));
        if b <= a {
            continue;
        }
        let mid = 0.5 * (a + b);
        let (quad, lin) = terms.iter().fold((0.0, 0.0), |(q, l), term| {
            let (tq, tl) = term.coefficients(mid);
            (q + tq, l + tl)
        });
        if quad > 0.0 {
            let vertex = -lin / (2.0 * quad);
            if vertex > a && vertex < b {
                least = least.min(gap(vertex));
            }
        }
    }
    least
}

/// The robot's own part in every pair's check at a sample: now, or after
/// holding a candidate command for the coming period.
#[derive(Clone, Copy, Debug)]
pub struct Own<const D: usize> {
    /// w = q + tau p.
    pub w: Vector<D>,
    /// z = p + tau a.
    pub z: Vector<D>,
    /// The applied acceleration.
    pub a: Vector<D>,
    /// The most w may be off (in norm).
    pub w_spread: f32,
    /// The most z may be off.
    pub z_spread: f32,
    /// The most the applied acceleration may be off.
    pub a_spread: f32,
    /// |z|.
    pub speed: f32,
}

/// The command braking z = p + tau a to rest at `brake` (rule S14): -brake
/// z / |z|, at most |z| / dt, 0 at rest.
pub fn braking_to_rest<const D: usize>(
    world: &Sampled,
    p: &Vector<D>,
    applied: Option<&Vector<D>>,
    brake: f32,
) -> Vector<D> {
    let z = applied.map_or(*p, |a| p + a * tau(world));
    let speed = sqrt(z.norm_squared());
    if !(speed.is_finite() && speed > 0.0) {
        return Vector::<D>::zeros();
    }
    z * (-(brake.min(speed / world.motion().dt)) / speed)
}

impl<const D: usize> Own<D> {
    /// The robot at predicted state (q, p) now, its actuators applying
    /// `applied` (unknown within max-accel where `None`), after holding `u`
    /// for a period (none: now); `exact`: the robot predicted its own state
    /// exactly from its commands (no speed limit cut them short), else it
    /// may be off by the delay's drift under accelerations up to max-accel.
    pub fn at(
        world: &Sampled,
        margins: &Margins,
        q: &Vector<D>,
        p: &Vector<D>,
        applied: Option<&Vector<D>>,
        u: Option<&Vector<D>>,
        exact: bool,
    ) -> Self {
        let m = world.motion();
        let tau = tau(world);
        let a0 = applied.copied().unwrap_or_else(Vector::<D>::zeros);
        let unknown_a = if applied.is_some() { 0.0 } else { margins.max_accel };
        // Where the robot does not predict its own state exactly, it may be
        // off by the delay's drift under accelerations up to max-accel (S7).
        let (drift_q, drift_v) = if exact { (0.0, 0.0) } else { m.drift(world.world().disturbance.delay) };
        let (own_q, own_v) = (drift_q * margins.max_accel, drift_v * margins.max_accel);
        let (q1, p1, a1, q_err, p_err, a_err) = match u {
            Some(u) => (
                q + p * m.dt + u * m.cq + a0 * m.kq,
                p + u * m.cv + a0 * m.kv,
                a0 * m.keep + u * m.blend,
                own_q + own_v * m.dt + m.kq * unknown_a,
                own_v + m.kv * unknown_a,
                m.keep * unknown_a,
            ),
            None => (*q, *p, a0, own_q, own_v, unknown_a),
        };
        let z = p1 + a1 * tau;
        Self {
            w: q1 + p1 * tau,
            z,
            speed: sqrt(z.norm_squared()),
            a: a1,
            w_spread: q_err + tau * p_err,
            z_spread: p_err + tau * a_err,
            a_spread: a_err,
        }
    }

    /// Its side of a pair along `n`: where its state is exact, one corner
    /// whose lag term follows a(t) from a1 towards the braking command (a
    /// lower bound: exp(-x) >= 1 - x); else the two ends of n . z with the
    /// lag term at the least of a1, the braking and 0.
    pub fn side(&self, margins: &Margins, n: &Vector<D>, dt: f32, tau: f32) -> Side {
        let brake = margins.brake;
        let along = n.dot(&self.z);
        let speed = self.speed;
        let tt = tau * tau;
        let alpha = n.dot(&self.a);
        let mut corners = [Corner::default(); 4];
        let count = if self.z_spread <= 0.0 && self.a_spread <= 0.0 {
            // The braking command's component along n (at most 0 here), and
            // below a(t) until the stop (exp(-x) >= 1 - x): lb(t) = alpha -
            // (alpha - beta) min(1, t / tau) where alpha >= beta, else alpha;
            // after the stop a(t) decays to 0. Bounded by the ramp from
            // min(alpha, 0) to min(lb(T), 0), T = min(tau, the stop).
            let beta = if speed > 0.0 { (-brake * along / speed).min(0.0) } else { 0.0 };
            let ramp = tau.min(speed / brake);
            let start = alpha.min(0.0);
            let end = if alpha >= beta && tau > 0.0 {
                alpha - (alpha - beta) * (ramp / tau).min(1.0)
            } else {
                alpha
            };
            corners[0] =
                Corner { c: along, lag0: tt * start, lag_k: tt * (end.min(0.0) - start), lag_t: ramp };
            1
        } else {
            let low = tt * (alpha - self.a_spread).min(-brake).min(0.0);
            corners[0] = Corner { c: along - self.z_spread, lag0: low, ..Corner::default() };
            corners[1] = Corner { c: along + self.z_spread, lag0: low, ..Corner::default() };
            2
        };
        Side {
            corners,
            count,
            speed,
            spread: self.z_spread,
            decel: (brake, brake),
            tail: brake * dt * dt * 0.125 + tau * brake * dt * 0.25,
        }
    }
}

/// A neighbour's side along `n` (+n towards the robot), `ahead` (the delay's
/// horizon, and the coming period where the robot checks a candidate) past
/// its sensed velocity `p`: it may command anything within max-accel until
/// then, its applied acceleration a1 is unknown within max-accel (or, where
/// it `sent` the one it applied when sensed, rule S15, that decayed towards
/// any command: a_s e^-x + (1 - e^-x) u, x = ahead / tau), and it brakes z
/// to rest at anything from its braking to max-accel (a dead robot, rule
/// F1, at max-accel). The four corners of its velocity's (of z's, where
/// sent: z = p + tau a_s moves at its command, z' = u) and a1's ranges
/// along n, the lag term an upper bound (1 - exp(-x) <= x; the braking
/// command along n at most 0 where z is not away from the robot, else
/// max-accel).
fn neighbour_side<const D: usize>(
    margins: &Margins,
    n: &Vector<D>,
    (p, sent): (&Vector<D>, Option<&Vector<D>>),
    ahead: f32,
    world: &Sampled,
) -> Side {
    let tau = tau(world);
    let dt = world.motion().dt;
    let a = margins.max_accel;
    let noise_v = NOISE_SIGMAS * world.world().disturbance.velocity_noise;
    let velocity = noise_v + ahead * a;
    let tt = tau * tau;
    let mut corners = [Corner::default(); 4];
    // Each corner: the offset of n . z from n . p (or from n . z_s), and n . a1.
    let (along, speed, spread, ranges) = match sent.filter(|_| tau > 0.0) {
        Some(a_s) => {
            let z = p + a_s * tau;
            // e^-x within `exp_neg_bounds`; a1 along n lies between the
            // ends of a_s e^-x +- (1 - e^-x) a at either bound (linear in e^-x).
            let x = ahead / tau;
            let along_a = n.dot(a_s);
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            let (e_lo, e_hi) = exp_neg_bounds(x);
            for e in [e_lo, e_hi] {
                lo = lo.min(along_a * e - (1.0 - e) * a);
                hi = hi.max(along_a * e + (1.0 - e) * a);
            }
            let (lo, hi) = (lo.max(-a), hi.min(a));
            let ranges = [(-velocity, lo), (-velocity, hi), (velocity, lo), (velocity, hi)];
            (n.dot(&z), sqrt(z.norm_squared()), velocity, ranges.map(|(dz, alpha)| (dz, alpha, 0.0)))
        }
        None => {
            let ranges = [(-velocity, -a), (-velocity, a), (velocity, -a), (velocity, a)];
            (
                n.dot(p),
                sqrt(p.norm_squared()),
                velocity + tau * a,
                ranges.map(|(dp, alpha)| (dp, alpha, tau * alpha)),
            )
        }
    };
    for (corner, (dz, alpha, lagged)) in corners.iter_mut().zip(ranges) {
        let c = along + dz + lagged;
        // The braking command along n is at most 0 where z is not away from
        // the robot, else at most max-accel. Above a(t) until the stop: where
        // alpha <= beta, ub(t) = alpha + (beta - alpha) min(1, t / tau)
        // (1 - exp(-x) <= x), to the latest stop; else ub(t) = alpha - (1 -
        // 1/e) (alpha - beta) min(1, t / tau) (1 - exp(-x) >= (1 - 1/e)
        // min(1, x)), to the earliest; after the stop a(t) decays to 0: the
        // ramp from alpha to max(ub(T), 0), T = min(tau, that stop).
        let beta = if c < 0.0 { a } else { 0.0 };
        let (end, ramp) = if tau <= 0.0 {
            (alpha, 0.0)
        } else if alpha <= beta {
            let ramp = tau.min((speed + spread) / margins.brake);
            (alpha + (beta - alpha) * (ramp / tau).min(1.0), ramp)
        } else {
            let ramp = tau.min((speed - spread).max(c.abs()) / a);
            (alpha - (1.0 - core::f32::consts::E.recip()) * (alpha - beta) * (ramp / tau).min(1.0), ramp)
        };
        *corner = Corner { c, lag0: tt * alpha, lag_k: tt * (end.max(0.0) - alpha), lag_t: ramp };
    }
    Side {
        corners,
        count: 4,
        speed,
        spread,
        decel: (margins.brake, a),
        tail: a * dt * dt * 0.125 + tau * a * dt * 0.25,
    }
}

/// How far [`exp_neg_bounds`] widens its bounds for the rounding of f32
/// (its sums of four terms below 4 round off by a few units in the last
/// place; measured at most 1.9e-7 against f64 over every f32 up to 1e6).
const EXP_ROUNDING: f32 = 1e-5;

/// Rigorous bounds on e^-x for x >= 0 (rule S15), from Taylor's series:
/// 1 - x + x^2/2 - x^3/6 <= e^-x (the remainder after an odd power is
/// positive) and e^x >= 1 + x + x^2/2 + x^3/6 (every term positive), each
/// widened by 1e-5 for f32 rounding and kept within [0, 1] (the lower one is
/// below 0 from x = 1.6 on); no `exp` approximation enters the bound.
/// Within 0.004 of each other up to x = 0.5, where the bounds
/// max(0, 1 - x) and 1 / (1 + x) were 0.17 apart.
pub fn exp_neg_bounds(x: f32) -> (f32, f32) {
    // Not a number, or negative: nothing is known but the range of e^-x
    // over x >= 0.
    if x.is_nan() || x < 0.0 {
        return (0.0, 1.0);
    }
    let (x2, x3) = (x * x, x * x * x);
    let lo = if x < 2.0 { (1.0 - x + 0.5 * x2 - x3 / 6.0 - EXP_ROUNDING).clamp(0.0, 1.0) } else { 0.0 };
    let hi = (1.0 / (1.0 + x + 0.5 * x2 + x3 / 6.0) + EXP_ROUNDING).min(1.0);
    (lo, hi)
}

/// Whether rule S15's bound holds for a neighbour at sensed velocity `p`
/// that sent `a_s`: with a lag (without one z is p), a sent acceleration
/// within max-accel (else it is no robot's), and no speed limit its
/// velocity can reach over the horizon `ahead` or while braking (|p| stays
/// below |p| + noise + ahead max-accel + 2 tau max-accel), since the
/// limit clips p but not a, and z = p + tau a then overstates where it
/// settles; elsewhere the neighbour is bounded as under S14.
fn sent_holds<const D: usize>(
    world: &Sampled,
    margins: &Margins,
    p: &Vector<D>,
    a_s: &Vector<D>,
    ahead: f32,
) -> bool {
    let (tau, a) = (tau(world), margins.max_accel);
    let noise_v = NOISE_SIGMAS * world.world().disturbance.velocity_noise;
    let reach = sqrt(p.norm_squared()) + noise_v + ahead * a + 2.0 * tau * a;
    tau > 0.0 && a_s.norm_squared() <= a * a && world.max_speed().is_none_or(|v| reach < v)
}

/// The least gap (rule S14) between the robot (`own`, now or after its
/// candidate: `own_period`) and neighbour j sensed at `other` (as sensed,
/// `margins.horizon` old, with the acceleration it applied then where it
/// sent it, rule S15): along rule S5's normal (from `sensed`, the
/// robot's own position as it sensed it, or of the predicted offset from
/// `q_now`), less the noise on j's sensed state and the in-period dip. j
/// may command anything within max-accel over the delay's horizon, and
/// over the coming period too where `their_period` (else it brakes from
/// now). `None` for a zero offset.
#[allow(clippy::too_many_arguments)]
pub fn neighbour_gap<const D: usize>(
    world: &Sampled,
    margins: &Margins,
    own: &Own<D>,
    q_now: &Vector<D>,
    sensed: Option<&Vector<D>>,
    other: (&Vector<D>, &Vector<D>, Option<&Vector<D>>),
    (own_period, their_period): (bool, bool),
    safe_distance: f32,
) -> Option<f32> {
    let (dt, tau) = (world.motion().dt, tau(world));
    let ahead = margins.horizon + if their_period { dt } else { 0.0 };
    let (_, _, n) = match sensed {
        Some(sensed) => super::barrier::unit_offset(&(sensed - other.0))?,
        None => super::barrier::unit_offset(&(q_now - (other.0 + other.1 * margins.horizon)))?,
    };
    let d = &world.world().disturbance;
    let (noise_q, noise_v) = (NOISE_SIGMAS * d.position_noise, NOISE_SIGMAS * d.velocity_noise);
    let a = margins.max_accel;
    // j's settled position `ahead` on: w = q + tau p moves at z, which its
    // commands move within max-accel, from p + tau a with a unknown (or
    // the one it sent, S15).
    let sent = other.2.filter(|a_s| sent_holds(world, margins, other.1, a_s, ahead));
    let (w, unknown_a) = match sent {
        Some(a_s) => (other.0 + other.1 * (tau + ahead) + a_s * (tau * ahead), 0.0),
        None => (other.0 + other.1 * (tau + ahead), a),
    };
    let w_spread = noise_q + tau * noise_v + ahead * (noise_v + tau * unknown_a) + 0.5 * a * ahead * ahead;
    let dip = if own_period || their_period { 0.25 * a * dt * dt } else { 0.0 };
    let x = n.dot(&(own.w - w)) - safe_distance - w_spread - own.w_spread - dip;
    let mine = own.side(margins, &n, dt, tau);
    let theirs = neighbour_side(margins, &n, (other.1, sent), ahead, world);
    Some(least_gap(x, &mine, Some(&theirs), tau))
}

/// Who of a pair moves first where neither may move whatever the other
/// does (rule S14), from each one's offset along a fixed direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lead {
    /// The robot's offset exceeds both views' noise: the other's is below
    /// minus it, so the other follows.
    Leads,
    /// The other leads.
    Follows,
    /// Within the noise: neither can tell.
    Unsure,
}

/// The direction a robot's pairs are led along in one period (rule S14),
/// with the bound on each view's sensing noise along it. It turns from
/// period to period (by the golden angle, and in 3-D along the golden
/// spiral over the sphere), so that a pair no direction decides for long
/// waits a few periods at most; robots that start together count periods
/// alike.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeadDirection {
    direction: [f32; 3],
    noise: f32,
}

impl LeadDirection {
    /// The direction of `period` for a `D`-dimensional robot in `world`.
    pub fn of<const D: usize>(world: &Sampled, period: u32) -> Self {
        /// The golden angle's share of a turn, 2 - (1 + sqrt 5) / 2.
        const GOLDEN_TURN: f32 = 0.381_966;
        /// (sqrt 5 - 1) / 2.
        const GOLDEN_SHARE: f32 = 0.618_034;
        let frac = |x: f32| x - (x as u32) as f32;
        let k = (period % 4096) as f32;
        let turn = core::f32::consts::TAU * frac(GOLDEN_TURN * k);
        let cos = crate::control::math::cos(turn);
        let sin = crate::control::math::cos(turn - core::f32::consts::FRAC_PI_2);
        let direction = if D == 2 {
            [cos, sin, 0.0]
        } else {
            // z evenly over [-1, 1] along the spiral.
            let z = 1.0 - 2.0 * frac(GOLDEN_SHARE * k);
            let r = sqrt((1.0 - z * z).max(0.0));
            [r * cos, r * sin, z]
        };
        // The bound on each view's noise along the direction (its length
        // is 1 within the cosine's error).
        let length = sqrt(direction.iter().take(D).map(|e| e * e).sum());
        Self { direction, noise: NOISE_SIGMAS * world.world().disturbance.position_noise * length }
    }
}

/// Who leads the pair the robot makes with a neighbour sensed at `other`
/// from its own sensed position `sensed`, at the same instant, along the
/// period's [`LeadDirection`] (rule S14): the robot leads where its offset
/// along it exceeds the sensing noise's bound, so that the two robots of a
/// pair never both lead.
pub fn lead<const D: usize>(direction: &LeadDirection, sensed: &Vector<D>, other: &Vector<D>) -> Lead {
    let along: f32 = (sensed - other).iter().zip(direction.direction).map(|(x, e)| x * e).sum();
    if along > direction.noise {
        Lead::Leads
    } else if along < -direction.noise {
        Lead::Follows
    } else {
        Lead::Unsure
    }
}

/// The least gap (rule S14) between the robot (now, or after its candidate:
/// `period`) and a static convex obstacle sensed at `surface` from
/// `sensed`: along the normal of rule S5's obstacle barrier, less the noise
/// on the sensed surface and the in-period dip.
pub fn obstacle_gap<const D: usize>(
    world: &Sampled,
    margins: &Margins,
    own: &Own<D>,
    sensed: &Vector<D>,
    surface: &Vector<D>,
    period: bool,
    safe_distance: f32,
) -> Option<f32> {
    let (dt, tau) = (world.motion().dt, tau(world));
    let (_, _, n) = super::barrier::unit_offset(&(sensed - surface))?;
    let noise_q = NOISE_SIGMAS * world.world().disturbance.position_noise;
    let dip = if period { 0.125 * margins.max_accel * dt * dt } else { 0.0 };
    let x = n.dot(&(own.w - surface)) - safe_distance - noise_q - own.w_spread - dip;
    let mine = own.side(margins, &n, dt, tau);
    Some(least_gap(x, &mine, None, tau))
}

/// Rule S14's check of one robot's candidate against everything it senses
/// and remembers.
#[derive(Clone, Copy, Debug)]
pub struct Check<'a, const D: usize> {
    /// The sampled world.
    pub world: &'a Sampled,
    /// The filtering's margins.
    pub margins: &'a Margins,
    /// The robot now.
    pub now: Own<D>,
    /// The robot after a period of braking to rest.
    pub stopped: Own<D>,
    /// Its position now, as predicted.
    pub q_now: Vector<D>,
    /// Its position as it sensed it.
    pub sensed: Vector<D>,
    /// The safe distance to a neighbour, 2 radius + margin.
    pub neighbour_distance: f32,
    /// The safe distance to an obstacle, radius + margin.
    pub obstacle_distance: f32,
    /// The periods the robot has commanded ([`super::sampled::Recall::periods`]).
    pub period: u32,
}

impl<const D: usize> Check<'_, D> {
    /// Whether the robot may hold the candidate that leaves it at `after`:
    /// every pair passes, the pair's least gap at least 0 whatever the
    /// other does over the coming period; a pair that fails that passes if
    /// the robot leads it this period ([`lead`]) and the pair's least gap is
    /// at least 0 while the other brakes from now (the other, which follows
    /// or cannot tell, fails the pair by the first test or its own lead,
    /// and brakes to rest, unless a command of its own passes the first).
    /// While the robot is at rest, a pair that braking from now does not
    /// keep apart (the robots started, or braked to rest, too close:
    /// nothing is guaranteed) passes for its leader if the candidate takes
    /// it at least as far from the other over the period as braking does
    /// along every normal within the sensing noise's angle of the sensed
    /// one. A pair without a normal (the two in one place) fails.
    ///
    /// With `blocking`, the check goes on past a failing pair and keeps the
    /// unit normals (away from the other) of the first it fails, as many as
    /// fit: the directions a candidate that slides past them must not close
    /// along.
    pub fn passes<const N: usize, const K: usize>(
        &self,
        ctl: &mut crate::Controller<D, N, K>,
        unheard: &[super::memory::Unheard<'_, D>],
        after: &Own<D>,
        mut blocking: Option<&mut heapless::Vec<Vector<D>, BLOCKING>>,
    ) -> bool {
        let (w, m) = (self.world, self.margins);
        let mut fine = true;
        // Notes a failing pair along `normal`; whether to go on checking.
        let mut fail = |normal: Option<Vector<D>>| {
            fine = false;
            match blocking.as_deref_mut() {
                Some(out) => {
                    if let Some(n) = normal {
                        let _ = out.push(n);
                    }
                    true
                }
                None => false,
            }
        };
        let normal =
            |from: &Vector<D>, to: &Vector<D>| super::barrier::unit_offset(&(from - to)).map(|(_, _, n)| n);
        for beta in ctl.beta_agents() {
            let gap = obstacle_gap(w, m, after, &self.sensed, &beta.q, true, self.obstacle_distance);
            // No normal (the robot on the surface) is no gap to keep.
            if !gap.is_some_and(|g| g >= 0.0) && !fail(normal(&self.sensed, &beta.q)) {
                return false;
            }
        }
        let direction = LeadDirection::of::<D>(w, self.period);
        // `sensed`: the robot's own sensed position, from which it may lead
        // the pair (none: the neighbour's state is older, and followed).
        let pair = |margins: &Margins,
                    sensed: Option<&Vector<D>>,
                    other: (&Vector<D>, &Vector<D>, Option<&Vector<D>>)| {
            let gap = |own: &Own<D>, periods| {
                neighbour_gap(w, margins, own, &self.q_now, sensed, other, periods, self.neighbour_distance)
            };
            // No normal (the two robots in one place) is no gap to keep.
            if gap(after, (true, true)).is_some_and(|g| g >= 0.0) {
                return true;
            }
            if !sensed.is_some_and(|sensed| lead(&direction, sensed, other.0) == Lead::Leads) {
                return false;
            }
            let Some(led) = gap(after, (true, false)) else { return false };
            if led >= 0.0 {
                return true;
            }
            // Outside what braking from now keeps apart, at rest (robots that
            // start too close, or braked to rest too close): the leader may
            // move away from the other over the period at least as braking
            // does, along the pair's true normal, which lies within the
            // sensing noise's angle of the sensed one, the other braking.
            let still = m.max_accel * w.motion().dt * 1e-3;
            let at_rest = self.now.z.norm_squared() <= still * still
                && self.now.a.norm_squared() <= (1e-3 * m.max_accel) * (1e-3 * m.max_accel);
            if !at_rest || !gap(&self.now, (false, false)).is_some_and(|g| g < 0.0) {
                return false;
            }
            let Some(sensed) = sensed else { return false };
            let Some((d, _, n)) = super::barrier::unit_offset(&(sensed - other.0)) else { return false };
            let t = tau(w);
            let position = |own: &Own<D>| own.w - own.z * t + own.a * (t * t);
            let moved = position(after) - position(&self.stopped);
            let along = n.dot(&moved);
            let across = sqrt((moved.norm_squared() - along * along).max(0.0));
            // Both positions off by the noise's bound: the normal by at most
            // asin(2 noise / d).
            let noise = 2.0 * NOISE_SIGMAS * w.world().disturbance.position_noise;
            noise < d && along * sqrt(d * d - noise * noise) >= across * noise
        };
        // Rule S15: a neighbour's acceleration as it sent it, where robots send them.
        let sends = w.world().cooperation.sends_accelerations();
        for (nb, sent) in ctl.neighbours_sent() {
            let sent = sent.filter(|_| sends);
            if !pair(m, Some(&self.sensed), (&nb.q, &nb.p, sent)) && !fail(normal(&self.sensed, &nb.q)) {
                return false;
            }
        }
        // A remembered neighbour's state is older than the robot's own: no
        // lead is taken over it. What it sent with that state is as old, so
        // S15's bound holds over the aged horizon alike.
        for remembered in unheard {
            let (nb, aged) = (remembered.state, w.aged(m, remembered.age));
            let sent = remembered.sent.filter(|_| sends);
            let there = nb.q + nb.p * aged.horizon;
            if !pair(&aged, None, (&nb.q, &nb.p, sent)) && !fail(normal(&self.q_now, &there)) {
                return false;
            }
        }
        fine
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exponential_lies_within_its_bounds() {
        let mut widest: f32 = 0.0;
        for k in 0..=200_000 {
            let x = k as f32 * 5e-4;
            let (lo, hi) = exp_neg_bounds(x);
            let e = (-f64::from(x)).exp();
            assert!(f64::from(lo) <= e && e <= f64::from(hi), "x {x}: {lo} <= {e} <= {hi}");
            if x <= 0.5 {
                widest = widest.max(hi - lo);
            }
        }
        // Far tighter than max(0, 1 - x) and 1 / (1 + x), 0.17 apart at x = 0.5.
        // (0.0034 at x = 0.5.)
        assert!(widest < 0.004, "{widest}");
        assert_eq!(exp_neg_bounds(f32::INFINITY), (0.0, 0.0 + EXP_ROUNDING));
        assert_eq!(exp_neg_bounds(f32::NAN), (0.0, 1.0));
        assert_eq!(exp_neg_bounds(-1.0), (0.0, 1.0));
    }

    #[test]
    fn a_sent_acceleration_counts_only_where_the_speed_limit_cannot_clip() {
        use super::super::sampled::{Cooperation, World};
        use flocktune_shared::conditions::UpdateRule;
        use flocktune_shared::robot::Disturbance;
        let world = World {
            dt: 0.02,
            update: UpdateRule::Exact,
            disturbance: Disturbance { delay: 1, ..Disturbance::NONE },
            cooperation: Cooperation::BrakingWithAccelerations,
            sight: None,
        };
        let limited = Sampled::new(world, 100.0, Some(0.05), Some(60.0));
        let m = limited.margins(50.0, false);
        let a = Vector::<2>::new(0.0, 99.0);
        // |p| + h A + 2 tau A = 20 + 4 + 10 < 60, but 50 + 4 + 10 is not.
        assert!(sent_holds(&limited, &m, &Vector::<2>::new(20.0, 0.0), &a, 0.04));
        assert!(!sent_holds(&limited, &m, &Vector::<2>::new(50.0, 0.0), &a, 0.04));
        // No limit: any speed; a sent acceleration beyond max-accel is no robot's.
        let free = Sampled::new(world, 100.0, Some(0.05), None);
        assert!(sent_holds(&free, &m, &Vector::<2>::new(50.0, 0.0), &a, 0.04));
        assert!(!sent_holds(&free, &m, &Vector::<2>::new(0.0, 0.0), &Vector::<2>::new(0.0, 101.0), 0.04));
        // Without a lag nothing is sent.
        let unlagged = Sampled::new(world, 100.0, None, None);
        assert!(!sent_holds(&unlagged, &m, &Vector::<2>::new(0.0, 0.0), &a, 0.04));
    }

    fn side(along: f32, speed: f32, b: f32) -> Side {
        Side {
            corners: [Corner { c: along, ..Corner::default() }; 4],
            count: 1,
            speed,
            spread: 0.0,
            decel: (b, b),
            tail: 0.0,
        }
    }

    #[test]
    fn the_least_gap_is_the_braking_trajectories_least() {
        // Two robots braking at 10 without lag: i at 3 away, j at 5 towards
        // i; the gap's least, by brute force over time.
        for (x1, ci, si, cj, sj) in
            [(2.0f32, 3.0f32, 4.0f32, 5.0f32, 6.0f32), (1.0, -2.0, 2.0, 1.0, 8.0), (0.5, 4.0, 5.0, 4.0, 4.0)]
        {
            let own = side(ci, si, 10.0);
            let other = side(cj, sj, 10.0);
            let got = least_gap(x1, &own, Some(&other), 0.0);
            let mut want = f32::INFINITY;
            for k in 0..=20_000 {
                let t = k as f32 * 1e-4;
                want = want.min(x1 + ci * path(t, si, 10.0) - cj * path(t, sj, 10.0));
            }
            assert!((got - want).abs() < 1e-4, "{got} vs {want}");
        }
    }
}
