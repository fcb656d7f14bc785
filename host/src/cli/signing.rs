//! `flocktune keygen`, `sign`, `keyset` and `keystore`: key pairs for a
//! fleet, gain blobs signed for it, key sets that rotate its keys
//! (`flocktune::signing`), and key stores for firmware that reads its own.

use anyhow::{bail, Context, Result};
use flocktune::files::{OutputFile, OutputKind};
use flocktune::image::Provision;
use flocktune::signing::{self, default_fleet, read_public, read_secret, SecretKey, SignOptions};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::trust::{FleetId, PublicKey, TrustedKeys};
use std::path::{Path, PathBuf};

/// `flocktune keygen`: a new key pair as `<stem>.pub` and `<stem>.key`.
pub(crate) fn keygen(stem: &Path, fleet: Option<FleetId>) -> Result<()> {
    let fleet = match fleet.or_else(|| default_fleet(stem)) {
        Some(f) => f,
        None => bail!(
            "{} makes no fleet name (1 to 16 of a-z, 0-9, '.', '_', '-'): give one with --fleet",
            stem.display()
        ),
    };
    let key = SecretKey::generate()?;
    let (public, secret) = signing::write_pair(stem, &key, fleet)?;
    println!("key id {} for fleet {fleet}", key.public().id());
    println!("wrote {} (give it to `flocktune flash --trust`)", public.display());
    println!(
        "wrote {} (the secret key: keep it off the robots and out of version control)",
        secret.display()
    );
    Ok(())
}

/// `flocktune sign`: a gain blob signed into a signed blob.
pub(crate) fn sign(gains: &Path, key: &Path, output: &Path, options: SignOptions) -> Result<()> {
    let policy = options.policy;
    let sequence = options.sequence;
    let signed = signing::sign_file(gains, key, output, options)
        .with_context(|| format!("cannot sign {}", gains.display()))?;
    for refusal in &signed.overridden {
        eprintln!("warning: --allow-unverified: signed although {refusal}");
    }
    if signed.replayed {
        eprintln!("the certificate's trials, run again, give what it says");
    } else if signed.blob.record().certificate.is_some() && signed.overridden.is_empty() {
        eprintln!("warning: --no-replay: the certificate was not checked against its trials");
    }
    let r = signed.blob.record();
    let state = flocktune_firmware::deploy::blob::VerificationState::of(&policy.judge(&signed.blob));
    // The signed blob is written: a reader that stops reading ends it quietly.
    super::output_only_from_here();
    println!(
        "wrote {}: {} bytes, {} gains for {} robots in {}-D (scenario `{}`), signed by key {} for fleet {}, sequence {}",
        output.display(),
        signed.len,
        state.name(),
        r.agents,
        r.dimension,
        r.scenario,
        signed.key,
        signed.fleet,
        sequence
    );
    Ok(())
}

/// The public keys in `paths` and the fleet they are for: `fleet` if
/// given, else the one every key file names.
pub(crate) fn public_keys(paths: &[PathBuf], fleet: Option<FleetId>) -> Result<(Vec<PublicKey>, FleetId)> {
    let mut keys = Vec::with_capacity(paths.len());
    let mut named: Option<(FleetId, &Path)> = None;
    for p in paths {
        let (key, key_fleet) = read_public(p)?;
        if let Some(f) = key_fleet {
            match named {
                Some((other, at)) if other != f && fleet.is_none() => bail!(
                    "{} is for fleet {f} and {} for fleet {other}: keys of one image are for one fleet \
                     (give --fleet to choose)",
                    p.display(),
                    at.display()
                ),
                None => named = Some((f, p)),
                _ => {}
            }
        }
        keys.push(key);
    }
    let fleet = match (fleet, named) {
        (Some(f), _) => f,
        (None, Some((f, _))) => f,
        (None, None) => {
            bail!("no key file names a fleet (files of an older flocktune): give it with --fleet")
        }
    };
    Ok((keys, fleet))
}

/// `flocktune keyset`'s flags.
pub(crate) struct KeysetArgs {
    pub(crate) trust: Vec<PathBuf>,
    pub(crate) sign: Vec<PathBuf>,
    pub(crate) epoch: u32,
    pub(crate) fleet: Option<FleetId>,
    pub(crate) threshold: u8,
    pub(crate) min_trials: u32,
    pub(crate) output: PathBuf,
    pub(crate) force: bool,
}

/// `flocktune keyset`: a new key set, signed.
pub(crate) fn keyset(args: &KeysetArgs) -> Result<()> {
    let inputs: Vec<&Path> = args.trust.iter().chain(&args.sign).map(PathBuf::as_path).collect();
    let out = OutputFile::check(&args.output, &inputs, OutputKind::KeySet, args.force)?;
    let (keys, fleet) = public_keys(&args.trust, args.fleet)?;
    let policy = GainPolicy::new(args.min_trials).unwrap_or_default();
    let set =
        TrustedKeys::new(&keys, fleet, args.epoch, args.threshold, policy).context("the new key set")?;
    let mut signers = Vec::with_capacity(args.sign.len());
    for p in &args.sign {
        let (key, key_fleet) = read_secret(p)?;
        if let Some(f) = key_fleet.filter(|f| *f != fleet) {
            bail!("{} is a key of fleet {f}, and the key set is for fleet {fleet}", p.display());
        }
        signers.push(key);
    }
    let bytes = signing::sign_key_set(&set, &signers).context("cannot sign the key set")?;
    out.write(&bytes)?;
    super::output_only_from_here();
    let ids: Vec<String> = keys.iter().map(|k| k.id().to_string()).collect();
    let by: Vec<String> = signers.iter().map(|k| k.public().id().to_string()).collect();
    println!(
        "wrote {}: key set {} for fleet {fleet} (keys {}, threshold {}, certificates of at least {} trials), signed by {}",
        args.output.display(),
        args.epoch,
        ids.join(", "),
        args.threshold,
        args.min_trials,
        by.join(", ")
    );
    Ok(())
}

/// `flocktune keystore`'s flags.
pub(crate) struct KeystoreArgs {
    pub(crate) trust: Vec<PathBuf>,
    pub(crate) fleet: Option<FleetId>,
    pub(crate) threshold: u8,
    pub(crate) min_trials: u32,
    pub(crate) epoch: u32,
    pub(crate) output: PathBuf,
    pub(crate) force: bool,
}

/// `flocktune keystore`: the key sector's bytes for `--trust`'s keys, as
/// `flash --trust` provisions them (`Provision::key_store`), in a file.
pub(crate) fn keystore(args: &KeystoreArgs) -> Result<()> {
    let inputs: Vec<&Path> = args.trust.iter().map(PathBuf::as_path).collect();
    let out = OutputFile::check(&args.output, &inputs, OutputKind::KeyStore, args.force)?;
    let (keys, fleet) = public_keys(&args.trust, args.fleet)?;
    let provision = Provision { keys, fleet, threshold: args.threshold, min_trials: Some(args.min_trials) };
    let (trusted, bytes) =
        provision.key_store(args.epoch, GainPolicy::DEFAULT).context("the keys cannot make a key store")?;
    out.write(&bytes)?;
    let ids: Vec<String> = trusted.keys().iter().map(|k| k.id().to_string()).collect();
    println!(
        "wrote {}: key store of epoch {} for fleet {fleet} (keys {}, threshold {}, certificates of at least {} trials; {} bytes)",
        args.output.display(),
        args.epoch,
        ids.join(", "),
        args.threshold,
        args.min_trials,
        bytes.len()
    );
    Ok(())
}
