//! What a Monte-Carlo verification found for a gain set: carried in a
//! version-2 gain blob, under its CRC, so a robot's gains say how they were
//! checked.

use heapless::String;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::robot::Disturbance;
use crate::scenario::MAX_NAME_LEN;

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
}
