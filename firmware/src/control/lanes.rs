//! Equation (4) for several robots at once: [`Lanes`], `L` single-precision
//! values computed together, and [`ControllerLanes`], `L` robots'
//! controllers whose sums over neighbours and beta-agents are taken on lanes.
//!
//! IEEE-754 single-precision addition, subtraction, multiplication,
//! division and comparison give in every SIMD lane the bits they give in a
//! scalar register, and micromath's estimates ([`crate::control::math`]) are
//! integer and float arithmetic that can be written lane by lane with the
//! same operations in the same order. So the equations of
//! [`crate::control::blocks`] and [`crate::control::action`], written once
//! over [`Real`], give in each lane of [`Lanes`] exactly what the robot's
//! `f32` code gives: branches become [`Real::choose`], which computes both
//! sides and keeps each lane's own; robots with fewer neighbours are masked.
//! Nothing here contracts a multiplication and an addition into one fused
//! operation (Rust never does unless asked), which would round differently.
//!
//! The layout is nalgebra's "array of structures of arrays" (simba's
//! `SimdRealField`, <https://docs.rs/simba>): one lane per robot, each
//! vector component an array of lanes. The robot itself never uses lanes;
//! the host simulator steps its robots `L` at a time with them, and the
//! tests hold them to the scalar controller bit for bit.

use crate::control::action::{AlphaAction, BetaAction, Weights};
use crate::control::controller::{equation_4, settle, Control, Controller, Status, Sums};
use crate::control::math::{refine_inv_sqrt, Real};
use crate::{AgentState, ControlLaw, Vector};
use core::ops::{Add, BitAnd, Div, Mul, Neg, Sub};

/// `L` values of `f32` computed together, lane `k` exactly as `f32`
/// computes it (micromath's square root and cosine included).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes<const L: usize>(pub [f32; L]);

/// One comparison's outcome per lane: all ones where it holds, zero where
/// not (the form a SIMD comparison leaves and a bitwise select reads).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LaneMask<const L: usize>([u32; L]);

impl<const L: usize> LaneMask<L> {
    /// The mask holding in the lanes where `flags` is true.
    #[inline]
    pub fn from_flags(flags: [bool; L]) -> Self {
        Self(flags.map(|f| if f { u32::MAX } else { 0 }))
    }

    /// Whether it holds, lane by lane.
    #[inline]
    pub fn flags(self) -> [bool; L] {
        self.0.map(|m| m != 0)
    }
}

impl<const L: usize> BitAnd for LaneMask<L> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        Self(core::array::from_fn(|k| self.0[k] & other.0[k]))
    }
}

impl<const L: usize> Lanes<L> {
    /// `x` in every lane.
    #[inline(always)]
    pub const fn splat(x: f32) -> Self {
        Self([x; L])
    }

    /// `f` applied to each pair of lanes.
    #[inline(always)]
    fn zip(self, other: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        Self(core::array::from_fn(|k| f(self.0[k], other.0[k])))
    }

    /// `f` compared on each pair of lanes.
    #[inline(always)]
    fn compare(self, other: Self, f: impl Fn(f32, f32) -> bool) -> LaneMask<L> {
        LaneMask(core::array::from_fn(|k| if f(self.0[k], other.0[k]) { u32::MAX } else { 0 }))
    }

    /// `then`'s lane where `mask` holds, `otherwise`'s where not (bitwise).
    #[inline(always)]
    pub fn select(mask: LaneMask<L>, then: Self, otherwise: Self) -> Self {
        Self(core::array::from_fn(|k| {
            f32::from_bits((then.0[k].to_bits() & mask.0[k]) | (otherwise.0[k].to_bits() & !mask.0[k]))
        }))
    }

    /// `self == other`, lane by lane.
    #[inline(always)]
    fn equal(self, other: Self) -> LaneMask<L> {
        self.compare(other, |a, b| a == b)
    }

