//! Signing: key pairs in files ([`keyfile`]), gain blobs signed for a
//! fleet ([`sign_blob`], [`sign_file`]) that images provisioned with the
//! public key run, and key sets signed by the keys a robot trusts and the
//! new ones ([`sign_key_set`]) that rotate them
//! (`flocktune_firmware::deploy::trust`).
//!
//! Keys come from the operating system's randomness, not from a seeded
//! generator: nothing about a key may be reproducible from a run's seed.

pub mod keyfile;

pub use keyfile::{
    default_fleet, pair_paths, read_public, read_secret, write_pair, KeyFileError, KeyKind, SecretKey,
};

use crate::files::{read_bounded, OutputError, OutputFile, OutputKind, ReadError};
use crate::image::{FlashPolicy, FlashRefusal, ImageError};
use crate::limits::{MAX_GAINS_BYTES, SEQUENCE_HEADROOM};
use flocktune_firmware::deploy::blob::{self, ValidBlob};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::trust::{
    self, seal_key_set, FleetId, KeyId, KeySetSealError, SealError, TrustedKeys, MAX_SIGNED_KEY_SET_LEN,
    MAX_SIGNED_LEN, SIGNED_MAGIC,
};
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a blob or key set could not be signed.
#[derive(Debug)]
#[non_exhaustive]
pub enum SignError {
    /// The gains file could not be read.
    Read(ReadError),
    /// A key file could not be read.
    Key(KeyFileError),
    /// The gains file is already signed.
    AlreadySigned {
        /// The key it names.
        key: KeyId,
        /// Its sequence number.
        sequence: u32,
    },
    /// The gains file is not a valid blob, or could not be sealed.
    Seal(SealError),
    /// The verification policy refuses the gains (unverified, unsafe, too
    /// few trials); `--allow-unverified` signs them anyway.
    Refused(ImageError),
    /// Neither `--fleet` nor the key file names the fleet to sign for.
    NoFleet(PathBuf),
    /// `--fleet` names another fleet than the key file: a key made for one
    /// deployment signing for another.
    OtherFleet {
        /// The fleet given.
        given: FleetId,
        /// The key file's.
        key: FleetId,
    },
    /// A sequence number so high that few releases could follow it.
    SequenceTooHigh(u32),
    /// The key set could not be sealed.
    KeySet(KeySetSealError),
    /// The output cannot be written where it was asked for.
    Output(OutputError),
    /// The certificate covers a scenario that is no built-in one, and none was given to replay it on.
    ReplayNeedsScenario(String),
    /// Replaying the certificate's trials failed, or they do not give what it says.
    Replay(crate::verify::replay::ReplayError),
}

impl fmt::Display for SignError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => e.fmt(f),
            Self::Key(e) => e.fmt(f),
            Self::AlreadySigned { key, sequence } => {
                write!(f, "already a signed blob (key {key}, sequence {sequence}): sign the gain blob itself")
            }
            Self::Seal(e) => e.fmt(f),
            Self::Refused(e) => e.fmt(f),
            Self::NoFleet(key) => write!(
                f,
                "{} names no fleet (a key file of an older flocktune): give the fleet to sign for with --fleet",
                key.display()
            ),
            Self::OtherFleet { given, key } => write!(
                f,
                "--fleet {given}, and the key was made for fleet {key}: a key signs for its own fleet \
                 (make a key pair for {given} with keygen --fleet {given})"
            ),
            Self::SequenceTooHigh(n) => write!(
                f,
                "sequence {n} leaves fewer than {SEQUENCE_HEADROOM} releases above it: a robot updated to it \
                 refuses every later release with a lower number, and only re-flashing recovers it \
                 (--force signs it anyway)"
            ),
            Self::KeySet(e) => e.fmt(f),
            Self::Output(e) => e.fmt(f),
            Self::ReplayNeedsScenario(name) => write!(
                f,
                "the certificate's scenario `{name}` is no built-in one: give its file with --scenario to run its \
                 trials again before signing, or --no-replay to sign it unchecked"
            ),
            Self::Replay(e) => write!(f, "the certificate does not hold: {e}"),
        }
    }
}

impl std::error::Error for SignError {}

/// `blob` (a valid gain blob) signed by `key` for `fleet` with `sequence`.
pub fn sign_blob(blob: &[u8], sequence: u32, key: &SecretKey, fleet: FleetId) -> Result<Vec<u8>, SealError> {
    let mut out = [0u8; MAX_SIGNED_LEN];
    let len = trust::seal(blob, sequence, key.public().id(), fleet, |m| key.sign(m), &mut out)?;
    Ok(out[..len].to_vec())
}

/// What [`sign_file`] is asked to do.
#[derive(Clone, Debug)]
pub struct SignOptions {
    /// The blob's sequence number.
    pub sequence: u32,
    /// The fleet to sign for (none: the key file's).
    pub fleet: Option<FleetId>,
    /// The certificate policy the gains are held to.
    pub policy: GainPolicy,
    /// Sign unverified or unsafe gains anyway (`--allow-unverified`).
    pub allow_unverified: bool,
    /// Sign a sequence number without headroom, and write over a file
    /// that is no signed blob (`--force`).
    pub force: bool,
    /// How the certificate is checked against its trials before signing.
    pub replay: Replay,
}

