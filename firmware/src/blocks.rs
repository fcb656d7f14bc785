//! The building blocks of Olfati-Saber (2006), section II and VIII (SPEC section 2).

use crate::math::{cos, inv_sqrt, sqrt};
use crate::Vector;
use core::f32::consts::PI;

/// sigma-norm ||z||_s = (sqrt(1 + eps ||z||^2) - 1) / eps (Olfati-Saber eq. 8).
///
/// Computed as ||z||^2 / (sqrt(1 + eps ||z||^2) + 1), the same value without
/// the cancellation of the textbook form near z = 0.
///
/// ```
/// use flocktune_firmware::{blocks::sigma_norm, Vector};
/// assert_eq!(sigma_norm(&Vector::<2>::zeros(), 0.1), 0.0);
/// ```
#[inline]
pub fn sigma_norm<const D: usize>(z: &Vector<D>, eps: f32) -> f32 {
    sigma_norm_of_squared(z.norm_squared(), eps)
}

/// sigma-norm of a vector given its squared Euclidean norm `n2` (eq. 8).
#[inline]
pub fn sigma_norm_of_squared(n2: f32, eps: f32) -> f32 {
    n2 / (sqrt(1.0 + eps * n2) + 1.0)
}

/// sigma_eps(z) = z / sqrt(1 + eps ||z||^2), the gradient of the sigma-norm (eq. 9).
#[inline]
pub fn sigma_grad<const D: usize>(z: &Vector<D>, eps: f32) -> Vector<D> {
    z * inv_sqrt(1.0 + eps * z.norm_squared())
}

/// Bump function rho_h(z) (Olfati-Saber eq. 10): 1 on [0, h), a cosine ramp
/// down to 0 on [h, 1], 0 elsewhere.
///
/// ```
/// use flocktune_firmware::blocks::bump;
/// assert_eq!(bump(0.1, 0.2), 1.0);
/// assert_eq!(bump(0.2, 0.2), 1.0);
/// assert_eq!(bump(1.0, 0.2), 0.0);
/// assert_eq!(bump(1.5, 0.2), 0.0);
/// ```
#[inline]
pub fn bump(z: f32, h: f32) -> f32 {
    Bump::new(h).eval(z)
}

/// The bump function rho_h with its constant pi / (1 - h) computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bump {
    h: f32,
    scale: f32,
}

impl Bump {
    /// rho_h for a width `h` in (0, 1).
    pub fn new(h: f32) -> Self {
        Self { h, scale: PI / (1.0 - h) }
    }

    /// rho_h(z) (Olfati-Saber eq. 10); exactly 1 on [0, h] and 0 from 1 on.
    #[inline]
    pub fn eval(&self, z: f32) -> f32 {
        if (0.0..=self.h).contains(&z) {
            1.0
        } else if z > self.h && z < 1.0 {
            0.5 * (1.0 + cos((z - self.h) * self.scale))
        } else {
            0.0
        }
    }
}

/// sigma_1(z) = z / sqrt(1 + z^2) (Olfati-Saber, after eq. 15).
#[inline]
pub fn sigma1(z: f32) -> f32 {
    z * inv_sqrt(1.0 + z * z)
}

/// sigma_1 of a vector, z / sqrt(1 + ||z||^2): the bounded target pull of Algorithm 3.
#[inline]
pub fn sigma1_vec<const D: usize>(z: &Vector<D>) -> Vector<D> {
    z * inv_sqrt(1.0 + z.norm_squared())
}

/// Action function phi(z) = ((a + b) sigma_1(z + c) + (a - b)) / 2 with
/// c = |a - b| / sqrt(4ab) (Olfati-Saber eq. 15); phi(0) = 0.
#[inline]
pub fn phi(z: f32, a: f32, b: f32, c: f32) -> f32 {
    0.5 * ((a + b) * sigma1(z + c) + (a - b))
}

/// The constant c = |a - b| / sqrt(4ab) of [`phi`].
#[inline]
pub fn phi_offset(a: f32, b: f32) -> f32 {
    (a - b).abs() / sqrt(4.0 * a * b)
}

/// phi_alpha(z) = rho_h(z / r_a) phi(z - d_a), the pairwise action (Olfati-Saber eq. 16).
#[inline]
pub fn phi_alpha(z: f32, r_a: f32, d_a: f32, h: f32, a: f32, b: f32, c: f32) -> f32 {
    bump(z / r_a, h) * phi(z - d_a, a, b, c)
}

