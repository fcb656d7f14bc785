//! `settings.json` of an optimisation folder: what its F values were
//! measured on ([`Measure`]) and how it searched, so that `compare` can
//! tell optimisations whose F values are not comparable.

use super::{malformed, read, DataError};
use crate::optimize::operators::Ordering;
use crate::optimize::{Algorithm, SearchConfig};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What an optimisation's F values are measured on: optimisations whose
/// measures differ do not score strings alike, so their F values are not
/// comparable (`flocktune compare` says so). `settings.json` holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measure {
    /// The scenario's name.
    pub scenario: String,
    /// The other scenarios every string was scored on (rule O7; none
    /// before `optimize --also-on`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub also_on: Vec<String>,
    /// Its obstacles.
    pub obstacles: usize,
    /// Iterations per simulation.
    pub steps: u32,
    /// Controller period.
    pub dt: f64,
    /// Integrator.
    pub integrator: crate::sim::Integrator,
    /// Target term.
    pub target_term: flocktune_firmware::TargetTerm,
    /// The robot.
    pub robot: flocktune_shared::RobotModel,
    /// The sensing disturbances.
    pub disturbance: flocktune_shared::Disturbance,
    /// The safety filter the robots ran, if any.
    pub safety: Option<flocktune_shared::SafetySettings>,
    /// The sampled world its barriers were derived for, if they were
    /// sampled (absent in older folders: continuous).
    #[serde(default)]
    pub world: Option<flocktune_shared::barriers::World>,
    /// Whether starts were drawn apart.
    pub start_apart: bool,
    /// Layouts each string was scored on.
    pub layouts: usize,
    /// How a string's layouts' F were combined.
    pub objective: crate::optimize::Objective,
    /// Whether contacts broke the constraints.
    pub require_safe: bool,
}

/// `settings.json`: what an optimisation measured and how it searched.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SettingsRecord {
    /// What F was measured on.
    pub measure: Measure,
    /// The optimiser.
    pub algorithm: Algorithm,
    /// The search's counts and draws.
    pub search: SearchConfig,
    /// The ordering strings obeyed.
    pub ordering: Ordering,
    /// The run's seed.
    pub seed: u64,
    /// The flock sizes tuned.
    pub flock_sizes: Vec<usize>,
}

impl Measure {
    /// The names of the fields in which `self` and `other` differ.
    pub fn differences(&self, other: &Self) -> Vec<String> {
        let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) =
            (serde_json::to_value(self), serde_json::to_value(other))
        else {
            return Vec::new();
        };
        a.iter().filter(|(k, v)| b.get(*k) != Some(v)).map(|(k, _)| k.replace('_', " ")).collect()
    }

    /// The measure in a few words, as a table shows it.
    pub fn brief(&self) -> String {
        format!(
            "{}, {} layout{}, {}{}",
            self.scenario,
            self.layouts,
            if self.layouts == 1 { "" } else { "s" },
            if self.start_apart { "starts apart" } else { "uniform starts" },
            if self.safety.is_some() { ", safety filter" } else { "" }
        )
    }
}

/// Reads an optimisation folder's `settings.json`; `None` where the
/// folder has none (written before it existed).
pub fn load_settings(dir: &Path) -> Result<Option<SettingsRecord>, DataError> {
    let path = dir.join("settings.json");
    if !path.exists() {
        return Ok(None);
    }
    let text = read(&path)?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| malformed(&path, e.line(), format!("not an optimisation's settings: {e}")))
}
