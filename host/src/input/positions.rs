//! Start positions from CSV: one `x,y` or `x,y,z` line per robot; blank
//! lines and lines starting with `#` are skipped.

use super::InputError;
use crate::files::read_text_bounded;
use crate::limits::{MAX_AGENTS, MAX_COORDINATE, MAX_POSITIONS_BYTES};
use crate::sim::layout::Layout;
use std::fmt;
use std::path::Path;

/// What is wrong with a start-positions file, and on which line (1-based).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum PositionsError {
    /// A field is not a number.
    NotNumbers {
        /// The line.
        line: usize,
    },
    /// A line has the wrong number of coordinates.
    Columns {
        /// The line.
        line: usize,
        /// Coordinates given.
        found: usize,
        /// The scenario's dimension.
        expected: usize,
    },
    /// A coordinate is NaN or infinite.
    NotFinite {
        /// The line.
        line: usize,
    },
    /// A coordinate exceeds [`MAX_COORDINATE`] in magnitude.
    TooFar {
        /// The line.
        line: usize,
    },
    /// More rows than [`MAX_AGENTS`] robots.
    TooManyRows,
    /// No rows at all.
    Empty,
}

impl fmt::Display for PositionsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotNumbers { line } => write!(f, "line {line}: not a list of numbers"),
            Self::Columns { line, found, expected } => {
                write!(f, "line {line}: {found} coordinates, the scenario is {expected}-D")
            }
            Self::NotFinite { line } => write!(f, "line {line}: not a finite number"),
            Self::TooFar { line } => {
                write!(f, "line {line}: a coordinate exceeds {MAX_COORDINATE:e} in magnitude")
            }
            Self::TooManyRows => write!(f, "more than {MAX_AGENTS} rows (the most robots a run may have)"),
            Self::Empty => f.write_str("no positions (every line is blank or a comment)"),
        }
    }
}

impl std::error::Error for PositionsError {}

/// Reads start positions of `dimension` coordinates from CSV text.
///
/// ```
/// use flocktune::input::positions::{parse_positions, PositionsError};
/// assert_eq!(parse_positions("# x, y\n1, 2\n\n3,4\n", 2), Ok(vec![vec![1.0, 2.0], vec![3.0, 4.0]]));
/// assert_eq!(
///     parse_positions("# x, y\n1, 2\n\n3,4,5\n", 2),
///     Err(PositionsError::Columns { line: 4, found: 3, expected: 2 })
/// );
/// ```
pub fn parse_positions(text: &str, dimension: usize) -> Result<Layout, PositionsError> {
    // Spreadsheets often start their CSV files with a byte-order mark.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let (line_no, line) = (k + 1, line.trim());
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if rows.len() == MAX_AGENTS as usize {
            return Err(PositionsError::TooManyRows);
        }
        let mut row = Vec::with_capacity(dimension);
        for field in line.split(',') {
            if row.len() > dimension {
                break;
            }
            let x: f64 = field.trim().parse().map_err(|_| PositionsError::NotNumbers { line: line_no })?;
            row.push(x);
        }
        if row.len() != dimension {
            let found = line.split(',').count();
            return Err(PositionsError::Columns { line: line_no, found, expected: dimension });
        }
        if !row.iter().all(|x| x.is_finite()) {
            return Err(PositionsError::NotFinite { line: line_no });
        }
        if row.iter().any(|x| x.abs() > f64::from(MAX_COORDINATE)) {
            return Err(PositionsError::TooFar { line: line_no });
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(PositionsError::Empty);
    }
    Ok(rows)
}

/// Reads a start-positions file for a `dimension`-D scenario.
pub fn load_positions(path: &Path, dimension: usize) -> Result<Layout, InputError> {
    let text = read_text_bounded(path, MAX_POSITIONS_BYTES)?;
    parse_positions(&text, dimension).map_err(|error| InputError::Positions { path: path.to_owned(), error })
}
