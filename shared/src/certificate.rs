//! What a Monte-Carlo verification found for a gain set: carried in a
//! version-2 gain blob, under its CRC, so a robot's gains say how they were
//! checked.

use core::fmt;
use heapless::String;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::robot::{Disturbance, DisturbanceError, RobotModel};
use crate::scenario::{MAX_NAME_LEN, MAX_STEPS};

/// The result of verifying a gain set over random trials.
///
/// Each trial is a fresh random start and disturbance stream drawn from
/// `seed`, simulated for `steps` steps on `scenario` with the blob's robot
/// model and `disturbance`. A contact is two robots closer than twice the
/// robot's radius at any step (the start included); an obstacle entry is a
/// robot closer than its radius to an obstacle's surface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Certificate {
    /// Name of the scenario verified on.
    pub scenario: String<MAX_NAME_LEN>,
    /// Steps per trial.
    pub steps: u32,
    /// The sensing disturbances of every trial.
    pub disturbance: Disturbance,
    /// Number of trials.
    pub trials: u32,
    /// Seed the trials were drawn from.
    pub seed: u64,
    /// Trials in which some pair of robots was in contact.
    pub trials_with_contacts: u32,
    /// Trials in which some robot entered an obstacle.
    pub trials_with_obstacle_entries: u32,
    /// The smallest distance between two robots' centres over all trials.
    pub worst_separation: f32,
    /// The smallest distance from a robot's centre to an obstacle surface
    /// over all trials (negative inside), or none without obstacles.
    pub worst_clearance: Option<f32>,
}

impl Certificate {
    /// Whether no trial had a contact or an obstacle entry.
    ///
    /// ```
    /// # use flocktune_shared::certificate::Certificate;
    /// # use flocktune_shared::robot::Disturbance;
    /// let mut c = Certificate {
    ///     scenario: heapless::String::try_from("paper-free").unwrap(),
    ///     steps: 400,
    ///     disturbance: Disturbance::NONE,
    ///     trials: 100,
    ///     seed: 1,
    ///     trials_with_contacts: 0,
    ///     trials_with_obstacle_entries: 0,
    ///     worst_separation: 1.3,
    ///     worst_clearance: None,
    /// };
    /// assert!(c.is_safe());
    /// c.trials_with_contacts = 1;
    /// assert!(!c.is_safe());
    /// ```
    pub const fn is_safe(&self) -> bool {
        self.trials > 0 && self.trials_with_contacts == 0 && self.trials_with_obstacle_entries == 0
    }

    /// Checks that the certificate describes a verification that could
    /// have happened, and reports the first defect: the scenario name
    /// (no control characters), the steps (1 to
    /// [`MAX_STEPS`]), the disturbance model, the trials (at least one),
    /// the two counts (at most the trials), the worst separation (finite,
    /// non-negative) and the worst clearance (finite, where given).
    ///
    /// Whether it is safe is a separate question ([`Certificate::is_safe`]):
    /// a valid certificate may record contacts.
    ///
    /// ```
    /// # use flocktune_shared::certificate::{Certificate, CertificateError};
    /// # use flocktune_shared::robot::Disturbance;
    /// let c = Certificate {
    ///     scenario: heapless::String::try_from("paper-free").unwrap(),
    ///     steps: 400,
    ///     disturbance: Disturbance::NONE,
    ///     trials: 100,
    ///     seed: 1,
    ///     trials_with_contacts: 3,
    ///     trials_with_obstacle_entries: 0,
    ///     worst_separation: 0.8,
    ///     worst_clearance: None,
    /// };
    /// assert_eq!(c.validate(), Ok(()));
    /// let bad = Certificate { trials_with_contacts: 101, ..c };
    /// assert_eq!(bad.validate(), Err(CertificateError::ContactsAboveTrials(101)));
    /// ```
    pub fn validate(&self) -> Result<(), CertificateError> {
        if self.scenario.chars().any(char::is_control) {
            return Err(CertificateError::ScenarioName);
        }
        if self.steps == 0 {
            return Err(CertificateError::NoSteps);
        }
        if self.steps > MAX_STEPS {
            return Err(CertificateError::TooManySteps(self.steps));
        }
        self.disturbance.validate().map_err(CertificateError::Disturbance)?;
        if self.trials == 0 {
            return Err(CertificateError::NoTrials);
        }
        if self.trials_with_contacts > self.trials {
            return Err(CertificateError::ContactsAboveTrials(self.trials_with_contacts));
        }
        if self.trials_with_obstacle_entries > self.trials {
            return Err(CertificateError::ObstacleEntriesAboveTrials(self.trials_with_obstacle_entries));
        }
        if !(self.worst_separation.is_finite() && self.worst_separation >= 0.0) {
            return Err(CertificateError::WorstSeparation);
        }
        if self.worst_clearance.is_some_and(|c| !c.is_finite()) {
            return Err(CertificateError::WorstClearance);
        }
        Ok(())
    }
}

impl Certificate {
    /// Checks that the certificate is consistent with the robot it was made
    /// for: no trial with contacts yet a separation below 2 x radius, or no
    /// obstacle entry yet a clearance below the radius, is refused (to a
    /// relative 1e-6, for rounding to `f32`).
    ///
    /// ```
    /// # use flocktune_shared::certificate::{Certificate, CertificateError};
    /// # use flocktune_shared::robot::{Disturbance, RobotModel};
    /// let c = Certificate {
    ///     scenario: heapless::String::try_from("paper-free").unwrap(),
    ///     steps: 400,
    ///     disturbance: Disturbance::NONE,
    ///     trials: 100,
    ///     seed: 1,
    ///     trials_with_contacts: 0,
    ///     trials_with_obstacle_entries: 0,
    ///     worst_separation: 0.1,
    ///     worst_clearance: None,
    /// };
    /// assert_eq!(c.check_for(&RobotModel::PAPER), Err(CertificateError::SeparationBelowContact));
    /// ```
    pub fn check_for(&self, robot: &RobotModel) -> Result<(), CertificateError> {
        let below = |value: f32, bound: f32| value < bound * (1.0 - 1e-6);
        if self.trials_with_contacts == 0 && below(self.worst_separation, 2.0 * robot.radius) {
            return Err(CertificateError::SeparationBelowContact);
        }
        if self.trials_with_obstacle_entries == 0
            && self.worst_clearance.is_some_and(|c| below(c, robot.radius))
        {
            return Err(CertificateError::ClearanceBelowRadius);
        }
        Ok(())
    }
}

