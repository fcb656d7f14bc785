//! Why gains are not certified under a robot's certificate policy: the
//! verdict the firmware's `deploy::policy` gives, which `flocktune flash`,
//! `sign`, `inspect` and `verify --certify` report, and which a robot
//! sends back when it refuses an update.

use core::fmt;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

/// Why a blob's gains do not count as certified.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[non_exhaustive]
pub enum Uncertified {
    /// The blob carries no certificate.
    NoCertificate,
    /// The blob is of format version 2 or 3, whose certificate binds no gains.
    OlderFormat {
        /// The blob's format version.
        version: u16,
    },
    /// The certificate's digest is not that of the blob's gains, parameters,
    /// robot, safety filter, flock and certificate: something was changed
    /// after the verification, or the certificate belongs to other gains.
    Mismatch,
    /// The certificate records contacts or obstacle entries.
    Unsafe {
        /// Trials run.
        trials: u32,
        /// Trials with a contact between two robots.
        trials_with_contacts: u32,
        /// Trials with a robot inside an obstacle.
        trials_with_obstacle_entries: u32,
    },
    /// The certificate rests on fewer trials than the policy asks for.
    TooFewTrials {
        /// Trials the certificate records.
        trials: u32,
        /// Trials the policy asks for.
        required: u32,
    },
    /// The certificate claims what no honest verification could have found.
    Claim(ClaimDefect),
}

/// What is wrong with what a certificate claims.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[non_exhaustive]
pub enum ClaimDefect {
    /// The trials ran at a controller period other than the scenario's.
    OtherDt,
    /// The trials are shorter than the scenario's run (steps x dt).
    ShortTrials,
    /// The certificate names another scenario than the one the gains are for.
    OtherScenario,
    /// The certificate names a built-in scenario but records other facts of it.
    NotTheBuiltin,
    /// The scenario has obstacles and the certificate records no clearance.
    NoClearance,
    /// The scenario has no obstacles and the certificate records a clearance.
    ClearanceWithoutObstacles,
    /// A flock of one robot: no pair was ever kept apart.
    SingleRobot,
    /// A robot of radius 0, which never comes into contact.
    NoBody,
    /// The trials ran another target term than the linear one robots run.
    OtherTargetTerm,
}

impl ClaimDefect {
    /// The defect in words.
    pub const fn describe(self) -> &'static str {
        match self {
            Self::OtherDt => "its trials ran at another controller period than the scenario's",
            Self::ShortTrials => "its trials are shorter than the scenario's run",
            Self::OtherScenario => "it names another scenario than the gains are for",
            Self::NotTheBuiltin => "it names a built-in scenario but records other steps, dt or obstacles",
            Self::NoClearance => "the scenario has obstacles and it records no clearance from them",
            Self::ClearanceWithoutObstacles => "it records a clearance for a scenario without obstacles",
            Self::SingleRobot => "a flock of one robot has no pair to keep apart",
            Self::NoBody => "a robot of radius 0 never comes into contact",
            Self::OtherTargetTerm => "its trials ran another target term than the linear one robots run",
        }
    }
}

impl Uncertified {
    /// The reason in a few words, without numbers: what a robot's boot line
    /// says (the firmware prints it without float or integer formatting).
    pub const fn reason(&self) -> &'static str {
        match self {
            Self::NoCertificate => "no certificate",
            Self::OlderFormat { .. } => "a certificate of an older format, which binds no gains",
            Self::Mismatch => "the certificate does not match the gains",
            Self::Unsafe { .. } => "certificate records contacts or obstacle entries",
            Self::TooFewTrials { .. } => "the certificate rests on fewer trials than this image requires",
            Self::Claim(_) => "the certificate claims what no verification could find",
        }
    }

    /// Whether the certificate records contacts or obstacle entries.
    pub const fn is_unsafe(&self) -> bool {
        matches!(self, Self::Unsafe { .. })
    }
}

impl fmt::Display for ClaimDefect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.describe())
    }
}

impl fmt::Display for Uncertified {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NoCertificate => {
                f.write_str("unverified gains: the blob carries no verification certificate")
            }
            Self::OlderFormat { version } => write!(
                f,
                "unverified gains: the certificate of a format-version-{version} blob binds no gains \
                 (verify them again with verify --certify)"
            ),
            Self::Mismatch => f.write_str(
                "unverified gains: the certificate does not match the gains, parameters, robot or \
                 safety filter beside it (changed after the verification?)",
            ),
            Self::Unsafe { trials, trials_with_contacts, trials_with_obstacle_entries } => {
                f.write_str("unsafe gains: the blob's certificate records ")?;
                match (trials_with_contacts, trials_with_obstacle_entries) {
                    (c, 0) => write!(f, "contacts in {c} of {trials} trials"),
                    (0, o) => write!(f, "obstacle entries in {o} of {trials} trials"),
                    (c, o) => write!(f, "contacts in {c} and obstacle entries in {o} of {trials} trials"),
                }
            }
            Self::TooFewTrials { trials, required } => write!(
                f,
                "weak evidence: the certificate rests on {trials} trials, fewer than the {required} required"
            ),
            Self::Claim(d) => write!(f, "a certificate no honest verification could give: {d}"),
        }
    }
}

impl core::error::Error for Uncertified {}
