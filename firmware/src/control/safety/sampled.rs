//! Braking barriers for the sampled world a robot runs in
//! (`docs/robot-model.md`, rules S5 to S9): the command held over the
//! controller period and moved by the update rule the blob's conditions
//! name, through the actuators' lag, on states sensed late and noisily.
//!
//! The barriers of [`super::barrier`] (Wang, Ames and Egerstedt 2017) hold
//! in continuous time for a double integrator sensed exactly. Here the
//! same braking-distance barrier is imposed at the next sample instead
//! (a discrete-time barrier, Agrawal and Sreenath 2017), along a fixed
//! normal so that the constraint on the command is an exact half-space
//! (rule S5); the margins come from the robot model and the disturbance
//! bounds: the largest dip of the gap between two samples (S6), the error
//! of predicting a state `delay` periods ahead at constant velocity under
//! bounded accelerations (S7; the predictor of Molnar, Ames and others for
//! delayed barriers, with a bounded error instead of a known input), the
//! sensing noise at [`NOISE_SIGMAS`] standard deviations (S8; bounded
//! measurement errors as in Dean and others, "Guaranteeing safety of
//! learned perception modules via measurement-robust control barrier
//! functions", CoRL 2020), and the velocity the actuators' lag loses before
//! braking takes hold (S9). Where neighbours may not cooperate (dead, or
//! running no filter) the robot takes the whole of each pair's constraint
//! against a neighbour that may brake to rest within its limit and pull
//! towards it within a bound (S11; the non-cooperative agents of Wang,
//! Ames and Egerstedt 2017, with the safe distance of Shalev-Shwartz,
//! Shammah and Shashua's Responsibility-Sensitive Safety, 2017); it keeps
//! its speed one it can stop from within its sensing range (S12), and
//! a neighbour whose message is lost gives a constraint on its last state,
//! aged (S13, [`super::memory`]).

use super::barrier::{padded, unit_offset};
use super::qp::HalfSpace;
use crate::control::math::sqrt;
use crate::Vector;
use flocktune_shared::conditions::UpdateRule;
use flocktune_shared::robot::Disturbance;

pub use flocktune_shared::barriers::{Cooperation, World};

/// How many standard deviations of the sensing noise the margins cover
/// (rule S8): the norm of a 2-D draw exceeds it with probability
/// exp(-k^2 / 2) = 3.7e-6, of a 3-D draw with 1.5e-5.
pub const NOISE_SIGMAS: f32 = 5.0;

/// One period's motion of a gap along a fixed normal, for a relative
/// command a held over it (rule S5): x' = x + dt v + cq a + kq a0 and
/// v' = v + cv a + kv a0, with a0 the applied acceleration at the period's
/// start (the actuators' lag, rule R2 of `docs/robot-model.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// The controller period.
    pub dt: f32,
    /// The gap's gain per unit of command over one period.
    pub cq: f32,
    /// The gap rate's gain per unit of command.
    pub cv: f32,
    /// The gap's gain per unit of the period's starting applied acceleration.
    pub kq: f32,
    /// The gap rate's gain per unit of it.
    pub kv: f32,
    /// The share of an acceleration the gap rate gains per unit time (1, the
    /// paper's update 1/2): braking at A slows the gap at beta A.
    pub beta: f32,
    /// The gap rate lost to the lag when braking starts from an applied
    /// acceleration one unit short of it (tau for the exact motion; 0 without lag).
    pub lag_tail: f32,
    /// e = exp(-dt / tau): the share of the applied acceleration a period
    /// leaves; the rest moves to the command (0 without lag).
    pub keep: f32,
    /// 1 - e, computed without cancellation (1 without lag).
    pub blend: f32,
    /// The most one period's position moves per unit of an unknown
    /// acceleration, and its velocity (for the delay's prediction, S7).
    pub reach: (f32, f32),
    /// Whether robots move between samples (the in-period dip, S6): not under
    /// the paper's update, which defines positions at samples only.
    pub continuous: bool,
}

