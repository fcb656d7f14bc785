//! What a Monte-Carlo verification of a gain set found, and what it was
//! run on: carried in a gain blob, under its CRC, so a robot's gains say
//! how they were checked.
//!
//! A version-4 [`Certificate`] names the scenario its trials ran on with
//! the facts a robot can check it against ([`ScenarioFacts`]), the
//! conditions of the trials ([`TrialConditions`]), what they found, and a
//! digest of everything it certifies ([`SubjectDigest`]: the gains,
//! parameters, robot, safety filter, flock and the certificate's own
//! fields), so that a certificate moved onto other gains, or gains edited
//! under their certificate, no longer read as certified. Version-2 and
//! version-3 blobs carry the older [`CertificateV3`], which binds no gains.

use core::fmt;
use heapless::String;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::conditions::{ConditionsError, TrialConditions};
use crate::risk::RiskBound;
use crate::robot::{Disturbance, DisturbanceError, RobotModel};
use crate::scenario::{MAX_NAME_LEN, MAX_OBSTACLES, MAX_STEPS};

/// Bytes of a [`SubjectDigest`].
pub const SUBJECT_DIGEST_LEN: usize = 16;

/// The digest of what a certificate certifies: the first 16 bytes of the
/// SHA-512 of a fixed prefix and the blob's payload up to the digest, that
/// is the whole record (gains, parameters, robot, safety filter, flock)
/// and the certificate's other fields (computed by the firmware crate's
/// `deploy::blob::payload_digest`; `docs/wire-format.md`).
///
/// In a human-readable format (a TOML twin, JSON) it is 32 hexadecimal
/// digits; in a blob, its 16 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, MaxSize)]
pub struct SubjectDigest(pub [u8; SUBJECT_DIGEST_LEN]);

impl Serialize for SubjectDigest {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        if serializer.is_human_readable() {
            serializer.collect_str(self)
        } else {
            self.0.serialize(serializer)
        }
    }
}

impl<'de> Deserialize<'de> for SubjectDigest {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Hex;
        impl serde::de::Visitor<'_> for Hex {
            type Value = SubjectDigest;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("32 hexadecimal digits")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<SubjectDigest, E> {
                SubjectDigest::parse(v).ok_or_else(|| E::invalid_value(serde::de::Unexpected::Str(v), &self))
            }
        }
        if deserializer.is_human_readable() {
            deserializer.deserialize_str(Hex)
        } else {
            <[u8; SUBJECT_DIGEST_LEN]>::deserialize(deserializer).map(Self)
        }
    }
}

impl fmt::Display for SubjectDigest {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.iter().try_for_each(|b| write!(f, "{b:02x}"))
    }
}

impl SubjectDigest {
    /// Reads 32 hexadecimal digits (either case); `None` for anything else.
    ///
    /// ```
    /// use flocktune_shared::certificate::SubjectDigest;
    /// let d = SubjectDigest::parse("00112233445566778899AABBCCDDEEFF").unwrap();
    /// assert_eq!(d.to_string(), "00112233445566778899aabbccddeeff");
    /// assert_eq!(SubjectDigest::parse("0011"), None);
    /// ```
    pub fn parse(text: &str) -> Option<Self> {
        let digits = text.as_bytes();
        if digits.len() != 2 * SUBJECT_DIGEST_LEN {
            return None;
        }
        let mut out = [0u8; SUBJECT_DIGEST_LEN];
        for (byte, pair) in out.iter_mut().zip(digits.chunks_exact(2)) {
            let digit = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
            *byte = (digit(pair[0])? << 4) | digit(pair[1])?;
        }
        Some(Self(out))
    }
}

/// What a robot can check of the scenario a certificate's trials ran on:
/// its own length and period, and how many obstacles it has.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ScenarioFacts {
    /// The scenario's iterations Kd.
    pub steps: u32,
    /// The scenario's controller period dt.
    pub dt: f32,
    /// The scenario's obstacles.
    pub obstacles: u16,
}

/// The result of verifying a gain set over random trials (blob format 4).
///
/// Each trial is a fresh random start and disturbance stream drawn from
/// `seed`, simulated for `steps` steps of `conditions.dt` on `scenario`
/// with the blob's robot model and `disturbance`. A contact is two robots
/// closer than twice the robot's radius at any step (the start included);
/// an obstacle entry is a robot closer than its radius to an obstacle's
/// surface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Certificate {
    /// Name of the scenario verified on.
    pub scenario: String<MAX_NAME_LEN>,
    /// What the scenario itself is: its steps, dt and obstacles.
    pub scenario_facts: ScenarioFacts,
    /// Steps per trial.
    pub steps: u32,
    /// How the trials were simulated: their dt, update rule, target term
    /// and start rule.
    pub conditions: TrialConditions,
    /// The sensing disturbances of every trial.
    pub disturbance: Disturbance,
    /// Number of trials.
    pub trials: u32,
    /// Seed the trials were drawn from.
    #[serde(with = "crate::wide")]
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
    /// The digest of what the certificate certifies.
    pub subject: SubjectDigest,
}

