//! Reading the user's files: scenarios, gains, start positions.
//!
//! Every reader returns an error naming the file and what is wrong; none panics.

use anyhow::{bail, Context, Result};
use flocktune_shared::scenario::Scenario;
use flocktune_shared::{Gains, ValidGains, ValidParams, TABLE_I};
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

/// Gains as read from `--gains`, with the parameters a blob carries.
pub struct LoadedGains {
    /// The gains.
    pub gains: ValidGains,
    /// The flocking parameters, when the source is a gain blob.
    pub params: Option<ValidParams>,
    /// Flock size and dimension a blob was tuned for.
    pub tuned_for: Option<(u32, u8)>,
}

/// Gains from `paper` (the Table I row for `agents`), a gain blob, a TOML
/// gains file (`c1a = ...`) or a blob's TOML twin.
pub fn load_gains(source: &str, agents: usize) -> Result<LoadedGains> {
    let plain = |gains: Gains| -> Result<LoadedGains> {
        let gains = gains.validate().with_context(|| format!("invalid gains from `{source}`"))?;
        Ok(LoadedGains { gains, params: None, tuned_for: None })
    };
    if source == "paper" {
        let rows: Vec<String> = TABLE_I.iter().map(|(n, _)| n.to_string()).collect();
        let gains = u32::try_from(agents).ok().and_then(Gains::paper).with_context(|| {
            format!(
                "the paper's Table I has no gains for {agents} robots; it has rows for {} \
                 (pass --agents with one of these, or --gains FILE)",
                rows.join(", ")
            )
        })?;
        return plain(gains);
    }
    let path = Path::new(source);
    let bytes = std::fs::read(path).with_context(|| format!("cannot read gains file {}", path.display()))?;
    if crate::blobs::looks_like_blob(&bytes) {
        let valid = flocktune_firmware::blob::decode(&bytes)
            .with_context(|| format!("{} is not a valid gain blob", path.display()))?;
        let r = valid.record();
        return Ok(LoadedGains {
            gains: valid.gains(),
            params: Some(valid.params()),
            tuned_for: Some((r.agents, r.dimension)),
        });
    }
    let text = String::from_utf8(bytes)
        .with_context(|| format!("{} is neither a gain blob nor text", path.display()))?;
    if let Ok(gains) = toml::from_str::<Gains>(&text) {
        return plain(gains);
    }
    let twin: crate::blobs::GainTwin = toml::from_str(&text).with_context(|| {
        format!("malformed gains file {} (expected c1a, c2a, c1b, c2b, c1t, c2t)", path.display())
    })?;
    let params =
        twin.params.validate().with_context(|| format!("invalid parameters in {}", path.display()))?;
    Ok(LoadedGains {
        params: Some(params),
        tuned_for: Some((twin.agents, twin.dimension)),
        ..plain(twin.gains)?
    })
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
