//! `verify --certify`: a blob rewritten with its verification as its certificate.

use super::verify::Verified;
use anyhow::Result;
use std::path::Path;

/// Writes `blob`'s record with `verified`'s certificate to `output`.
pub(crate) fn certify(_blob: &Path, _output: &Path, _verified: &Verified, _seed: u64) -> Result<()> {
    anyhow::bail!("certification needs version-2 blobs")
}