impl Motion {
    /// The motion of `update` with period `dt` and actuator lag `lag` (a time
    /// constant, or none).
    pub fn of(dt: f32, update: UpdateRule, lag: Option<f32>) -> Self {
        // e = exp(-dt / tau): the share of the applied acceleration left
        // after a period; blend = 1 - e, without cancellation for short periods.
        let x = lag.map_or(f32::INFINITY, |tau| dt / tau);
        let blend = one_minus_exp_neg(x);
        let e = 1.0 - blend;
        let (pos, vel, continuous) = match update {
            UpdateRule::Paper => (0.5 * dt * dt, 0.5 * dt, false),
            UpdateRule::Symplectic(s) => {
                let s = s.max(1) as f32;
                (0.5 * dt * dt * (s + 1.0) / s, dt, true)
            }
            UpdateRule::Exact => (0.5 * dt * dt, dt, true),
        };
        let beta = vel / dt;
        match (update, lag) {
            (UpdateRule::Exact, Some(tau)) => {
                // a(t) = u + (a0 - u) exp(-t / tau), integrated twice over dt:
                // the command's gains tau^2 (x^2 / 2 - x + 1 - e) and
                // tau (x - 1 + e), the start's tau^2 (x - 1 + e) and tau (1 - e),
                // each by its series where the terms would cancel.
                let (rest, third) = if x < 0.1 {
                    let x2 = x * x;
                    (
                        x2 * (0.5 - x / 6.0 + x2 / 24.0 - x2 * x / 120.0 + x2 * x2 / 720.0),
                        x2 * x * (1.0 / 6.0 - x / 24.0 + x2 / 120.0 - x2 * x / 720.0),
                    )
                } else {
                    let rest = x - blend;
                    (rest, 0.5 * x * x - rest)
                };
                Self {
                    dt,
                    cq: tau * tau * third,
                    cv: tau * rest,
                    kq: tau * tau * rest,
                    kv: tau * blend,
                    beta,
                    lag_tail: tau,
                    keep: e,
                    blend,
                    reach: (pos, vel),
                    continuous,
                }
            }
            _ => {
                // The applied acceleration e a0 + (1 - e) u moves the robot
                // by the update's own gains; braking loses e / (1 - e)
                // periods of it to the lag.
                let tail = if e > 0.0 && blend > 0.0 { vel * e / blend } else { 0.0 };
                Self {
                    dt,
                    cq: blend * pos,
                    cv: blend * vel,
                    kq: e * pos,
                    kv: e * vel,
                    beta,
                    lag_tail: tail,
                    keep: e,
                    blend,
                    reach: (pos, vel),
                    continuous,
                }
            }
        }
    }

    /// Rule S7: how far a gap and its rate may drift from their
    /// constant-velocity prediction `periods` ahead when each unit of
    /// relative acceleration is unknown: P = dt vel L (L - 1) / 2 + L pos
    /// and V = L vel.
    pub fn drift(&self, periods: u32) -> (f32, f32) {
        let l = periods as f32;
        let (pos, vel) = self.reach;
        (self.dt * vel * l * (l - 1.0) * 0.5 + l * pos, l * vel)
    }
}

/// exp(-x) for x >= 0 without std, within a relative 1e-5 for x up to 80:
/// 2^-(n + f) for x log2(e) = n + f, the power of two exact and
/// exp(-f ln 2) by its Taylor series (f ln 2 < 0.7, 12 terms).
fn exp_neg(x: f32) -> f32 {
    if x.is_nan() || x <= 0.0 {
        return 1.0;
    }
    if x > 80.0 {
        return 0.0;
    }
    let t = x * core::f32::consts::LOG2_E;
    // t < 116: its whole part fits, and 2^-116 is a normal f32.
    let whole = t as u32;
    let y = (t - whole as f32) * core::f32::consts::LN_2;
    let mut term = 1.0f32;
    let mut sum = 1.0f32;
    for k in 1..=12 {
        term *= -y / k as f32;
        sum += term;
    }
    for _ in 0..whole {
        sum *= 0.5;
    }
    sum
}

/// 1 - exp(-x) for x >= 0 (1 for an infinite x: no lag), by its series
/// below 0.1, where the subtraction would cancel.
fn one_minus_exp_neg(x: f32) -> f32 {
    if x.is_nan() || x <= 0.0 {
        return 0.0;
    }
    if x < 0.1 {
        let x2 = x * x;
        return x * (1.0 - x / 2.0 + x2 / 6.0 - x2 * x / 24.0 + x2 * x2 / 120.0);
    }
    1.0 - exp_neg(x)
}

