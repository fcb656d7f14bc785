//! Reading the user's files: scenarios, gains, start positions.
//!
//! Every reader returns an error naming the file and what is wrong; none panics.

use anyhow::{bail, Context, Result};
use flocktune_shared::scenario::Scenario;
use flocktune_shared::{Gains, ValidGains, TABLE_I};
use std::path::Path;

/// A built-in scenario by name, or a TOML scenario file by path, validated.
pub fn load_scenario(name_or_path: &str) -> Result<Scenario> {
    if let Some(s) = Scenario::builtin(name_or_path) {
        return Ok(s);
    }
    let path = Path::new(name_or_path);
    if !path.exists() {
        bail!(
            "unknown scenario `{name_or_path}`: not a built-in ({}) and no such file",
            Scenario::BUILTIN_NAMES.join(", ")
        );
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read scenario file {}", path.display()))?;
    let scenario: Scenario =
        toml::from_str(&text).with_context(|| format!("malformed scenario file {}", path.display()))?;
    scenario.validate().with_context(|| format!("invalid scenario file {}", path.display()))?;
    Ok(scenario)
}

/// Gains from `paper` (the Table I row for `agents`) or a TOML gains file.
pub fn load_gains(source: &str, agents: usize) -> Result<ValidGains> {
    let gains = if source == "paper" {
        let rows: Vec<String> = TABLE_I.iter().map(|(n, _)| n.to_string()).collect();
        u32::try_from(agents).ok().and_then(Gains::paper).with_context(|| {
            format!(
                "the paper's Table I has no gains for {agents} robots; it has rows for {} \
                 (pass --agents with one of these, or --gains FILE)",
                rows.join(", ")
            )
        })?
    } else {
        let path = Path::new(source);
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read gains file {}", path.display()))?;
        toml::from_str::<Gains>(&text).with_context(|| format!("malformed gains file {}", path.display()))?
    };
    gains.validate().with_context(|| format!("invalid gains from `{source}`"))
}

/// Start positions: one `x,y` or `x,y,z` line per robot. Blank lines and
/// lines starting with `#` are skipped.
pub fn load_positions(path: &Path) -> Result<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut rows = Vec::new();
    for (line_no, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let row = line
            .split(',')
            .map(|field| field.trim().parse::<f64>())
            .collect::<Result<Vec<f64>, _>>()
            .with_context(|| {
            format!("{}, line {}: `{line}` is not a list of numbers", path.display(), line_no + 1)
        })?;
        rows.push(row);
    }
    Ok(rows)
}
