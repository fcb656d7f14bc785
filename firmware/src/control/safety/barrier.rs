//! The safety barrier certificates of a double-integrator robot (Wang, Ames
//! and Egerstedt, "Safety barrier certificates for collisions-free
//! multirobot systems", IEEE T-RO 2017), as linear constraints on the
//! robot's own command (`docs/robot-model.md`, rules S1 and S2).
//!
//! A robot that can brake at `brake` keeps a distance d >= Ds to something
//! if h = sqrt(2 A (d - Ds)) + d' stays non-negative (A the braking the two
//! sides can share); the constraint h' >= -gamma h^3 keeps it so and is
//! linear in the commands.

use super::qp::HalfSpace;
use crate::control::math::{inv_sqrt, sqrt};
use crate::Vector;

/// How close to Ds a distance may come before the barrier is treated as
/// reached (the square root's argument is kept above it).
const AT_BOUND: f32 = 1e-6;

pub(super) fn padded<const D: usize>(v: &Vector<D>) -> [f32; 3] {
    let mut out = [0.0; 3];
    for (o, x) in out.iter_mut().zip(v.iter()) {
        *o = *x;
    }
    out
}

/// The distance d = ||dq|| > 0, 1 / d and the unit normal n = dq / d; `None`
/// for a zero or non-finite offset (no direction to keep apart along).
#[inline]
pub(super) fn unit_offset<const D: usize>(dq: &Vector<D>) -> Option<(f32, f32, Vector<D>)> {
    let d2 = dq.norm_squared();
    if d2.is_nan() || d2 <= 0.0 {
        return None;
    }
    let inv_d = inv_sqrt(d2);
    Some((d2 * inv_d, inv_d, dq * inv_d))
}

/// sqrt(2 `braking` gap) and h = it + s; `None` where the barrier is already
/// broken (h <= 0, or the gap at or below [`AT_BOUND`]: rule S4).
#[inline]
fn barrier_value(gap: f32, s: f32, braking: f32) -> Option<(f32, f32)> {
    let root = sqrt(2.0 * braking * gap.max(0.0));
    let h = root + s;
    (gap > AT_BOUND && h > 0.0).then_some((root, h))
}

/// Rule S1, between robot i and neighbour j: with dq = q_i - q_j,
/// dv = p_i - p_j, d = ||dq||, s = dq . dv / d, A = 2 `brake` (both robots
/// brake alike) and h = sqrt(2 A (d - Ds)) + s, robot i takes half of
///
/// -dq . (u_i - u_j) <= gamma h^3 d - s^2 + ||dv||^2 + A s d / sqrt(2 A (d - Ds)),
///
/// divided by d: -n . u_i <= b / 2 with n = dq / d. Where the barrier is
/// already broken (h <= 0, or d at or inside Ds: the discrete steps can
/// overshoot the continuous-time condition) the robot must push away at
/// half its braking (rule S4).
pub fn neighbour_barrier<const D: usize>(
    own_q: &Vector<D>,
    own_p: &Vector<D>,
    other_q: &Vector<D>,
    other_p: &Vector<D>,
    safe_distance: f32,
    brake: f32,
    gamma: f32,
) -> Option<HalfSpace> {
    let dq = own_q - other_q;
    let dv = own_p - other_p;
    let (d, inv_d, n) = unit_offset(&dq)?;
    let s = dq.dot(&dv) * inv_d;
    let a = 2.0 * brake;
    let normal = padded(&-n);
    let Some((root, h)) = barrier_value(d - safe_distance, s, a) else {
        return Some(HalfSpace { a: normal, b: -0.5 * brake });
    };
    let b = gamma * h * h * h - s * s * inv_d + dv.norm_squared() * inv_d + a * s / root;
    Some(HalfSpace { a: normal, b: 0.5 * b })
}

/// Rule S2, between a robot and a convex obstacle it senses as the
/// beta-agent at `surface` (the nearest point of the surface): with
/// n = (q_i - qhat) / d, d = ||q_i - qhat||, s = n . p_i and
/// h = sqrt(2 `brake` (d - Ds)) + s,
///
/// -n . u_i <= gamma h^3 + brake s / sqrt(2 brake (d - Ds)).
///
/// Exact for a wall; for a sphere the surface distance's second
/// derivative exceeds n . u_i (the curvature term), so the constraint is
/// sufficient. Where the barrier is already broken (h <= 0, or d at or
/// inside Ds) the robot must push away at half its braking (rule S4).
pub fn obstacle_barrier<const D: usize>(
    own_q: &Vector<D>,
    own_p: &Vector<D>,
    surface: &Vector<D>,
    safe_distance: f32,
    brake: f32,
    gamma: f32,
) -> Option<HalfSpace> {
    let (d, _, n) = unit_offset(&(own_q - surface))?;
    let s = n.dot(own_p);
    let normal = padded(&-n);
    let Some((root, h)) = barrier_value(d - safe_distance, s, brake) else {
        return Some(HalfSpace { a: normal, b: -0.5 * brake });
    };
    Some(HalfSpace { a: normal, b: gamma * h * h * h + brake * s / root })
}
