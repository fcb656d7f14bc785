//! What a Monte-Carlo verification of a gain set found, and what it was
//! run on: carried in a gain blob, under its CRC, so a robot's gains say
//! how they were checked.
//!
//! A version-6 [`Certificate`] names each scenario its trials ran on (at
//! most [`MAX_COVERED_SCENARIOS`]: the gains' own first) with the facts a
//! robot can check it against ([`ScenarioFacts`]) and what its trials
//! found ([`ScenarioTrials`]), the conditions of the trials
//! ([`TrialConditions`]), and a digest of everything it certifies
//! ([`SubjectDigest`]: the gains, parameters, robot, safety filter, flock
//! and the certificate's own fields), so that a certificate moved onto
//! other gains, or gains edited under their certificate, no longer read as
//! certified. Version-4 and version-5 blobs carry [`CertificateV5`], the
//! same for one scenario; version-2 and version-3 blobs the older
//! [`CertificateV3`], which binds no gains.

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

/// The trials of `trials` that failed as a certificate counts them (rule
/// V4): those with a contact plus those with an obstacle entry (a trial
/// with both counts twice), capped at the trials.
pub fn failing_trials(trials: u32, contacts: u32, entries: u32) -> u32 {
    contacts.saturating_add(entries).min(trials)
}

/// The bound a certificate of scenarios whose trials found `counts`
/// (trials, trials with contacts, trials with obstacle entries, per
/// scenario) states (rule V4): the largest of the scenarios' own, each
/// from its own [`failing_trials`]; `None` for no scenario, or one of no
/// trials.
pub fn largest_bound(counts: impl IntoIterator<Item = (u32, u32, u32)>) -> Option<RiskBound> {
    let mut worst: Option<RiskBound> = None;
    for (trials, contacts, entries) in counts {
        let bound = RiskBound::of(trials, failing_trials(trials, contacts, entries))?;
        worst = Some(worst.map_or(bound, |w| w.max(bound)));
    }
    worst
}

/// The most scenarios one certificate covers: free space and obstacles.
/// Every byte of a certificate is held on the robot's stack as its image
/// boots (`docs/memory.md`), so the bound is kept to what `optimize --also-on`
/// certifies.
pub const MAX_COVERED_SCENARIOS: usize = 2;

/// What the trials on one scenario found (a part of a version-6
/// [`Certificate`]).
///
/// Each trial is a fresh random start and disturbance stream drawn from
/// `seed`, simulated for `steps` steps of the certificate's
/// `conditions.dt` on `scenario` with the blob's robot model and the
/// certificate's `disturbance`. A contact is two robots closer than twice
/// the robot's radius at any step (the start included); an obstacle entry
/// is a robot closer than its radius to an obstacle's surface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ScenarioTrials {
    /// Name of the scenario verified on.
    pub scenario: String<MAX_NAME_LEN>,
    /// What the scenario itself is: its steps, dt and obstacles.
    pub scenario_facts: ScenarioFacts,
    /// Steps per trial.
    pub steps: u32,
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
}

impl ScenarioTrials {
    /// Whether no trial had a contact or an obstacle entry (and there was a trial).
    pub const fn is_safe(&self) -> bool {
        self.trials > 0 && self.trials_with_contacts == 0 && self.trials_with_obstacle_entries == 0
    }

    /// The trials that failed, at most: those with a contact plus those
    /// with an obstacle entry (a trial with both counts twice), capped at
    /// the trials.
    pub fn failing_trials(&self) -> u32 {
        failing_trials(self.trials, self.trials_with_contacts, self.trials_with_obstacle_entries)
    }

    /// The 95 % upper bound on the per-run probability of a contact or an
    /// obstacle entry on this scenario (rule V4, [`RiskBound::of`]);
    /// `None` for no trials.
    pub fn risk_bound(&self) -> Option<RiskBound> {
        RiskBound::of(self.trials, self.failing_trials())
    }