/// The margins of one kind of pair (robot and neighbour, or robot and
/// obstacle), from the motion, the robot and the disturbances (a few
/// operations, made for each filtering).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairMargins {
    /// The braking the pair shares, A (2 brake for two robots, brake for an obstacle).
    pub braking: f32,
    /// The largest unknown relative acceleration, M (2 max-accel, or max-accel).
    pub unknown: f32,
    /// What the gap may be over-estimated by: the in-period dip (S6), the
    /// delay's drift (S7) and the noise (S8).
    pub gap: f32,
    /// What the gap's rate may be over-estimated by: the delay's drift and
    /// the noise.
    pub rate: f32,
}

/// The least a with X + cq a >= 0 and (V + cv a >= 0 or
/// (V + cv a)^2 <= K (X + bonus + cq a)): where the gap, X + cq a after the
/// period, can still stop at its rate V + cv a braking at K / 2, with
/// `bonus` (at least 0) more room to stop in (rule S11: the distance a
/// retreating neighbour needs to stop). The set of such a is
/// [a, infinity) (the condition grows with a); `None` when the command has
/// no grip (cq or cv not positive) or the result is not finite.
fn solve(big_x: f32, bonus: f32, big_v: f32, cq: f32, cv: f32, k: f32) -> Option<f32> {
    if !(cq > 0.0 && cv > 0.0 && k > 0.0 && big_x.is_finite() && big_v.is_finite() && bonus >= 0.0) {
        return None;
    }
    // Where the gap reaches 0, and where its rate does.
    let at_gap = -big_x / cq;
    let at_rate = -big_v / cv;
    let a = if at_gap >= at_rate {
        at_gap
    } else {
        // The smaller root of cv^2 a^2 + (2 V cv - K cq) a + V^2 - K Xb = 0
        // (Xb = X + bonus), which lies in (-Xb / cq, at_rate); its
        // discriminant is K (K cq^2 + 4 cv (cv Xb - V cq)).
        let xb = big_x + bonus;
        let b = 2.0 * big_v * cv - k * cq;
        let c = big_v * big_v - k * xb;
        let disc = k * (k * cq * cq + 4.0 * cv * (cv * xb - big_v * cq));
        let root = sqrt(disc.max(0.0));
        let r = if b >= 0.0 { (-b - root) / (2.0 * cv * cv) } else { 2.0 * c / (root - b) };
        // Within its bracket (rounding aside); max and min, not clamp,
        // whose bounds may not cross.
        r.max(at_gap).min(at_rate)
    };
    a.is_finite().then_some(a)
}

/// The braking-distance barrier of rule S5 for a gap x (beyond every
/// margin) closing at rate v, without lag: the least relative command a,
/// held over the next period, after which the pair can still stop,
/// braking at A from the next sample, without the gap falling below 0:
/// the least a with X + cq a >= 0 and (V + cv a >= 0 or
/// (V + cv a)^2 <= K (X + cq a)), X = x + dt v, V = v, K = 2 beta A.
pub fn least_command(x: f32, v: f32, motion: &Motion, braking: f32) -> Option<f32> {
    solve(x + motion.dt * v, 0.0, v, motion.cq, motion.cv, 2.0 * motion.beta * braking)
}

