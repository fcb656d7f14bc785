//! A finished run read back from its output folder: what the figures and
//! the report are drawn from, so that `flocktune plot DIR` redraws exactly
//! what the run itself drew.
//!
//! A run folder holds `summary.json` ([`Summary`]), `scenario.json` (the
//! [`Scenario`] as simulated), `metrics.csv` (one row per recorded step)
//! and `trajectories.csv` (one row per recorded step and robot);
//! [`RunWriter`] writes them while the run goes, [`RunData::load`] reads
//! them back. Trajectories are read as a stream, keeping only the steps a
//! figure needs, so memory does not grow with robots x steps.
//!
//! Every reader parses text or a byte stream (so it can be fuzzed), bounds
//! what it reads, and reports the file and line of what is wrong.

use crate::files::{read_text_bounded, ReadError};
use crate::limits::{MAX_AGENTS, MAX_RUN_FILE_BYTES, MAX_STEPS};
use crate::metrics::Summary;
use flocktune_shared::scenario::Scenario;
use std::fmt;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use table::Table;

pub mod settings;

mod table;
mod write;
pub use write::{cell, metrics_header, metrics_row, trajectories_header, RunWriter};

/// What went wrong reading or writing a run folder's files.
#[derive(Debug)]
#[non_exhaustive]
pub enum DataError {
    /// A file is missing, unreadable or too large.
    Read(ReadError),
    /// A file could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file's contents are not what a run writes.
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
            Self::Read(e) => e.fmt(f),
            Self::Write { path, source } => write!(f, "cannot write {}: {source}", path.display()),
            Self::Malformed { path, line: 0, reason } => write!(f, "{}: {reason}", path.display()),
            Self::Malformed { path, line, reason } => write!(f, "{} line {line}: {reason}", path.display()),
        }
    }
}

impl std::error::Error for DataError {}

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
    /// Time t = k dt (`None` in a file without the column).
    pub t: Option<f64>,
    /// sum_i ||q_i - q_t||, the integrand of F (`None` without the column).
    pub target_distance_sum: Option<f64>,
    /// Pairs in contact at this step (`None` without the column).
    pub colliding_pairs: Option<u64>,
}

/// A run folder, loaded (trajectories stay on disk until asked for).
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
    /// Whether `trajectories.csv` is there.
    pub has_trajectories: bool,
}

fn read(path: &Path) -> Result<String, DataError> {
    read_text_bounded(path, MAX_RUN_FILE_BYTES).map_err(DataError::Read)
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
    /// Strings simulated so far (absent in histories written before the
    /// column existed).
    pub evaluations: Option<u64>,
    /// Strings of the population that meet every constraint (absent in
    /// histories before the column existed, whose strings all did: they
    /// were rejected otherwise).
    pub feasible: Option<u64>,
}

/// The best F of a feasible string found so far against strings simulated,
/// one point per generation from the first with a feasible string on;
/// `None` for a history without the `evaluations` column.
///
/// ```
/// use flocktune::output::rundata::{best_feasible_curve, HistoryRow};
/// let row = |generation, best, evaluations, feasible| HistoryRow {
///     agents: 20,
///     generation,
///     best,
///     mean: best,
///     evaluations: Some(evaluations),
///     feasible: Some(feasible),
/// };
/// let rows = [row(0, 9.0, 15, 0), row(1, 0.5, 30, 2), row(2, 0.6, 45, 3), row(3, 0.4, 60, 1)];
/// assert_eq!(best_feasible_curve(&rows), Some(vec![(30, 0.5), (45, 0.5), (60, 0.4)]));
/// ```
pub fn best_feasible_curve(rows: &[HistoryRow]) -> Option<Vec<(u64, f64)>> {
    let mut best = f64::INFINITY;
    let mut curve = Vec::with_capacity(rows.len());
    for h in rows {
        let evaluations = h.evaluations?;
        // A history without the column rejected every infeasible string.
        if h.feasible.unwrap_or(1) > 0 && h.best.is_finite() {
            best = best.min(h.best);
        }
        if best.is_finite() {
            curve.push((evaluations, best));
        }
    }
    Some(curve)
}

/// Reads an optimisation's `history.csv`.
pub fn load_history(path: &Path) -> Result<Vec<HistoryRow>, DataError> {
    parse_history(path, &read(path)?)
}