    /// `(x as i32) as f32` in each lane, in float arithmetic only (SSE2 has
    /// no saturating conversion, and the compiler would take the lanes one
    /// at a time): rounded to an integer by adding and removing 2^23 with
    /// x's sign, then moved towards zero where that rounded away; x itself
    /// from 2^23 on (already an integer); ±2^31 beyond i32's range, as the
    /// saturating cast gives; 0 for NaN.
    #[inline(always)]
    fn through_i32(self) -> Self {
        const SIGN: u32 = 0x8000_0000;
        let with_sign = |magnitude: f32| {
            Self(core::array::from_fn(|k| f32::from_bits((self.0[k].to_bits() & SIGN) | magnitude.to_bits())))
        };
        let magnitude = self.abs();
        let shift = with_sign(8_388_608.0);
        let rounded = (self + shift) - shift;
        let toward_zero = Self::select(rounded.abs().gt(magnitude), rounded - with_sign(1.0), rounded);
        let integral = Self::select(magnitude.ge(Self::splat(8_388_608.0)), self, toward_zero);
        let limit = Self::splat(2_147_483_648.0);
        let saturated = Self::select(self.ge(limit), limit, Self::select(self.lt(-limit), -limit, integral));
        // NaN: not equal to itself.
        Self::select(self.equal(self), saturated, Self::ZERO)
    }
}

/// A lane-by-lane operator.
macro_rules! lane_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const L: usize> $trait for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                self.zip(other, |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self(core::array::from_fn(|k| -self.0[k]))
    }
}

impl<const L: usize> Real for Lanes<L> {
    type Mask = LaneMask<L>;
    const ZERO: Self = Self::splat(0.0);
    const ONE: Self = Self::splat(1.0);
    const HALF: Self = Self::splat(0.5);
    const PI: Self = Self::splat(core::f32::consts::PI);

    /// [`crate::control::math::sqrt`] in each lane: 0 for 0, x / sqrt(x) else.
    #[inline(always)]
    fn sqrt(self) -> Self {
        Self::select(self.equal(Self::ZERO), Self::ZERO, self * self.inv_sqrt())
    }

    /// [`crate::control::math::inv_sqrt`] in each lane: micromath's
    /// estimate (its integer subtraction, wrapping where a lane's input is
    /// negative and the result is not kept) and the same three Newton steps.
    #[inline(always)]
    fn inv_sqrt(self) -> Self {
        let x = self;
        // micromath's estimate, lane by lane.
        let estimate = Self(core::array::from_fn(|k| {
            f32::from_bits(0x5f37_5a86u32.wrapping_sub(x.0[k].to_bits() >> 1))
        }));
        let y = refine_inv_sqrt(x, estimate);
        Self::select(
            x.gt(Self::ZERO),
            y,
            Self::select(x.equal(Self::ZERO), Self::splat(f32::INFINITY), Self::splat(f32::NAN)),
        )
    }

    /// [`crate::control::math::cos`] in each lane: micromath's parabolic
    /// approximation, its floor as a truncation corrected below zero.
    #[inline(always)]
    fn cos(self) -> Self {
        let quarter = Self::splat(0.25);
        let x = self * Self::splat(core::f32::consts::FRAC_1_PI / 2.0);
        let v = x + quarter;
        // micromath's floor: (v as i32) as f32, less one where that is above v.
        let truncated = v.through_i32();
        let floor = Self::select(v.lt(truncated), truncated - Self::ONE, truncated);
        let x = x - (quarter + floor);
        let x = x * (Self::splat(16.0) * (x.abs() - Self::HALF));
        x + Self::splat(0.225) * x * (x.abs() - Self::ONE)
    }

    #[inline(always)]
    fn abs(self) -> Self {
        Self(core::array::from_fn(|k| f32::abs(self.0[k])))
    }

    #[inline(always)]
    fn from_f32(x: f32) -> Self {
        Self::splat(x)
    }

    #[inline(always)]
    fn lt(self, other: Self) -> LaneMask<L> {
        self.compare(other, |a, b| a < b)
    }

    #[inline(always)]
    fn le(self, other: Self) -> LaneMask<L> {
        self.compare(other, |a, b| a <= b)
    }

    #[inline(always)]
    fn gt(self, other: Self) -> LaneMask<L> {
        self.compare(other, |a, b| a > b)
    }

    #[inline(always)]
    fn ge(self, other: Self) -> LaneMask<L> {
        self.compare(other, |a, b| a >= b)
    }

    #[inline(always)]
    fn both(first: LaneMask<L>, second: impl FnOnce() -> LaneMask<L>) -> LaneMask<L> {
        first & second()
    }