    /// The checks of [`Certificate::validate`] on one scenario's part.
    fn validate(&self) -> Result<(), CertificateError> {
        if self.scenario.is_empty() {
            return Err(CertificateError::NoScenarioName);
        }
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
        check_counts(
            self.trials,
            (self.trials_with_contacts, self.worst_separation),
            (self.trials_with_obstacle_entries, self.worst_clearance),
        )
    }
}

/// The result of verifying a gain set over random trials on each of the
/// scenarios its robots will meet (blob format 6): per scenario, what its
/// trials found; for all, how they were simulated and the digest of what
/// the certificate certifies. The first scenario is the one the gains
/// were tuned on (the record's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Certificate {
    /// What the trials on each covered scenario found, the gains' own first.
    pub scenarios: heapless::Vec<ScenarioTrials, MAX_COVERED_SCENARIOS>,
    /// How the trials were simulated: their dt, update rule, target term
    /// and start rule.
    pub conditions: TrialConditions,
    /// The sensing disturbances of every trial.
    pub disturbance: Disturbance,
    /// The digest of what the certificate certifies.
    pub subject: SubjectDigest,
}

/// The certificate of a version-4 or version-5 blob: one scenario's
/// trials, the conditions and the digest (it reads as a version-6
/// [`Certificate`] covering that scenario alone).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct CertificateV5 {
    /// Name of the scenario verified on.
    pub scenario: String<MAX_NAME_LEN>,
    /// What the scenario itself is: its steps, dt and obstacles.
    pub scenario_facts: ScenarioFacts,
    /// Steps per trial.
    pub steps: u32,
    /// How the trials were simulated.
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
    /// The smallest distance to an obstacle surface, or none.
    pub worst_clearance: Option<f32>,
    /// The digest of what the certificate certifies.
    pub subject: SubjectDigest,
}

impl From<CertificateV5> for Certificate {
    /// The one scenario's trials as a version-6 certificate's only part.
    fn from(v5: CertificateV5) -> Self {
        let mut scenarios = heapless::Vec::new();
        // One part fits a vector of at least one (MAX_COVERED_SCENARIOS >= 1).
        let _ = scenarios.push(ScenarioTrials {
            scenario: v5.scenario,
            scenario_facts: v5.scenario_facts,
            steps: v5.steps,
            trials: v5.trials,
            seed: v5.seed,
            trials_with_contacts: v5.trials_with_contacts,
            trials_with_obstacle_entries: v5.trials_with_obstacle_entries,
            worst_separation: v5.worst_separation,
            worst_clearance: v5.worst_clearance,
        });
        Self { scenarios, conditions: v5.conditions, disturbance: v5.disturbance, subject: v5.subject }
    }
}