/// Rule S5 with the lag of S9, for a gap x closing at rate v whose applied
/// relative acceleration at the period's start is a0: after the period the
/// gap is x + dt v + cq a + kq a0, its rate v + cv a + kv a0 and its applied
/// acceleration a1 = e a0 + (1 - e) a; braking from there loses
/// max(0, A - a1) lag_tail of rate before it takes hold, so the braking set
/// is taken at the rate less that. Below a1 = A the loss is affine in a
/// (the command's grip grows to cv + (1 - e) lag_tail); above it there is
/// none. The least a of the two pieces, which join at a1 = A. `bonus`: more
/// room to stop in than the gap (rule S11; 0 elsewhere).
pub fn least_command_lagged(
    x: f32,
    v: f32,
    a0: f32,
    bonus: f32,
    motion: &Motion,
    braking: f32,
) -> Option<f32> {
    let k = 2.0 * motion.beta * braking;
    let big_x = x + motion.dt * v + motion.kq * a0;
    let v1 = v + motion.kv * a0;
    let (e, blend, tail) = (motion.keep, motion.blend, motion.lag_tail);
    if tail <= 0.0 || blend <= 0.0 {
        return solve(big_x, bonus, v1, motion.cq, motion.cv, k);
    }
    let lagged = solve(big_x, bonus, v1 - (braking - e * a0) * tail, motion.cq, motion.cv + blend * tail, k)?;
    // The command at which a1 = A.
    let switch = (braking - e * a0) / blend;
    if lagged <= switch {
        return Some(lagged);
    }
    let plain = solve(big_x, bonus, v1, motion.cq, motion.cv, k)?;
    Some(plain.max(switch))
}

impl PairMargins {
    /// The margins for a pair sharing braking `braking` against unknown
    /// relative accelerations up to `unknown` (of which `drift` over the
    /// delay's prediction: less where the robot predicts its own state from
    /// its own commands, [`Recall`]), sensed through `world`'s
    /// disturbances with relative sensing errors of `noise_scale` noise
    /// draws (1: the neighbour's or obstacle's sensed position alone).
    pub fn new(
        motion: &Motion,
        world: &World,
        braking: f32,
        unknown: f32,
        drift: f32,
        noise_scale: f32,
    ) -> Self {
        let d = &world.disturbance;
        let delay = d.delay;
        let horizon = delay as f32 * world.dt;
        let (drift_q, drift_v) = motion.drift(delay);
        let noise_q = noise_scale * NOISE_SIGMAS * d.position_noise;
        let noise_v = noise_scale * NOISE_SIGMAS * d.velocity_noise;
        // S6: a gap whose second derivative stays within M dips at most
        // M dt^2 / 8 below the lower of its two samples.
        let dip = if motion.continuous { unknown * world.dt * world.dt * 0.125 } else { 0.0 };
        // S8: a velocity error shifts the prediction by horizon times it.
        let gap = dip + drift * drift_q + noise_q + horizon * noise_v;
        let rate = drift * drift_v + noise_v;
        Self { braking, unknown, gap, rate }
    }

    /// The least relative command along the normal for a gap `gap` (beyond
    /// the safe distance) closing at rate `rate`, as predicted from the
    /// sensed states: [`least_command_lagged`] on the margins' worst case,
    /// the applied relative acceleration at the period's start at least
    /// `a0` (S9), with `bonus` more room to stop in (S11).
    pub fn least_command(&self, gap: f32, rate: f32, a0: f32, bonus: f32, motion: &Motion) -> Option<f32> {
        least_command_lagged(gap - self.gap, rate - self.rate, a0, bonus, motion, self.braking)
    }
}

/// A filter's sampled world, derived once: the motion and the margins of
/// each kind of pair for a robot of acceleration limit `max_accel`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampled {
    motion: Motion,
    world: World,
    max_accel: f32,
    speed_limited: bool,
    /// The robots' speed limit, if any.
    max_speed: Option<f32>,
}

/// The most periods of its own commands a robot keeps ([`Recall`]); under
/// a longer delay it predicts its own state as it predicts a neighbour's.
pub const RECALL: usize = 8;

/// What a robot remembers of its own commands (rules S7 and S9): the last
/// `delay` of them, the acceleration its actuators applied when the oldest
/// began and the one they apply now, each followed through the lag as the
/// robot's own model has it (rule R2). Memory of a fixed size, kept by the
/// robot from period to period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recall<const D: usize> {
    commands: [Vector<D>; RECALL],
    /// Commands kept (at most the delay, and [`RECALL`]).
    len: usize,
    /// Where the oldest is.
    head: usize,
    applied_then: Vector<D>,
    applied_now: Vector<D>,
    /// Periods commanded since the robot started (wrapping).
    periods: u32,
}

