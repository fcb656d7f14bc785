//! The six controller gains of equation (4) and their one-time validation.

use core::fmt;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

/// The gains (c1a, c2a, c1b, c2b, c1t, c2t) of the control law, equation (4).
///
/// `c1*` weight the position (gradient) terms, `c2*` the velocity terms; `a`
/// is the robot-robot (alpha) interaction, `b` the obstacle (beta) one, `t`
/// the target (gamma) tracking. This field order is the genetic string
/// `Omega = (c1a, c2a, c1b, c2b, c1t, c2t)` of the paper's section III.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// c1 alpha: weight of the alpha-lattice gradient term.
    pub c1a: f32,
    /// c2 alpha: weight of the velocity-consensus term.
    pub c2a: f32,
    /// c1 beta: weight of the obstacle-repulsion gradient term.
    pub c1b: f32,
    /// c2 beta: weight of the obstacle velocity term.
    pub c2b: f32,
    /// c1 t: weight of the target position term.
    pub c1t: f32,
    /// c2 t: weight of the target velocity term.
    pub c2t: f32,
}

/// [`Gains::MAX`] as an integer: messages print it without pulling float
/// formatting into the firmware image.
const MAX_GAIN: u32 = 1_000_000;

/// The paper's Table I: optimal gains found by its GA, per flock size.
///
/// The literals are the paper's digits; f32 keeps about seven of them.
#[allow(clippy::excessive_precision)]
pub const TABLE_I: [(u32, Gains); 5] = [
    (20, Gains::table(31.99523, 23.32457, 45.05901, 32.92191, 919.91231, 52.57912)),
    (45, Gains::table(33.00721, 24.65109, 46.08719, 34.66901, 940.15267, 56.33411)),
    (60, Gains::table(35.32712, 25.66322, 46.45919, 36.67810, 949.91510, 64.45910)),
    (90, Gains::table(38.79923, 26.73234, 47.13214, 39.74959, 1090.92536, 70.53211)),
    (115, Gains::table(41.48864, 26.89120, 50.29770, 43.87073, 1200.88581, 71.44092)),
];

impl Gains {
    /// Builds gains from a row in Table I's column order (c1a, c2a, c1t, c2t, c1b, c2b).
    const fn table(c1a: f32, c2a: f32, c1t: f32, c2t: f32, c1b: f32, c2b: f32) -> Self {
        Self { c1a, c2a, c1b, c2b, c1t, c2t }
    }

    /// The Table I row for a flock of `agents` robots, if the paper has one.
    ///
    /// ```
    /// use flocktune_shared::Gains;
    /// assert_eq!(Gains::paper(45).unwrap().c1b, 940.15267);
    /// assert!(Gains::paper(50).is_none());
    /// ```
    pub fn paper(agents: u32) -> Option<Self> {
        TABLE_I.iter().find(|(n, _)| *n == agents).map(|(_, g)| *g)
    }

    /// The gains as the genetic string (c1a, c2a, c1b, c2b, c1t, c2t).
    pub const fn to_array(self) -> [f32; 6] {
        [self.c1a, self.c2a, self.c1b, self.c2b, self.c1t, self.c2t]
    }

    /// Gains from the genetic string (c1a, c2a, c1b, c2b, c1t, c2t).
    pub const fn from_array(v: [f32; 6]) -> Self {
        Self { c1a: v[0], c2a: v[1], c1b: v[2], c2b: v[3], c1t: v[4], c2t: v[5] }
    }

    /// The largest value any gain may take: far above the paper's search
    /// box (at most 1500), small enough that the control law's sums stay
    /// finite in `f32` for any state the simulator accepts.
    pub const MAX: f32 = MAX_GAIN as f32;

    /// Checks the gains once and returns a value the controller trusts.
    ///
    /// Rules: every gain finite, strictly positive and at most [`Gains::MAX`]:
    /// what makes the control law's sums meaningful. The paper's ordering
    /// c_alpha < c_t < c_beta is a heuristic of its genetic algorithm, not a
    /// property of the law, and is the optimiser's to impose
    /// ([`Gains::is_paper_ordered`]).
    ///
    /// ```
    /// use flocktune_shared::{GainField, Gains, GainsError};
    /// let g = Gains::paper(20).unwrap();
    /// assert!(g.validate().is_ok());
    /// // Outside the paper's ordering, yet a valid gain set.
    /// assert!(Gains { c1a: 200.0, ..g }.validate().is_ok());
    /// assert_eq!(Gains { c1t: 0.0, ..g }.validate(), Err(GainsError::NotPositive(GainField::C1t)));
    /// ```
    pub fn validate(self) -> Result<ValidGains, GainsError> {
        use GainField as F;
        let fields = [
            (F::C1a, self.c1a),
            (F::C2a, self.c2a),
            (F::C1b, self.c1b),
            (F::C2b, self.c2b),
            (F::C1t, self.c1t),
            (F::C2t, self.c2t),
        ];
        for (field, value) in fields {
            if !value.is_finite() {
                return Err(GainsError::NotFinite(field));
            }
            if value <= 0.0 {
                return Err(GainsError::NotPositive(field));
            }
            if value > Self::MAX {
                return Err(GainsError::TooLarge(field));
            }
        }
        Ok(ValidGains(self))
    }