/// Why [`Certificate::validate`] refused a certificate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CertificateError {
    /// The scenario name holds a control character.
    ScenarioName,
    /// The trials ran for zero steps.
    NoSteps,
    /// The trials ran for more than [`MAX_STEPS`] steps.
    TooManySteps(u32),
    /// The disturbance model is invalid.
    Disturbance(DisturbanceError),
    /// The certificate records no trials.
    NoTrials,
    /// More trials with contacts than trials.
    ContactsAboveTrials(u32),
    /// More trials with obstacle entries than trials.
    ObstacleEntriesAboveTrials(u32),
    /// The worst separation is not a finite, non-negative distance.
    WorstSeparation,
    /// The worst clearance is given but not a finite number.
    WorstClearance,
    /// No trial had contacts, yet the worst separation is below 2 x radius.
    SeparationBelowContact,
    /// No trial had obstacle entries, yet the worst clearance is below the radius.
    ClearanceBelowRadius,
}

impl fmt::Display for CertificateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("certificate: ")?;
        match self {
            Self::ScenarioName => f.write_str("the scenario name holds a control character"),
            Self::NoSteps => f.write_str("the trials ran for zero steps"),
            Self::TooManySteps(n) => write!(f, "{n} steps per trial exceed {MAX_STEPS}"),
            Self::Disturbance(e) => e.fmt(f),
            Self::NoTrials => f.write_str("no trials were run"),
            Self::ContactsAboveTrials(n) => {
                write!(f, "{n} trials with contacts, more than the trials run")
            }
            Self::ObstacleEntriesAboveTrials(n) => {
                write!(f, "{n} trials with obstacle entries, more than the trials run")
            }
            Self::WorstSeparation => {
                f.write_str("the worst separation must be a finite, non-negative distance")
            }
            Self::WorstClearance => f.write_str("the worst clearance must be a finite number"),
            Self::SeparationBelowContact => f.write_str(
                "no trial had contacts, yet the worst separation is below twice the robot's radius",
            ),
            Self::ClearanceBelowRadius => f.write_str(
                "no trial had obstacle entries, yet the worst clearance is below the robot's radius",
            ),
        }
    }
}

impl core::error::Error for CertificateError {}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> Certificate {
        Certificate {
            scenario: String::try_from("paper-obstacles").unwrap(),
            steps: 400,
            disturbance: Disturbance::NONE,
            trials: 10,
            seed: 7,
            trials_with_contacts: 0,
            trials_with_obstacle_entries: 10,
            worst_separation: 0.0,
            worst_clearance: Some(-1.5),
        }
    }

    #[test]
    fn each_defect_is_named() {
        let c = good();
        assert_eq!(c.validate(), Ok(()));
        assert!(!c.is_safe(), "obstacle entries");
        let name = String::try_from("a\nb").unwrap();
        assert_eq!(Certificate { scenario: name, ..good() }.validate(), Err(CertificateError::ScenarioName));
        assert_eq!(Certificate { steps: 0, ..good() }.validate(), Err(CertificateError::NoSteps));
        assert_eq!(Certificate { steps: MAX_STEPS, ..good() }.validate(), Ok(()));
        assert_eq!(
            Certificate { steps: MAX_STEPS + 1, ..good() }.validate(),
            Err(CertificateError::TooManySteps(MAX_STEPS + 1))
        );
        let noisy = Disturbance { loss: 2.0, ..Disturbance::NONE };
        assert_eq!(
            Certificate { disturbance: noisy, ..good() }.validate(),
            Err(CertificateError::Disturbance(DisturbanceError::Loss))
        );
        assert_eq!(
            Certificate { trials: 0, trials_with_obstacle_entries: 0, ..good() }.validate(),
            Err(CertificateError::NoTrials)
        );
        assert_eq!(
            Certificate { trials_with_contacts: 11, ..good() }.validate(),
            Err(CertificateError::ContactsAboveTrials(11))
        );
        assert_eq!(
            Certificate { trials_with_obstacle_entries: 11, ..good() }.validate(),
            Err(CertificateError::ObstacleEntriesAboveTrials(11))
        );
        for bad in [-0.1, f32::NAN, f32::INFINITY] {
            assert_eq!(
                Certificate { worst_separation: bad, ..good() }.validate(),
                Err(CertificateError::WorstSeparation),
                "{bad}"
            );
        }
        for bad in [f32::NAN, f32::NEG_INFINITY] {
            assert_eq!(
                Certificate { worst_clearance: Some(bad), ..good() }.validate(),
                Err(CertificateError::WorstClearance),
                "{bad}"
            );
        }
        assert_eq!(Certificate { worst_clearance: None, ..good() }.validate(), Ok(()));
    }

    #[test]
    fn errors_read_as_sentences() {
        let mut s = String::<128>::new();
        fmt::write(&mut s, format_args!("{}", CertificateError::ContactsAboveTrials(11))).unwrap();
        assert_eq!(s, "certificate: 11 trials with contacts, more than the trials run");
    }
}
