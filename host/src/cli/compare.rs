//! `flocktune compare`: the best feasible F against strings simulated for
//! several optimisation folders in one figure (for example the GA and
//! CMA-ES over seeds 1 to 5), and the same as a table.

use anyhow::{bail, Context, Result};
use flocktune::limits::MAX_COMPARED;
use flocktune::output::figures::charts::{ConvergenceChart, ConvergenceSeries};
use flocktune::output::figures::save;
use flocktune::output::rundata::{best_feasible_curve, load_history};
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct CompareArgs {
    /// Optimisation folders (`optimize --out`), each as LABEL=DIR; runs
    /// with the same label share a colour (a bare DIR is labelled by its name).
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

fn split(run: &str) -> (String, PathBuf) {
    match run.split_once('=') {
        Some((label, dir)) if !label.is_empty() => (label.to_owned(), PathBuf::from(dir)),
        _ => {
            let dir = PathBuf::from(run);
            let label = dir.file_name().map_or_else(|| run.to_owned(), |n| n.to_string_lossy().into_owned());
            (label, dir)
        }
    }
}

fn load(args: &CompareArgs) -> Result<Vec<Compared>> {
    let mut out = Vec::new();
    for run in &args.runs {
        let (label, dir) = split(run);
        let path = dir.join("history.csv");
        let history = load_history(&path)
            .with_context(|| format!("{} is not an optimisation folder (`optimize --out`)", dir.display()))?;
        let mut sizes: Vec<usize> = history.iter().map(|h| h.agents).collect();
        sizes.sort_unstable();
        sizes.dedup();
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
    let several_sizes = runs.iter().any(|r| r.agents != runs[0].agents);
    let mut labels: Vec<&str> = Vec::new();
    let series = runs
        .iter()
        .map(|r| {
            let label =
                if several_sizes { format!("{}, {} robots", r.label, r.agents) } else { r.label.clone() };
            let colour = match labels.iter().position(|l| *l == r.label) {
                Some(k) => k,
                None => {
                    labels.push(&r.label);
                    labels.len() - 1
                }
            };
            ConvergenceSeries { label, colour, points: r.curve.clone() }
        })
        .collect();
    let title = if several_sizes {
        "Best feasible F against strings simulated".to_owned()
    } else {
        format!("Best feasible F against strings simulated, {} robots", runs[0].agents)
    };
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