impl<const D: usize> Default for Recall<D> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const D: usize> Recall<D> {
    /// A robot at rest that has issued no command (its actuators apply none).
    pub fn new() -> Self {
        Self {
            commands: [Vector::<D>::zeros(); RECALL],
            len: 0,
            head: 0,
            applied_then: Vector::<D>::zeros(),
            applied_now: Vector::<D>::zeros(),
            periods: 0,
        }
    }

    /// Records the command `u` the robot applies over the coming period.
    pub fn remember(&mut self, u: &Vector<D>, world: &Sampled) {
        let (e, blend) = (world.motion.keep, world.motion.blend);
        let lag = |a: &Vector<D>, u: &Vector<D>| a * e + u * blend;
        self.applied_now = lag(&self.applied_now, u);
        self.periods = self.periods.wrapping_add(1);
        let delay = world.world.disturbance.delay as usize;
        if delay == 0 || delay > RECALL {
            self.applied_then = self.applied_now;
            return;
        }
        if self.len == delay {
            // The oldest leaves: the applied acceleration then moves past it.
            let oldest = self.commands[self.head];
            self.applied_then = lag(&self.applied_then, &oldest);
            self.head = (self.head + 1) % RECALL;
            self.len -= 1;
        }
        self.commands[(self.head + self.len) % RECALL] = *u;
        self.len += 1;
    }

    /// The acceleration the robot's actuators apply now.
    pub const fn applied(&self) -> &Vector<D> {
        &self.applied_now
    }

    /// How many periods the robot has commanded since it started (wrapping):
    /// robots that start together count alike (rule S14's lead).
    pub const fn periods(&self) -> u32 {
        self.periods
    }

    /// The robot's own state now, predicted from the state it sensed of
    /// itself `delay` periods ago through the commands it issued since (the
    /// world's update rule, rule S7); `None` until it has issued `delay`
    /// commands, or where it keeps too few. With it, the largest speed the
    /// prediction passes through (at the periods' ends, and over each
    /// period's displacement): where it is within the robot's speed limit,
    /// the limit cut no command short and the prediction is exact.
    fn predict(&self, q: &Vector<D>, p: &Vector<D>, world: &Sampled) -> Option<(Vector<D>, Vector<D>, f32)> {
        let delay = world.world.disturbance.delay as usize;
        if delay > RECALL || self.len != delay {
            return None;
        }
        let m = &world.motion;
        let (mut q, mut p, mut a) = (*q, *p, self.applied_then);
        let mut fastest = p.norm_squared();
        for k in 0..self.len {
            let u = &self.commands[(self.head + k) % RECALL];
            let step = p * m.dt + u * m.cq + a * m.kq;
            q += step;
            p += u * m.cv + a * m.kv;
            a = a * m.keep + u * m.blend;
            fastest = fastest.max(p.norm_squared()).max(step.norm_squared() / (m.dt * m.dt));
        }
        Some((q, p, sqrt(fastest)))
    }
}

/// The margins a filter applies in one dimension: both kinds of pair and
/// the prediction horizon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margins {
    /// Robot and neighbour: braking 2 brake each side's half, unknown
    /// relative accelerations up to 2 max-accel, both sensed states late
    /// and the neighbour's noisy (sharing; alone, S11: braking brake less
    /// the neighbour's bound, unknown accelerations up to max-accel and it).
    pub neighbour: PairMargins,
    /// The most a neighbour accelerates towards the robot: max-accel where
    /// it shares the constraint, else [`Cooperation::Alone`]'s bound.
    pub neighbour_accel: f32,
    /// Whether the robot takes the whole of each neighbour's constraint (S11).
    pub alone: bool,
    /// Robot and a static obstacle: braking brake, unknown accelerations up
    /// to max-accel, the obstacle's sensed position noisy.
    pub obstacle: PairMargins,
    /// How far ahead the sensed states are predicted: delay x dt.
    pub horizon: f32,
    /// The braking the robot can count on in every direction (rule S3).
    pub brake: f32,
    /// The robot's acceleration limit.
    pub max_accel: f32,
    /// Whether the robot's own state is predicted to now (its neighbours'
    /// states are then predicted the delay ahead alone).
    pub predicted: bool,
    /// Whether the robot predicts its own state exactly (predicted, and no
    /// speed limit to cut its commands short).
    pub own_known: bool,
    /// How far ahead the robot's own sensed state is predicted at constant
    /// velocity: the delay's horizon, or 0 where it is predicted to now.
    pub own_ahead: f32,
    /// The largest speed the robot's prediction of its own state passed
    /// through (infinite where it is not predicted): within its speed
    /// limit, the prediction is exact (rule S14).
    pub fastest: f32,
}