/// Reads the text of a `history.csv` (`path` names it in errors).
pub fn parse_history(path: &Path, text: &str) -> Result<Vec<HistoryRow>, DataError> {
    let t = Table::parse(path, text)?;
    let (agents, generation, best, mean) =
        (t.column("agents")?, t.column("generation")?, t.column("best")?, t.column("mean")?);
    let (evaluations, feasible) = (t.column("evaluations").ok(), t.column("feasible").ok());
    (0..t.rows.len())
        .map(|r| {
            let row = HistoryRow {
                agents: t.count(r, agents)? as usize,
                generation: u32::try_from(t.count(r, generation)?)
                    .map_err(|_| malformed(path, t.rows[r].0, "generation beyond 2^32"))?,
                best: t.number(r, best)?,
                mean: t.number(r, mean)?,
                evaluations: evaluations.map(|c| t.count(r, c)).transpose()?,
                feasible: feasible.map(|c| t.count(r, c)).transpose()?,
            };
            if row.agents == 0 || row.agents > MAX_AGENTS as usize {
                return Err(malformed(
                    path,
                    t.rows[r].0,
                    format!("{} robots: between 1 and {MAX_AGENTS}", row.agents),
                ));
            }
            // F is a ratio of distances: never negative; NaN where no string was feasible.
            for (name, f) in [("best", row.best), ("mean", row.mean)] {
                if f < 0.0 || f.is_infinite() || (row.feasible.is_some_and(|n| n > 0) && f.is_nan()) {
                    return Err(malformed(
                        path,
                        t.rows[r].0,
                        format!(
                            "{name} F {f}: F is a non-negative number (NaN only without a feasible string)"
                        ),
                    ));
                }
            }
            Ok(row)
        })
        .collect::<Result<Vec<HistoryRow>, DataError>>()
        .and_then(|rows| {
            // Each flock size's generations in order: 0, 1, 2, ...
            let mut next: Vec<(usize, u32)> = Vec::new();
            for (k, row) in rows.iter().enumerate() {
                let expected = match next.iter_mut().find(|(n, _)| *n == row.agents) {
                    Some((_, g)) => g,
                    None => {
                        next.push((row.agents, 0));
                        &mut next.last_mut().expect("just pushed").1
                    }
                };
                if row.generation != *expected {
                    let line = t.rows[k].0;
                    return Err(malformed(
                        path,
                        line,
                        format!(
                            "{} robots: generation {} where {} comes next",
                            row.agents, row.generation, *expected
                        ),
                    ));
                }
                *expected += 1;
            }
            Ok(rows)
        })
}

/// Reads the text of a `summary.json` and checks the sizes it claims.
pub fn parse_summary(path: &Path, text: &str) -> Result<Summary, DataError> {
    let summary: Summary = serde_json::from_str(text)
        .map_err(|e| malformed(path, e.line(), format!("not a run summary: {e}")))?;
    if summary.agents == 0 || summary.agents > MAX_AGENTS as usize {
        return Err(malformed(path, 0, format!("{} robots: a run has 1 to {MAX_AGENTS}", summary.agents)));
    }
    if summary.dimension != 2 && summary.dimension != 3 {
        return Err(malformed(path, 0, format!("dimension {}: a run is 2-D or 3-D", summary.dimension)));
    }
    if summary.steps > MAX_STEPS {
        return Err(malformed(path, 0, format!("{} steps: a run has at most {MAX_STEPS}", summary.steps)));
    }
    Ok(summary)
}

/// Reads the text of a `scenario.json`, validated.
pub fn parse_scenario_json(path: &Path, text: &str) -> Result<Scenario, DataError> {
    let scenario: Scenario =
        serde_json::from_str(text).map_err(|e| malformed(path, e.line(), format!("not a scenario: {e}")))?;
    scenario.validate().map_err(|e| malformed(path, 0, format!("invalid scenario: {e}")))?;
    Ok(scenario)
}

