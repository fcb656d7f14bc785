//! `flocktune inspect` and `flocktune pack`: gain blobs and their TOML twins.

use anyhow::{Context, Result};
use flocktune::files::{read_bounded, read_text_bounded, write_atomic};
use flocktune::input::gains::parse_twin;
use flocktune::input::GainTwin;
use flocktune::limits::MAX_GAINS_BYTES;
use flocktune_firmware::blob::{self, ValidBlob, MAX_BLOB_LEN};
use flocktune_shared::GainRecord;
use std::path::Path;

/// Encodes a validated record.
pub(crate) fn encode(record: &GainRecord) -> Result<Vec<u8>> {
    let mut slot = [0u8; MAX_BLOB_LEN];
    let len = blob::encode(record, &mut slot)?;
    Ok(slot[..len].to_vec())
}

/// Reads and validates a blob file with the firmware's own decoder.
fn read_blob(path: &Path) -> Result<(ValidBlob, usize)> {
    let bytes = read_bounded(path, MAX_GAINS_BYTES)?;
    let valid =
        blob::decode(&bytes).with_context(|| format!("{} is not a valid gain blob", path.display()))?;
    Ok((valid, bytes.len()))
}

/// `flocktune inspect`: every field, as text or one JSON object.
pub(crate) fn inspect(path: &Path, json: bool) -> Result<()> {
    let (valid, len) = read_blob(path)?;
    let r = valid.record();
    if json {
        let mut v = serde_json::to_value(GainTwin::of(r))?;
        v["bytes"] = len.into();
        v["crc_ok"] = true.into();
        println!("{v}");
        return Ok(());
    }
    let (g, p) = (&r.gains, &r.params);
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
pub(crate) fn pack(input: &Path, output: &Path) -> Result<()> {
    let text = read_text_bounded(input, MAX_GAINS_BYTES)?;
    let valid = parse_twin(&text).with_context(|| format!("gains file {}", input.display()))?;
    let bytes = encode(valid.record())?;
    write_atomic(output, &bytes).with_context(|| format!("cannot write {}", output.display()))?;
    println!("wrote {} ({} bytes)", output.display(), bytes.len());
    Ok(())
}