/// The certificate of a version-2 or version-3 blob: what it found, on
/// which scenario and trials, without the scenario's facts, the
/// conditions (a version-3 record carries them beside it) or a digest of
/// the gains: it binds none, and reads as no certificate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct CertificateV3 {
    /// Name of the scenario verified on.
    pub scenario: String<MAX_NAME_LEN>,
    /// Steps per trial.
    pub steps: u32,
    /// The sensing disturbances of every trial.
    pub disturbance: Disturbance,
    /// Number of trials.
    pub trials: u32,
    /// Seed the trials were drawn from.
    #[serde(with = "crate::wide")]
    pub seed: u64,
    /// Trials in which some pair of robots was in contact.
    pub trials_with_contacts: u32,
    /// Trials in which some robot entered an obstacle.
    pub trials_with_obstacle_entries: u32,
    /// The smallest distance between two robots' centres over all trials.
    pub worst_separation: f32,
    /// The smallest distance to an obstacle surface, or none.
    pub worst_clearance: Option<f32>,
}

impl Certificate {
    /// Whether no trial had a contact or an obstacle entry (and there was a trial).
    pub const fn is_safe(&self) -> bool {
        self.trials > 0 && self.trials_with_contacts == 0 && self.trials_with_obstacle_entries == 0
    }

    /// The trials that failed, at most: those with a contact plus those
    /// with an obstacle entry (a trial with both counts twice), capped at
    /// the trials.
    pub fn failing_trials(&self) -> u32 {
        self.trials_with_contacts.saturating_add(self.trials_with_obstacle_entries).min(self.trials)
    }

    /// The 95 % upper bound on the per-run probability of a contact or an
    /// obstacle entry that the certificate's trials give (rule V4,
    /// [`RiskBound::of`]); `None` for a certificate of no trials.
    pub fn risk_bound(&self) -> Option<RiskBound> {
        RiskBound::of(self.trials, self.failing_trials())
    }

    /// The risk bound of a certificate of no failing trial, computed
    /// without the general case's code (what a robot's boot line prints
    /// for certified gains); `None` for any other.
    pub fn clean_risk_bound(&self) -> Option<RiskBound> {
        (self.trials > 0 && self.failing_trials() == 0).then(|| RiskBound::clean(self.trials))
    }

    /// Checks that the certificate's fields are each possible, and reports
    /// the first defect: the scenario name (no control characters), the
    /// scenario's facts (steps 1 to [`MAX_STEPS`], a valid dt, at most
    /// [`MAX_OBSTACLES`] obstacles), the steps (1 to [`MAX_STEPS`]), the
    /// trial conditions, the disturbance model, the trials (at least one),
    /// the two counts (at most the trials), the worst separation (finite,
    /// non-negative) and the worst clearance (finite, where given).
    ///
    /// Whether it is safe ([`Certificate::is_safe`]) and whether what it
    /// claims is enough to run gains on (the firmware's certificate
    /// policy) are separate questions: a valid certificate may record
    /// contacts.
    pub fn validate(&self) -> Result<(), CertificateError> {
        if self.scenario.chars().any(char::is_control) {
            return Err(CertificateError::ScenarioName);
        }
        let facts = &self.scenario_facts;
        if facts.steps == 0 || facts.steps > MAX_STEPS {
            return Err(CertificateError::ScenarioSteps(facts.steps));
        }
        if !crate::scenario::period_in_range(facts.dt) {
            return Err(CertificateError::ScenarioDt);
        }
        if usize::from(facts.obstacles) > MAX_OBSTACLES {
            return Err(CertificateError::ScenarioObstacles(facts.obstacles));
        }
        if self.steps == 0 {
            return Err(CertificateError::NoSteps);
        }
        if self.steps > MAX_STEPS {
            return Err(CertificateError::TooManySteps(self.steps));
        }
        self.conditions.validate().map_err(CertificateError::Conditions)?;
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

    /// Checks that the certificate is consistent with the robot it was made
    /// for: no trial with contacts yet a separation below 2 x radius, or no
    /// obstacle entry yet a clearance below the radius, is refused (to a
    /// relative 1e-6, for rounding to `f32`).
    pub fn check_for(&self, robot: &RobotModel) -> Result<(), CertificateError> {
        check_worst(
            robot,
            (self.trials_with_contacts, self.worst_separation),
            (self.trials_with_obstacle_entries, self.worst_clearance),
        )
    }
}

/// [`Certificate::check_for`] on the counts and worst distances of either version.
fn check_worst(
    robot: &RobotModel,
    (contacts, separation): (u32, f32),
    (entries, clearance): (u32, Option<f32>),
) -> Result<(), CertificateError> {
    let below = |value: f32, bound: f32| value < bound * (1.0 - 1e-6);
    if contacts == 0 && below(separation, 2.0 * robot.radius) {
        return Err(CertificateError::SeparationBelowContact);
    }
    if entries == 0 && clearance.is_some_and(|c| below(c, robot.radius)) {
        return Err(CertificateError::ClearanceBelowRadius);
    }
    Ok(())
}

impl CertificateV3 {
    /// [`Certificate::check_for`].
    pub fn check_for(&self, robot: &RobotModel) -> Result<(), CertificateError> {
        check_worst(
            robot,
            (self.trials_with_contacts, self.worst_separation),
            (self.trials_with_obstacle_entries, self.worst_clearance),
        )
    }

