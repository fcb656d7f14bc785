//! Sensed neighbours (alpha-agents) and the deterministic nearest-first order.

use crate::control::buffer::Nearest;
use crate::Vector;
use core::cmp::Ordering;

/// A neighbour j as robot i senses it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour<const D: usize> {
    /// Position q_j.
    pub q: Vector<D>,
    /// Velocity p_j.
    pub p: Vector<D>,
    /// ||q_j - q_i||^2, the ranking key.
    pub dist2: f32,
}

/// Whether a controller keeps the accelerations neighbours sent (rule
/// S15): the `sent-accelerations` feature, which images leave out.
pub const KEEPS_SENT_ACCELERATIONS: bool = cfg!(feature = "sent-accelerations");

/// The accelerations neighbours sent with their states (rule S15), kept
/// beside a neighbour buffer by the index each neighbour holds in it, so
/// that the buffer's items stay their state and a distance, and a world
/// whose robots send nothing writes nothing here.
#[cfg(feature = "sent-accelerations")]
#[derive(Clone, Debug)]
pub(crate) struct SentAccelerations<const D: usize, const N: usize> {
    /// By buffer index; read only where `from` holds.
    values: [Vector<D>; N],
    /// Whether the neighbour at an index sent its acceleration; read only
    /// while `any`.
    from: [bool; N],
    /// Whether some neighbour sent one since [`SentAccelerations::clear`].
    any: bool,
}

#[cfg(feature = "sent-accelerations")]
impl<const D: usize, const N: usize> SentAccelerations<D, N> {
    /// None sent.
    pub(crate) const fn new() -> Self {
        Self { values: [crate::zero_vector(); N], from: [false; N], any: false }
    }

    /// Forgets every acceleration (a new step: the buffer is emptied).
    #[inline]
    pub(crate) fn clear(&mut self) {
        self.any = false;
    }

    /// Records what the neighbour now at index `at` sent.
    #[inline]
    pub(crate) fn record(&mut self, at: usize, sent: Option<Vector<D>>) {
        match sent {
            Some(a) => {
                if !self.any {
                    self.from = [false; N];
                    self.any = true;
                }
                if let (Some(v), Some(f)) = (self.values.get_mut(at), self.from.get_mut(at)) {
                    (*v, *f) = (a, true);
                }
            }
            None if self.any => {
                if let Some(f) = self.from.get_mut(at) {
                    *f = false;
                }
            }
            None => {}
        }
    }

    /// What the neighbour at index `at` sent, if it sent one.
    #[inline]
    pub(crate) fn get(&self, at: usize) -> Option<&Vector<D>> {
        if self.any && self.from.get(at).copied().unwrap_or(false) {
            self.values.get(at)
        } else {
            None
        }
    }
}

impl<const D: usize> Nearest for Neighbour<D> {
    fn cmp_nearest(&self, other: &Self) -> Ordering {
        cmp_state(self.dist2, &self.q, &self.p, other.dist2, &other.q, &other.p)
    }

    fn rank_key(&self) -> u32 {
        crate::control::buffer::total_order_key(self.dist2)
    }
}

/// Nearest first; equal distances are ordered by position, then velocity,
/// coordinate by coordinate (IEEE total order), so the order is total.
pub(crate) fn cmp_state<const D: usize>(
    d_a: f32,
    q_a: &Vector<D>,
    p_a: &Vector<D>,
    d_b: f32,
    q_b: &Vector<D>,
    p_b: &Vector<D>,
) -> Ordering {
    d_a.total_cmp(&d_b).then_with(|| cmp_vec(q_a, q_b)).then_with(|| cmp_vec(p_a, p_b))
}

fn cmp_vec<const D: usize>(a: &Vector<D>, b: &Vector<D>) -> Ordering {
    a.iter().zip(b.iter()).map(|(x, y)| x.total_cmp(y)).find(|o| o.is_ne()).unwrap_or(Ordering::Equal)
}