impl Sampled {
    /// The sampled world of a robot with acceleration limit `max_accel` and
    /// actuator lag `lag` in `world`.
    pub fn new(world: World, max_accel: f32, lag: Option<f32>, max_speed: Option<f32>) -> Self {
        let speed_limited = max_speed.is_some();
        Self { motion: Motion::of(world.dt, world.update, lag), world, max_accel, speed_limited, max_speed }
    }

    /// The world it was derived for.
    pub const fn world(&self) -> &World {
        &self.world
    }

    /// The motion over one period.
    pub const fn motion(&self) -> &Motion {
        &self.motion
    }

    /// The robots' speed limit, if any.
    pub const fn max_speed(&self) -> Option<f32> {
        self.max_speed
    }

    /// The margins for a robot that can brake at `brake` in every
    /// direction; `own_known`: it predicts its own state exactly from its
    /// commands (no speed limit to cut them short), so only the
    /// neighbour's accelerations drift from the prediction.
    pub fn margins(&self, brake: f32, own_known: bool) -> Margins {
        self.margins_aged(brake, own_known, 0)
    }

    /// `margins` for a neighbour last heard `age` periods ago (rule S13):
    /// its state predicted over the delay and the age together, the robot's
    /// own as before.
    pub fn aged(&self, margins: &Margins, age: u32) -> Margins {
        Margins {
            predicted: margins.predicted,
            own_ahead: margins.own_ahead,
            fastest: margins.fastest,
            ..self.margins_aged(margins.brake, margins.own_known, age)
        }
    }

    fn margins_aged(&self, brake: f32, own_known: bool, age: u32) -> Margins {
        let (m, own_world, a) = (&self.motion, &self.world, self.max_accel);
        let d = own_world.disturbance;
        let w = &World { disturbance: Disturbance { delay: d.delay.saturating_add(age), ..d }, ..*own_world };
        let own_drift = if own_known { 0.0 } else { a };
        let toward = w.cooperation.neighbour_accel(a);
        let (alone, braking) = match w.cooperation {
            Cooperation::Shared | Cooperation::Braking | Cooperation::BrakingWithAccelerations => {
                (false, 2.0 * brake)
            }
            // S11: braking alone against the neighbour's pull (at least 0:
            // past it no gap is brakeable, and the pair pushes apart).
            Cooperation::Alone { .. } => (true, (brake - toward).max(0.0)),
        };
        // The neighbour's drift over the delay and the age, the robot's own
        // over the delay alone (its state is as old as the delay).
        let mut neighbour = PairMargins::new(m, w, braking, a + toward, toward, 1.0);
        let (own_q, own_v) = m.drift(d.delay);
        neighbour.gap += own_drift * own_q;
        neighbour.rate += own_drift * own_v;
        Margins {
            neighbour,
            neighbour_accel: toward,
            alone,
            obstacle: PairMargins::new(m, own_world, brake, a, own_drift, 1.0),
            horizon: w.disturbance.delay as f32 * w.dt,
            brake,
            max_accel: a,
            predicted: false,
            own_known,
            own_ahead: d.delay as f32 * w.dt,
            fastest: f32::INFINITY,
        }
    }

    /// The margins and the robot's own state for this period: predicted
    /// from `recall` where it can (rule S7), with the applied acceleration
    /// it knows (rule S9).
    pub fn own_state<const D: usize>(
        &self,
        brake: f32,
        q: &Vector<D>,
        p: &Vector<D>,
        recall: Option<&Recall<D>>,
    ) -> (Margins, Vector<D>, Vector<D>, Option<Vector<D>>) {
        let predicted = recall.and_then(|r| r.predict(q, p, self));
        let mut margins = self.margins(brake, predicted.is_some() && !self.speed_limited);
        margins.predicted = predicted.is_some();
        if let Some((_, _, fastest)) = predicted {
            margins.own_ahead = 0.0;
            margins.fastest = fastest;
        }
        let (q, p) = predicted.map_or((*q, *p), |(q, p, _)| (q, p));
        (margins, q, p, recall.map(|r| *r.applied()))
    }

