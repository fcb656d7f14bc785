//! Finishing an output folder: figures and reports drawn from the files a
//! run or an optimisation wrote, so that `flocktune plot DIR` redraws the
//! same figures without simulating.
//!
//! A run folder holds `summary.json`, `scenario.json`, `metrics.csv`,
//! `trajectories.csv`; an optimisation folder holds `history.csv` and one
//! run folder per flock size under `runs/` (`runs/N` for the tuned gains,
//! `runs/N-table-i` for the paper's Table I row on the same layout).

use crate::output::figures::{self, charts, FigureError, RunFigures};
use crate::output::report;
use crate::output::rundata::{load_history, RunData};
use std::path::{Path, PathBuf};

/// Draws a run folder's figures and writes its `report.md`, with `extra`
/// (markdown) after the title.
pub fn finish_run(dir: &Path, gif: bool, extra: &str) -> Result<RunFigures, FigureError> {
    let run = RunData::load(dir)?;
    let figures = figures::draw_run(&run, dir, gif)?;
    write_report(&run, &figures, extra)?;
    Ok(figures)
}

/// Writes a loaded run folder's `report.md`, with `extra` after the title.
fn write_report(run: &RunData, figures: &RunFigures, extra: &str) -> Result<(), FigureError> {
    let path = run.dir.join("report.md");
    crate::files::write_atomic(&path, report::run_report(run, figures, extra).as_bytes())
        .map_err(|source| FigureError::Write { path, source })
}

/// Redraws the figures of the run folder `from` into `into` (a copy of it).
pub fn redraw_run(from: &Path, into: &Path, gif: bool) -> Result<RunFigures, FigureError> {
    figures::draw_run(&RunData::load(from)?, into, gif)
}

/// A run folder of an optimisation: its flock size and whether it holds
/// the Table I reference.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct SizeRun {
    /// Flock size.
    pub agents: usize,
    /// `runs/N-table-i` rather than `runs/N`.
    pub table_i: bool,
    /// The folder.
    pub dir: PathBuf,
}

/// The run folder for `agents` robots (tuned gains, or Table I's).
pub fn size_run_dir(out: &Path, agents: usize, table_i: bool) -> PathBuf {
    out.join("runs").join(if table_i { format!("{agents}-table-i") } else { agents.to_string() })
}

/// The run folders under `out/runs`, by flock size, tuned before Table I.
pub fn size_runs(out: &Path) -> Result<Vec<SizeRun>, FigureError> {
    let runs = out.join("runs");
    let entries = std::fs::read_dir(&runs).map_err(|source| {
        FigureError::Data(crate::output::rundata::DataError::Read(crate::files::ReadError::Io {
            path: runs.clone(),
            source,
        }))
    })?;
    let mut found = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some((agents, table_i)) = crate::files::staged::size_run_name(&name) {
            found.push(SizeRun { agents, table_i, dir: entry.path() });
        }
    }
    found.sort();
    Ok(found)
}

/// The figures of an optimisation folder.
#[derive(Clone, Debug, Default)]
pub struct OptimizationFigures {
    /// `fitness.{png,svg}`.
    pub fitness: Vec<PathBuf>,
    /// `com_error.{png,svg}`: every flock size, tuned and Table I.
    pub com_error: Vec<PathBuf>,
    /// Each run folder, as loaded, with its figures.
    pub runs: Vec<FinishedRun>,
}

/// A run folder of an optimisation, loaded and drawn.
#[derive(Clone, Debug)]
pub struct FinishedRun {
    /// Which flock size and gains.
    pub size: SizeRun,
    /// Its files.
    pub data: RunData,
    /// Its figures.
    pub figures: RunFigures,
}

impl OptimizationFigures {
    /// Every figure file written.
    pub fn files(&self) -> impl Iterator<Item = &PathBuf> {
        self.fitness.iter().chain(&self.com_error).chain(self.runs.iter().flat_map(|r| r.figures.files()))
    }
}

/// Draws the figures of the optimisation folder `from` (fitness per
/// generation, CoM error of every flock size, each run folder's) into
/// `into` (the same folder, or a copy of it); with `reports`, also writes
/// each run folder's `report.md` (only where `from` is `into`).
pub fn finish_optimization(
    from: &Path,
    into: &Path,
    gif: bool,
    reports: bool,
) -> Result<OptimizationFigures, FigureError> {
    let history = load_history(&from.join("history.csv"))?;
    let fitness = figures::save(&charts::FitnessChart { history: &history }, &into.join("fitness"))?.to_vec();
    // Only the flock sizes of this optimisation: runs/ may hold others from earlier ones.
    let size_runs: Vec<SizeRun> =
        size_runs(from)?.into_iter().filter(|s| history.iter().any(|h| h.agents == s.agents)).collect();
    let mut runs = Vec::new();
    for size in size_runs {
        let data = RunData::load(&size.dir)?;
        let target = size.dir.strip_prefix(from).map_or(size.dir.clone(), |rel| into.join(rel));
        let figures = figures::draw_run(&data, &target, gif)?;
        if reports && from == into {
            write_report(&data, &figures, "")?;
        }
        runs.push(FinishedRun { size, data, figures });
    }
    let mut sizes: Vec<usize> = runs.iter().map(|r| r.size.agents).collect();
    sizes.dedup();
    let series = runs
        .iter()
        .map(|FinishedRun { size: s, data: run, .. }| charts::ComSeries {
            label: format!(
                "{} robots, {}",
                s.agents,
                if s.table_i { "Table I gains" } else { "tuned gains" }
            ),
            metrics: &run.metrics,
            dashed: s.table_i,
            colour: sizes.iter().position(|&n| n == s.agents).unwrap_or(0),
        })
        .collect();
    let chart = charts::ComErrorChart { title: "CoM tracking error per flock size".into(), series };
    let com_error = figures::save(&chart, &into.join("com_error"))?.to_vec();
    Ok(OptimizationFigures { fitness, com_error, runs })
}
