//! What runs leave behind: run and optimisation folders, read back, drawn
//! and reported.
//!
//! - [`rundata`]: a run folder's files, written while the run goes and read back;
//! - [`figures`]: the figures, drawn from those files;
//! - [`report`]: `report.md`, with the figures and the paper's claims checked;
//! - [`folders`]: finishing a run or optimisation folder (figures and reports);
//! - [`optimization`]: an optimisation folder's data, gains, replays and report;
//! - [`verification`]: a verification folder: trials, figures, the worst trial, report;
//! - [`viewer`]: a run folder as one self-contained HTML page that plays it back.

pub mod figures;
pub mod folders;
pub mod optimization;
pub mod report;
pub mod rundata;
pub mod verification;
pub mod viewer;
