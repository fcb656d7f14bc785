//! The CLI around gain blobs: reading, writing, their TOML twin, `inspect`, `pack`.

use anyhow::{bail, Context, Result};
use flocktune_firmware::blob::{self, ValidBlob, MAX_BLOB_LEN};
use flocktune_shared::{FlockParams, GainRecord, Gains};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The human-readable twin of a gain blob (what `pack` reads).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainTwin {
    /// Blob format version the twin describes.
    #[serde(default = "current_version")]
    pub format_version: u16,
    /// Dimension the gains are for (2 or 3).
    pub dimension: u8,
    /// Flock size the gains are for.
    pub agents: u32,
    /// Scenario they were tuned on.
    #[serde(default = "custom")]
    pub scenario: String,
    /// Fitness F they reached (omitted: unknown).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fitness: Option<f32>,
    /// The optimiser's seed.
    #[serde(default)]
    pub seed: u64,
    /// The six gains.
    pub gains: Gains,
    /// The flocking parameters (omitted: the paper's).
    #[serde(default)]
    pub params: FlockParams,
}

fn current_version() -> u16 {
    blob::VERSION
}

fn custom() -> String {
    "custom".to_owned()
}

impl GainTwin {
    /// The twin of a record.
    pub fn of(record: &GainRecord) -> Self {
        Self {
            format_version: blob::VERSION,
            dimension: record.dimension,
            agents: record.agents,
            scenario: record.scenario.as_str().to_owned(),
            fitness: record.fitness.is_finite().then_some(record.fitness),
            seed: record.seed,
            gains: record.gains,
            params: record.params,
        }
    }

    /// The record the twin describes.
    pub fn record(&self) -> Result<GainRecord> {
        if self.format_version != blob::VERSION {
            bail!("format_version {} is not supported (this is {})", self.format_version, blob::VERSION);
        }
        let scenario = heapless::String::try_from(self.scenario.as_str()).map_err(|_| {
            anyhow::anyhow!(
                "scenario name `{}` is longer than {} bytes",
                self.scenario,
                flocktune_shared::scenario::MAX_NAME_LEN
            )
        })?;
        Ok(GainRecord {
            dimension: self.dimension,
            agents: self.agents,
            params: self.params,
            gains: self.gains,
            scenario,
            fitness: self.fitness.unwrap_or(f32::NAN),
            seed: self.seed,
        })
    }
}

/// Encodes a record (refusing an invalid one).
pub fn encode(record: &GainRecord) -> Result<Vec<u8>> {
    let mut slot = [0u8; MAX_BLOB_LEN];
    let len = blob::encode(record, &mut slot)?;
    Ok(slot[..len].to_vec())
}

/// Whether `bytes` start like a gain blob.
pub fn looks_like_blob(bytes: &[u8]) -> bool {
    bytes.starts_with(&blob::MAGIC)
}

/// Reads and validates a blob file with the firmware's own decoder.
pub fn read_blob(path: &Path) -> Result<ValidBlob> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    blob::decode(&bytes).with_context(|| format!("{} is not a valid gain blob", path.display()))
}

/// The TOML twin of a record, with a header comment. Numbers are written
/// in their shortest f32 form, so reading the twin back gives the same bits.
pub fn twin_toml(record: &GainRecord, blob_name: &str) -> Result<String> {
    let (g, p) = (&record.gains, &record.params);
    let mut s = format!(
        "# flocktune gains: the human-readable twin of {blob_name}.\n\
         # `flocktune pack` turns this file back into the blob.\n\
         format_version = {}\ndimension = {}\nagents = {}\nscenario = {}\n",
        blob::VERSION,
        record.dimension,
        record.agents,
        toml::Value::String(record.scenario.as_str().to_owned()),
    );
    if record.fitness.is_finite() {
        s += &format!("fitness = {:?}\n", record.fitness);
    }
    s += &format!("seed = {}\n\n[gains]\n", record.seed);
    for (name, v) in
        [("c1a", g.c1a), ("c2a", g.c2a), ("c1b", g.c1b), ("c2b", g.c2b), ("c1t", g.c1t), ("c2t", g.c2t)]
    {
        s += &format!("{name} = {v:?}\n");
    }
    s += "\n[params]\n";
    for (name, v) in [
        ("d", p.d),
        ("r", p.r),
        ("eps", p.eps),
        ("a", p.a),
        ("b", p.b),
        ("h_alpha", p.h_alpha),
        ("h_beta", p.h_beta),
        ("d_obs", p.d_obs),
        ("r_obs", p.r_obs),
    ] {
        s += &format!("{name} = {v:?}\n");
    }
    Ok(s)
}

/// `flocktune inspect`: every field, as text or one JSON object.
pub fn inspect(path: &Path, json: bool) -> Result<()> {
    let valid = read_blob(path)?;
    let len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let r = valid.record();
    if json {
        let mut v = serde_json::to_value(GainTwin::of(r))?;
        v["bytes"] = len.into();
        v["crc_ok"] = true.into();
        println!("{v}");
        return Ok(());
    }
    let g = &r.gains;
    let p = &r.params;
    println!(
        "{}: gain blob, format version {}, {len} bytes, CRC ok, contents valid",
        path.display(),
        blob::VERSION
    );
    println!("tuned for      {} robots in {}-D on scenario `{}`", r.agents, r.dimension, r.scenario);
    if r.fitness.is_finite() {
        println!("fitness F      {}", r.fitness);
    } else {
        println!("fitness F      unknown");
    }
    println!("seed           {}", r.seed);
    println!(
        "gains          c1a {}  c2a {}  c1b {}  c2b {}  c1t {}  c2t {}",
        g.c1a, g.c2a, g.c1b, g.c2b, g.c1t, g.c2t
    );
    println!(
        "parameters     d {}  r {}  eps {}  a {}  b {}  h_alpha {}  h_beta {}  d_obs {}  r_obs {}",
        p.d, p.r, p.eps, p.a, p.b, p.h_alpha, p.h_beta, p.d_obs, p.r_obs
    );
    Ok(())
}

/// `flocktune pack`: a TOML twin to a blob.
pub fn pack(input: &Path, output: &Path) -> Result<()> {
    let text = std::fs::read_to_string(input).with_context(|| format!("cannot read {}", input.display()))?;
    let twin: GainTwin =
        toml::from_str(&text).with_context(|| format!("malformed gains file {}", input.display()))?;
    let record = twin.record().with_context(|| format!("invalid gains file {}", input.display()))?;
    let bytes = encode(&record).with_context(|| format!("invalid gains file {}", input.display()))?;
    crate::output::write_atomic(output, &bytes)?;
    println!("wrote {} ({} bytes)", output.display(), bytes.len());
    Ok(())
}