    /// Rule S5 between robot i and neighbour j, on their states as sensed:
    /// the offset predicted at constant velocity, `own_ahead` for the robot
    /// and `horizon` for the neighbour, dq = q_i + own_ahead p_i - q_j -
    /// horizon p_j (`own_ahead` is `horizon`, or 0 where `own` is already
    /// predicted to now from the robot's commands; `horizon` is longer for
    /// a neighbour last heard periods ago, S13), gives the gap n . dq - Ds
    /// and its rate n . (p_i - p_j) along the normal n of the offset as
    /// sensed, from `sensed` (the robot's own position as it sensed it) to
    /// q_j: the normal both robots of a pair sense alike, so that their
    /// halves lie along one line (along any unit normal the gap bounds the
    /// distance from below); without `sensed` (a neighbour's state older
    /// than the robot's own, S13), the normal of dq; the
    /// applied relative acceleration is at least n . a_i less the
    /// neighbour's acceleration where the robot knows its own a_i
    /// (`applied`), else less max-accel too. Sharing, robot i takes half of
    /// the least relative command along n, n . u_i >= a / 2; alone (S11), a
    /// retreating neighbour is taken where it was sensed, the robot's own
    /// velocity is the gap's rate and the neighbour's least stopping
    /// distance is room to stop in, and n . u_i >= a + neighbour-accel;
    /// either at most the robot's braking (a pair beyond the design's reach
    /// pushes apart as hard as the polygon allows). `None` for a zero
    /// predicted offset.
    pub fn neighbour<const D: usize>(
        &self,
        margins: &Margins,
        sensed: Option<&Vector<D>>,
        own: (&Vector<D>, &Vector<D>),
        other: (&Vector<D>, &Vector<D>),
        applied: Option<&Vector<D>>,
        safe_distance: f32,
    ) -> Option<HalfSpace> {
        let dv = own.1 - other.1;
        let dq = own.0 + own.1 * margins.own_ahead - other.0 - other.1 * margins.horizon;
        let (_, _, n) = match sensed {
            Some(sensed) => unit_offset(&(sensed - other.0))?,
            None => unit_offset(&dq)?,
        };
        let d = n.dot(&dq);
        // S11: a retreating neighbour is taken where it was sensed (it moves
        // no nearer), the robot's own velocity as the gap's rate, and the
        // distance the neighbour needs to stop, braking within its limit
        // less its pull, as room to stop in beyond the gap.
        let toward = margins.neighbour_accel;
        let (retreat, bonus) = if margins.alone {
            let w = (-n.dot(other.1)).max(0.0);
            let sure = (w - margins.neighbour.rate).max(0.0);
            (w, sure * sure / (2.0 * (margins.max_accel - toward)))
        } else {
            (0.0, 0.0)
        };
        let gap = d - safe_distance - margins.horizon * retreat;
        let rate = n.dot(&dv) - retreat;
        // S9: the applied relative acceleration, the robot's own known.
        let a0 = applied.map_or(-margins.neighbour.unknown, |a| n.dot(a) - toward);
        let a = margins.neighbour.least_command(gap, rate, a0, bonus, &self.motion);
        let share = |a: f32| if margins.alone { a + toward } else { 0.5 * a };
        let need = a.map_or(margins.brake, |a| share(a).min(margins.brake));
        Some(HalfSpace { a: padded(&-n), b: -need })
    }

    /// Rule S12: the robot's speed kept one it can stop from within `sight`
    /// of what it senses, as the obstacle rule for a wall `sight` ahead,
    /// along its velocity, of the position it `sensed` itself at (what it
    /// could not sense then, a robot at rest or an obstacle, is no nearer;
    /// its own position now, `own`, is predicted as for any obstacle);
    /// `None` at rest, or where the world keeps no sight.
    pub fn sight<const D: usize>(
        &self,
        margins: &Margins,
        sensed: &Vector<D>,
        own: (&Vector<D>, &Vector<D>),
        applied: Option<&Vector<D>>,
        safe_distance: f32,
    ) -> Option<HalfSpace> {
        let sight = self.world.sight?;
        let (_, _, ahead) = unit_offset(own.1)?;
        let wall = sensed + ahead * sight;
        self.obstacle(margins, sensed, own, &wall, applied, safe_distance)
    }

