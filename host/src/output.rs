//! Writing a run's results: CSV files and a JSON summary, each written to a
//! temporary file and renamed into place, so an interrupted write never
//! leaves a truncated file where a good one was.

use anyhow::{Context, Result};
use flocktune::metrics::RunOutput;
use flocktune_shared::scenario::Scenario;
use std::path::Path;

/// Writes `bytes` to `path` atomically ([`flocktune::files::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    flocktune::files::write_atomic(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}

/// Writes a run folder's data files ([`flocktune::rundata::write_run`]).
pub fn write_run(dir: &Path, out: &RunOutput, scenario: &Scenario) -> Result<()> {
    Ok(flocktune::rundata::write_run(dir, out, scenario)?)
}

/// Draws a run folder's figures and writes its `report.md` (with `extra`
/// after the title), timing it on stderr.
pub fn finish_run(dir: &Path, gif: bool, extra: &str) -> Result<flocktune::figures::RunFigures> {
    let started = std::time::Instant::now();
    let figures = flocktune::folders::finish_run(dir, gif, extra)
        .with_context(|| format!("cannot draw the figures of {}", dir.display()))?;
    eprintln!("figures and report: {:.2} s", started.elapsed().as_secs_f64());
    Ok(figures)
}

/// `flocktune plot DIR`: redraws the figures of an optimisation folder (it
/// has `history.csv`) or a run folder from its files; reports are left as
/// the run wrote them.
pub fn plot(dir: &Path, gif: bool) -> Result<()> {
    if !dir.is_dir() {
        anyhow::bail!("{} is not a folder", dir.display());
    }
    let started = std::time::Instant::now();
    let files: Vec<std::path::PathBuf> = if dir.join("history.csv").exists() {
        flocktune::folders::finish_optimization(dir, gif, false)
            .with_context(|| format!("cannot redraw {}", dir.display()))?
            .files()
            .cloned()
            .collect()
    } else if dir.join("metrics.csv").exists() {
        let run = flocktune::rundata::RunData::load(dir)?;
        flocktune::figures::draw_run(&run, gif)
            .with_context(|| format!("cannot redraw {}", dir.display()))?
            .files()
            .cloned()
            .collect()
    } else {
        anyhow::bail!(
            "{} holds neither history.csv (an optimisation) nor metrics.csv (a run)",
            dir.display()
        );
    };
    for f in &files {
        println!("{}", f.display());
    }
    eprintln!("{} figures in {:.2} s", files.len(), started.elapsed().as_secs_f64());
    Ok(())
}
