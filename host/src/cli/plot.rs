//! `flocktune plot DIR`: redraws a run or optimisation folder's figures
//! from its files, in a copy of the folder moved into place when done.

use anyhow::{bail, Context, Result};
use flocktune::files::{FolderKind, StagedDir};
use flocktune::output::folders::{finish_optimization, redraw_run};
use std::path::{Path, PathBuf};

pub(crate) fn plot(dir: &Path, gif: bool) -> Result<()> {
    if !dir.is_dir() {
        bail!("{} is not a folder", dir.display());
    }
    let kind = if dir.join("history.csv").exists() {
        FolderKind::Optimization
    } else if dir.join("metrics.csv").exists() {
        FolderKind::Run
    } else {
        bail!(
            "{} holds neither history.csv (an optimisation) nor metrics.csv (a run); a verification folder is redrawn by verifying again, its worst/ run by plot",
            dir.display()
        );
    };
    let started = std::time::Instant::now();
    let staged = StagedDir::copy_of(dir, kind)?;
    let redraw = || -> Result<Vec<PathBuf>> {
        Ok(match kind {
            FolderKind::Optimization => {
                finish_optimization(dir, staged.path(), gif, false)?.files().cloned().collect()
            }
            FolderKind::Run => redraw_run(dir, staged.path(), gif)?.files().cloned().collect(),
            // Not chosen above: a verification is redrawn by verifying again.
            _ => bail!("{} is not a run or optimisation folder", dir.display()),
        })
    };
    let files = redraw().with_context(|| format!("cannot redraw {}", dir.display()))?;
    // Drawn in the copy: name them where they will be.
    let files: Vec<PathBuf> =
        files.iter().map(|f| f.strip_prefix(staged.path()).map_or(f.clone(), |rel| dir.join(rel))).collect();
    staged.commit()?;
    // The figures are in place: a reader that stops reading ends it quietly.
    super::output_only_from_here();
    for f in &files {
        println!("{}", f.display());
    }
    eprintln!("{} figures in {:.2} s", files.len(), started.elapsed().as_secs_f64());
    Ok(())
}
