//! Obstacles and their beta-agents (Olfati-Saber 2006, section VII;
//! `docs/equations.md`, B10 and B11).

use crate::control::buffer::Nearest;
use crate::control::math::sqrt;
use crate::{AgentState, Vector};
use core::cmp::Ordering;

/// The geometry of an obstacle as a robot senses it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObstacleShape<const D: usize> {
    /// A circle (D = 2) or sphere (D = 3) with centre y_k and radius R_k.
    Sphere {
        /// Centre y_k.
        centre: Vector<D>,
        /// Radius R_k.
        radius: f32,
    },
    /// A hyperplane through `point`; `normal` need not be unit length.
    Wall {
        /// A point y_k on the wall.
        point: Vector<D>,
        /// Normal a_k (normalised by [`BetaAgent::of`]).
        normal: Vector<D>,
    },
}

/// The beta-agent (qhat_ik, phat_ik) of robot i on an obstacle: the robot's
/// projection onto the obstacle's surface (B10, B11).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BetaAgent<const D: usize> {
    /// Position qhat_ik on the surface.
    pub q: Vector<D>,
    /// Velocity phat_ik.
    pub p: Vector<D>,
    /// ||qhat_ik - q_i||^2, the ranking key.
    pub dist2: f32,
}

impl<const D: usize> BetaAgent<D> {
    /// The beta-agent of robot `own` on `shape`.
    ///
    /// Sphere: mu = R / ||q - y||, a = (q - y) / ||q - y||, P = I - a a^T,
    /// qhat = mu q + (1 - mu) y, phat = mu P p. Wall with unit normal a:
    /// qhat = P q + (I - P) y, phat = P p.
    ///
    /// Returns `None` where the projection is undefined: a robot exactly at
    /// a sphere's centre, or a wall whose normal's squared length is below
    /// f32's normal range (a normal shorter than about 1.1e-19) or
    /// overflows it (longer than about 1.8e19).
    pub fn of(own: &AgentState<D>, shape: &ObstacleShape<D>) -> Option<Self> {
        let (q, p) = match shape {
            ObstacleShape::Sphere { centre, radius } => {
                let v = own.q - centre;
                let dist = sqrt(v.norm_squared());
                if dist == 0.0 {
                    return None;
                }
                let mu = radius / dist;
                let a = v / dist;
                let q = own.q * mu + centre * (1.0 - mu);
                let p = (own.p - a * a.dot(&own.p)) * mu;
                (q, p)
            }
            ObstacleShape::Wall { point, normal } => {
                let len2 = normal.norm_squared();
                // Zero or below f32's normal range (where the square root
                // is far from exact), or overflowing it: no wall the
                // robot can take a side of.
                if len2 < f32::MIN_POSITIVE || len2 == f32::INFINITY {
                    return None;
                }
                let len = sqrt(len2);
                let a = normal / len;
                let q = own.q - a * a.dot(&(own.q - point));
                let p = own.p - a * a.dot(&own.p);
                (q, p)
            }
        };
        Some(Self { q, p, dist2: (q - own.q).norm_squared() })
    }
}

impl<const D: usize> Nearest for BetaAgent<D> {
    fn cmp_nearest(&self, other: &Self) -> Ordering {
        crate::control::neighbour::cmp_state(self.dist2, &self.q, &self.p, other.dist2, &other.q, &other.p)
    }

    fn rank_key(&self) -> u32 {
        crate::control::buffer::total_order_key(self.dist2)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_wall_is_the_same_whatever_the_length_of_its_normal_or_none() {
        use super::*;
        let own = AgentState { q: Vector::<2>::new(1.0, 2.0), p: Vector::<2>::new(0.5, -1.0) };
        let wall = |scale: f32| {
            let normal = Vector::<2>::new(0.0, 1.0) * scale;
            BetaAgent::of(&own, &ObstacleShape::Wall { point: Vector::<2>::new(0.0, -3.0), normal })
        };
        let near = |a: Vector<2>, b: Vector<2>| (a - b).norm() < 1e-4;
        // Within the approximate square root's error, at any length whose
        // square f32 holds.
        for scale in [1.1e-19, 1e-3, 0.5, 1.0, 3.0, 1e3, 1e18, 1.8e19] {
            let b = wall(scale).unwrap();
            let ok = near(b.q, Vector::<2>::new(1.0, -3.0)) && near(b.p, Vector::<2>::new(0.5, 0.0));
            assert!(ok, "normal of length {scale}: {b:?}");
        }
        // Beyond (its square overflows, or falls below f32's normal
        // range), no wall: never one at the robot's own position that
        // takes a real obstacle's place in the buffer, nor one misplaced.
        for scale in [0.0, 1e-30, 1e-21, 1e-20, 1e-19, 2e19, 1e30, f32::MAX] {
            assert!(wall(scale).is_none(), "normal of length {scale}");
        }
    }

    use super::*;

    fn state(q: [f32; 2], p: [f32; 2]) -> AgentState<2> {
        AgentState { q: Vector::<2>::from(q), p: Vector::<2>::from(p) }
    }

    #[test]
    fn sphere_projection_lies_on_the_surface_with_tangential_velocity() {
        let shape = ObstacleShape::Sphere { centre: Vector::<2>::new(10.0, 0.0), radius: 4.0 };
        let b = BetaAgent::of(&state([0.0, 0.0], [2.0, 3.0]), &shape).unwrap();
        assert!((b.q - Vector::<2>::new(6.0, 0.0)).norm() < 1e-5);
        // mu = 0.4, P p keeps the y component only.
        assert!((b.p - Vector::<2>::new(0.0, 1.2)).norm() < 1e-5);
        assert!((b.dist2 - 36.0).abs() < 1e-3);
    }

    #[test]
    fn wall_projection() {
        let shape =
            ObstacleShape::Wall { point: Vector::<2>::new(0.0, 5.0), normal: Vector::<2>::new(0.0, -2.0) };
        let b = BetaAgent::of(&state([3.0, 1.0], [1.0, 1.0]), &shape).unwrap();
        assert!((b.q - Vector::<2>::new(3.0, 5.0)).norm() < 1e-5);
        assert!((b.p - Vector::<2>::new(1.0, 0.0)).norm() < 1e-5);
        assert!((b.dist2 - 16.0).abs() < 1e-4);
    }

    #[test]
    fn degenerate_geometry_has_no_beta_agent() {
        let at_centre = ObstacleShape::Sphere { centre: Vector::<2>::zeros(), radius: 1.0 };
        assert!(BetaAgent::of(&state([0.0, 0.0], [1.0, 0.0]), &at_centre).is_none());
        let no_normal = ObstacleShape::Wall { point: Vector::<2>::zeros(), normal: Vector::<2>::zeros() };
        assert!(BetaAgent::of(&state([1.0, 0.0], [1.0, 0.0]), &no_normal).is_none());
    }
}
