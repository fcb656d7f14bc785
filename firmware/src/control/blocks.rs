//! The scalar building blocks of Olfati-Saber's algorithm (IEEE TAC 2006,
//! sections II and VIII): the sigma-norm, the bump function, the action
//! function phi and sigma_1 (`docs/equations.md`, B1-B5).
//!
//! The scalar functions are generic over [`Real`]: the controller evaluates
//! them in `f32`, the host's stability analysis in `f64`, from this one source.

use crate::control::math::{inv_sqrt, Real};
use crate::Vector;

/// sigma-norm ||z||_s = (sqrt(1 + eps ||z||^2) - 1) / eps (B1).
///
/// Computed as ||z||^2 / (sqrt(1 + eps ||z||^2) + 1), the same value without
/// the cancellation of the textbook form near z = 0.
///
/// ```
/// use flocktune_firmware::{control::blocks::sigma_norm, Vector};
/// assert_eq!(sigma_norm(&Vector::<2>::zeros(), 0.1), 0.0);
/// ```
#[inline]
pub fn sigma_norm<const D: usize>(z: &Vector<D>, eps: f32) -> f32 {
    sigma_norm_of_squared(z.norm_squared(), eps)
}

/// sigma-norm of a vector given its squared Euclidean norm `n2` (B1).
#[inline]
pub fn sigma_norm_of_squared<R: Real>(n2: R, eps: R) -> R {
    n2 / ((R::ONE + eps * n2).sqrt() + R::ONE)
}

/// sigma_eps(z) = z / sqrt(1 + eps ||z||^2), the gradient of the sigma-norm (B2).
#[inline]
pub fn sigma_grad<const D: usize>(z: &Vector<D>, eps: f32) -> Vector<D> {
    z * inv_sqrt(1.0 + eps * z.norm_squared())
}

/// For a vector z with ||z||^2 = `n2`: its sigma-norm ||z||_s (B1) and
/// 1 / sqrt(1 + eps ||z||^2), the factor that turns z into its
/// sigma-gradient sigma_eps(z) (B2), from one square root.
///
/// ```
/// use flocktune_firmware::control::blocks::{sigma_norm_of_squared, sigma_parts};
/// let (z, inv_s) = sigma_parts(25.0f32, 0.1);
/// assert_eq!(z, sigma_norm_of_squared(25.0f32, 0.1));
/// assert!((inv_s - 1.0 / 3.5f32.sqrt()).abs() < 1e-6);
/// ```
#[inline(always)]
pub fn sigma_parts<R: Real>(n2: R, eps: R) -> (R, R) {
    let w = R::ONE + eps * n2;
    let inv_s = w.inv_sqrt();
    (n2 / (w * inv_s + R::ONE), inv_s)
}

/// Bump function rho_h(z) (B3): 1 on [0, h], a cosine ramp down
/// to 0 on (h, 1), 0 elsewhere.
///
/// ```
/// use flocktune_firmware::control::blocks::bump;
/// assert_eq!(bump(0.1f32, 0.2), 1.0);
/// assert_eq!(bump(0.2f32, 0.2), 1.0);
/// assert_eq!(bump(1.0f32, 0.2), 0.0);
/// assert_eq!(bump(1.5f64, 0.2), 0.0);
/// ```
#[inline]
pub fn bump<R: Real>(z: R, h: R) -> R {
    Bump::new(h).eval(z)
}

/// The bump function rho_h with its constant pi / (1 - h) computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bump<R> {
    h: R,
    scale: R,
}

impl Bump<f32> {
    /// `L` bumps side by side: lane k of each constant is `bumps[k]`'s,
    /// put together by `join` (for [`crate::control::lanes::Lanes`]).
    pub fn joined<S, const L: usize>(bumps: [&Self; L], join: impl Fn([f32; L]) -> S) -> Bump<S> {
        Bump { h: join(bumps.map(|b| b.h)), scale: join(bumps.map(|b| b.scale)) }
    }
}

impl<R: Real> Bump<R> {
    /// rho_h for a width `h` in (0, 1).
    pub fn new(h: R) -> Self {
        Self { h, scale: R::PI / (R::ONE - h) }
    }

    /// The cosine ramp of rho_h on (h, 1) (B3): (1 + cos(pi (z - h) / (1 - h))) / 2.
    #[inline(always)]
    fn ramp(&self, z: R) -> R {
        R::HALF * (R::ONE + ((z - self.h) * self.scale).cos())
    }