const _: () = assert!(MAX_COVERED_SCENARIOS >= 1);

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
    /// The scenario the gains were tuned on: the first covered (a valid
    /// certificate has one).
    pub fn primary(&self) -> Option<&ScenarioTrials> {
        self.scenarios.first()
    }

    /// The covered scenario named `name`, if the certificate covers it.
    pub fn covering(&self, name: &str) -> Option<&ScenarioTrials> {
        self.scenarios.iter().find(|s| s.scenario == name)
    }

    /// Whether no trial on any covered scenario had a contact or an
    /// obstacle entry (and each had a trial).
    pub fn is_safe(&self) -> bool {
        !self.scenarios.is_empty() && self.scenarios.iter().all(ScenarioTrials::is_safe)
    }

    /// The trials on every covered scenario.
    pub fn trials(&self) -> u32 {
        self.scenarios.iter().fold(0, |n, s| n.saturating_add(s.trials))
    }

    /// The trials of the covered scenario with the fewest.
    pub fn fewest_trials(&self) -> u32 {
        self.scenarios.iter().map(|s| s.trials).min().unwrap_or(0)
    }

    /// Trials with a contact, on every covered scenario.
    pub fn trials_with_contacts(&self) -> u32 {
        self.scenarios.iter().fold(0, |n, s| n.saturating_add(s.trials_with_contacts))
    }

    /// Trials with an obstacle entry, on every covered scenario.
    pub fn trials_with_obstacle_entries(&self) -> u32 {
        self.scenarios.iter().fold(0, |n, s| n.saturating_add(s.trials_with_obstacle_entries))
    }

    /// The trials that failed on every covered scenario, at most
    /// ([`ScenarioTrials::failing_trials`] summed).
    pub fn failing_trials(&self) -> u32 {
        self.scenarios.iter().fold(0, |n, s| n.saturating_add(s.failing_trials()))
    }

    /// The smallest distance between two robots over every trial.
    pub fn worst_separation(&self) -> f32 {
        self.scenarios.iter().map(|s| s.worst_separation).fold(f32::INFINITY, f32::min)
    }

    /// The 95 % upper bound on the per-run probability of a contact or an
    /// obstacle entry on whichever covered scenario the robots meet (rule
    /// V4): the largest of the scenarios' own bounds, each from its own
    /// trials ([`ScenarioTrials::risk_bound`]), so that it holds for a
    /// robot that only ever meets one of them; `None` for no trials.
    pub fn risk_bound(&self) -> Option<RiskBound> {
        largest_bound(
            self.scenarios.iter().map(|s| (s.trials, s.trials_with_contacts, s.trials_with_obstacle_entries)),
        )
    }

    /// The risk bound of a certificate of no failing trial, computed
    /// without the general case's code (what a robot's boot line prints
    /// for certified gains: the bound of the fewest trials); `None` for
    /// any other.
    pub fn clean_risk_bound(&self) -> Option<RiskBound> {
        self.is_safe().then(|| RiskBound::clean(self.fewest_trials()))
    }

    /// Checks that the certificate's fields are each possible, and reports
    /// the first defect: at least one scenario, none twice; per scenario
    /// its name (not empty, no control characters), its facts (steps 1 to
    /// [`MAX_STEPS`], a valid dt, at most [`MAX_OBSTACLES`] obstacles), the
    /// steps (1 to [`MAX_STEPS`]), the trials (at least one), the two
    /// counts (at most the trials), the worst separation (finite,
    /// non-negative) and the worst clearance (finite, where given); then
    /// the trial conditions and the disturbance model.
    ///
    /// Whether it is safe ([`Certificate::is_safe`]) and whether what it
    /// claims is enough to run gains on (the firmware's certificate
    /// policy) are separate questions: a valid certificate may record
    /// contacts.
    pub fn validate(&self) -> Result<(), CertificateError> {
        if self.scenarios.is_empty() {
            return Err(CertificateError::NoScenarios);
        }
        for (i, s) in self.scenarios.iter().enumerate() {
            s.validate()?;
            if self.scenarios[..i].iter().any(|t| t.scenario == s.scenario) {
                return Err(CertificateError::RepeatedScenario);
            }
        }
        self.conditions.validate().map_err(CertificateError::Conditions)?;
        self.disturbance.validate().map_err(CertificateError::Disturbance)?;
        Ok(())
    }

    /// Checks that the certificate is consistent with the robot it was made
    /// for: no scenario with no contacts yet a separation below 2 x radius,
    /// or no obstacle entry yet a clearance below the radius, is refused
    /// (to a relative 1e-6, for rounding to `f32`).
    pub fn check_for(&self, robot: &RobotModel) -> Result<(), CertificateError> {
        self.scenarios.iter().try_for_each(|s| {
            check_worst(
                robot,
                (s.trials_with_contacts, s.worst_separation),
                (s.trials_with_obstacle_entries, s.worst_clearance),
            )
        })
    }
}

