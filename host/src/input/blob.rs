//! Gain blobs as files: opened with the firmware's own checks (a signed
//! blob's signature only against keys, when given), described field by
//! field as `flocktune inspect --json` prints them, and encoded from a
//! validated record, as `flocktune pack` and the Python package's `Blob` do.

use super::GainTwin;
use flocktune_firmware::deploy::blob::{self, EncodeError, ValidBlob, VerificationState, MAX_BLOB_LEN};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::trust::{self, FleetId, KeyId, Signer, TrustError, TrustedKeys};
use flocktune_shared::GainRecord;

/// A signed blob's envelope: who signed it, for which fleet, and whether
/// its signature was checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnvelopeInfo {
    /// The key the signer names.
    pub key: KeyId,
    /// The sequence number the signer gave.
    pub sequence: u32,
    /// The fleet it was signed for.
    pub fleet: Option<FleetId>,
    /// Whether the signature was checked against trusted keys.
    pub checked: bool,
}

/// A gain blob file's contents, validated.
#[derive(Clone, Debug)]
pub struct OpenedBlob {
    /// The gain blob (inside its envelope, for a signed one).
    pub blob: ValidBlob,
    /// The envelope of a signed blob.
    pub envelope: Option<EnvelopeInfo>,
    /// The file's length in bytes.
    pub len: usize,
}

/// Opens a blob file's bytes: a plain gain blob, or a signed one (checked
/// against `keys` when given, else only read).
pub fn open_blob(bytes: &[u8], keys: Option<&TrustedKeys>) -> Result<OpenedBlob, TrustError> {
    let opened = trust::open(bytes, keys)?;
    let envelope = match opened.signer {
        Signer::Unsigned => None,
        Signer::Verified { key, sequence } | Signer::Unchecked { key, sequence } => Some(EnvelopeInfo {
            key,
            sequence,
            fleet: trust::Envelope::parse(bytes).map(|e| e.fleet).ok(),
            checked: matches!(opened.signer, Signer::Verified { .. }),
        }),
    };
    Ok(OpenedBlob { blob: opened.blob, envelope, len: bytes.len() })
}

impl OpenedBlob {
    /// Every field as `inspect --json` prints it: the blob's TOML twin's
    /// tables, its format version, the verdict of `policy` (rule V4's
    /// risk bound among them), its size and its envelope.
    pub fn describe(&self, policy: &GainPolicy) -> Result<serde_json::Value, serde_json::Error> {
        let valid = &self.blob;
        let mut v = serde_json::to_value(GainTwin::of(valid.record()))?;
        let verdict = policy.judge(valid);
        v["format_version"] = valid.version().into();
        v["verification"] = VerificationState::of(&verdict).name().into();
        v["uncertified_because"] = match verdict {
            Ok(_) => serde_json::Value::Null,
            Err(why) => why.to_string().into(),
        };
        v["min_trials"] = policy.min_trials().into();
        // Rule V4: the 95 % upper bound on a run's risk its certificate gives.
        v["risk_bound"] = valid
            .verification()
            .certificate()
            .and_then(|c| c.risk_bound())
            .map_or(serde_json::Value::Null, |b| b.probability().into());
        v["bytes"] = self.len.into();
        v["crc_ok"] = true.into();
        // A version-1 blob stores no robot: its `robot` is the paper's, by default.
        v["robot_stored"] = (valid.version() >= 2).into();
        v["signed"] = match self.envelope {
            None => serde_json::Value::Null,
            Some(e) => serde_json::json!({
                "key": e.key.to_string(),
                "fleet": e.fleet.map(|f| f.to_string()),
                "sequence": e.sequence,
                "signature_checked": e.checked,
            }),
        };
        Ok(v)
    }
}

/// A validated record as the bytes of its gain blob.
pub fn encode_blob(record: &GainRecord) -> Result<Vec<u8>, EncodeError> {
    let mut slot = [0u8; MAX_BLOB_LEN];
    let len = blob::encode(record, &mut slot)?;
    Ok(slot[..len].to_vec())
}