/// Reads the text of a `metrics.csv`: steps in increasing order, at least one.
pub fn parse_metrics(path: &Path, text: &str) -> Result<Vec<MetricRow>, DataError> {
    let t = Table::parse(path, text)?;
    let (com, target) = (t.axes("com_")?, t.axes("target_")?);
    let [step, err, pair, clearance, edges, components] =
        ["step", "com_error", "min_pair_distance", "min_obstacle_clearance", "edges", "components"]
            .map(|c| t.column(c));
    let (step, err, pair, clearance, edges, components) =
        (step?, err?, pair?, clearance?, edges?, components?);
    let [t_column, sum, colliding] =
        ["t", "target_distance_sum", "colliding_pairs"].map(|c| t.column(c).ok());
    let mut rows = Vec::with_capacity(t.rows.len());
    for r in 0..t.rows.len() {
        let line = t.rows[r].0;
        let k = t.count(r, step)?;
        let row = MetricRow {
            step: u32::try_from(k)
                .ok()
                .filter(|k| *k <= MAX_STEPS)
                .ok_or_else(|| malformed(path, line, format!("step {k} beyond {MAX_STEPS}")))?,
            com: t.point(r, &com)?,
            target: t.point(r, &target)?,
            com_error: t.number(r, err)?,
            min_pair_distance: t.optional(r, pair)?,
            min_obstacle_clearance: t.optional(r, clearance)?,
            edges: t.count(r, edges)? as usize,
            components: t.count(r, components)? as usize,
            t: t_column.map(|c| t.number(r, c)).transpose()?,
            target_distance_sum: sum.map(|c| t.number(r, c)).transpose()?,
            colliding_pairs: colliding.map(|c| t.count(r, c)).transpose()?,
        };
        if rows.last().is_some_and(|p: &MetricRow| p.step >= row.step) {
            return Err(malformed(path, line, "steps out of order"));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(malformed(path, 0, "no steps"));
    }
    Ok(rows)
}

/// Longest line of `trajectories.csv` read (far above what 3-D rows need).
const MAX_TRAJECTORY_LINE: usize = 4096;

/// Streams the positions of `trajectories.csv` from `reader`: calls
/// `f(s, positions)` for each recorded step index s (into `metrics`) with
/// the `n` robots' positions, checking that every row is the step and robot
/// the order calls for. `path` names the file in errors.
pub fn stream_positions<R: BufRead, E: From<DataError>>(
    path: &Path,
    mut reader: R,
    metrics: &[MetricRow],
    n: usize,
    mut f: impl FnMut(usize, &[[f64; 3]]) -> Result<(), E>,
) -> Result<(), E> {
    let mut lines = LineReader { reader: &mut reader, path, line: 0, buf: Vec::new() };
    let header = lines.next()?.ok_or_else(|| malformed(path, 0, "empty file"))?;
    let header = Table::parse(path, &header)?;
    let (step, robot, q) = (header.column("step")?, header.column("robot")?, header.axes("")?);
    let width = header.width();
    let mut positions = Vec::with_capacity(n.min(1 << 20));
    for (s, m) in metrics.iter().enumerate() {
        positions.clear();
        for i in 0..n {
            let text = lines.next()?.ok_or_else(|| {
                malformed(
                    path,
                    0,
                    format!(
                        "ends before step {}, robot {i} ({} steps x {n} robots expected)",
                        m.step,
                        metrics.len()
                    ),
                )
            })?;
            let line = lines.line;
            let cells: Vec<&str> = text.split(',').map(str::trim).collect();
            if cells.len() != width {
                return Err(
                    malformed(path, line, format!("{} cells, the header has {width}", cells.len())).into()
                );
            }
            let count = |c: usize| cells[c].parse::<u64>().ok();
            if count(step) != Some(u64::from(m.step)) || count(robot) != Some(i as u64) {
                return Err(malformed(path, line, format!("expected step {}, robot {i}", m.step)).into());
            }
            let mut p = [0.0; 3];
            for (c, &k) in p.iter_mut().zip(&q) {
                *c = cells[k]
                    .parse::<f64>()
                    .map_err(|_| malformed(path, line, format!("`{}` is not a number", cells[k])))?;
            }
            positions.push(p);
        }
        f(s, &positions)?;
    }
    if lines.next()?.is_some() {
        return Err(malformed(
            path,
            lines.line,
            format!("more rows than {} steps x {n} robots", metrics.len()),
        )
        .into());
    }
    Ok(())
}

/// Non-blank lines of a stream, each at most [`MAX_TRAJECTORY_LINE`] bytes.
struct LineReader<'a, R> {
    reader: &'a mut R,
    path: &'a Path,
    line: usize,
    buf: Vec<u8>,
}