    #[inline(always)]
    fn choose(mask: LaneMask<L>, then: impl FnOnce() -> Self, otherwise: impl FnOnce() -> Self) -> Self {
        Self::select(mask, then(), otherwise())
    }
}

/// A vector of the robot's space for `L` robots: one array of lanes per
/// component.
pub type LaneVector<const D: usize, const L: usize> = [Lanes<L>; D];

/// One of equation (4)'s sums for `L` robots, kept where `mask` holds:
/// `sum + (x_j - x_i) * weight` per component, as the scalar
/// `sum += (x_j - x_i) * weight` computes it.
#[inline(always)]
fn accumulate<const D: usize, const L: usize>(
    sum: &mut LaneVector<D, L>,
    mask: LaneMask<L>,
    other: &LaneVector<D, L>,
    own: &LaneVector<D, L>,
    weight: Lanes<L>,
) {
    for c in 0..D {
        sum[c] = Lanes::select(mask, sum[c] + (other[c] - own[c]) * weight, sum[c]);
    }
}

/// What one rank of `L` robots' sensed items contributes: positions,
/// velocities and squared distances gathered lane by lane.
struct Gathered<const D: usize, const L: usize> {
    q: LaneVector<D, L>,
    p: LaneVector<D, L>,
    dist2: Lanes<L>,
    present: [bool; L],
}

impl<const D: usize, const L: usize> Gathered<D, L> {
    /// Nothing gathered yet: every lane absent.
    #[inline(always)]
    fn empty() -> Self {
        Self { q: [Lanes::ZERO; D], p: [Lanes::ZERO; D], dist2: Lanes::ZERO, present: [false; L] }
    }

    /// Puts one item in lane `k`.
    #[inline(always)]
    fn put(&mut self, k: usize, q: &Vector<D>, p: &Vector<D>, dist2: f32) {
        for c in 0..D {
            self.q[c].0[k] = q[c];
            self.p[c].0[k] = p[c];
        }
        self.dist2.0[k] = dist2;
        self.present[k] = true;
    }
}

impl<const D: usize, const N: usize, const K: usize> Controller<D, N, K> {
    /// [`Controller::out_of_range`] for `L` robots at once, at positions
    /// `q` (one array of lanes per component): each lane's flag is the one
    /// the scalar test gives, ||q - q_i||^2 summed in its order.
    #[inline]
    pub fn out_of_range_lanes<const L: usize>(&self, q: &LaneVector<D, L>) -> [bool; L] {
        let own = &self.own().q;
        let mut sum = Lanes::ZERO;
        for (c, qc) in q.iter().enumerate() {
            let d = *qc - Lanes::splat(own[c]);
            // nalgebra's norm_squared: 0 + (d0 d0 + d1 d1 [+ d2 d2]).
            sum = if c == 0 { d * d } else { sum + d * d };
        }
        (Lanes::ZERO + sum).ge(Lanes::splat(self.law().r2)).flags()
    }
}

/// Two of equation (4)'s sums for `L` robots, rank by rank, nearest first
/// in every lane (each robot's sum in its own order, as alone): `next(k)`
/// gives lane k's next item (position, velocity, squared distance),
/// `weigh` its [`Weights`]; lanes not `active`, or out of items, are masked.
#[inline(always)]
fn sum_by_rank<const D: usize, const L: usize>(
    active: &[bool; L],
    mut next: impl FnMut(usize) -> Option<(Vector<D>, Vector<D>, f32)>,
    weigh: impl Fn(Lanes<L>) -> Weights<Lanes<L>>,
    own: (&LaneVector<D, L>, &LaneVector<D, L>),
    sums: (&mut LaneVector<D, L>, &mut LaneVector<D, L>),
) {
    loop {
        let mut rank = Gathered::<D, L>::empty();
        for (k, _) in active.iter().enumerate().filter(|(_, &a)| a) {
            if let Some((q, p, dist2)) = next(k) {
                rank.put(k, &q, &p, dist2);
            }
        }
        if !rank.present.contains(&true) {
            return;
        }
        let mask = LaneMask::from_flags(rank.present);
        let w = weigh(rank.dist2);
        accumulate(sums.0, mask, &rank.q, own.0, w.gradient);
        accumulate(sums.1, mask, &rank.p, own.1, w.adjacency);
    }
}

