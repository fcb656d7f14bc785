//! What a robot senses in a disturbed world (`docs/robot-model.md`, rules
//! D1 to D3): Gaussian noise on every sensed position and velocity, lost
//! neighbour messages, and the delay's history of past states.
//!
//! Every draw is a pure function of the run's seed, the sensing robot, the
//! step, the sensed item (neighbour j, obstacle k or the target) and the
//! coordinate: a counter-based generator (SplitMix64's finaliser over the
//! combined counters), so a draw does not depend on the thread count, on
//! the order in which robots are sensed, or on which robots run on an MCU.

use super::target::WorldVector;
use flocktune_shared::robot::Disturbance;
use std::collections::VecDeque;

/// The kinds of draw; each its own stream.
#[derive(Clone, Copy)]
#[repr(u64)]
enum Stream {
    NeighbourPosition = 1,
    NeighbourVelocity = 2,
    Loss = 3,
    Obstacle = 4,
    TargetPosition = 5,
    TargetVelocity = 6,
}

/// SplitMix64's output function: a bijective 64-bit mix.
#[inline]
const fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The golden-ratio increment of SplitMix64.
const GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// A robot's sensing disturbances over a run, drawn from its seed.
#[derive(Clone, Copy, Debug)]
pub struct Sensing {
    model: Disturbance,
    key: u64,
}

impl Sensing {
    /// The disturbances `model` of a run with seed `seed`.
    pub fn new(model: Disturbance, seed: u64) -> Self {
        // A key apart from the layout's use of the seed.
        Self { model, key: mix(seed ^ 0x5345_4e53_494e_4721) }
    }

    /// The model.
    pub const fn model(&self) -> &Disturbance {
        &self.model
    }

    /// The counter of one (stream, robot, step, item): three rounds of the
    /// mix, one per counter pair.
    #[inline]
    fn counter(&self, stream: Stream, robot: usize, step: u32, item: usize) -> u64 {
        let h = mix(self.key ^ (stream as u64).wrapping_mul(GAMMA) ^ (robot as u64));
        let h = mix(h.wrapping_add(GAMMA) ^ u64::from(step));
        mix(h.wrapping_add(GAMMA) ^ (item as u64))
    }