/// Whether and on what `sign` runs a certificate's trials again
/// (`verify::replay`) before it vouches for the gains.
#[derive(Clone, Debug, PartialEq)]
pub enum Replay {
    /// On the scenarios the certificate covers, which must be built-in ones.
    Builtin,
    /// On this scenario (one the certificate covers, from its file) and
    /// the built-in ones it covers.
    On(Box<flocktune_shared::scenario::Scenario>),
    /// Not at all (`--no-replay`): the signer vouches for the certificate unchecked.
    Skip,
}

/// What [`sign_file`] wrote.
#[derive(Debug)]
pub struct Signed {
    /// The gains it signed.
    pub blob: ValidBlob,
    /// The key that signed them.
    pub key: KeyId,
    /// The fleet they are signed for.
    pub fleet: FleetId,
    /// Bytes of the signed blob.
    pub len: usize,
    /// The policy's refusals it overrode.
    pub overridden: Vec<FlashRefusal>,
    /// Whether the certificate's trials were run again and gave what it says.
    pub replayed: bool,
}

/// The fleet to sign for: `given`, which must be the key file's if it
/// names one, else the key file's.
fn fleet_for(key_path: &Path, given: Option<FleetId>, key: Option<FleetId>) -> Result<FleetId, SignError> {
    match (given, key) {
        (Some(g), Some(k)) if g != k => Err(SignError::OtherFleet { given: g, key: k }),
        (Some(f), _) | (None, Some(f)) => Ok(f),
        (None, None) => Err(SignError::NoFleet(key_path.to_owned())),
    }
}

/// Signs the gain blob file `gains` with the secret key file `key`,
/// writing `output` (beside it, then renamed into place; never over the
/// blob, the key or a file that is no signed blob). The blob is held to
/// the certificate policy (a robot's model is checked when it is flashed
/// or updated); a refused or unreadable blob leaves `output` as it was.
pub fn sign_file(gains: &Path, key: &Path, output: &Path, options: SignOptions) -> Result<Signed, SignError> {
    let out = OutputFile::check(output, &[gains, key], OutputKind::SignedBlob, options.force)
        .map_err(SignError::Output)?;
    let bytes = read_bounded(gains, MAX_GAINS_BYTES).map_err(SignError::Read)?;
    if bytes.starts_with(&SIGNED_MAGIC) {
        let envelope =
            trust::Envelope::parse(&bytes).map_err(|_| SignError::Seal(SealError::AlreadySigned))?;
        return Err(SignError::AlreadySigned { key: envelope.key, sequence: envelope.sequence });
    }
    let valid = blob::decode(&bytes).map_err(|e| SignError::Seal(SealError::Blob(e)))?;
    let refusals: Vec<FlashRefusal> =
        options.policy.judge(&valid).err().map(FlashRefusal::Uncertified).into_iter().collect();
    let policy = FlashPolicy { allow_unverified: options.allow_unverified, ..FlashPolicy::STRICT };
    let overridden = policy.decide(refusals).map_err(SignError::Refused)?;
    if options.sequence > u32::MAX - SEQUENCE_HEADROOM && !options.force {
        return Err(SignError::SequenceTooHigh(options.sequence));
    }
    // A certificate the policy accepts is vouched for only once its trials
    // give what it says (anyone can compute its digest).
    let replayed = match (&options.replay, &valid.record().certificate) {
        (Replay::Skip, _) | (_, None) => false,
        (replay, Some(c)) if overridden.is_empty() => {
            if let Replay::On(s) = replay {
                if c.covering(&s.name).is_none() {
                    return Err(SignError::Replay(crate::verify::replay::ReplayError::OtherScenario));
                }
            }
            let scenarios = c
                .scenarios
                .iter()
                .map(|part| match replay {
                    Replay::On(s) if s.name == part.scenario => Ok((**s).clone()),
                    _ => flocktune_shared::scenario::Scenario::builtin(&part.scenario)
                        .ok_or_else(|| SignError::ReplayNeedsScenario(part.scenario.to_string())),
                })
                .collect::<Result<Vec<_>, _>>()?;
            let pool = rayon::ThreadPoolBuilder::new().build().map_err(|e| {
                SignError::Replay(crate::verify::replay::ReplayError::Invalid(format!(
                    "no worker threads: {e}"
                )))
            })?;
            crate::verify::replay::replay(valid.record(), &scenarios, &pool).map_err(SignError::Replay)?;
            true
        }
        _ => false,
    };
    let (secret, key_fleet) = read_secret(key).map_err(SignError::Key)?;
    let fleet = fleet_for(key, options.fleet, key_fleet)?;
    let signed = sign_blob(&bytes, options.sequence, &secret, fleet).map_err(SignError::Seal)?;
    out.write(&signed).map_err(SignError::Output)?;
    Ok(Signed { blob: valid, key: secret.public().id(), fleet, len: signed.len(), overridden, replayed })
}

/// `keys` as a signed key set, signed by each of `signers`.
pub fn sign_key_set(keys: &TrustedKeys, signers: &[SecretKey]) -> Result<Vec<u8>, SignError> {
    let ids: Vec<KeyId> = signers.iter().map(|k| k.public().id()).collect();
    let mut out = [0u8; MAX_SIGNED_KEY_SET_LEN];
    let len = seal_key_set(keys, &ids, |i, m| signers[i].sign(m), &mut out).map_err(SignError::KeySet)?;
    Ok(out[..len].to_vec())
}
