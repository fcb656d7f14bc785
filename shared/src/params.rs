//! Flocking parameters of Olfati-Saber's algorithm (`docs/equations.md`) and
//! their one-time validation.

use core::fmt;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

/// The flocking parameters of Olfati-Saber's alpha-lattice algorithm.
///
/// Distances are in the scenario's length unit. [`FlockParams::PAPER`] holds
/// the values of La & Sheng (2009), completed by Olfati-Saber's ratios where
/// the paper is silent (d = r / 1.2, d' = 0.6 d, r' = 1.2 d').
///
/// In a scenario file, fields left out take the paper's values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(default, deny_unknown_fields)]
pub struct FlockParams {
    /// Desired inter-robot distance d of the alpha-lattice (equation 3).
    pub d: f32,
    /// Interaction (sensing) range r: j is a neighbour of i when ||q_j - q_i|| < r.
    pub r: f32,
    /// Parameter eps of the sigma-norm, 0 < eps.
    pub eps: f32,
    /// Parameter a of the action function phi, 0 < a <= b.
    pub a: f32,
    /// Parameter b of the action function phi, 0 < a <= b.
    pub b: f32,
    /// Bump width h of phi_alpha and a_ij, 0 < h < 1.
    pub h_alpha: f32,
    /// Bump width h of phi_beta and b_ik, 0 < h < 1.
    pub h_beta: f32,
    /// Desired distance d' from a robot to an obstacle's surface.
    pub d_obs: f32,
    /// Obstacle sensing range r': an obstacle counts while ||qhat - q|| < r'.
    pub r_obs: f32,
}

impl FlockParams {
    /// The paper's parameters: r = 7.8, eps = 0.1, a = b = 5, h = 0.2 / 0.9,
    /// with d = r / 1.2 = 6.5, d' = 0.6 d = 3.9 and r' = 1.2 d' = 4.68.
    pub const PAPER: Self =
        Self { d: 6.5, r: 7.8, eps: 0.1, a: 5.0, b: 5.0, h_alpha: 0.2, h_beta: 0.9, d_obs: 3.9, r_obs: 4.68 };

    /// The largest value any parameter may take: far beyond any robot's
    /// scale, small enough that eps r^2 and every product the controller
    /// forms stay finite in `f32`.
    pub const MAX: f32 = MAX_PARAM as f32;

    /// Checks every parameter once and returns a value the controller trusts.
    ///
    /// Rules: all finite and at most [`FlockParams::MAX`]; d, r, eps, a, d', r' strictly positive; a <= b;
    /// r > d (a neighbour at the lattice distance must be inside the range);
    /// r' > d' (likewise for obstacles); 0 < h < 1 for both bumps.
    ///
    /// ```
    /// use flocktune_shared::{FlockParams, ParamField, ParamsError};
    /// assert!(FlockParams::PAPER.validate().is_ok());
    /// let bad = FlockParams { r: f32::NAN, ..FlockParams::PAPER };
    /// assert_eq!(bad.validate(), Err(ParamsError::NotFinite(ParamField::R)));
    /// ```
    pub fn validate(self) -> Result<ValidParams, ParamsError> {
        use ParamField as F;
        let fields = [
            (F::D, self.d),
            (F::R, self.r),
            (F::Eps, self.eps),
            (F::A, self.a),
            (F::B, self.b),
            (F::HAlpha, self.h_alpha),
            (F::HBeta, self.h_beta),
            (F::DObs, self.d_obs),
            (F::RObs, self.r_obs),
        ];
        for (field, value) in fields {
            if !value.is_finite() {
                return Err(ParamsError::NotFinite(field));
            }
            if value <= 0.0 {
                return Err(ParamsError::NotPositive(field));
            }
            if value > Self::MAX {
                return Err(ParamsError::TooLarge(field));
            }
        }
        if self.a > self.b {
            return Err(ParamsError::AAboveB);
        }
        if self.r <= self.d {
            return Err(ParamsError::RangeNotAboveDistance);
        }
        if self.r_obs <= self.d_obs {
            return Err(ParamsError::ObstacleRangeNotAboveDistance);
        }
        for (field, h) in [(F::HAlpha, self.h_alpha), (F::HBeta, self.h_beta)] {
            if h >= 1.0 {
                return Err(ParamsError::BumpWidthOutOfRange(field));
            }
        }
        Ok(ValidParams(self))
    }
}

impl Default for FlockParams {
    fn default() -> Self {
        Self::PAPER
    }
}

