//! `flocktune compare`: the best feasible F against strings simulated for
//! several optimisation folders in one figure (for example the GA and
//! CMA-ES over seeds 1 to 5), and the same as a table.

use anyhow::{bail, Context, Result};
use flocktune::limits::MAX_COMPARED;
use flocktune::output::figures::charts::{ConvergenceChart, ConvergenceSeries};
use flocktune::output::figures::{save, PALETTE};
use flocktune::output::rundata::{best_feasible_curve, load_history};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub(crate) struct CompareArgs {
    /// Optimisation folders (`optimize --out`), each as LABEL=DIR; runs
    /// with the same label share a colour. A bare DIR (an existing folder,
    /// even with `=` in its path) is labelled by its name.
    #[arg(required = true, num_args = 1..)]
    runs: Vec<String>,
    /// Only this flock size's history (default: every size in each folder).
    #[arg(long)]
    agents: Option<usize>,
    /// The figure to write, as OUTPUT.png and OUTPUT.svg.
    #[arg(short, long)]
    output: PathBuf,
}

/// A compared optimisation: its label, folder and one flock size's curve.
struct Compared {
    label: String,
    dir: PathBuf,
    agents: usize,
    curve: Vec<(u64, f64)>,
    simulated: u64,
}

/// A folder's name, as its label.
fn name_of(dir: &Path) -> String {
    dir.file_name().map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// LABEL=DIR, or a bare DIR when `run` is an existing folder or has no `=`.
fn split(run: &str) -> Result<(String, PathBuf)> {
    let bare = Path::new(run);
    if bare.is_dir() {
        return Ok((name_of(bare), bare.to_owned()));
    }
    match run.split_once('=') {
        Some((_, "")) => bail!("`{run}`: no folder after `=` (LABEL=DIR)"),
        Some(("", dir)) => Ok((name_of(Path::new(dir)), PathBuf::from(dir))),
        Some((label, dir)) => Ok((label.to_owned(), PathBuf::from(dir))),
        None => Ok((name_of(bare), bare.to_owned())),
    }
}

fn load(args: &CompareArgs) -> Result<Vec<Compared>> {
    let mut out = Vec::new();
    for run in &args.runs {
        let (label, dir) = split(run)?;
        let path = dir.join("history.csv");
        let history = load_history(&path)
            .with_context(|| format!("{} is not an optimisation folder (`optimize --out`)", dir.display()))?;
        let mut sizes: Vec<usize> = history.iter().map(|h| h.agents).collect();
        sizes.sort_unstable();
        sizes.dedup();
        if sizes.is_empty() {
            bail!("{} has no generations", path.display());
        }
        if let Some(n) = args.agents {
            if !sizes.contains(&n) {
                bail!("{} holds no optimisation for {n} robots (it has {sizes:?})", dir.display());
            }
            sizes = vec![n];
        }
        for agents in sizes {
            let rows: Vec<_> = history.iter().filter(|h| h.agents == agents).cloned().collect();
            let curve = best_feasible_curve(&rows).with_context(|| {
                format!("{} has no `evaluations` column (written by an older flocktune)", path.display())
            })?;
            let simulated = rows.iter().filter_map(|h| h.evaluations).max().unwrap_or(0);
            out.push(Compared { label: label.clone(), dir: dir.clone(), agents, curve, simulated });
        }
    }
    Ok(out)
}

pub(crate) fn compare(args: CompareArgs) -> Result<()> {
    if args.runs.len() > MAX_COMPARED {
        bail!("{} folders given; compare draws at most {MAX_COMPARED}", args.runs.len());
    }
    let runs = load(&args)?;
    if runs.len() > MAX_COMPARED {
        bail!("{} histories in the folders given; compare draws at most {MAX_COMPARED} lines", runs.len());
    }
    let Some(first) = runs.first() else { bail!("no optimisation to compare") };
    let several_sizes = runs.iter().any(|r| r.agents != first.agents);
    // One colour per label shown (a label and a flock size when there are several).
    let shown: Vec<String> = runs
        .iter()
        .map(|r| if several_sizes { format!("{}, {} robots", r.label, r.agents) } else { r.label.clone() })
        .collect();
    let mut distinct: Vec<&str> = Vec::new();
    for label in &shown {
        if !distinct.contains(&label.as_str()) {
            distinct.push(label);
        }
    }
    if distinct.len() > PALETTE.len() {
        bail!(
            "{} different labels, and the figure has {} colours: give runs that belong together the same label",
            distinct.len(),
            PALETTE.len()
        );
    }
    let series = runs
        .iter()
        .zip(&shown)
        .map(|(r, label)| ConvergenceSeries {
            label: label.clone(),
            colour: distinct.iter().position(|l| l == label).unwrap_or(0),
            points: r.curve.clone(),
        })
        .collect();
    let title = if several_sizes {
        "Best feasible F against strings simulated".to_owned()
    } else {
        format!("Best feasible F against strings simulated, {} robots", first.agents)
    };
    if runs.iter().all(|r| r.curve.is_empty()) {
        eprintln!("warning: no run found a feasible string: the figure has no lines");
    }
    let files = save(&ConvergenceChart { title, series }, &args.output)
        .with_context(|| format!("cannot draw {}", args.output.display()))?;
    println!(
        "| label | folder | robots | first feasible after (strings) | best feasible F | strings simulated |"
    );
    println!("|---|---|---|---|---|---|");
    for r in &runs {
        let (first, best) = match (r.curve.first(), r.curve.last()) {
            (Some(first), Some(last)) => (first.0.to_string(), format!("{:.4}", last.1)),
            _ => ("-".to_owned(), "none feasible".to_owned()),
        };
        println!("| {} | {} | {} | {first} | {best} | {} |", r.label, r.dir.display(), r.agents, r.simulated);
    }
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}