/// `L` robots' controllers under one control law, whose equation (4) is
/// computed for all of them at once on [`Lanes`].
///
/// Each robot is fed as a [`Controller`] is (`begin`, `sense_*`, through
/// [`ControllerLanes::robot`]); [`ControllerLanes::control`] then gives
/// each robot exactly the [`Control`] its own [`Controller::control`]
/// would give, bit for bit, statuses and counts included.
///
/// ```
/// use flocktune_firmware::control::lanes::ControllerLanes;
/// use flocktune_firmware::{AgentState, Control, ControlLaw, TargetTerm, Vector};
/// use flocktune_shared::{FlockParams, Gains};
/// let law = ControlLaw::new(
///     FlockParams::PAPER.validate().unwrap(),
///     Gains::paper(20).unwrap().validate().unwrap(),
///     TargetTerm::Linear,
/// );
/// let mut lanes: ControllerLanes<2, 8, 2, 4> = ControllerLanes::new(law);
/// let at = |x: f32| AgentState { q: Vector::<2>::new(x, 0.0), p: Vector::<2>::zeros() };
/// for k in 0..3 {
///     let robot = lanes.robot(k).unwrap();
///     robot.begin(at(k as f32));
///     robot.sense_neighbour(at(k as f32 + 6.5));
/// }
/// let targets = [at(1.0); 3];
/// let mut out = [Control { u: Vector::<2>::zeros(), ..lanes.robot(0).unwrap().control(&at(1.0)) }; 3];
/// assert_eq!(lanes.control(&targets, &mut out), 3);
/// for k in 0..3 {
///     assert_eq!(out[k], lanes.robot(k).unwrap().control(&targets[k]));
/// }
/// ```
#[derive(Clone, Debug)]
pub struct ControllerLanes<const D: usize, const N: usize, const K: usize, const L: usize> {
    robots: [Controller<D, N, K>; L],
}

impl<const D: usize, const N: usize, const K: usize, const L: usize> ControllerLanes<D, N, K, L> {
    /// `L` controllers with empty buffers running `law` (each lane then
    /// computes with its own robot's law, so a lane given another
    /// controller is still exact).
    pub fn new(law: ControlLaw) -> Self {
        Self { robots: core::array::from_fn(|_| Controller::new(law)) }
    }

    /// The controller of lane `lane` (none beyond `L`), to feed it this
    /// step's sensing or read what it kept.
    #[inline]
    pub fn robot(&mut self, lane: usize) -> Option<&mut Controller<D, N, K>> {
        self.robots.get_mut(lane)
    }