/// [`FlockParams::MAX`] as an integer: messages print it without pulling
/// float formatting into the firmware image.
const MAX_PARAM: u32 = 1_000_000;

/// Flocking parameters that passed [`FlockParams::validate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidParams(FlockParams);

impl ValidParams {
    /// The validated values.
    pub const fn get(&self) -> &FlockParams {
        &self.0
    }
}

/// Names one field of [`FlockParams`] in an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamField {
    /// `d`
    D,
    /// `r`
    R,
    /// `eps`
    Eps,
    /// `a`
    A,
    /// `b`
    B,
    /// `h_alpha`
    HAlpha,
    /// `h_beta`
    HBeta,
    /// `d_obs` (d')
    DObs,
    /// `r_obs` (r')
    RObs,
}

impl ParamField {
    /// The field's name as written in scenario files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::D => "d",
            Self::R => "r",
            Self::Eps => "eps",
            Self::A => "a",
            Self::B => "b",
            Self::HAlpha => "h_alpha",
            Self::HBeta => "h_beta",
            Self::DObs => "d_obs",
            Self::RObs => "r_obs",
        }
    }
}

/// Why [`FlockParams::validate`] refused a parameter set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ParamsError {
    /// The field is NaN or infinite.
    NotFinite(ParamField),
    /// The field is zero or negative.
    NotPositive(ParamField),
    /// The field exceeds [`FlockParams::MAX`].
    TooLarge(ParamField),
    /// a > b; the action function phi needs 0 < a <= b.
    AAboveB,
    /// r <= d: neighbours at the lattice distance would be out of range.
    RangeNotAboveDistance,
    /// r' <= d': obstacles at the desired distance would be out of range.
    ObstacleRangeNotAboveDistance,
    /// A bump width h is not inside (0, 1).
    BumpWidthOutOfRange(ParamField),
}

impl fmt::Display for ParamsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            // Names are written with `write_str`, not `{}`: a `&str`
            // argument would link `Formatter::pad` into a firmware image.
            Self::NotFinite(p) => named(f, p.name(), "` is not a finite number"),
            Self::NotPositive(p) => named(f, p.name(), "` must be positive"),
            Self::TooLarge(p) => {
                named(f, p.name(), "` exceeds the largest allowed value ")?;
                write!(f, "{MAX_PARAM}")
            }
            Self::AAboveB => f.write_str("flocking parameters need a <= b"),
            Self::RangeNotAboveDistance => {
                f.write_str("flocking parameters need r > d (interaction range above lattice distance)")
            }
            Self::ObstacleRangeNotAboveDistance => {
                f.write_str("flocking parameters need r_obs > d_obs (obstacle range above obstacle distance)")
            }
            Self::BumpWidthOutOfRange(p) => named(f, p.name(), "` must lie strictly between 0 and 1"),
        }
    }
}

/// "flocking parameter `NAME" then `rest`.
fn named(f: &mut fmt::Formatter<'_>, name: &str, rest: &str) -> fmt::Result {
    f.write_str("flocking parameter `")?;
    f.write_str(name)?;
    f.write_str(rest)
}

impl core::error::Error for ParamsError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_values_validate() {
        let p = FlockParams::PAPER.validate().unwrap();
        assert_eq!(p.get().d, 6.5);
        assert_eq!(p.get().r_obs, 4.68);
    }

    #[test]
    fn each_rule_has_its_error() {
        let p = FlockParams::PAPER;
        let cases = [
            (FlockParams { eps: f32::INFINITY, ..p }, ParamsError::NotFinite(ParamField::Eps)),
            (FlockParams { d: -1.0, ..p }, ParamsError::NotPositive(ParamField::D)),
            (FlockParams { r_obs: 0.0, ..p }, ParamsError::NotPositive(ParamField::RObs)),
            (FlockParams { r: 1e30, ..p }, ParamsError::TooLarge(ParamField::R)),
            (FlockParams { a: 6.0, ..p }, ParamsError::AAboveB),
            (FlockParams { r: 6.5, ..p }, ParamsError::RangeNotAboveDistance),
            (FlockParams { r_obs: 3.0, ..p }, ParamsError::ObstacleRangeNotAboveDistance),
            (FlockParams { h_beta: 1.0, ..p }, ParamsError::BumpWidthOutOfRange(ParamField::HBeta)),
        ];
        for (params, err) in cases {
            assert_eq!(params.validate(), Err(err), "{params:?}");
        }
    }
}
