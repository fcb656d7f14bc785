//! Scalar functions of the control law, computed with micromath on every target.
//!
//! micromath's `F32Ext` trait methods are silently replaced by std's inherent
//! methods whenever std is linked (the host, unit tests). The controller
//! calls [`micromath::F32`] explicitly instead, so the robot and the host
//! simulator execute the same arithmetic and a hardware-in-the-loop run can
//! be compared bit for bit with a native one.
//!
//! Accuracy, measured by this module's tests against f64:
//! - [`inv_sqrt`]: micromath's bit-level estimate (up to about 3.5 % off)
//!   refined by three Newton–Raphson steps, which need no division; relative
//!   error below 1e-6 over [1e-12, 1e12]. [`sqrt`] is x times it.
//! - [`cos`]: micromath's approximation as it is; absolute error below 2e-3,
//!   exact at 0 and pi.
//!
//! [`Real`] lets the scalar equations of [`crate::control::blocks`] and
//! [`crate::control::action`] be written once and evaluated in three
//! forms: in `f32` with the functions above (what the controller runs), in
//! `f64` with libm's correctly rounded ones (what the host's stability
//! analysis uses), and in [`crate::control::lanes::Lanes`], several `f32`
//! robots at once, each lane to the bit what `f32` gives. A branch of an
//! equation is written as [`Real::choose`] on a [`Real::Mask`]: a scalar
//! takes one branch, lanes compute both and select per lane.

use core::ops::{Add, Div, Mul, Neg, Sub};
use micromath::F32;

/// A floating-point type the scalar equations can be evaluated in.
///
/// `f32` uses this module's micromath-based [`sqrt`], [`inv_sqrt`] and
/// [`cos`], so generic code evaluated in `f32` performs exactly the
/// operations of the controller; `f64` uses libm.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// The outcome of a comparison: `bool` for a scalar, one flag per lane
    /// for lanes.
    type Mask: Copy;
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// 1/2.
    const HALF: Self;
    /// pi.
    const PI: Self;
    /// Square root (0 for 0, NaN below 0).
    fn sqrt(self) -> Self;
    /// 1 / square root (infinity for 0, NaN below 0).
    fn inv_sqrt(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// The value of an `f32` (exact in both precisions).
    fn from_f32(x: f32) -> Self;
    /// `self < other`.
    fn lt(self, other: Self) -> Self::Mask;
    /// `self <= other`.
    fn le(self, other: Self) -> Self::Mask;
    /// `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self >= other`.
    fn ge(self, other: Self) -> Self::Mask;
    /// `first` and `second()`: a scalar evaluates `second` only where
    /// `first` holds (as `&&`), lanes evaluate both.
    fn both(first: Self::Mask, second: impl FnOnce() -> Self::Mask) -> Self::Mask;
    /// `then()` where `mask` holds, `otherwise()` where it does not: a
    /// scalar evaluates only the branch it takes (the same instructions as
    /// an `if`), lanes evaluate both and select each lane's.
    fn choose(mask: Self::Mask, then: impl FnOnce() -> Self, otherwise: impl FnOnce() -> Self) -> Self;
}

/// The comparisons and the branch of a scalar type, for [`Real`].
macro_rules! scalar_branches {
    () => {
        type Mask = bool;
        #[inline]
        fn lt(self, other: Self) -> bool {
            self < other
        }
        #[inline]
        fn le(self, other: Self) -> bool {
            self <= other
        }
        #[inline]
        fn gt(self, other: Self) -> bool {
            self > other
        }
        #[inline]
        fn ge(self, other: Self) -> bool {
            self >= other
        }
        #[inline]
        fn both(first: bool, second: impl FnOnce() -> bool) -> bool {
            first && second()
        }
        #[inline]
        fn choose(mask: bool, then: impl FnOnce() -> Self, otherwise: impl FnOnce() -> Self) -> Self {
            if mask {
                then()
            } else {
                otherwise()
            }
        }
    };
}

