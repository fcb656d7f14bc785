//! What the library says to the user beside its results: notes where a
//! run or job departs from what was given, warnings where it may not be
//! what was meant (said on stderr by the command line, as Python warnings
//! by the package).

use std::fmt;

/// What a run, a job or their options depart from, said to the user.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Note {
    /// How much it matters.
    pub level: NoteLevel,
    /// What is said.
    pub text: String,
}

/// How much a [`Note`] matters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum NoteLevel {
    /// The run departs from what was given, as asked.
    Note,
    /// The run may not be what the user meant (a certificate that does not
    /// cover it, a share of robots that rounds to none).
    Warning,
}

impl fmt::Display for Note {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let level = match self.level {
            NoteLevel::Note => "note",
            NoteLevel::Warning => "warning",
        };
        write!(f, "{level}: {}", self.text)
    }
}