    /// The `k`-th uniform draw in [0, 1) of a counter.
    #[inline]
    fn uniform_at(counter: u64, k: usize) -> f64 {
        let h = mix(counter.wrapping_add((k as u64 + 1).wrapping_mul(GAMMA)));
        // The top 53 bits as a fraction.
        (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform draw in [0, 1) for (stream, robot, step, item).
    #[inline]
    fn uniform(&self, stream: Stream, robot: usize, step: u32, item: usize) -> f64 {
        Self::uniform_at(self.counter(stream, robot, step, item), 0)
    }

    /// A vector of independent normals of standard deviation `sigma`
    /// (zero, and no draw, when `sigma` is 0): Box-Muller, both outputs of
    /// each pair of uniforms used.
    #[inline]
    fn noise<const D: usize>(
        &self,
        sigma: f32,
        stream: Stream,
        robot: usize,
        step: u32,
        item: usize,
    ) -> WorldVector<D> {
        let mut v = WorldVector::<D>::zeros();
        if sigma == 0.0 {
            return v;
        }
        let s = f64::from(sigma);
        let counter = self.counter(stream, robot, step, item);
        for pair in 0..D.div_ceil(2) {
            let (u1, u2) = (Self::uniform_at(counter, 2 * pair), Self::uniform_at(counter, 2 * pair + 1));
            // 1 - u1 lies in (0, 1]: its logarithm is finite.
            let radius = s * (-2.0 * (1.0 - u1).ln()).sqrt();
            let (sin, cos) = (std::f64::consts::TAU * u2).sin_cos();
            v[2 * pair] = radius * cos;
            if 2 * pair + 1 < D {
                v[2 * pair + 1] = radius * sin;
            }
        }
        v
    }

    /// Whether robot `robot` loses neighbour `j`'s message at `step` (rule D2).
    #[inline]
    pub fn lost(&self, robot: usize, step: u32, j: usize) -> bool {
        self.model.loss > 0.0 && self.uniform(Stream::Loss, robot, step, j) < f64::from(self.model.loss)
    }

    /// Neighbour `j`'s position and velocity as robot `robot` senses them at `step` (rule D1).
    #[inline]
    pub fn neighbour<const D: usize>(
        &self,
        robot: usize,
        step: u32,
        j: usize,
        q: &WorldVector<D>,
        p: &WorldVector<D>,
    ) -> (WorldVector<D>, WorldVector<D>) {
        let m = &self.model;
        (
            q + self.noise::<D>(m.position_noise, Stream::NeighbourPosition, robot, step, j),
            p + self.noise::<D>(m.velocity_noise, Stream::NeighbourVelocity, robot, step, j),
        )
    }

    /// The offset robot `robot` sees obstacle `k` displaced by at `step` (rule D1).
    #[inline]
    pub fn obstacle<const D: usize>(&self, robot: usize, step: u32, k: usize) -> WorldVector<D> {
        self.noise::<D>(self.model.position_noise, Stream::Obstacle, robot, step, k)
    }

    /// The target's position and velocity as robot `robot` estimates them at `step` (rule D1).
    #[inline]
    pub fn target<const D: usize>(
        &self,
        robot: usize,
        step: u32,
        q: &WorldVector<D>,
        p: &WorldVector<D>,
    ) -> (WorldVector<D>, WorldVector<D>) {
        let m = &self.model;
        (
            q + self.noise::<D>(m.position_noise, Stream::TargetPosition, robot, step, 0),
            p + self.noise::<D>(m.velocity_noise, Stream::TargetVelocity, robot, step, 0),
        )
    }

    /// Whether any sensed value is perturbed (noise or loss).
    pub fn perturbs(&self) -> bool {
        self.model.position_noise > 0.0 || self.model.velocity_noise > 0.0 || self.model.loss > 0.0
    }

    /// How far beyond the sensing range a neighbour's true position may
    /// lie and still be sensed within it: six standard deviations of the
    /// position noise per coordinate (a draw beyond that, probability
    /// below 2e-9, may miss a neighbour the noise put just inside r).
    pub fn reach(&self) -> f64 {
        6.0 * f64::from(self.model.position_noise) * (3f64).sqrt()
    }
}

/// One flock state in a [`History`]: positions, velocities and the
/// accelerations the actuators applied.
type State<const D: usize> = (Vec<WorldVector<D>>, Vec<WorldVector<D>>, Vec<WorldVector<D>>);

/// The last `delay + 1` states of the flock, so the controllers can act on
/// what was sensed `delay` periods ago (rule D3).
#[derive(Clone, Debug)]
pub struct History<const D: usize> {
    delay: usize,
    states: VecDeque<State<D>>,
}

impl<const D: usize> History<D> {
    /// A history for `delay` periods, starting at the state (q, p, a).
    pub fn new(delay: u32, q: &[WorldVector<D>], p: &[WorldVector<D>], a: &[WorldVector<D>]) -> Self {
        let mut states = VecDeque::with_capacity(delay as usize + 1);
        states.push_back((q.to_vec(), p.to_vec(), a.to_vec()));
        Self { delay: delay as usize, states }
    }

    /// Records the state after a step, forgetting what is older than the delay.
    pub fn push(&mut self, q: &[WorldVector<D>], p: &[WorldVector<D>], a: &[WorldVector<D>]) {
        if self.states.len() > self.delay {
            if let Some((mut oq, mut op, mut oa)) = self.states.pop_front() {
                oq.copy_from_slice(q);
                op.copy_from_slice(p);
                oa.copy_from_slice(a);
                self.states.push_back((oq, op, oa));
                return;
            }
        }
        self.states.push_back((q.to_vec(), p.to_vec(), a.to_vec()));
    }

    /// The state `delay` periods ago (the start, before `delay` periods have passed).
    pub fn delayed(&self) -> (&[WorldVector<D>], &[WorldVector<D>], &[WorldVector<D>]) {
        // Never empty: `new` records the start.
        let (q, p, a) = &self.states[0];
        (q, p, a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_pure_functions_of_their_counters() {
        let s = Sensing::new(Disturbance { loss: 0.5, ..Disturbance::NONE }, 7);
        let a = s.uniform(Stream::Loss, 3, 10, 4);
        assert_eq!(a, s.uniform(Stream::Loss, 3, 10, 4));
        assert_ne!(a, s.uniform(Stream::Loss, 4, 10, 3));
        assert_ne!(a, s.uniform(Stream::Obstacle, 3, 10, 4));
        assert_ne!(a, Sensing::new(*s.model(), 8).uniform(Stream::Loss, 3, 10, 4));
        // About half the messages lost at p = 0.5, and none at p = 0.
        let lost = (0..10_000).filter(|&j| s.lost(1, 2, j)).count();
        assert!((4_800..5_200).contains(&lost), "{lost}");
        assert!(!(0..1000).any(|j| Sensing::new(Disturbance::NONE, 7).lost(1, 2, j)));
    }

    #[test]
    fn noise_has_the_model_s_spread() {
        let s = Sensing::new(Disturbance { position_noise: 0.05, ..Disturbance::NONE }, 1);
        let n = 20_000;
        let samples: Vec<f64> = (0..n / 2)
            .flat_map(|j| {
                let v = s.obstacle::<3>(0, 0, j);
                [v.x, v.z]
            })
            .collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let sd = (samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!(mean.abs() < 0.002, "{mean}");
        assert!((sd - 0.05).abs() < 0.002, "{sd}");
        // No velocity noise: velocities pass unchanged.
        let (q, p) = (WorldVector::<2>::new(1.0, 2.0), WorldVector::<2>::new(3.0, 4.0));
        let (sq, sp) = s.neighbour::<2>(0, 0, 1, &q, &p);
        assert_ne!(sq, q);
        assert_eq!(sp, p);
    }

    #[test]
    fn history_hands_back_the_state_delay_steps_ago() {
        let state = |x: f64| vec![WorldVector::<1>::new(x)];
        let mut h = History::new(2, &state(0.0), &state(0.0), &state(0.0));
        assert_eq!(h.delayed().0[0].x, 0.0);
        for k in 1..=5 {
            h.push(&state(f64::from(k)), &state(f64::from(k)), &state(-f64::from(k)));
            let (q, _, a) = h.delayed();
            assert_eq!((q[0].x, a[0].x), (f64::from((k - 2).max(0)), -f64::from((k - 2).max(0))));
        }
    }
}