impl Real for f32 {
    scalar_branches!();
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const PI: Self = core::f32::consts::PI;
    #[inline]
    fn sqrt(self) -> Self {
        sqrt(self)
    }
    #[inline]
    fn inv_sqrt(self) -> Self {
        inv_sqrt(self)
    }
    #[inline]
    fn cos(self) -> Self {
        cos(self)
    }
    #[inline]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline]
    fn from_f32(x: f32) -> Self {
        x
    }
}

impl Real for f64 {
    scalar_branches!();
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const PI: Self = core::f64::consts::PI;
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    #[inline]
    fn inv_sqrt(self) -> Self {
        1.0 / libm::sqrt(self)
    }
    #[inline]
    fn cos(self) -> Self {
        libm::cos(self)
    }
    #[inline]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline]
    fn from_f32(x: f32) -> Self {
        f64::from(x)
    }
}

/// 1 / sqrt(x) for x > 0: micromath's estimate refined by three Newton steps
/// y <- y (3/2 - x y^2 / 2).
///
/// Returns infinity for 0 and NaN for negative or NaN input.
///
/// ```
/// assert!((flocktune_firmware::control::math::inv_sqrt(4.0) - 0.5).abs() < 1e-6);
/// ```
#[inline]
pub fn inv_sqrt(x: f32) -> f32 {
    if x > 0.0 {
        refine_inv_sqrt(x, F32(x).invsqrt().0)
    } else if x == 0.0 {
        f32::INFINITY
    } else {
        f32::NAN
    }
}

/// Three Newton steps y <- y (3/2 - x y^2 / 2) from an estimate `y` of
/// 1 / sqrt(x): [`inv_sqrt`]'s refinement, in any [`Real`] (lanes too).
#[inline(always)]
pub fn refine_inv_sqrt<R: Real>(x: R, estimate: R) -> R {
    let (half_x, three_halves) = (R::HALF * x, R::from_f32(1.5));
    let mut y = estimate;
    y = y * (three_halves - half_x * y * y);
    y = y * (three_halves - half_x * y * y);
    y * (three_halves - half_x * y * y)
}

/// Square root of `x >= 0`, as x / sqrt(x) with [`inv_sqrt`].
///
/// Returns 0 for 0 and NaN for negative or NaN input.
///
/// ```
/// assert!((flocktune_firmware::control::math::sqrt(25.0) - 5.0).abs() < 1e-5);
/// assert_eq!(flocktune_firmware::control::math::sqrt(0.0), 0.0);
/// ```
#[inline]
pub fn sqrt(x: f32) -> f32 {
    if x == 0.0 {
        0.0
    } else {
        x * inv_sqrt(x)
    }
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
        assert!((sqrt(1.0) - 1.0).abs() <= 1e-6);
        assert!((sqrt(25.0) - 5.0).abs() <= 5.0 * 1e-6);
        assert!((sqrt(2.0) - core::f32::consts::SQRT_2).abs() <= core::f32::consts::SQRT_2 * 1e-6);
        assert_eq!(inv_sqrt(0.0), f32::INFINITY);
        assert!(inv_sqrt(-4.0).is_nan());
        assert!((inv_sqrt(0.25) - 2.0).abs() <= 2.0 * 1e-6);
    }

    #[test]
    fn sqrt_and_inv_sqrt_relative_error_is_below_1e_6() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut worst_sqrt, mut worst_inv) = (0.0f64, 0.0f64);
        for _ in 0..200_000 {
            let x: f32 = 10f32.powf(rng.gen_range(-12.0..12.0));
            let exact = f64::from(x).sqrt();
            worst_sqrt = worst_sqrt.max(((f64::from(sqrt(x)) - exact) / exact).abs());
            worst_inv = worst_inv.max(((f64::from(inv_sqrt(x)) * exact) - 1.0).abs());
        }
        assert!(worst_sqrt < 1e-6, "sqrt: worst relative error {worst_sqrt:e}");
        assert!(worst_inv < 1e-6, "inv_sqrt: worst relative error {worst_inv:e}");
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
