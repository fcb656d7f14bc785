//! Scenarios: the built-in ones by name, or TOML files (format in
//! `docs/design.md`, examples in `scenarios/`).

use super::InputError;
use crate::files::read_text_bounded;
use crate::limits::{MAX_NAME_LEN, MAX_OBSTACLES, MAX_SCENARIO_BYTES, MAX_WAYPOINTS};
use flocktune_shared::scenario::{Scenario, ScenarioError};
use std::fmt;
use std::path::PathBuf;

/// Where a scenario comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioSource {
    /// A built-in scenario, by name.
    Builtin(&'static str),
    /// A TOML scenario file.
    File(PathBuf),
}

impl std::fmt::Display for ScenarioSource {
    /// As `--scenario` takes it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Builtin(name) => f.write_str(name),
            Self::File(path) => write!(f, "{}", path.display()),
        }
    }
}

impl ScenarioSource {
    /// A built-in name, or else a file path (as `--scenario` takes it).
    pub fn parse(s: &str) -> Self {
        match Scenario::BUILTIN_NAMES.iter().find(|n| **n == s) {
            Some(name) => Self::Builtin(name),
            None => Self::File(PathBuf::from(s)),
        }
    }

    /// The scenario, validated.
    pub fn load(&self) -> Result<Scenario, InputError> {
        match self {
            Self::Builtin(name) => {
                Scenario::builtin(name).ok_or_else(|| InputError::UnknownScenario((*name).to_owned()))
            }
            Self::File(path) => {
                if !path.exists() {
                    return Err(InputError::UnknownScenario(path.display().to_string()));
                }
                let text = read_text_bounded(path, MAX_SCENARIO_BYTES)?;
                parse_scenario(&text).map_err(|error| InputError::Scenario { path: path.clone(), error })
            }
        }
    }
}

impl std::str::FromStr for ScenarioSource {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(Self::parse(s))
    }
}

/// What is wrong with a scenario file.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ScenarioFileError {
    /// Not TOML, or not a scenario's structure (the parser's message, with line and column).
    Toml(String),
    /// More obstacles or waypoints than a scenario holds.
    TooMany {
        /// `obstacles` or `waypoints`.
        what: &'static str,
        /// How many the file has.
        found: usize,
        /// The most allowed.
        limit: usize,
    },
    /// The name is longer than [`MAX_NAME_LEN`] bytes.
    NameTooLong(usize),
    /// An obstacle is not exactly one shape (`sphere = {...}` or `wall = {...}`).
    ObstacleShape {
        /// The obstacle (0-based, in file order).
        index: usize,
        /// The keys it has.
        keys: String,
    },
    /// The target is not exactly one path table (`[target.sine]`, ...).
    TargetPath {
        /// The tables and keys `target` has.
        keys: String,
    },
    /// A point has more than three coordinates.
    PointTooLong {
        /// Where, as a TOML key path.
        key: String,
        /// Its length.
        found: usize,
    },
    /// The values break a rule of [`Scenario::validate`].
    Invalid(ScenarioError),
}

impl fmt::Display for ScenarioFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Toml(e) => write!(f, "malformed: {}", e.trim_end()),
            Self::TooMany { what, found, limit } => {
                write!(f, "{found} {what}; a scenario holds at most {limit}")
            }
            Self::NameTooLong(n) => {
                write!(f, "the name is {n} bytes long; at most {MAX_NAME_LEN} are allowed")
            }
            Self::ObstacleShape { index, keys } => write!(
                f,
                "obstacle {index} has {}: an obstacle is exactly one of `sphere = {{ centre, radius }}` and \
                 `wall = {{ point, normal }}`",
                if keys.is_empty() { "no keys".to_owned() } else { format!("the keys {keys}") }
            ),
            Self::TargetPath { keys } => write!(
                f,
                "target has {}: a target is exactly one of [target.sine], [target.line], [target.circle] and \
                 [target.waypoints]",
                if keys.is_empty() { "no path".to_owned() } else { format!("the keys {keys}") }
            ),
            Self::PointTooLong { key, found } => {
                write!(f, "`{key}` has {found} coordinates; points have 2 or 3")
            }
            Self::Invalid(e) => write!(f, "invalid: {e}"),
        }
    }
}

impl std::error::Error for ScenarioFileError {}

/// Reads a scenario from TOML text and validates it.
///
/// The sizes a scenario's fixed-capacity fields hold are checked first, so
/// that too many obstacles get an error naming the limit rather than the
/// decoder's "invalid length".
pub fn parse_scenario(text: &str) -> Result<Scenario, ScenarioFileError> {
    let value: toml::Table = toml::from_str(text).map_err(|e| ScenarioFileError::Toml(e.to_string()))?;
    check_sizes(&value)?;
    let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioFileError::Toml(e.to_string()))?;
    scenario.validate().map_err(ScenarioFileError::Invalid)?;
    Ok(scenario)
}

