//! `verify --certify`: a blob written again with its verification as its
//! certificate, bound to it (`flocktune::verify::certified`), and only
//! where the certificate policy allows what it would claim.

use anyhow::{Context, Result};
use flocktune::files::{OutputFile, OutputKind};
use flocktune::sim::RunSpec;
use flocktune::verify::{TrialResult, VerifySummary};
use flocktune_firmware::deploy::blob::{ValidBlob, VerificationState};
use flocktune_firmware::deploy::policy::GainPolicy;
use std::path::Path;

/// Checks, before the trials run, that verifying `spec` can certify the
/// blob `valid` (read from `path`) and that `output` may be written
/// (`flocktune::verify::check_certifiable`; never over one of the
/// command's `inputs`, the blob among them, nor a key; over a file that
/// is no blob only with `force`).
pub(crate) fn check_certifiable(
    path: &Path,
    valid: &ValidBlob,
    spec: &RunSpec,
    output: &Path,
    inputs: &[&Path],
    force: bool,
) -> Result<OutputFile> {
    flocktune::verify::check_certifiable(valid.record(), &[spec])
        .with_context(|| format!("{} cannot be certified by these trials", path.display()))?;
    let out = OutputFile::check(output, inputs, OutputKind::Blob, force)?;
    let parent = output.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !parent.is_dir() {
        anyhow::bail!("cannot write {}: its folder does not exist", output.display());
    }
    Ok(out)
}

/// Writes the blob `valid` (read from `path`) with the certificate of
/// the verification `verified` (its run, trials and summary), and the
/// robot it was verified for, to `out` (atomically; the blob's file is
/// untouched).
pub(crate) fn certify(
    path: &Path,
    valid: &ValidBlob,
    out: &OutputFile,
    verified: (&RunSpec, &[TrialResult], &VerifySummary),
    seed: u64,
) -> Result<()> {
    let (spec, trials, summary) = verified;
    if valid.record().robot != *spec.robot.get() {
        eprintln!("note: the certified blob is for the robot verified, not the one {} named", path.display());
    }
    if (valid.record().safety, valid.record().world) != (spec.safety, spec.world()) {
        let said = |safety: bool, world: Option<&flocktune_shared::barriers::World>| match safety {
            true => format!("barriers {}", flocktune::verify::made_for::barrier_words(world)),
            false => "none".to_owned(),
        };
        let run_world = spec.world();
        eprintln!(
            "note: the certified blob's safety filter is the one verified ({}), not the one {} named ({})",
            said(spec.safety.is_some(), run_world.as_ref()),
            path.display(),
            said(valid.record().safety.is_some(), valid.record().world.as_ref()),
        );
    }
    if let Some(old) = valid.verification().certificate().filter(|c| c.scenarios.len() > 1) {
        eprintln!(
            "note: {}'s certificate covered {}; the new one covers `{}` alone (these trials' scenario; \
             optimize --also-on certifies two)",
            path.display(),
            super::gains::covered_names(old),
            spec.scenario.name
        );
    }
    let run = flocktune::verify::Verified { spec, results: trials, summary, seed };
    let record = flocktune::verify::certified(valid.record().clone(), &[run])
        .with_context(|| format!("{} was not written", out.path().display()))?;
    let blob = super::gains::encode(&record)?;
    let certified = flocktune_firmware::deploy::blob::decode(&blob)?;
    out.write(&blob)?;
    let verdict = GainPolicy::DEFAULT.judge(&certified);
    let said = match (&verdict, VerificationState::of(&verdict)) {
        (Ok(_), _) => "no contact and no obstacle entry: certified".to_owned(),
        (Err(why), VerificationState::Unsafe) => format!("UNSAFE: {why} (flash will refuse it)"),
        (Err(why), _) => format!("not certified under the default policy: {why}"),
    };
    eprintln!("wrote {}: verified over {} trials, {said}", out.path().display(), summary.trials);
    // The certificate counts a trial with both a contact and an entry twice (rule V4).
    if let Some(c) = certified.verification().certificate() {
        eprintln!("its certificate: {}", super::gains::risk_words(c));
    }
    Ok(())
}
