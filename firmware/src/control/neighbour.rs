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
    /// The acceleration j's actuators applied, where j sent it with its
    /// state (rule S15); the control law does not use it.
    #[cfg(feature = "sent-accelerations")]
    pub applied: Option<Vector<D>>,
}

/// Whether a [`Neighbour`] keeps the acceleration it sent (rule S15): the
/// `sent-accelerations` feature, which images leave out.
pub const KEEPS_SENT_ACCELERATIONS: bool = cfg!(feature = "sent-accelerations");

impl<const D: usize> Neighbour<D> {
    /// The acceleration j sent with its state (rule S15), if it sent one
    /// (none in a build without the `sent-accelerations` feature).
    #[inline]
    pub fn sent_acceleration(&self) -> Option<&Vector<D>> {
        #[cfg(feature = "sent-accelerations")]
        return self.applied.as_ref();
        #[cfg(not(feature = "sent-accelerations"))]
        None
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