/// The count checks of a certificate of either version: at least one
/// trial, counts at most the trials, a finite non-negative separation and
/// a finite clearance where given.
fn check_counts(
    trials: u32,
    (contacts, separation): (u32, f32),
    (entries, clearance): (u32, Option<f32>),
) -> Result<(), CertificateError> {
    if trials == 0 {
        return Err(CertificateError::NoTrials);
    }
    if contacts > trials {
        return Err(CertificateError::ContactsAboveTrials(contacts));
    }
    if entries > trials {
        return Err(CertificateError::ObstacleEntriesAboveTrials(entries));
    }
    if !(separation.is_finite() && separation >= 0.0) {
        return Err(CertificateError::WorstSeparation);
    }
    if clearance.is_some_and(|c| !c.is_finite()) {
        return Err(CertificateError::WorstClearance);
    }
    Ok(())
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
        check_counts(
            self.trials,
            (self.trials_with_contacts, self.worst_separation),
            (self.trials_with_obstacle_entries, self.worst_clearance),
        )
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
    /// The certificate covers no scenario.
    NoScenarios,
    /// A covered scenario has no name.
    NoScenarioName,
    /// The certificate covers one scenario twice.
    RepeatedScenario,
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
            Self::NoScenarios => f.write_str("it covers no scenario"),
            Self::NoScenarioName => f.write_str("a scenario it covers has no name"),
            Self::RepeatedScenario => f.write_str("it covers one scenario twice"),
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

    fn part() -> ScenarioTrials {
        ScenarioTrials {
            scenario: String::try_from("paper-obstacles").unwrap(),
            scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 2 },
            steps: 400,
            trials: 10,
            seed: 7,
            trials_with_contacts: 0,
            trials_with_obstacle_entries: 10,
            worst_separation: 0.0,
            worst_clearance: Some(-1.5),
        }
    }

    fn with(parts: &[ScenarioTrials]) -> Certificate {
        Certificate {
            scenarios: heapless::Vec::from_slice(parts).unwrap(),
            conditions: TrialConditions {
                dt: 0.02,
                update: UpdateRule::Paper,
                target: TargetPull::Linear,
                start: StartRule::Apart,
            },
            disturbance: Disturbance::NONE,
            subject: SubjectDigest([0; SUBJECT_DIGEST_LEN]),
        }
    }

    fn good() -> Certificate {
        with(&[part()])
    }

    fn one(p: ScenarioTrials) -> Result<(), CertificateError> {
        with(&[p]).validate()
    }

    #[test]
    fn each_defect_is_named() {
        let c = good();
        assert_eq!(c.validate(), Ok(()));
        assert!(!c.is_safe(), "obstacle entries");
        let name = String::try_from("a\nb").unwrap();
        assert_eq!(one(ScenarioTrials { scenario: name, ..part() }), Err(CertificateError::ScenarioName));
        let facts = |steps, dt, obstacles| ScenarioTrials {
            scenario_facts: ScenarioFacts { steps, dt, obstacles },
            ..part()
        };
        assert_eq!(one(facts(0, 0.02, 0)), Err(CertificateError::ScenarioSteps(0)));
        assert_eq!(one(facts(400, 1e-30, 0)), Err(CertificateError::ScenarioDt));
        assert_eq!(one(facts(400, f32::NAN, 0)), Err(CertificateError::ScenarioDt));
        assert_eq!(one(facts(400, 0.02, 65)), Err(CertificateError::ScenarioObstacles(65)));
        assert_eq!(one(ScenarioTrials { steps: 0, ..part() }), Err(CertificateError::NoSteps));
        assert_eq!(one(ScenarioTrials { steps: MAX_STEPS, ..part() }), Ok(()));
        assert_eq!(
            one(ScenarioTrials { steps: MAX_STEPS + 1, ..part() }),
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
            one(ScenarioTrials { trials: 0, trials_with_obstacle_entries: 0, ..part() }),
            Err(CertificateError::NoTrials)
        );
        assert_eq!(
            one(ScenarioTrials { trials_with_contacts: 11, ..part() }),
            Err(CertificateError::ContactsAboveTrials(11))
        );
        assert_eq!(
            one(ScenarioTrials { trials_with_obstacle_entries: 11, ..part() }),
            Err(CertificateError::ObstacleEntriesAboveTrials(11))
        );
        for bad in [-0.1, f32::NAN, f32::INFINITY] {
            assert_eq!(
                one(ScenarioTrials { worst_separation: bad, ..part() }),
                Err(CertificateError::WorstSeparation),
                "{bad}"
            );
        }
        for bad in [f32::NAN, f32::NEG_INFINITY] {
            assert_eq!(
                one(ScenarioTrials { worst_clearance: Some(bad), ..part() }),
                Err(CertificateError::WorstClearance),
                "{bad}"
            );
        }
        assert_eq!(one(ScenarioTrials { worst_clearance: None, ..part() }), Ok(()));
        assert_eq!(with(&[]).validate(), Err(CertificateError::NoScenarios));
        assert_eq!(
            one(ScenarioTrials { scenario: String::new(), ..part() }),
            Err(CertificateError::NoScenarioName)
        );
        assert_eq!(with(&[part(), part()]).validate(), Err(CertificateError::RepeatedScenario));
        let safe = with(&[ScenarioTrials { trials_with_obstacle_entries: 0, ..part() }]);
        assert!(safe.is_safe());
        assert_eq!(
            with(&[ScenarioTrials { worst_separation: 0.1, trials_with_obstacle_entries: 0, ..part() }])
                .check_for(&RobotModel::PAPER),
            Err(CertificateError::SeparationBelowContact)
        );
    }

    #[test]
    fn the_bound_holds_on_each_scenario_covered() {
        let clean = |name: &str, trials| ScenarioTrials {
            scenario: String::try_from(name).unwrap(),
            trials,
            trials_with_obstacle_entries: 0,
            worst_separation: 1.0,
            worst_clearance: Some(1.0),
            ..part()
        };
        let c = with(&[clean("paper-free", 1000), clean("paper-obstacles", 600)]);
        assert_eq!(c.validate(), Ok(()));
        assert!(c.is_safe());
        assert_eq!(c.trials(), 1600);
        assert_eq!(c.fewest_trials(), 600);
        // The bound of the scenario with the fewest trials, not of the 1,600 pooled.
        assert_eq!(c.risk_bound(), RiskBound::of(600, 0));
        assert_eq!(c.clean_risk_bound(), RiskBound::of(600, 0));
        assert!(c.risk_bound() > RiskBound::of(1600, 0));
        assert!(c.covering("paper-obstacles").is_some());
        assert!(c.covering("corridor").is_none());
        let one_unsafe = with(&[clean("paper-free", 1000), ScenarioTrials { trials: 600, ..part() }]);
        assert!(!one_unsafe.is_safe());
        assert_eq!(one_unsafe.failing_trials(), 10);
        assert_eq!(one_unsafe.risk_bound(), RiskBound::of(600, 10));
        assert_eq!(one_unsafe.clean_risk_bound(), None);
    }

    #[test]
    fn a_version_5_certificate_covers_its_one_scenario() {
        let p = part();
        let v5 = CertificateV5 {
            scenario: p.scenario.clone(),
            scenario_facts: p.scenario_facts,
            steps: p.steps,
            conditions: good().conditions,
            disturbance: Disturbance::NONE,
            trials: p.trials,
            seed: p.seed,
            trials_with_contacts: p.trials_with_contacts,
            trials_with_obstacle_entries: p.trials_with_obstacle_entries,
            worst_separation: p.worst_separation,
            worst_clearance: p.worst_clearance,
            subject: SubjectDigest([0; SUBJECT_DIGEST_LEN]),
        };
        assert_eq!(Certificate::from(v5), good());
    }

    #[test]
    fn errors_read_as_sentences() {
        let mut s = String::<128>::new();
        fmt::write(&mut s, format_args!("{}", CertificateError::ContactsAboveTrials(11))).unwrap();
        assert_eq!(s, "certificate: 11 trials with contacts, more than the trials run");
    }

    #[test]
    fn the_largest_certificate() {
        // Per scenario: name 33, facts 5 + 4 + 3, steps 5, trials 5, seed
        // 10, counts 10, separation 4, clearance 5 (84); a length byte;
        // conditions 12, disturbance 17, digest 16.
        assert_eq!(ScenarioTrials::POSTCARD_MAX_SIZE, 84);
        assert_eq!(Certificate::POSTCARD_MAX_SIZE, 1 + 2 * 84 + 12 + 17 + 16);
        assert_eq!(CertificateV5::POSTCARD_MAX_SIZE, 33 + 12 + 5 + 12 + 17 + 5 + 10 + 10 + 4 + 5 + 16);
        assert_eq!(CertificateV3::POSTCARD_MAX_SIZE, 89);
    }
}