    /// Rule S5 between the robot and a convex static obstacle it senses as
    /// the beta-agent at `surface` from its `sensed` position: along
    /// n = (q_sensed - qhat) / ||q_sensed - qhat|| (the obstacle lies beyond
    /// the tangent plane there, so the gap along n bounds the distance from
    /// below), the robot's own position now (`own`, predicted from its
    /// commands, or `horizon` ahead at constant velocity) gives the gap
    /// n . (q - qhat) - Ds and its rate n . p; the applied acceleration is
    /// n . a_i where the robot knows it, else -max-accel; the robot takes
    /// the whole least command, n . u_i >= a, at most its braking.
    pub fn obstacle<const D: usize>(
        &self,
        margins: &Margins,
        sensed: &Vector<D>,
        own: (&Vector<D>, &Vector<D>),
        surface: &Vector<D>,
        applied: Option<&Vector<D>>,
        safe_distance: f32,
    ) -> Option<HalfSpace> {
        let (_, _, n) = unit_offset(&(sensed - surface))?;
        let rate = n.dot(own.1);
        let ahead = margins.own_ahead * rate;
        let gap = n.dot(&(own.0 - surface)) + ahead - safe_distance;
        let a0 = applied.map_or(-margins.obstacle.unknown, |a| n.dot(a));
        let a = margins.obstacle.least_command(gap, rate, a0, 0.0, &self.motion);
        let need = a.map_or(margins.brake, |a| a.min(margins.brake));
        Some(HalfSpace { a: padded(&-n), b: -need })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_predicts_its_own_state_from_its_commands() {
        use flocktune_shared::conditions::UpdateRule;
        for (update, lag) in [
            (UpdateRule::Exact, None),
            (UpdateRule::Exact, Some(0.05)),
            (UpdateRule::Paper, Some(0.1)),
            (UpdateRule::Symplectic(4), None),
        ] {
            let delay = 3;
            let world = World {
                dt: 0.02,
                update,
                disturbance: Disturbance { delay, ..Disturbance::NONE },
                cooperation: Cooperation::Shared,
                sight: None,
            };
            let sampled = Sampled::new(world, 100.0, lag, None);
            let m = sampled.motion;
            let mut recall = Recall::<2>::new();
            // The truth, by the same per-period gains.
            let mut states = [(Vector::<2>::new(1.0, 2.0), Vector::<2>::new(3.0, -1.0))].to_vec();
            let mut a = Vector::<2>::zeros();
            for k in 0..12 {
                let u = Vector::<2>::new(50.0 * (k as f32).cos(), -40.0 + 7.0 * k as f32);
                if k >= delay as usize {
                    let (q0, p0) = states[k - delay as usize];
                    let (q, p, _) = recall.predict(&q0, &p0, &sampled).unwrap();
                    let (tq, tp) = states[k];
                    assert!(
                        (q - tq).norm() < 1e-4 && (p - tp).norm() < 1e-3,
                        "{update:?} {lag:?} step {k}: {q} {p} vs {tq} {tp}"
                    );
                }
                let (q, p) = *states.last().unwrap();
                let q1 = q + p * m.dt + u * m.cq + a * m.kq;
                let p1 = p + u * m.cv + a * m.kv;
                a = a * m.keep + u * m.blend;
                states.push((q1, p1));
                recall.remember(&u, &sampled);
                assert!((recall.applied() - a).norm() < 1e-3);
            }
        }
    }

    #[test]
    fn exp_neg_is_exp() {
        for x in [0.0f32, 1e-6, 0.01, 0.125, 0.4, 1.0, 2.5, 10.0, 50.0] {
            let want = (-f64::from(x)).exp() as f32;
            let got = exp_neg(x);
            assert!((got - want).abs() <= 1e-5 * want, "{x}: {got} vs {want}");
        }
        assert_eq!(exp_neg(100.0), 0.0);
    }
}