    /// Whether the gains keep the paper's ordering c_alpha < c_t < c_beta,
    /// for the position gains (c1) and for the velocity gains (c2), which
    /// its genetic algorithm imposes on every string (rule G1).
    ///
    /// ```
    /// use flocktune_shared::Gains;
    /// let g = Gains::paper(45).unwrap();
    /// assert!(g.is_paper_ordered());
    /// assert!(!Gains { c1a: 200.0, ..g }.is_paper_ordered());
    /// ```
    pub fn is_paper_ordered(&self) -> bool {
        self.c1a < self.c1t && self.c1t < self.c1b && self.c2a < self.c2t && self.c2t < self.c2b
    }
}

/// Gains that passed [`Gains::validate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidGains(Gains);

impl ValidGains {
    /// The validated values.
    pub const fn get(&self) -> &Gains {
        &self.0
    }
}

/// Names one gain in an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GainField {
    /// `c1a`
    C1a,
    /// `c2a`
    C2a,
    /// `c1b`
    C1b,
    /// `c2b`
    C2b,
    /// `c1t`
    C1t,
    /// `c2t`
    C2t,
}

impl GainField {
    /// The gain's name as written in gain files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::C1a => "c1a",
            Self::C2a => "c2a",
            Self::C1b => "c1b",
            Self::C2b => "c2b",
            Self::C1t => "c1t",
            Self::C2t => "c2t",
        }
    }
}

/// Why [`Gains::validate`] refused a gain set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum GainsError {
    /// The gain is NaN or infinite.
    NotFinite(GainField),
    /// The gain is zero or negative.
    NotPositive(GainField),
    /// The gain exceeds [`Gains::MAX`].
    TooLarge(GainField),
}

impl fmt::Display for GainsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Names are written with `write_str`, not `{}`: a `&str` argument
        // would link `Formatter::pad` (1.5 KiB) into a firmware image.
        let (Self::NotFinite(g) | Self::NotPositive(g) | Self::TooLarge(g)) = self;
        f.write_str("gain `")?;
        f.write_str(g.name())?;
        match self {
            Self::NotFinite(_) => f.write_str("` is not a finite number"),
            Self::NotPositive(_) => f.write_str("` must be positive"),
            Self::TooLarge(_) => write!(f, "` exceeds the largest allowed gain {MAX_GAIN}"),
        }
    }
}

impl core::error::Error for GainsError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_table_row_validates() {
        for (_, g) in TABLE_I {
            g.validate().unwrap();
        }
    }

    #[test]
    #[allow(clippy::excessive_precision)]
    fn table_columns_land_in_the_right_fields() {
        let g = Gains::paper(115).unwrap();
        assert_eq!(g.to_array(), [41.48864, 26.89120, 1200.88581, 71.44092, 50.29770, 43.87073]);
        assert_eq!(Gains::from_array(g.to_array()), g);
    }

    #[test]
    fn rejections() {
        let g = Gains::paper(20).unwrap();
        assert_eq!(Gains { c2b: f32::NAN, ..g }.validate(), Err(GainsError::NotFinite(GainField::C2b)));
        assert_eq!(Gains { c1a: -1.0, ..g }.validate(), Err(GainsError::NotPositive(GainField::C1a)));
        assert_eq!(Gains { c1b: 1e37, ..g }.validate(), Err(GainsError::TooLarge(GainField::C1b)));
        // The paper's ordering is the optimiser's rule, not a validity one.
        assert_eq!(Gains { c1a: 50.0, ..g }.validate().map(|v| *v.get()), Ok(Gains { c1a: 50.0, ..g }));
        assert!(!Gains { c2t: 60.0, ..g }.is_paper_ordered());
    }

    #[test]
    fn postcard_round_trip() {
        let g = Gains::paper(60).unwrap();
        let bytes = postcard::to_allocvec(&g).unwrap();
        assert_eq!(bytes.len(), 24);
        assert_eq!(postcard::from_bytes::<Gains>(&bytes).unwrap(), g);
    }
}
