//! The one rule every command that writes a file follows: an output never
//! replaces an input, nor a file flocktune did not write as that kind of
//! output, and a secret key is never replaced at all (only `keygen`
//! writes one, and never over a file).
//!
//! [`OutputFile::check`] decides before any work is done: the output may
//! not be any of the command's inputs (the same file, through links or
//! hard links too), and an existing file there must be of the kind being
//! written (a blob where a blob is written, an ELF where an image is),
//! empty, or replaced on the user's word (`--force`), which never covers
//! a secret key. [`OutputFile::write`] then writes beside the target and
//! renames into place. Output folders follow the same rule
//! ([`check_folder_inputs`]): a folder that holds one of the command's
//! inputs is never replaced.

use super::write_atomic;
use std::fmt;
use std::io::Read as _;
use std::path::{Path, PathBuf};

/// How a secret key file begins (`signing::keyfile` writes it so).
pub const SECRET_KEY_HEADER: &str = "flocktune ed25519 secret key, key id ";
/// How a public key file begins.
pub const PUBLIC_KEY_HEADER: &str = "flocktune ed25519 public key, key id ";

/// What a command writes, or what a file already there is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// A gain blob.
    Blob,
    /// A signed gain blob.
    SignedBlob,
    /// A signed key set.
    KeySet,
    /// A key store (the bytes of an image's key sector).
    KeyStore,
    /// A firmware image (ELF).
    Image,
    /// A figure (PNG or SVG).
    Figure,
}

/// What an existing file holds, as far as its first bytes tell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FoundKind {
    /// One of the outputs flocktune writes.
    Output(OutputKind),
    /// A secret signing key.
    SecretKey,
    /// A public key.
    PublicKey,
    /// Anything else.
    Other,
}

impl OutputKind {
    /// The kind in words.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Blob => "a gain blob",
            Self::SignedBlob => "a signed blob",
            Self::KeySet => "a signed key set",
            Self::KeyStore => "a key store",
            Self::Image => "a firmware image",
            Self::Figure => "a figure",
        }
    }
}

impl FoundKind {
    /// The kind in words.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Output(k) => k.name(),
            Self::SecretKey => "a secret key",
            Self::PublicKey => "a public key",
            Self::Other => "a file flocktune did not write",
        }
    }

    /// What the file `path` holds (`None`: it is empty).
    pub fn of(path: &Path) -> std::io::Result<Option<Self>> {
        // Not opened unless a regular file: opening a FIFO waits for a writer.
        if !std::fs::metadata(path)?.is_file() {
            return Ok(Some(Self::Other));
        }
        let mut head = [0u8; 64];
        let mut file = std::fs::File::open(path)?;
        let mut n = 0;
        while n < head.len() {
            match file.read(&mut head[n..])? {
                0 => break,
                k => n += k,
            }
        }
        let head = &head[..n];
        if head.is_empty() {
            return Ok(None);
        }
        use flocktune_firmware::deploy::{blob, trust};
        let kind = if head.starts_with(b"\x7fELF") {
            Self::Output(OutputKind::Image)
        } else if head.starts_with(&blob::MAGIC) {
            Self::Output(OutputKind::Blob)
        } else if head.starts_with(&trust::SIGNED_MAGIC) {
            Self::Output(OutputKind::SignedBlob)
        } else if head.starts_with(&trust::KEY_SET_MAGIC) {
            Self::Output(OutputKind::KeySet)
        } else if head.starts_with(&trust::KEYS_MAGIC) {
            Self::Output(OutputKind::KeyStore)
        } else if head.starts_with(b"\x89PNG") || head.starts_with(b"<svg") {
            Self::Output(OutputKind::Figure)
        } else if head.starts_with(SECRET_KEY_HEADER.as_bytes()) {
            Self::SecretKey
        } else if head.starts_with(PUBLIC_KEY_HEADER.as_bytes()) {
            Self::PublicKey
        } else {
            Self::Other
        };
        Ok(Some(kind))
    }
}