fn check_sizes(table: &toml::Table) -> Result<(), ScenarioFileError> {
    if let Some(toml::Value::String(name)) = table.get("name") {
        if name.len() > MAX_NAME_LEN {
            return Err(ScenarioFileError::NameTooLong(name.len()));
        }
    }
    if let Some(toml::Value::Array(obstacles)) = table.get("obstacles") {
        if obstacles.len() > MAX_OBSTACLES {
            return Err(ScenarioFileError::TooMany {
                what: "obstacles",
                found: obstacles.len(),
                limit: MAX_OBSTACLES,
            });
        }
    }
    check_one_of(table)?;
    let points = table.get("target").and_then(|t| t.get("waypoints")).and_then(|w| w.get("points"));
    if let Some(toml::Value::Array(points)) = points {
        if points.len() > MAX_WAYPOINTS {
            return Err(ScenarioFileError::TooMany {
                what: "waypoints",
                found: points.len(),
                limit: MAX_WAYPOINTS,
            });
        }
    }
    check_points(&toml::Value::Table(table.clone()), &mut String::new())
}

/// `a`, `b` of a TOML table's keys, for a message.
fn key_list(t: &toml::Table) -> String {
    t.keys().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
}

/// Every obstacle is one shape and the target one path, so that serde's
/// "wanted exactly 1 element" becomes a message naming what is there.
fn check_one_of(table: &toml::Table) -> Result<(), ScenarioFileError> {
    if let Some(toml::Value::Array(obstacles)) = table.get("obstacles") {
        for (index, o) in obstacles.iter().enumerate() {
            if let toml::Value::Table(t) = o {
                let shapes = t.keys().filter(|k| *k == "sphere" || *k == "wall").count();
                if shapes != 1 || t.len() != 1 {
                    return Err(ScenarioFileError::ObstacleShape { index, keys: key_list(t) });
                }
            }
        }
    }
    if let Some(toml::Value::Table(t)) = table.get("target") {
        let paths = ["sine", "line", "circle", "waypoints"];
        if t.len() != 1 || !t.keys().all(|k| paths.contains(&k.as_str())) {
            return Err(ScenarioFileError::TargetPath { keys: key_list(t) });
        }
    }
    Ok(())
}

/// Every array of numbers (a point) has at most three entries.
fn check_points(value: &toml::Value, key: &mut String) -> Result<(), ScenarioFileError> {
    match value {
        toml::Value::Array(items) => {
            if items.len() > 3 && items.iter().all(|v| v.is_integer() || v.is_float()) {
                return Err(ScenarioFileError::PointTooLong { key: key.clone(), found: items.len() });
            }
            for (i, item) in items.iter().enumerate() {
                let len = key.len();
                key.push_str(&format!("[{i}]"));
                check_points(item, key)?;
                key.truncate(len);
            }
        }
        toml::Value::Table(t) => {
            for (k, v) in t {
                let len = key.len();
                if !key.is_empty() {
                    key.push('.');
                }
                key.push_str(k);
                check_points(v, key)?;
                key.truncate(len);
            }
        }
        _ => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "name = \"t\"\ndimension = 2\nagents = 20\nsteps = 50\ndt = 0.02\n\
        [spawn]\nmin = [0, 0]\nmax = [50, 50]\n[target.line]\nstart = [60, 25]\nvelocity = [10, 0]\n";

    #[test]
    fn limits_are_named_before_decoding() {
        assert!(parse_scenario(GOOD).is_ok());
        let many: String = (0..65)
            .map(|k| format!("[[obstacles]]\nsphere = {{ centre = [{k}, 200], radius = 1 }}\n"))
            .collect();
        assert_eq!(
            parse_scenario(&format!("{GOOD}{many}")),
            Err(ScenarioFileError::TooMany { what: "obstacles", found: 65, limit: 64 })
        );
        let long = GOOD.replace("min = [0, 0]", "min = [0, 0, 0, 0]");
        assert_eq!(
            parse_scenario(&long),
            Err(ScenarioFileError::PointTooLong { key: "spawn.min".into(), found: 4 })
        );
        let named = GOOD.replace("name = \"t\"", &format!("name = \"{}\"", "x".repeat(40)));
        assert_eq!(parse_scenario(&named), Err(ScenarioFileError::NameTooLong(40)));
        assert!(matches!(parse_scenario("dimension = "), Err(ScenarioFileError::Toml(_))));
    }
}
