//! Reading the user's files: scenarios, gains, start positions.
//!
//! Every reader takes text (so each can be fuzzed without a file system),
//! bounds what it reads and returns an error naming the file, the line where
//! there is one, and what is wrong; none panics.
//!
//! - [`scenario`]: built-in scenarios and TOML scenario files;
//! - [`gains`]: `paper`, gain blobs, TOML gains and blob twins;
//! - [`blob`]: gain blob files opened, described and encoded;
//! - [`positions`]: CSV start positions.

pub mod blob;
pub mod gains;
pub mod positions;
pub mod scenario;

pub use gains::{GainSource, GainTwin, LoadedGains};
pub use scenario::ScenarioSource;

use crate::files::ReadError;
use std::fmt;
use std::path::PathBuf;

/// Why a user's file could not be used.
#[derive(Debug)]
#[non_exhaustive]
pub enum InputError {
    /// The file could not be read (or is too large).
    Read(ReadError),
    /// `--scenario` names neither a built-in scenario nor a file.
    UnknownScenario(String),
    /// A scenario file is malformed or invalid.
    Scenario {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        error: scenario::ScenarioFileError,
    },
    /// A gains file is malformed or invalid.
    Gains {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        error: gains::GainsFileError,
    },
    /// The gains given as values are invalid.
    GivenGains(flocktune_shared::GainsError),
    /// `--gains paper` for a flock size without a Table I row.
    NoTableRow {
        /// The flock size.
        agents: usize,
    },
    /// A start-positions file is malformed.
    Positions {
        /// The file.
        path: PathBuf,
        /// What is wrong, and where.
        error: positions::PositionsError,
    },
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => e.fmt(f),
            Self::UnknownScenario(name) => write!(
                f,
                "unknown scenario `{name}`: not a built-in ({}) and no such file",
                flocktune_shared::scenario::Scenario::BUILTIN_NAMES.join(", ")
            ),
            Self::Scenario { path, error } => write!(f, "scenario file {}: {error}", path.display()),
            Self::Gains { path, error } => write!(f, "gains file {}: {error}", path.display()),
            Self::GivenGains(error) => write!(f, "the gains given: {error}"),
            Self::NoTableRow { agents } => write!(
                f,
                "the paper's Table I has no gains for {agents} robots; it has rows for {} \
                 (pass --agents with one of these, or --gains FILE)",
                flocktune_shared::TABLE_I.iter().map(|(n, _)| n.to_string()).collect::<Vec<_>>().join(", ")
            ),
            Self::Positions { path, error } => write!(f, "{}, {error}", path.display()),
        }
    }
}

impl std::error::Error for InputError {}

impl From<ReadError> for InputError {
    fn from(e: ReadError) -> Self {
        Self::Read(e)
    }
}
