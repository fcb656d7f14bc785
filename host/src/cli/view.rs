//! `flocktune view RUN_DIR`: the run folder as one self-contained HTML page
//! that plays it back in a browser (`docs/viewer.md`).

use anyhow::{Context, Result};
use flocktune::output::viewer::{default_page, write_viewer, ViewLimits};
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct ViewArgs {
    /// A run folder: from simulate --out, hil --out, an optimisation's
    /// runs/N or a verification's worst/.
    run_dir: PathBuf,
    /// The page to write [default: RUN_DIR/view.html]; never one of the
    /// run's files, nor an existing file that is no viewer page.
    #[arg(long, value_name = "FILE.html")]
    out: Option<PathBuf>,
}

pub(crate) fn view(args: &ViewArgs) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(|| default_page(&args.run_dir));
    let summary = write_viewer(&args.run_dir, &out, &ViewLimits::default())
        .with_context(|| format!("cannot view {}", args.run_dir.display()))?;
    // The page is in place: a reader that stops reading ends it quietly.
    super::output_only_from_here();
    println!("{}", summary.out.display());
    let d = &summary.decimation;
    let size = if summary.bytes < 1_000_000 {
        format!("{} kB", summary.bytes.div_ceil(1000))
    } else {
        format!("{:.1} MB", summary.bytes as f64 / 1e6)
    };
    eprintln!(
        "{} ({size}): {}{}{}",
        if d.thinned() { "thinned" } else { "not thinned" },
        d.words(),
        if summary.hil_robots > 0 {
            format!(
                "; the {} robots on firmware images (0 to {}) marked",
                summary.hil_robots,
                summary.hil_robots - 1
            )
        } else {
            String::new()
        },
        if summary.radius_recorded { "" } else { "; no robot radius recorded, 0.5 drawn" },
    );
    Ok(())
}
