//! Scalar functions of the control law, computed with micromath on every target.
//!
//! micromath's `F32Ext` trait methods are silently replaced by std's inherent
//! methods whenever std is linked (the host, unit tests). The controller
//! calls [`micromath::F32`] explicitly instead, so the robot and the host
//! simulator execute the same arithmetic and a hardware-in-the-loop run can
//! be compared bit for bit with a native one.
//!
//! Accuracy, measured by this module's tests against f64:
//! - [`sqrt`]: micromath's bit-level estimate (up to about 6 % off) refined by
//!   two Newton–Raphson steps; relative error below 2e-6 over [1e-12, 1e12].
//! - [`cos`]: micromath's approximation as it is; absolute error below 2e-3,
//!   exact at 0 and pi (so the bump function's edges are exact).

use micromath::F32;

/// Square root of `x >= 0`: micromath's estimate refined by two Newton steps.
///
/// Returns 0 for 0 and NaN for negative or NaN input.
///
/// ```
/// assert!((flocktune_firmware::math::sqrt(25.0) - 5.0).abs() < 1e-5);
/// assert_eq!(flocktune_firmware::math::sqrt(0.0), 0.0);
/// ```
#[inline]
pub fn sqrt(x: f32) -> f32 {
    if x == 0.0 {
        return 0.0;
    }
    let mut y = F32(x).sqrt().0;
    y = 0.5 * (y + x / y);
    0.5 * (y + x / y)
}

/// Cosine, as micromath approximates it (absolute error below 2e-3).
#[inline]
pub fn cos(x: f32) -> f32 {
    F32(x).cos().0
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn sqrt_literals() {
        assert_eq!(sqrt(0.0), 0.0);
        assert!(sqrt(-1.0).is_nan());
        assert!(sqrt(f32::NAN).is_nan());
        assert_eq!(sqrt(1.0), 1.0);
        assert!((sqrt(25.0) - 5.0).abs() <= 5.0 * 2e-6);
        assert!((sqrt(2.0) - core::f32::consts::SQRT_2).abs() <= core::f32::consts::SQRT_2 * 2e-6);
    }

    #[test]
    fn sqrt_relative_error_is_below_2e_6() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut worst = 0.0f64;
        for _ in 0..200_000 {
            let x: f32 = 10f32.powf(rng.gen_range(-12.0..12.0));
            let exact = f64::from(x).sqrt();
            let rel = ((f64::from(sqrt(x)) - exact) / exact).abs();
            worst = worst.max(rel);
        }
        assert!(worst < 2e-6, "worst relative error {worst:e}");
    }

    #[test]
    fn cos_absolute_error_is_below_2e_3_and_exact_at_bump_edges() {
        assert_eq!(cos(0.0), 1.0);
        assert_eq!(cos(core::f32::consts::PI), -1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut worst = 0.0f64;
        for _ in 0..200_000 {
            let x: f32 = rng.gen_range(-10.0..10.0);
            worst = worst.max((f64::from(cos(x)) - f64::from(x).cos()).abs());
        }
        assert!(worst < 2e-3, "worst absolute error {worst:e}");
    }
}