    /// The checks of [`Certificate::validate`] that apply to it.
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

/// Why [`Certificate::validate`] refused a certificate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CertificateError {
    /// The scenario name holds a control character.
    ScenarioName,
    /// The scenario's own steps are zero or above [`MAX_STEPS`].
    ScenarioSteps(u32),
    /// The scenario's own dt is not a valid controller period.
    ScenarioDt,
    /// The scenario has more than [`MAX_OBSTACLES`] obstacles.
    ScenarioObstacles(u16),
    /// The trials ran for zero steps.
    NoSteps,
    /// The trials ran for more than [`MAX_STEPS`] steps.
    TooManySteps(u32),
    /// The trial conditions are invalid.
    Conditions(ConditionsError),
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
            Self::ScenarioSteps(n) => write!(f, "the scenario's {n} steps are not between 1 and {MAX_STEPS}"),
            Self::ScenarioDt => f.write_str("the scenario's dt is not a valid controller period"),
            Self::ScenarioObstacles(n) => write!(f, "{n} obstacles exceed {MAX_OBSTACLES}"),
            Self::NoSteps => f.write_str("the trials ran for zero steps"),
            Self::TooManySteps(n) => write!(f, "{n} steps per trial exceed {MAX_STEPS}"),
            Self::Conditions(e) => e.fmt(f),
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
    use crate::conditions::{StartRule, TargetPull, UpdateRule};

    fn good() -> Certificate {
        Certificate {
            scenario: String::try_from("paper-obstacles").unwrap(),
            scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 2 },
            steps: 400,
            conditions: TrialConditions {
                dt: 0.02,
                update: UpdateRule::Paper,
                target: TargetPull::Linear,
                start: StartRule::Apart,
            },
            disturbance: Disturbance::NONE,
            trials: 10,
            seed: 7,
            trials_with_contacts: 0,
            trials_with_obstacle_entries: 10,
            worst_separation: 0.0,
            worst_clearance: Some(-1.5),
            subject: SubjectDigest([0; SUBJECT_DIGEST_LEN]),
        }
    }

    #[test]
    fn each_defect_is_named() {
        let c = good();
        assert_eq!(c.validate(), Ok(()));
        assert!(!c.is_safe(), "obstacle entries");
        let name = String::try_from("a\nb").unwrap();
        assert_eq!(Certificate { scenario: name, ..good() }.validate(), Err(CertificateError::ScenarioName));
        let facts = |steps, dt, obstacles| Certificate {
            scenario_facts: ScenarioFacts { steps, dt, obstacles },
            ..good()
        };
        assert_eq!(facts(0, 0.02, 0).validate(), Err(CertificateError::ScenarioSteps(0)));
        assert_eq!(facts(400, 1e-30, 0).validate(), Err(CertificateError::ScenarioDt));
        assert_eq!(facts(400, f32::NAN, 0).validate(), Err(CertificateError::ScenarioDt));
        assert_eq!(facts(400, 0.02, 65).validate(), Err(CertificateError::ScenarioObstacles(65)));
        assert_eq!(Certificate { steps: 0, ..good() }.validate(), Err(CertificateError::NoSteps));
        assert_eq!(Certificate { steps: MAX_STEPS, ..good() }.validate(), Ok(()));
        assert_eq!(
            Certificate { steps: MAX_STEPS + 1, ..good() }.validate(),
            Err(CertificateError::TooManySteps(MAX_STEPS + 1))
        );
        let conditions = TrialConditions { dt: 0.0, ..good().conditions };
        assert_eq!(
            Certificate { conditions, ..good() }.validate(),
            Err(CertificateError::Conditions(ConditionsError::Dt))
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
        let safe = Certificate { trials_with_obstacle_entries: 0, ..good() };
        assert!(safe.is_safe());
        assert_eq!(
            Certificate { worst_separation: 0.1, ..safe.clone() }.check_for(&RobotModel::PAPER),
            Err(CertificateError::SeparationBelowContact)
        );
    }

    #[test]
    fn errors_read_as_sentences() {
        let mut s = String::<128>::new();
        fmt::write(&mut s, format_args!("{}", CertificateError::ContactsAboveTrials(11))).unwrap();
        assert_eq!(s, "certificate: 11 trials with contacts, more than the trials run");
    }

    #[test]
    fn the_largest_certificate() {
        // Name 33, facts 5 + 4 + 3, steps 5, conditions 12, disturbance 17,
        // trials 5, seed 10, counts 10, separation 4, clearance 5, digest 16.
        assert_eq!(Certificate::POSTCARD_MAX_SIZE, 33 + 12 + 5 + 12 + 17 + 5 + 10 + 10 + 4 + 5 + 16);
        assert_eq!(CertificateV3::POSTCARD_MAX_SIZE, 89);
    }
}
