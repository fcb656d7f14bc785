//! A finished run read back from its output folder: what the figures and
//! the report are drawn from, so that `flocktune plot DIR` redraws exactly
//! what the run itself drew.
//!
//! A run folder holds `summary.json` ([`Summary`]), `scenario.json` (the
//! [`Scenario`] as simulated), `metrics.csv` (one row per step) and
//! `trajectories.csv` (one row per step and robot); [`write_run`] writes
//! them, [`RunData::load`] reads them back.

use crate::metrics::Summary;
use flocktune_shared::scenario::Scenario;
use std::fmt;
use std::path::{Path, PathBuf};
use table::Table;

mod table;
mod write;
pub use write::{metrics_csv, trajectories_csv, write_run};

/// What went wrong reading or writing a run folder's files.
#[derive(Debug)]
pub enum DataError {
    /// A file is missing or unreadable.
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file's contents are not what the run wrote.
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line, 0 for the whole file.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read { path, source } => write!(f, "cannot read {}: {source}", path.display()),
            Self::Write { path, source } => write!(f, "cannot write {}: {source}", path.display()),
            Self::Malformed { path, line: 0, reason } => write!(f, "{}: {reason}", path.display()),
            Self::Malformed { path, line, reason } => write!(f, "{} line {line}: {reason}", path.display()),
        }
    }
}

impl std::error::Error for DataError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Read { source, .. } | Self::Write { source, .. } => Some(source),
            Self::Malformed { .. } => None,
        }
    }
}

/// One row of `metrics.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricRow {
    /// Step k.
    pub step: u32,
    /// Centre of mass (x, y, z; z = 0 in 2-D).
    pub com: [f64; 3],
    /// Target position.
    pub target: [f64; 3],
    /// ||qbar - q_t||.
    pub com_error: f64,
    /// Smallest distance between two robots within r.
    pub min_pair_distance: Option<f64>,
    /// Smallest signed clearance to an obstacle surface.
    pub min_obstacle_clearance: Option<f64>,
    /// Edges of the r-disk graph.
    pub edges: usize,
    /// Components of the r-disk graph.
    pub components: usize,
}

/// A run folder, loaded.
#[derive(Clone, Debug)]
pub struct RunData {
    /// The folder.
    pub dir: PathBuf,
    /// `summary.json`.
    pub summary: Summary,
    /// `scenario.json`.
    pub scenario: Scenario,
    /// `metrics.csv`, in step order.
    pub metrics: Vec<MetricRow>,
    /// Robot positions per recorded step (`trajectories.csv`), in step order:
    /// `positions[s][i]` is robot i at `metrics[s].step`. Empty if the file
    /// is absent.
    pub positions: Vec<Vec<[f64; 3]>>,
}

fn read(path: &Path) -> Result<String, DataError> {
    std::fs::read_to_string(path).map_err(|source| DataError::Read { path: path.to_owned(), source })
}

fn malformed(path: &Path, line: usize, reason: impl Into<String>) -> DataError {
    DataError::Malformed { path: path.to_owned(), line, reason: reason.into() }
}

/// Rows of `history.csv` that the fitness figure needs.
#[derive(Clone, Debug, PartialEq)]
pub struct HistoryRow {
    /// Flock size.
    pub agents: usize,
    /// Generation (0: the initial population).
    pub generation: u32,
    /// Best F.
    pub best: f64,
    /// Population mean F.
    pub mean: f64,
}

/// Reads an optimisation's `history.csv`.
pub fn load_history(path: &Path) -> Result<Vec<HistoryRow>, DataError> {
    let text = read(path)?;
    let t = Table::parse(path, &text)?;
    let (agents, generation, best, mean) =
        (t.column("agents")?, t.column("generation")?, t.column("best")?, t.column("mean")?);
    (0..t.rows.len())
        .map(|r| {
            Ok(HistoryRow {
                agents: t.count(r, agents)? as usize,
                generation: t.count(r, generation)? as u32,
                best: t.number(r, best)?,
                mean: t.number(r, mean)?,
            })
        })
        .collect()
}

impl RunData {
    /// Loads the run folder `dir`.
    pub fn load(dir: &Path) -> Result<Self, DataError> {
        let path = dir.join("summary.json");
        let summary: Summary = serde_json::from_str(&read(&path)?)
            .map_err(|e| malformed(&path, e.line(), format!("not a run summary: {e}")))?;
        let path = dir.join("scenario.json");
        let scenario: Scenario = serde_json::from_str(&read(&path)?)
            .map_err(|e| malformed(&path, e.line(), format!("not a scenario: {e}")))?;
        scenario.validate().map_err(|e| malformed(&path, 0, format!("invalid scenario: {e}")))?;
        let metrics = Self::load_metrics(&dir.join("metrics.csv"))?;
        let path = dir.join("trajectories.csv");
        let positions =
            if path.exists() { Self::load_positions(&path, &metrics, summary.agents)? } else { vec![] };
        Ok(Self { dir: dir.to_owned(), summary, scenario, metrics, positions })
    }