    /// rho_h(z) (B3); exactly 1 on [0, h] and 0 from 1 on.
    #[inline(always)]
    pub fn eval(&self, z: R) -> R {
        // The branch past h inlined always, as every step of the law (out
        // of line, lanes would take narrower registers than their caller's).
        R::choose(
            R::both(z.ge(R::ZERO), || z.le(self.h)),
            || R::ONE,
            #[inline(always)]
            || {
                R::choose(
                    R::both(z.gt(self.h), || z.lt(R::ONE)),
                    #[inline(always)]
                    || self.ramp(z),
                    || R::ZERO,
                )
            },
        )
    }
}

/// sigma_1(z) = z / sqrt(1 + z^2) (B4).
#[inline(always)]
pub fn sigma1<R: Real>(z: R) -> R {
    z * (R::ONE + z * z).inv_sqrt()
}

/// sigma_1 of a vector, z / sqrt(1 + ||z||^2) (B4): the bounded target pull.
#[inline]
pub fn sigma1_vec<const D: usize>(z: &Vector<D>) -> Vector<D> {
    z * inv_sqrt(1.0 + z.norm_squared())
}

/// Action function phi(z) = ((a + b) sigma_1(z + c) + (a - b)) / 2 with
/// c = |a - b| / sqrt(4ab) (B5); phi(0) = 0.
#[inline(always)]
pub fn phi<R: Real>(z: R, a: R, b: R, c: R) -> R {
    R::HALF * ((a + b) * sigma1(z + c) + (a - b))
}

/// The constant c = |a - b| / sqrt(4ab) of [`phi`] (B5).
#[inline]
pub fn phi_offset<R: Real>(a: R, b: R) -> R {
    (a - b).abs() / (R::from_f32(4.0) * a * b).sqrt()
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
        // The f64 evaluation of the same source agrees with the textbook form.
        let exact = ((1.0f64 + 0.1 * 25.0).sqrt() - 1.0) / 0.1;
        assert!((sigma_norm_of_squared(25.0f64, 0.1) - exact).abs() < 1e-14);
    }

    #[test]
    fn sigma_parts_are_the_sigma_norm_and_gradient_scale_bit_for_bit() {
        for n2 in [0.0f32, 1e-6, 0.5, 25.0, 60.84, 1e6] {
            let (z, inv_s) = sigma_parts(n2, P.eps);
            assert_eq!(z.to_bits(), sigma_norm_of_squared(n2, P.eps).to_bits(), "{n2}");
            assert_eq!(inv_s.to_bits(), inv_sqrt(1.0 + P.eps * n2).to_bits(), "{n2}");
        }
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
        assert_eq!(bump(0.0f32, 0.2), 1.0);
        assert_eq!(bump(0.199f32, 0.2), 1.0);
        assert_eq!(bump(0.2f32, 0.2), 1.0);
        assert_eq!(bump(1.0f32, 0.2), 0.0);
        assert_eq!(bump(1.0001f32, 0.2), 0.0);
        assert_eq!(bump(-0.1f32, 0.2), 0.0);
        // Halfway along the ramp the bump is 1/2 (cos(pi/2) = 0, micromath within 2e-3).
        assert!(close(bump(0.6f32, 0.2), 0.5, 1e-3));
        assert!(close(bump(0.95f32, 0.9), 0.5, 1e-3));
        // In f64 (libm) the midpoint is 1/2 to rounding.
        assert!((bump(0.6f64, 0.2) - 0.5).abs() < 1e-15);
        assert!(bump(f32::NAN, 0.2).to_bits() == 0f32.to_bits());
    }

    #[test]
    fn sigma1_and_phi_literals() {
        assert_eq!(sigma1(0.0f32), 0.0);
        assert!(close(sigma1(1.0f32), core::f32::consts::FRAC_1_SQRT_2, 2e-6));
        assert_eq!(phi_offset(5.0f32, 5.0), 0.0);
        assert_eq!(phi(0.0f32, 5.0, 5.0, 0.0), 0.0);
        // a != b: c = |a-b|/sqrt(4ab) makes phi(0) = 0 all the same.
        let c = phi_offset(2.0f32, 8.0);
        assert!(close(c, 0.75, 1e-6));
        assert!(close(phi(0.0, 2.0, 8.0, c), 0.0, 1e-6));
        // phi tends to a far out (bounded attraction) and to -b close in.
        assert!(close(phi(1e4, 2.0, 8.0, c), 2.0, 1e-3));
        assert!(close(phi(-1e4, 2.0, 8.0, c), -8.0, 1e-3));
        assert_eq!(phi_offset(2.0f64, 8.0), 0.75);
    }
}