/// Why an output cannot be written where it was asked for.
#[derive(Debug)]
#[non_exhaustive]
pub enum OutputError {
    /// The output is one of the command's inputs.
    NamesInput {
        /// The output.
        output: PathBuf,
        /// The input it is.
        input: PathBuf,
    },
    /// The output is a secret key, which only `keygen` writes.
    SecretKey(PathBuf),
    /// The output exists and holds another kind of file.
    OtherKind {
        /// The output.
        path: PathBuf,
        /// What it holds.
        found: FoundKind,
        /// What would be written.
        writing: OutputKind,
    },
    /// An output folder holds one of the command's inputs.
    FolderHoldsInput {
        /// The folder.
        folder: PathBuf,
        /// The input in it.
        input: PathBuf,
    },
    /// The output lies inside a folder the command reads.
    InsideInputFolder {
        /// The output.
        output: PathBuf,
        /// The folder.
        folder: PathBuf,
    },
    /// The output could not be looked at or written.
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NamesInput { output, input } => write!(
                f,
                "{} is {}, an input of this command: an output never replaces an input; write it elsewhere",
                output.display(),
                input.display()
            ),
            Self::SecretKey(p) => write!(
                f,
                "{} is a secret key: only keygen writes secret keys, and never over a file; write elsewhere",
                p.display()
            ),
            Self::OtherKind { path, found, writing } => write!(
                f,
                "{} holds {}, and this would write {} there: choose another file, or give --force to replace it",
                path.display(),
                found.name(),
                writing.name()
            ),
            Self::FolderHoldsInput { folder, input } => write!(
                f,
                "{} holds {}, an input of this command: the output folder would replace it; write elsewhere",
                folder.display(),
                input.display()
            ),
            Self::InsideInputFolder { output, folder } => write!(
                f,
                "{} is inside {}, a folder this command reads: its files are left as they are; write elsewhere",
                output.display(),
                folder.display()
            ),
            Self::Io { path, source } => write!(f, "cannot write {}: {source}", path.display()),
        }
    }
}

impl std::error::Error for OutputError {}

/// Whether `a` and `b` name the same file (the same device and inode on
/// Unix, links followed; the same canonical path elsewhere).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => {
            #[cfg(unix)]
            {
                use std::os::unix::fs::MetadataExt as _;
                x.dev() == y.dev() && x.ino() == y.ino()
            }
            #[cfg(not(unix))]
            {
                let _ = (x, y);
                std::fs::canonicalize(a).ok().is_some_and(|a| std::fs::canonicalize(b).is_ok_and(|b| a == b))
            }
        }
        _ => false,
    }
}

/// An output file that may be written: checked against the rule.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OutputFile {
    path: PathBuf,
}

impl OutputFile {
    /// Checks that `output` may receive `kind` for a command reading
    /// `inputs`: not one of them, not a secret key, and either absent,
    /// empty, of that kind, or (with `force`) of any kind but a secret key.
    pub fn check(
        output: &Path,
        inputs: &[&Path],
        kind: OutputKind,
        force: bool,
    ) -> Result<Self, OutputError> {
        for input in inputs {
            if same_file(output, input) {
                return Err(OutputError::NamesInput {
                    output: output.to_owned(),
                    input: input.to_path_buf(),
                });
            }
        }
        let io = |source| OutputError::Io { path: output.to_owned(), source };
        match std::fs::symlink_metadata(output) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(e)),
            Ok(meta) if !meta.file_type().is_file() => {
                return Err(io(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!(
                        "{} exists and is not a regular file (a link, device, pipe or folder)",
                        output.display()
                    ),
                )))
            }
            Ok(_) => match FoundKind::of(output).map_err(io)? {
                None => {}
                Some(FoundKind::SecretKey) => return Err(OutputError::SecretKey(output.to_owned())),
                Some(FoundKind::Output(k)) if k == kind => {}
                Some(_) if force => {}
                Some(found) => {
                    return Err(OutputError::OtherKind { path: output.to_owned(), found, writing: kind })
                }
            },
        }
        Ok(Self { path: output.to_owned() })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `bytes` beside the file and renames them into place.
    pub fn write(&self, bytes: &[u8]) -> Result<(), OutputError> {
        write_atomic(&self.path, bytes).map_err(|source| OutputError::Io { path: self.path.clone(), source })
    }
}

/// Checks that the output folder `folder` holds none of `inputs` (files
/// the command reads), since the folder is replaced as a whole.
pub fn check_folder_inputs(folder: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    let Ok(folder_path) = std::fs::canonicalize(folder) else { return Ok(()) };
    for input in inputs {
        let Ok(input_path) = std::fs::canonicalize(input) else { continue };
        if input_path.starts_with(&folder_path) {
            return Err(OutputError::FolderHoldsInput {
                folder: folder.to_owned(),
                input: input.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Checks that `output` (a file to be written) lies in none of `folders`,
/// which the command reads.
pub fn check_outside(output: &Path, folders: &[&Path]) -> Result<(), OutputError> {
    let parent = output.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let Ok(at) = std::fs::canonicalize(parent) else { return Ok(()) };
    for folder in folders {
        let Ok(folder_path) = std::fs::canonicalize(folder) else { continue };
        if at.starts_with(&folder_path) {
            return Err(OutputError::InsideInputFolder {
                output: output.to_owned(),
                folder: folder.to_path_buf(),
            });
        }
    }
    Ok(())
}
