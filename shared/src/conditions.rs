//! How the trials of a verification were simulated, beyond the scenario,
//! the robot and the disturbances: the controller period, the update rule,
//! the target term and how starts were drawn. Carried, with the
//! certificate, in a version-3 gain blob.

use core::fmt;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::scenario::{period_in_range, MAX_DT};

/// The most physics sub-steps per controller period a blob may name.
pub const MAX_SUBSTEPS: u32 = 10_000;

/// How the simulator advanced the robots over one controller period.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[serde(rename_all = "kebab-case")]
pub enum UpdateRule {
    /// The paper's update (rule U1 of `docs/equations.md`).
    Paper,
    /// u held over the period, in this many semi-implicit Euler sub-steps (rule U2).
    Symplectic(u32),
    /// u held over the period, integrated exactly through the actuators'
    /// lag (rule U4): a real robot's motion.
    Exact,
}

/// Which target term the control law used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetPull {
    /// The paper's linear term, equation (4).
    Linear,
    /// Olfati-Saber's bounded pull.
    Bounded,
}

/// How random starts were drawn (rule U3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[serde(rename_all = "kebab-case")]
pub enum StartRule {
    /// Uniform in the spawn box: bodies may start in contact (the paper's).
    Uniform,
    /// Uniform with no two bodies closer than twice the robot radius.
    Apart,
}

/// The conditions of a verification's trials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct TrialConditions {
    /// The controller period dt.
    pub dt: f32,
    /// The update rule.
    pub update: UpdateRule,
    /// The target term.
    pub target: TargetPull,
    /// How starts were drawn.
    pub start: StartRule,
}

/// A [`TrialConditions`] defect.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConditionsError {
    /// dt is not a finite number in [[`MIN_DT`](crate::scenario::MIN_DT), [`MAX_DT`]].
    Dt,
    /// Symplectic sub-steps outside 1 to [`MAX_SUBSTEPS`].
    Substeps(u32),
}

/// [`MAX_DT`] as an integer: the firmware prints errors without float formatting.
const MAX_DT_WHOLE: u32 = MAX_DT as u32;

impl fmt::Display for ConditionsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Dt => {
                write!(f, "trial conditions: dt must be at least 0.000001 and at most {MAX_DT_WHOLE}")
            }
            Self::Substeps(s) => {
                write!(f, "trial conditions: {s} sub-steps; between 1 and {MAX_SUBSTEPS}")
            }
        }
    }
}

impl core::error::Error for ConditionsError {}

impl TrialConditions {
    /// Checks dt (at least [`MIN_DT`](crate::scenario::MIN_DT)) and the sub-steps.
    ///
    /// ```
    /// use flocktune_shared::conditions::*;
    /// let c = TrialConditions {
    ///     dt: 0.02,
    ///     update: UpdateRule::Paper,
    ///     target: TargetPull::Linear,
    ///     start: StartRule::Apart,
    /// };
    /// assert_eq!(c.validate(), Ok(()));
    /// assert_eq!(TrialConditions { dt: 0.0, ..c }.validate(), Err(ConditionsError::Dt));
    /// let c = TrialConditions { update: UpdateRule::Symplectic(0), ..c };
    /// assert_eq!(c.validate(), Err(ConditionsError::Substeps(0)));
    /// ```
    pub fn validate(&self) -> Result<(), ConditionsError> {
        if !period_in_range(self.dt) {
            return Err(ConditionsError::Dt);
        }
        self.update.validate()
    }
}

impl UpdateRule {
    /// Checks the symplectic rule's sub-steps (1 to [`MAX_SUBSTEPS`]).
    ///
    /// ```
    /// use flocktune_shared::conditions::{ConditionsError, UpdateRule};
    /// assert_eq!(UpdateRule::Symplectic(10).validate(), Ok(()));
    /// assert_eq!(UpdateRule::Symplectic(0).validate(), Err(ConditionsError::Substeps(0)));
    /// ```
    // Out of line: the blob, certificate and filter checks share one copy.
    #[inline(never)]
    pub fn validate(&self) -> Result<(), ConditionsError> {
        match *self {
            Self::Symplectic(s) if !(1..=MAX_SUBSTEPS).contains(&s) => Err(ConditionsError::Substeps(s)),
            _ => Ok(()),
        }
    }
}
