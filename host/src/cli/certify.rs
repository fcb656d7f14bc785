//! `verify --certify`: a blob rewritten with its verification as its certificate.

use super::verify::Verified;
use anyhow::{bail, Context, Result};
use flocktune::files::{read_bounded, write_atomic};
use flocktune::limits::MAX_GAINS_BYTES;
use flocktune_firmware::blob;
use std::path::Path;

/// Checks, before the trials run, that verifying `spec`'s flock certifies
/// the blob at `path`: the same flock size and dimension.
pub(crate) fn check_certifiable(path: &Path, agents: usize, dimension: u8) -> Result<()> {
    let bytes = read_bounded(path, MAX_GAINS_BYTES)?;
    let valid =
        blob::decode(&bytes).with_context(|| format!("{} is not a valid gain blob", path.display()))?;
    let r = valid.record();
    if r.agents as usize != agents || r.dimension != dimension {
        bail!(
            "{} holds gains for {} robots in {}-D: a certificate for it must verify that flock, not {agents} robots in {dimension}-D",
            path.display(),
            r.agents,
            r.dimension
        );
    }
    Ok(())
}

/// Writes `blob`'s record with `verified`'s certificate, and the robot it
/// was verified for, to `output` (atomically; `blob` itself is untouched
/// unless it is `output`).
pub(crate) fn certify(path: &Path, output: &Path, verified: &Verified, seed: u64) -> Result<()> {
    let bytes = read_bounded(path, MAX_GAINS_BYTES)?;
    let valid =
        blob::decode(&bytes).with_context(|| format!("{} is not a valid gain blob", path.display()))?;
    let spec = &verified.spec;
    let mut record = valid.record().clone();
    if record.robot != *spec.robot.get() {
        eprintln!("note: the certified blob is for the robot verified, not the one {} named", path.display());
        record.robot = *spec.robot.get();
    }
    let certificate = verified.summary.certificate(
        &verified.trials,
        &spec.scenario.name,
        spec.steps,
        spec.disturbance,
        seed,
    );
    let safe = certificate.is_safe();
    record.certificate = Some(certificate);
    let blob = super::gains::encode(&record)?;
    write_atomic(output, &blob).with_context(|| format!("cannot write {}", output.display()))?;
    eprintln!(
        "wrote {}: certified over {} trials, {}",
        output.display(),
        verified.summary.trials,
        if safe {
            "no contact and no obstacle entry".to_owned()
        } else {
            format!(
                "UNSAFE: {} trials with contacts, {} with obstacle entries (flash will refuse it)",
                verified.summary.trials_with_contacts, verified.summary.trials_with_obstacle_entries
            )
        }
    );
    Ok(())
}