impl<R: BufRead> LineReader<'_, R> {
    fn next(&mut self) -> Result<Option<String>, DataError> {
        loop {
            self.buf.clear();
            let mut limited = std::io::Read::take(&mut *self.reader, MAX_TRAJECTORY_LINE as u64 + 1);
            let read = limited
                .read_until(b'\n', &mut self.buf)
                .map_err(|source| DataError::Read(ReadError::Io { path: self.path.to_owned(), source }))?;
            if read == 0 {
                return Ok(None);
            }
            self.line += 1;
            if self.buf.len() > MAX_TRAJECTORY_LINE {
                return Err(malformed(
                    self.path,
                    self.line,
                    format!("longer than {MAX_TRAJECTORY_LINE} bytes"),
                ));
            }
            let text =
                std::str::from_utf8(&self.buf).map_err(|_| malformed(self.path, self.line, "not text"))?;
            if !text.trim().is_empty() {
                return Ok(Some(text.trim_end().to_owned()));
            }
        }
    }
}

impl RunData {
    /// Loads the run folder `dir` (summary, scenario and metrics).
    pub fn load(dir: &Path) -> Result<Self, DataError> {
        let path = dir.join("summary.json");
        let summary = parse_summary(&path, &read(&path)?)?;
        let path = dir.join("scenario.json");
        let scenario = parse_scenario_json(&path, &read(&path)?)?;
        if usize::from(scenario.dimension) != summary.dimension {
            return Err(malformed(&path, 0, "its dimension differs from summary.json's"));
        }
        let path = dir.join("metrics.csv");
        let metrics = parse_metrics(&path, &read(&path)?)?;
        let has_trajectories = dir.join("trajectories.csv").exists();
        Ok(Self { dir: dir.to_owned(), summary, scenario, metrics, has_trajectories })
    }

    /// Streams the recorded positions: `f(s, positions)` for each step
    /// index s into [`RunData::metrics`].
    pub fn for_each_positions<E: From<DataError>>(
        &self,
        f: impl FnMut(usize, &[[f64; 3]]) -> Result<(), E>,
    ) -> Result<(), E> {
        let path = self.dir.join("trajectories.csv");
        let file = crate::files::open_regular(&path).map_err(DataError::Read)?;
        stream_positions(&path, std::io::BufReader::new(file), &self.metrics, self.summary.agents, f)
    }