    /// u_i (equation 4) for the first `n` robots, `n` the least of `L`,
    /// `targets.len()` and `out.len()`: robot `k` given `targets[k]`, its
    /// output in `out[k]`, each exactly as [`Controller::control`] gives
    /// it. Returns `n`.
    #[inline(always)]
    pub fn control(&mut self, targets: &[AgentState<D>], out: &mut [Control<D>]) -> usize {
        let n = L.min(targets.len()).min(out.len());
        // Robots whose input is not finite output zero, as alone.
        let mut active = [false; L];
        for (k, flag) in active.iter_mut().enumerate().take(n) {
            *flag = self.robots[k].input_finite(&targets[k]);
        }
        let mut own_q = [Lanes::ZERO; D];
        let mut own_p = [Lanes::ZERO; D];
        for (k, robot) in self.robots.iter().enumerate().take(n) {
            for c in 0..D {
                own_q[c].0[k] = robot.own().q[c];
                own_p[c].0[k] = robot.own().p[c];
            }
        }
        // Each lane's constants its own robot's law's.
        let laws = self.robots.each_ref().map(Controller::law);
        let eps = Lanes(laws.map(|law| law.params.eps));
        let alpha = AlphaAction::joined(laws.map(ControlLaw::alpha), Lanes);
        let beta = BetaAction::joined(laws.map(ControlLaw::beta), Lanes);
        let mut gradient = [Lanes::ZERO; D];
        let mut consensus = [Lanes::ZERO; D];
        let mut repulsion = [Lanes::ZERO; D];
        let mut damping = [Lanes::ZERO; D];
        // Each robot's buffers ranked in this function's own loop (an array
        // map's closure may be compiled out of line, for narrower registers
        // than this function's); the map below then finds them ranked.
        for robot in self.robots.iter_mut().take(n) {
            let _ = robot.sensed();
        }
        let mut sensed = self.robots.each_mut().map(|r| r.sensed());
        let own = (&own_q, &own_p);
        // Closures inlined always, as every step of the law: compiled out of
        // line they would take narrower registers than their caller's.
        sum_by_rank(
            &active,
            #[inline(always)]
            |k| sensed[k].0.next().map(|nb| (nb.q, nb.p, nb.dist2)),
            #[inline(always)]
            |d2| alpha.weights(d2, eps),
            own,
            (&mut gradient, &mut consensus),
        );
        sum_by_rank(
            &active,
            #[inline(always)]
            |k| sensed[k].1.next().map(|b| (b.q, b.p, b.dist2)),
            #[inline(always)]
            |d2| beta.weights(d2, eps),
            own,
            (&mut repulsion, &mut damping),
        );
        let lane = |v: &LaneVector<D, L>, k: usize| Vector::<D>::from_fn(|c, _| v[c].0[k]);
        for k in 0..n {
            let robot = &self.robots[k];
            out[k] = if active[k] {
                let sums = Sums {
                    gradient: lane(&gradient, k),
                    consensus: lane(&consensus, k),
                    repulsion: lane(&repulsion, k),
                    damping: lane(&damping, k),
                };
                let mut control = robot.zeroed(Status::Ok);
                let u = equation_4(robot.law(), robot.own(), sums, &targets[k]);
                settle(&mut control, u, robot.law().max_accel);
                control
            } else {
                robot.zeroed(Status::NonFiniteInput)
            };
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::math::{cos, inv_sqrt, sqrt};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Inputs that reach every branch: zeros of both signs, subnormals,
    /// the largest values, infinities, NaNs, and random bit patterns.
    fn samples(seed: u64, count: usize) -> impl Iterator<Item = f32> {
        let specials = [
            0.0,
            -0.0,
            f32::MIN_POSITIVE,
            f32::MIN_POSITIVE / 3.0,
            -f32::MIN_POSITIVE / 3.0,
            1.0,
            -1.0,
            f32::MAX,
            -f32::MAX,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
            2.147_483_5e9,
            -2.147_483_5e9,
            2_147_483_648.0,
            -2_147_483_648.0,
            2_147_483_520.0,
            8_388_608.0,
            8_388_607.5,
            -8_388_607.5,
            16_777_215.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            -0.7,
            0.75,
            -0.25,
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        specials.into_iter().chain((0..count).map(move |i| match i % 5 {
            0 => f32::from_bits(rng.gen()),
            1 => rng.gen_range(-10.0f32..10.0),
            // Halves and integers, where rounding and truncation part.
            2 => rng.gen_range(-20_000i32..20_000) as f32 * 0.5,
            3 => rng.gen_range(-1.7e7f32..1.7e7),
            _ => rng.gen_range(-3e9f32..3e9),
        }))
    }

    /// Each lane of `lanes(x)` has the bits of `scalar(x)`, x in eight
    /// lanes of differing inputs.
    fn same_bits(name: &str, scalar: impl Fn(f32) -> f32, lanes: impl Fn(Lanes<8>) -> Lanes<8>) {
        let mut xs = samples(7, 200_000).peekable();
        while xs.peek().is_some() {
            let chunk: heapless::Vec<f32, 8> = xs.by_ref().take(8).collect();
            let mut x = Lanes::splat(1.0);
            x.0[..chunk.len()].copy_from_slice(&chunk);
            let got = lanes(x);
            for (k, &v) in chunk.iter().enumerate() {
                let (a, b) = (got.0[k], scalar(v));
                // Every NaN is told apart by its bits as well.
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "{name}({v:e}) [{:#x}]: {a:e} against {b:e}",
                    v.to_bits()
                );
            }
        }
    }

    #[test]
    fn square_roots_and_cosine_are_the_scalar_ones_bit_for_bit() {
        same_bits("inv_sqrt", inv_sqrt, Real::inv_sqrt);
        same_bits("sqrt", sqrt, Real::sqrt);
        same_bits("cos", cos, Real::cos);
        same_bits("abs", f32::abs, Real::abs);
        same_bits("as i32 as f32", |x| (x as i32) as f32, Lanes::through_i32);
    }
}