    fn load_metrics(path: &Path) -> Result<Vec<MetricRow>, DataError> {
        let text = read(path)?;
        let t = Table::parse(path, &text)?;
        let (com, target) = (t.axes("com_")?, t.axes("target_")?);
        let [step, err, pair, clearance, edges, components] =
            ["step", "com_error", "min_pair_distance", "min_obstacle_clearance", "edges", "components"]
                .map(|c| t.column(c));
        let (step, err, pair, clearance, edges, components) =
            (step?, err?, pair?, clearance?, edges?, components?);
        let mut rows = Vec::with_capacity(t.rows.len());
        for r in 0..t.rows.len() {
            let row = MetricRow {
                step: t.count(r, step)? as u32,
                com: t.point(r, &com)?,
                target: t.point(r, &target)?,
                com_error: t.number(r, err)?,
                min_pair_distance: t.optional(r, pair)?,
                min_obstacle_clearance: t.optional(r, clearance)?,
                edges: t.count(r, edges)? as usize,
                components: t.count(r, components)? as usize,
            };
            if rows.last().is_some_and(|p: &MetricRow| p.step >= row.step) {
                return Err(malformed(path, t.rows[r].0, "steps out of order"));
            }
            rows.push(row);
        }
        if rows.is_empty() {
            return Err(malformed(path, 0, "no steps"));
        }
        Ok(rows)
    }

    fn load_positions(path: &Path, metrics: &[MetricRow], n: usize) -> Result<Vec<Vec<[f64; 3]>>, DataError> {
        let text = read(path)?;
        let t = Table::parse(path, &text)?;
        let (step, robot, q) = (t.column("step")?, t.column("robot")?, t.axes("")?);
        if t.rows.len() != metrics.len() * n {
            return Err(malformed(
                path,
                0,
                format!("{} rows, expected {} steps x {n} robots", t.rows.len(), metrics.len()),
            ));
        }
        let mut positions = vec![Vec::with_capacity(n); metrics.len()];
        for r in 0..t.rows.len() {
            let (s, i) = (r / n, r % n);
            if t.count(r, step)? != u64::from(metrics[s].step) || t.count(r, robot)? != i as u64 {
                return Err(malformed(
                    path,
                    t.rows[r].0,
                    format!("expected step {}, robot {i}", metrics[s].step),
                ));
            }
            positions[s].push(t.point(r, &q)?);
        }
        Ok(positions)
    }

    /// Index into [`RunData::metrics`] of the step nearest the obstacles: the
    /// smallest obstacle clearance; without obstacles, the middle step.
    pub fn passing_step(&self) -> usize {
        self.metrics
            .iter()
            .enumerate()
            .filter_map(|(k, m)| m.min_obstacle_clearance.map(|c| (k, c)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(self.metrics.len() / 2, |(k, _)| k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{run, RunSpec};
    use flocktune_shared::Gains;

    #[test]
    fn a_written_run_reads_back_as_it_was() {
        let scenario = Scenario::paper_obstacles();
        let params = scenario.params.validate().unwrap();
        let gains = Gains::paper(20).unwrap().validate().unwrap();
        let spec =
            RunSpec { steps: 30, record_trajectories: true, ..RunSpec::new(scenario, params, gains, 20) };
        let out = run(&spec).unwrap();
        let dir = tempfile::tempdir().unwrap();
        write_run(dir.path(), &out, &spec.scenario).unwrap();
        let back = RunData::load(dir.path()).unwrap();
        assert_eq!(back.scenario, spec.scenario);
        assert_eq!(back.summary.cost_f, out.summary.cost_f);
        assert_eq!(back.metrics.len(), 31);
        for (m, o) in back.metrics.iter().zip(&out.steps) {
            assert_eq!(
                (m.step, m.com_error, m.min_obstacle_clearance),
                (o.step, o.com_error, o.min_obstacle_clearance)
            );
            assert_eq!(&m.com[..2], &o.com[..]);
        }
        let q = out.trajectories.as_ref().unwrap();
        assert_eq!(back.positions[30][7][..2], q[(30 * 20 + 7) * 4..][..2]);
    }

    #[test]
    fn history_rows_are_read_by_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("history.csv");
        std::fs::write(&path, "agents,generation,best,mean,worst\n45,0,0.5,0.7,0.9\n45,1,0.4,0.6,0.8\n")
            .unwrap();
        let h = load_history(&path).unwrap();
        assert_eq!(h[1], HistoryRow { agents: 45, generation: 1, best: 0.4, mean: 0.6 });
        let err = load_history(&dir.path().join("absent.csv")).unwrap_err().to_string();
        assert!(err.starts_with("cannot read ") && err.contains("absent.csv"), "{err}");
    }
}
