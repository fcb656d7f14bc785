//! Writing a run folder's data files, each atomically.

use super::DataError;
use crate::metrics::RunOutput;
use flocktune_shared::scenario::Scenario;
use std::fmt::Write as _;
use std::path::Path;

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

fn write(path: &Path, bytes: &[u8]) -> Result<(), DataError> {
    crate::files::write_atomic(path, bytes)
        .map_err(|source| DataError::Write { path: path.to_owned(), source })
}

fn json<T: serde::Serialize>(value: &T) -> String {
    // Summaries and scenarios hold only maps, numbers and strings: they always serialise.
    serde_json::to_string_pretty(value).unwrap_or_default()
}

/// Writes `summary.json`, `scenario.json`, `metrics.csv` and (if recorded)
/// `trajectories.csv` into `dir`, creating it: what [`super::RunData::load`] reads back.
pub fn write_run(dir: &Path, out: &RunOutput, scenario: &Scenario) -> Result<(), DataError> {
    std::fs::create_dir_all(dir).map_err(|source| DataError::Write { path: dir.to_owned(), source })?;
    write(&dir.join("summary.json"), json(&out.summary).as_bytes())?;
    write(&dir.join("scenario.json"), json(scenario).as_bytes())?;
    write(&dir.join("metrics.csv"), metrics_csv(out).as_bytes())?;
    if let Some(values) = &out.trajectories {
        write(&dir.join("trajectories.csv"), trajectories_csv(out, values).as_bytes())?;
    }
    Ok(())
}
