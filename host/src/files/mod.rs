//! Files and folders written so that an interrupted or failed write never
//! leaves a damaged file or folder where a good one was, and files read
//! with a bound on their size.
//!
//! - [`write_atomic`]: one file, to a temporary name beside it, then renamed;
//! - [`read_bounded`]: a whole file, refused beyond a size limit;
//! - [`staged`]: a whole output folder built beside its target and moved
//!   into place only when complete;
//! - [`output`]: the rule every writer follows: no output over an input,
//!   over a file of another kind, or over a secret key.

pub mod output;
pub mod staged;

pub use output::{
    check_folder_inputs, check_outside, same_file, FoundKind, OutputError, OutputFile, OutputKind,
};
pub use staged::{check_replaceable, FolderError, FolderKind, StagedDir};

use std::fmt;
use std::io::{Read as _, Write as _};
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: to a temporary file in the same
/// folder, flushed to disk, then renamed over `path`. An existing `path`
/// that is not a regular file (a link, a device, a pipe, a folder) is
/// refused rather than replaced.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        if !meta.file_type().is_file() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "{} exists and is not a regular file (a link, device, pipe or folder)",
                    path.display()
                ),
            ));
        }
    }
    let tmp = temporary_path(path)?;
    let written = std::fs::File::create(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        f.sync_all()
    });
    let result = written.and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A hidden temporary name beside `path`, unique to this process.
pub fn temporary_path(path: &Path) -> std::io::Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} is not a file path", path.display()),
        )
    })?;
    Ok(path.with_file_name(format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id())))
}

/// Why a file could not be read.
#[derive(Debug)]
#[non_exhaustive]
pub enum ReadError {
    /// It could not be opened or read.
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// It is no regular file (a pipe, a device, a folder): reading it
    /// could wait for ever or never end.
    NotAFile(PathBuf),
    /// It is larger than the reader accepts.
    TooLarge {
        /// The file.
        path: PathBuf,
        /// The limit, bytes.
        limit: u64,
    },
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "cannot read {}: {source}", path.display()),
            Self::NotAFile(path) => {
                write!(f, "{} is not a regular file (a pipe, device or folder): give a file", path.display())
            }
            Self::TooLarge { path, limit } => {
                write!(f, "{} is larger than {limit} bytes, the most this file may have", path.display())
            }
        }
    }
}

impl std::error::Error for ReadError {}

/// Reads a whole regular file of at most `limit` bytes (a larger one is
/// refused without reading it all; a pipe or a device before it is opened,
/// since opening or reading one may never end).
pub fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    let io = |source| ReadError::Io { path: path.to_owned(), source };
    if !std::fs::metadata(path).map_err(io)?.is_file() {
        return Err(ReadError::NotAFile(path.to_owned()));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge { path: path.to_owned(), limit });
    }
    Ok(bytes)
}

/// How a page `flocktune view` writes begins.
pub const VIEW_PAGE_MARK: &str = "<!DOCTYPE html>\n<!-- flocktune run viewer -->";

/// Whether `path` is a regular file that is empty or begins as a viewer
/// page ([`VIEW_PAGE_MARK`]): one flocktune may write over.
pub fn is_view_page(path: &Path) -> bool {
    let Ok(file) = open_regular(path) else { return false };
    let mut head = Vec::with_capacity(VIEW_PAGE_MARK.len());
    file.take(VIEW_PAGE_MARK.len() as u64).read_to_end(&mut head).is_ok()
        && (head.is_empty() || head == VIEW_PAGE_MARK.as_bytes())
}

/// Opens a regular file to stream it (a pipe or device is refused, as by
/// [`read_bounded`]: reading it could wait for ever or never end).
pub fn open_regular(path: &Path) -> Result<std::fs::File, ReadError> {
    let io = |source| ReadError::Io { path: path.to_owned(), source };
    if !std::fs::metadata(path).map_err(io)?.is_file() {
        return Err(ReadError::NotAFile(path.to_owned()));
    }
    std::fs::File::open(path).map_err(io)
}

/// [`read_bounded`], as UTF-8 text.
pub fn read_text_bounded(path: &Path, limit: u64) -> Result<String, ReadError> {
    String::from_utf8(read_bounded(path, limit)?).map_err(|e| ReadError::Io {
        path: path.to_owned(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, e.utf8_error()),
    })
}