    /// The positions at the step indices `wanted` (into [`RunData::metrics`]), in that order.
    pub fn positions_at(&self, wanted: &[usize]) -> Result<Vec<Vec<[f64; 3]>>, DataError> {
        let mut out = vec![Vec::new(); wanted.len()];
        self.for_each_positions(|s, positions| {
            for (slot, _) in out.iter_mut().zip(wanted).filter(|(_, &w)| w == s) {
                *slot = positions.to_vec();
            }
            Ok::<(), DataError>(())
        })?;
        Ok(out)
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
    use crate::run::{run_observed, Recording};
    use crate::sim::{NoRemote, RunSpec};
    use flocktune_shared::Gains;

    fn written(steps: u32, every: u32) -> (RunSpec, Recording, Summary, tempfile::TempDir) {
        let scenario = Scenario::paper_obstacles();
        let params = scenario.params.validate().unwrap();
        let gains = Gains::paper(20).unwrap().validate().unwrap();
        let spec = RunSpec { steps, ..RunSpec::new(scenario, params, gains, 20) };
        let mut recording = Recording::default();
        let summary = run_observed(&spec, &mut NoRemote, &mut recording).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut writer = RunWriter::create(dir.path(), 2, true, every).unwrap();
        let again = run_observed(&spec, &mut NoRemote, &mut writer).unwrap();
        assert_eq!(again.cost_f.to_bits(), summary.cost_f.to_bits());
        writer.finish(&summary, &spec.as_simulated()).unwrap();
        (spec, recording, summary, dir)
    }

    #[test]
    fn a_written_run_reads_back_as_it_was() {
        let (spec, recording, summary, dir) = written(30, 1);
        let back = RunData::load(dir.path()).unwrap();
        assert_eq!(back.scenario, spec.as_simulated());
        assert_eq!(back.summary.cost_f, summary.cost_f);
        assert_eq!(back.metrics.len(), 31);
        for (m, o) in back.metrics.iter().zip(&recording.steps) {
            assert_eq!(
                (m.step, m.com_error, m.min_obstacle_clearance),
                (o.step, o.com_error, o.min_obstacle_clearance)
            );
            assert_eq!(&m.com[..2], &o.com[..]);
        }
        let q = &recording.states;
        let at = back.positions_at(&[30, 0]).unwrap();
        assert_eq!(at[0][7][..2], q[(30 * 20 + 7) * 4..][..2]);
        assert_eq!(at[1][0][..2], q[..2]);
    }

    #[test]
    fn record_every_keeps_every_kth_step_and_the_last() {
        let (_, recording, _, dir) = written(23, 10);
        let back = RunData::load(dir.path()).unwrap();
        let steps: Vec<u32> = back.metrics.iter().map(|m| m.step).collect();
        assert_eq!(steps, [0, 10, 20, 23]);
        let last = back.positions_at(&[3]).unwrap();
        assert_eq!(last[0][19][..2], recording.states[(23 * 20 + 19) * 4..][..2]);
    }

    #[test]
    fn a_summary_is_typed_and_its_sizes_bounded() {
        let (_, _, summary, dir) = written(5, 1);
        let text = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
        let path = Path::new("summary.json");
        let back = parse_summary(path, &text).unwrap();
        assert_eq!((back.integrator, back.target_term), (summary.integrator, summary.target_term));
        let bogus = text.replace("\"integrator\": \"paper\"", "\"integrator\": \"rk4\"");
        let err = parse_summary(path, &bogus).unwrap_err().to_string();
        assert!(err.contains("unknown variant `rk4`"), "{err}");
        // Summaries written before warnings, robot models and saturation were recorded still load.
        let mut old: serde_json::Value = serde_json::from_str(&text).unwrap();
        for key in [
            "warnings",
            "collisions_at_start",
            "robots_started_in_obstacles",
            "robot",
            "disturbance",
            "saturated_steps",
            "saturated_fraction",
        ] {
            old.as_object_mut().unwrap().remove(key).unwrap();
        }
        let old = old.to_string();
        assert_eq!(parse_summary(path, &old).unwrap().robot, flocktune_shared::RobotModel::PAPER);
        assert!(parse_summary(path, &old).unwrap().warnings.is_empty());
    }

    #[test]
    fn history_rows_are_read_by_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("history.csv");
        std::fs::write(&path, "agents,generation,best,mean,worst\n45,0,0.5,0.7,0.9\n45,1,0.4,0.6,0.8\n")
            .unwrap();
        let h = load_history(&path).unwrap();
        assert_eq!(
            h[1],
            HistoryRow { agents: 45, generation: 1, best: 0.4, mean: 0.6, evaluations: None, feasible: None }
        );
        let with_counts = "agents,generation,best,mean,evaluations,feasible\n20,0,0.2,0.3,60,0\n";
        let h = parse_history(&path, with_counts).unwrap();
        assert_eq!((h[0].evaluations, h[0].feasible), (Some(60), Some(0)));
        // Each flock size's generations in order from 0.
        let gap = parse_history(&path, "agents,generation,best,mean\n20,0,1,1\n45,0,1,1\n20,2,1,1\n");
        assert!(gap.unwrap_err().to_string().contains("20 robots: generation 2 where 1 comes next"));
        let bad = parse_history(&path, "agents,generation,best,mean,feasible\n20,3,0.2,0.3,-1\n");
        assert!(bad.unwrap_err().to_string().contains("`-1` is not a count"));
        let err = load_history(&dir.path().join("absent.csv")).unwrap_err().to_string();
        assert!(err.starts_with("cannot read ") && err.contains("absent.csv"), "{err}");
        let huge = parse_history(&path, "agents,generation,best,mean\n9223372036854775808,0,1,1\n");
        assert!(huge.unwrap_err().to_string().contains("between 1 and 1000000"));
    }
}
