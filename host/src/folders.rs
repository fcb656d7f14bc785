//! Finishing an output folder: figures and reports drawn from the files a
//! run or an optimisation wrote, so that `flocktune plot DIR` redraws the
//! same figures without simulating.
//!
//! A run folder holds `summary.json`, `scenario.json`, `metrics.csv`,
//! `trajectories.csv`; an optimisation folder holds `history.csv` and one
//! run folder per flock size under `runs/` (`runs/N` for the tuned gains,
//! `runs/N-table-i` for the paper's Table I row on the same layout).

use crate::figures::{self, charts, FigureError, RunFigures};
use crate::report;
use crate::rundata::{load_history, RunData};
use std::path::{Path, PathBuf};

/// Draws a run folder's figures and writes its `report.md`, with `extra`
/// (markdown) after the title.
pub fn finish_run(dir: &Path, gif: bool, extra: &str) -> Result<RunFigures, FigureError> {
    let run = RunData::load(dir)?;
    let figures = figures::draw_run(&run, gif)?;
    let path = dir.join("report.md");
    crate::files::write_atomic(&path, report::run_report(&run, &figures, extra).as_bytes())
        .map_err(|source| FigureError::Write { path, source })?;
    Ok(figures)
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
        FigureError::Data(crate::rundata::DataError::Read { path: runs.clone(), source })
    })?;
    let mut found = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let (number, table_i) = match name.strip_suffix("-table-i") {
            Some(n) => (n.to_owned(), true),
            None => (name.clone(), false),
        };
        if let Ok(agents) = number.parse::<usize>() {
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
    /// Each run folder's figures.
    pub runs: Vec<(SizeRun, RunFigures)>,
}

impl OptimizationFigures {
    /// Every figure file written.
    pub fn files(&self) -> impl Iterator<Item = &PathBuf> {
        self.fitness.iter().chain(&self.com_error).chain(self.runs.iter().flat_map(|(_, f)| f.files()))
    }
}

/// Draws an optimisation folder's figures (fitness per generation, CoM
/// error of every flock size) and each run folder's; with `reports`, also
/// writes each run folder's `report.md`.
pub fn finish_optimization(out: &Path, gif: bool, reports: bool) -> Result<OptimizationFigures, FigureError> {
    let history = load_history(&out.join("history.csv"))?;
    let fitness = figures::save(&charts::FitnessChart { history: &history }, &out.join("fitness"))?.to_vec();
    // Only the flock sizes of this optimisation: runs/ may hold others from earlier ones.
    let size_runs: Vec<SizeRun> =
        size_runs(out)?.into_iter().filter(|s| history.iter().any(|h| h.agents == s.agents)).collect();
    let mut loaded = Vec::new();
    let mut runs = Vec::new();
    for s in &size_runs {
        let run = RunData::load(&s.dir)?;
        let figures = if reports { finish_run(&s.dir, gif, "")? } else { figures::draw_run(&run, gif)? };
        runs.push((s.clone(), figures));
        loaded.push(run);
    }
    let mut sizes: Vec<usize> = size_runs.iter().map(|s| s.agents).collect();
    sizes.dedup();
    let series = size_runs
        .iter()
        .zip(&loaded)
        .map(|(s, run)| charts::ComSeries {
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
    let com_error = figures::save(&chart, &out.join("com_error"))?.to_vec();
    Ok(OptimizationFigures { fitness, com_error, runs })
}
