//! Writing a run's results: CSV files and a JSON summary, each written to a
//! temporary file and renamed into place, so an interrupted write never
//! leaves a truncated file where a good one was.

use anyhow::{Context, Result};
use flocktune::metrics::RunOutput;
use flocktune_shared::scenario::Scenario;
use std::fmt::Write as _;
use std::path::Path;

/// Writes `bytes` to `path` atomically ([`flocktune::files::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    flocktune::files::write_atomic(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}

/// `,{prefix}x,{prefix}y(,{prefix}z)` for `d` dimensions.
fn axis_columns(prefix: &str, d: usize) -> String {
    ["x", "y", "z"][..d].iter().map(|a| format!(",{prefix}{a}")).collect()
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(String::new, |x| x.to_string())
}

/// `metrics.csv`: one row per step.
pub fn metrics_csv(out: &RunOutput) -> String {
    let d = out.summary.dimension;
    let mut s = format!("step,t{}{}", axis_columns("com_", d), axis_columns("target_", d));
    s.push_str(
        ",com_error,target_distance_sum,min_pair_distance,colliding_pairs,min_obstacle_clearance,\
         edges,components,formation_variance,iteration_difference,dropped_neighbours,dropped_obstacles\n",
    );
    for m in &out.steps {
        let _ = write!(s, "{},{}", m.step, m.t);
        for v in m.com.iter().chain(&m.target) {
            let _ = write!(s, ",{v}");
        }
        let _ = writeln!(
            s,
            ",{},{},{},{},{},{},{},{},{},{},{}",
            m.com_error,
            m.target_distance_sum,
            opt(m.min_pair_distance),
            m.colliding_pairs,
            opt(m.min_obstacle_clearance),
            m.edges,
            m.components,
            opt(m.formation_variance),
            opt(m.iteration_difference),
            m.dropped_neighbours,
            m.dropped_obstacles
        );
    }
    s
}

/// `trajectories.csv`: one row per step and robot.
pub fn trajectories_csv(out: &RunOutput, values: &[f64]) -> String {
    let d = out.summary.dimension;
    let mut s = format!("step,robot{}{}\n", axis_columns("", d), axis_columns("v", d));
    let n = out.summary.agents;
    for (row, state) in values.chunks_exact(2 * d).enumerate() {
        let _ = write!(s, "{},{}", out.steps[row / n].step, row % n);
        for v in state {
            let _ = write!(s, ",{v}");
        }
        s.push('\n');
    }
    s
}

/// Writes `summary.json`, `scenario.json`, `metrics.csv` and (if recorded)
/// `trajectories.csv` into `dir`: what `flocktune::rundata` reads back.
pub fn write_run(dir: &Path, out: &RunOutput, scenario: &Scenario) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create output folder {}", dir.display()))?;
    write_atomic(&dir.join("summary.json"), serde_json::to_string_pretty(&out.summary)?.as_bytes())?;
    write_atomic(&dir.join("scenario.json"), serde_json::to_string_pretty(scenario)?.as_bytes())?;
    write_atomic(&dir.join("metrics.csv"), metrics_csv(out).as_bytes())?;
    if let Some(values) = &out.trajectories {
        write_atomic(&dir.join("trajectories.csv"), trajectories_csv(out, values).as_bytes())?;
    }
    Ok(())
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