/// phi_beta(z) = rho_h(z / d_b) (sigma_1(z - d_b) - 1), the obstacle repulsion
/// (Olfati-Saber eq. 56); never positive.
#[inline]
pub fn phi_beta(z: f32, d_b: f32, h: f32) -> f32 {
    bump(z / d_b, h) * (sigma1(z - d_b) - 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use flocktune_shared::FlockParams;

    const P: FlockParams = FlockParams::PAPER;

    fn close(a: f32, b: f32, tol: f32) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn sigma_norm_literals() {
        assert_eq!(sigma_norm(&Vector::<3>::zeros(), 0.1), 0.0);
        // ||(3, 4)||_s with eps = 0.1: (sqrt(1 + 2.5) - 1) / 0.1 = 8.7082869
        assert!(close(sigma_norm(&Vector::<2>::new(3.0, 4.0), 0.1), 8.708_287, 2e-5));
        // r_a for the paper: (sqrt(1 + 0.1 * 7.8^2) - 1) / 0.1 = 16.305...
        let r_a = sigma_norm_of_squared(P.r * P.r, P.eps);
        assert!(close(r_a, ((1.0f64 + 0.1 * 7.8 * 7.8).sqrt() as f32 - 1.0) / 0.1, 1e-4));
    }

    #[test]
    fn sigma_grad_literals() {
        let g = sigma_grad(&Vector::<2>::new(3.0, 4.0), 0.1);
        let s = 3.5f32.sqrt();
        assert!(close(g.x, 3.0 / s, 1e-5) && close(g.y, 4.0 / s, 1e-5));
        assert_eq!(sigma_grad(&Vector::<3>::zeros(), 0.1), Vector::<3>::zeros());
    }

    #[test]
    fn bump_edges_and_middle() {
        assert_eq!(bump(0.0, 0.2), 1.0);
        assert_eq!(bump(0.199, 0.2), 1.0);
        assert_eq!(bump(0.2, 0.2), 1.0);
        assert_eq!(bump(1.0, 0.2), 0.0);
        assert_eq!(bump(1.0001, 0.2), 0.0);
        assert_eq!(bump(-0.1, 0.2), 0.0);
        // Halfway along the ramp the bump is 1/2 (cos(pi/2) = 0, micromath within 2e-3).
        assert!(close(bump(0.6, 0.2), 0.5, 1e-3));
        assert!(close(bump(0.95, 0.9), 0.5, 1e-3));
    }

    #[test]
    fn sigma1_and_phi_literals() {
        assert_eq!(sigma1(0.0), 0.0);
        assert!(close(sigma1(1.0), core::f32::consts::FRAC_1_SQRT_2, 2e-6));
        assert_eq!(phi_offset(5.0, 5.0), 0.0);
        assert_eq!(phi(0.0, 5.0, 5.0, 0.0), 0.0);
        // a != b: c = |a-b|/sqrt(4ab) makes phi(0) = 0 all the same.
        let c = phi_offset(2.0, 8.0);
        assert!(close(c, 0.75, 1e-6));
        assert!(close(phi(0.0, 2.0, 8.0, c), 0.0, 1e-6));
        // phi tends to a far out (bounded attraction) and to -b close in.
        assert!(close(phi(1e4, 2.0, 8.0, c), 2.0, 1e-3));
        assert!(close(phi(-1e4, 2.0, 8.0, c), -8.0, 1e-3));
    }

    #[test]
    fn phi_alpha_vanishes_at_lattice_distance_and_beyond_range() {
        let r_a = sigma_norm_of_squared(P.r * P.r, P.eps);
        let d_a = sigma_norm_of_squared(P.d * P.d, P.eps);
        let pa = |z| phi_alpha(z, r_a, d_a, P.h_alpha, P.a, P.b, 0.0);
        assert_eq!(pa(d_a), 0.0);
        assert_eq!(pa(r_a), 0.0);
        assert_eq!(pa(r_a * 1.5), 0.0);
        assert!(pa(d_a * 0.5) < 0.0, "repulsive inside the lattice distance");
        assert!(pa((d_a + r_a) * 0.5) > 0.0, "attractive between d and r");
    }

    #[test]
    fn phi_beta_is_repulsive_inside_d_b_and_zero_beyond() {
        let d_b = sigma_norm_of_squared(P.d_obs * P.d_obs, P.eps);
        assert_eq!(phi_beta(d_b, d_b, P.h_beta), 0.0);
        assert_eq!(phi_beta(d_b * 2.0, d_b, P.h_beta), 0.0);
        // At z = 0: sigma1(-d_b) - 1 times rho(0) = 1.
        assert!(close(phi_beta(0.0, d_b, P.h_beta), sigma1(-d_b) - 1.0, 1e-6));
        assert!(phi_beta(0.5 * d_b, d_b, P.h_beta) < 0.0);
    }
}
