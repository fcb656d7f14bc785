//! `flocktune view`: a run folder as one self-contained HTML page that
//! plays the run back in a browser, with no network: its script, style and
//! data are all in the page (`docs/viewer.md`).
//!
//! The page is drawn by hand-written JavaScript on a canvas: the robots as
//! discs of their radius, their interaction ranges, the obstacles, the
//! target's and the centre of mass's paths, the pairs in contact and the
//! robots touching an obstacle (by the recorder's own definitions,
//! [`crate::metrics::contact_distance`] and
//! [`crate::metrics::touches_obstacle`]), the robots on firmware images of a
//! HIL run, and three charts (CoM error, F so far, smallest separation).
//! A 3-D run is shown in an orthographic projection turned by dragging.
//!
//! - [`decimate`]: which recorded steps and robots a page keeps, within
//!   [`crate::limits::MAX_VIEW_FRAMES`], [`crate::limits::MAX_VIEW_VALUES`]
//!   and [`crate::limits::MAX_VIEW_ROBOTS`].

pub mod decimate;

pub use decimate::{Decimation, ViewLimits};

use crate::files::{read_text_bounded, same_file, OutputError};
use crate::limits::MAX_RUN_FILE_BYTES;
use crate::metrics::contact_distance;
use crate::output::rundata::{DataError, MetricRow, RunData};
use flocktune_shared::scenario::Obstacle;
use serde::Serialize;
use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};

/// How every viewer page begins: what tells a page `view` may replace.
pub const PAGE_MARK: &str = crate::files::VIEW_PAGE_MARK;

/// The page's parts, inlined into it.
const TEMPLATE: &str = include_str!("page.html");
const STYLE: &str = include_str!("viewer.css");
const SCRIPT: &str = include_str!("viewer.js");

/// The files of a run folder that `view` reads, which its page never replaces.
pub const RUN_INPUTS: [&str; 5] =
    ["summary.json", "scenario.json", "metrics.csv", "trajectories.csv", "hil.json"];

/// The radius drawn when a run recorded none usable (a point robot's).
pub const DEFAULT_RADIUS: f64 = 0.5;

/// Why a viewer page could not be made.
#[derive(Debug)]
#[non_exhaustive]
pub enum ViewError {
    /// The folder does not exist or is no folder.
    NotAFolder(PathBuf),
    /// The folder is not a run folder (what it is instead, if known).
    NotARun {
        /// The folder.
        dir: PathBuf,
        /// What is missing, and where the runs are if it is another kind of folder.
        why: String,
    },
    /// The run recorded no trajectories.
    NoTrajectories(PathBuf),
    /// A file of the run is unreadable or malformed.
    Data(DataError),
    /// The page would replace one of the run's files, or a file that is no viewer page.
    Output(OutputError),
    /// The page names an existing file that is not a viewer page.
    NotAPage(PathBuf),
    /// The page's name does not end in `.html`.
    NotHtml(PathBuf),
}

impl fmt::Display for ViewError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotAFolder(p) => write!(f, "{} is not a folder", p.display()),
            Self::NotARun { dir, why } => write!(f, "{} is not a run folder: {why}", dir.display()),
            Self::NoTrajectories(p) => {
                write!(f, "{} recorded no trajectories.csv, so there is nothing to play back", p.display())
            }
            Self::Data(e) => e.fmt(f),
            Self::Output(e) => e.fmt(f),
            Self::NotAPage(p) => write!(
                f,
                "{} exists and is not a viewer page: view replaces only a page it wrote; write elsewhere",
                p.display()
            ),
            Self::NotHtml(p) => write!(f, "{}: the page's name must end in .html", p.display()),
        }
    }
}

impl std::error::Error for ViewError {}

impl From<DataError> for ViewError {
    fn from(e: DataError) -> Self {
        Self::Data(e)
    }
}

/// What a written page holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ViewSummary {
    /// The page.
    pub out: PathBuf,
    /// Its size, bytes.
    pub bytes: usize,
    /// The run's dimension.
    pub dimension: usize,
    /// What the page keeps of the run.
    pub decimation: Decimation,
    /// Robots on firmware images (robots 0..K of a HIL run; 0 otherwise).
    pub hil_robots: usize,
    /// Whether the run recorded its robots' radius (else
    /// [`DEFAULT_RADIUS`] is drawn, and the page says so).
    pub radius_recorded: bool,
}

/// The page `view` writes for `run_dir` without `--out`.
pub fn default_page(run_dir: &Path) -> PathBuf {
    run_dir.join("view.html")
}

/// Writes the viewer page of the run folder `run_dir` to `out`, beside it
/// then renamed into place, keeping within `limits`. Refuses an `out` that
/// is one of the run's files or an existing file that is no viewer page.
pub fn write_viewer(run_dir: &Path, out: &Path, limits: &ViewLimits) -> Result<ViewSummary, ViewError> {
    if !run_dir.is_dir() {
        return Err(ViewError::NotAFolder(run_dir.to_owned()));
    }
    check_output(run_dir, out)?;
    let (html, mut summary) = page(run_dir, limits)?;
    crate::files::write_atomic(out, html.as_bytes())
        .map_err(|source| ViewError::Output(OutputError::Io { path: out.to_owned(), source }))?;
    summary.out = out.to_owned();
    Ok(summary)
}

/// Refuses an `out` that is one of the run's input files (through links
/// too), or an existing file other than a viewer page.
fn check_output(run_dir: &Path, out: &Path) -> Result<(), ViewError> {
    for name in RUN_INPUTS {
        let input = run_dir.join(name);
        if same_file(out, &input) {
            return Err(ViewError::Output(OutputError::NamesInput { output: out.to_owned(), input }));
        }
    }
    let is_html = out.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("html"));
    if !is_html {
        return Err(ViewError::NotHtml(out.to_owned()));
    }
    let io = |source| ViewError::Output(OutputError::Io { path: out.to_owned(), source });
    match std::fs::symlink_metadata(out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io(e)),
        Ok(meta) if !meta.file_type().is_file() => Err(ViewError::NotAPage(out.to_owned())),
        Ok(_) if crate::files::is_view_page(out) => Ok(()),
        Ok(_) => Err(ViewError::NotAPage(out.to_owned())),
    }
}

/// Loads `run_dir` as a run folder, saying what it is when it is not one.
fn load_run(run_dir: &Path) -> Result<RunData, ViewError> {
    if !run_dir.is_dir() {
        return Err(ViewError::NotAFolder(run_dir.to_owned()));
    }
    if !run_dir.join("summary.json").is_file() || !run_dir.join("metrics.csv").is_file() {
        let why = if run_dir.join("history.csv").is_file() {
            "it is an optimisation folder; its runs are in runs/N (view runs/N)".to_owned()
        } else if run_dir.join("verification.json").is_file() {
            "it is a verification folder; its worst trial's run is in worst/ (view worst)".to_owned()
        } else {
            "it holds no summary.json and metrics.csv (simulate --out or hil --out writes one)".to_owned()
        };
        return Err(ViewError::NotARun { dir: run_dir.to_owned(), why });
    }
    let run = RunData::load(run_dir)?;
    if !run.has_trajectories {
        return Err(ViewError::NoTrajectories(run_dir.to_owned()));
    }
    Ok(run)
}

/// The robots on firmware images of a HIL run folder (robots 0..K, as
/// `hil.json`'s `mcu_robots` says); 0 for a folder without `hil.json`.
pub fn hil_robots(run_dir: &Path, agents: usize) -> Result<usize, DataError> {
    let path = run_dir.join("hil.json");
    if !path.exists() {
        return Ok(0);
    }
    let text = read_text_bounded(&path, MAX_RUN_FILE_BYTES).map_err(DataError::Read)?;
    let malformed = |reason: String| DataError::Malformed { path: path.clone(), line: 0, reason };
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| malformed(format!("not a HIL report: {e}")))?;
    let k = value
        .get("mcu_robots")
        .and_then(serde_json::Value::as_u64)
        .ok_or_else(|| malformed("no count `mcu_robots`".to_owned()))?;
    usize::try_from(k)
        .ok()
        .filter(|&k| k <= agents)
        .ok_or_else(|| malformed(format!("{k} robots on firmware images, of {agents}")))
}

/// F so far at each recorded step: the integral of sum_i ||q_i - q_t||
/// from 0 to t_k by the trapezoid rule over the recorded steps, over
/// t_k times its value at t = 0 (equation (7) ended at t_k; at the last
/// step of a run recording every step, the run's F). `None` where it is
/// undefined (t = 0, a zero start, a missing column).
pub fn f_so_far(metrics: &[MetricRow], dt: f64) -> Vec<Option<f64>> {
    let time = |m: &MetricRow| m.t.unwrap_or(f64::from(m.step) * dt);
    let (Some(first), Some(s0)) = (metrics.first(), metrics.first().and_then(|m| m.target_distance_sum))
    else {
        return vec![None; metrics.len()];
    };
    let t0 = time(first);
    let mut integral = 0.0;
    let mut out = Vec::with_capacity(metrics.len());
    let mut last: Option<(f64, f64)> = None;
    for m in metrics {
        let (t, s) = (time(m), m.target_distance_sum);
        let value = match (last, s) {
            (Some((tl, sl)), Some(s)) => {
                integral += 0.5 * (t - tl) * (sl + s);
                last = Some((t, s));
                Some(integral / ((t - t0) * s0))
            }
            (None, Some(s)) => {
                last = Some((t, s));
                None
            }
            (_, None) => None,
        };
        out.push(value.filter(|v| v.is_finite()));
    }
    out
}

/// An obstacle as the page draws it.
#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
enum PageObstacle {
    /// A sphere (a circle in 2-D): its centre and radius.
    Sphere { centre: [f64; 3], radius: f64 },
    /// A wall: a point on it and its unit normal.
    Wall { point: [f64; 3], normal: [f64; 3] },
}

/// The `f64` nearest an `f32`'s shortest decimal form (7.8, not 7.800000190734863).
fn decimal(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// A 2-D or 3-D point as three decimals (z = 0 in 2-D).
fn padded(p: &[f32]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (o, &c) in out.iter_mut().zip(p) {
        *o = decimal(c);
    }
    out
}

/// A scenario's obstacle as the page draws it.
fn page_obstacle(o: &Obstacle) -> PageObstacle {
    match o {
        Obstacle::Sphere { centre, radius } => {
            PageObstacle::Sphere { centre: padded(centre), radius: decimal(*radius) }
        }
        Obstacle::Wall { point, normal } => {
            let n = padded(normal);
            let len = n.iter().map(|c| c * c).sum::<f64>().sqrt();
            // A validated scenario's wall normal is not zero.
            let unit = if len > 0.0 { n.map(|c| c / len) } else { n };
            PageObstacle::Wall { point: padded(point), normal: unit }
        }
    }
}

/// What the page knows of the run besides positions.
#[derive(Serialize)]
struct Meta<'a> {
    /// The scenario's name.
    scenario: &'a str,
    /// 2 or 3.
    dimension: usize,
    /// Robots in the run.
    agents: usize,
    /// The robots kept, by index.
    robots: &'a [usize],
    /// Robots on firmware images (0..K).
    hil_robots: usize,
    /// A HIL run's verdict against its native run, if it has one.
    identical_to_native: Option<bool>,
    /// The robots' radius drawn.
    radius: f64,
    /// Whether the run recorded it.
    radius_recorded: bool,
    /// The distance below which two robots are in contact.
    contact_distance: f64,
    /// The clearance below which a robot touches an obstacle.
    touch_clearance: f64,
    /// The interaction range r (the r-disks).
    range: f64,
    /// The controller period.
    dt: f64,
    /// The run's F, if defined.
    cost_f: Option<f64>,
    /// Pairs that came into contact over the run.
    collisions: usize,
    /// The run's warnings, as its summary says them.
    warnings: Vec<String>,
    /// The obstacles.
    obstacles: Vec<PageObstacle>,
    /// What was kept, in words.
    decimation: String,
    /// Whether frames or robots were left out.
    thinned: bool,
    /// Steps the run recorded.
    recorded_frames: usize,
    /// Per frame: its step.
    steps: Vec<u32>,
    /// Per frame: its time.
    t: Vec<f64>,
    /// Per frame: the centre of mass.
    com: Vec<[f64; 3]>,
    /// Per frame: the target.
    target: Vec<[f64; 3]>,
    /// Per frame: the CoM error.
    com_error: Vec<Option<f64>>,
    /// Per frame: F up to its time.
    f_so_far: Vec<Option<f64>>,
    /// Per frame: the smallest distance between two robots.
    min_pair_distance: Vec<Option<f64>>,
    /// Per frame: pairs in contact.
    colliding_pairs: Vec<Option<u64>>,
    /// Per frame: the smallest clearance to an obstacle.
    min_obstacle_clearance: Vec<Option<f64>>,
}

/// The clearance below which [`crate::metrics::touches_obstacle`] holds for `radius`: the
/// page marks a robot whose clearance is below it.
pub fn touch_clearance(radius: f64) -> f64 {
    radius
}

/// `v` if it is finite (JSON has no NaN: the page draws none).
fn finite(v: f64) -> Option<f64> {
    Some(v).filter(|v| v.is_finite())
}

/// The positions of the kept robots at the kept steps, flat, as `f32`
/// text (the page's precision: the CSV's `f64` within a relative 6e-8;
/// `null` where not finite).
fn positions_text(run: &RunData, dec: &Decimation) -> Result<String, DataError> {
    let d = run.summary.dimension;
    let mut q = String::with_capacity(dec.frames.len() * dec.robots.len() * d * 10);
    let mut next = 0;
    run.for_each_positions(|s, positions| {
        if dec.frames.get(next) == Some(&s) {
            next += 1;
            for &i in &dec.robots {
                for &c in positions.get(i).map_or(&[][..], |p| &p[..d]) {
                    if !q.is_empty() {
                        q.push(',');
                    }
                    let c = c as f32;
                    if c.is_finite() {
                        let _ = write!(q, "{c}");
                    } else {
                        q.push_str("null");
                    }
                }
            }
        }
        Ok::<(), DataError>(())
    })?;
    Ok(q)
}

/// The page of the run folder `run_dir` and what it holds (its `out` empty).
pub fn page(run_dir: &Path, limits: &ViewLimits) -> Result<(String, ViewSummary), ViewError> {
    let run = load_run(run_dir)?;
    let (n, d) = (run.summary.agents, run.summary.dimension);
    let hil = hil_robots(run_dir, n)?;
    let always: Vec<usize> = (0..hil).collect();
    let dec = decimate::decimate(run.metrics.len(), n, d, &always, limits);
    let radius_recorded = run.summary.robot_radius.is_finite() && run.summary.robot_radius > 0.0;
    let radius = if radius_recorded { run.summary.robot_radius } else { DEFAULT_RADIUS };
    let q = positions_text(&run, &dec)?;
    let f = f_so_far(&run.metrics, run.summary.dt);
    let rows: Vec<&MetricRow> = dec.frames.iter().map(|&k| &run.metrics[k]).collect();
    let identical = hil_identical(run_dir);
    let meta = Meta {
        scenario: &run.summary.scenario,
        dimension: d,
        agents: n,
        robots: &dec.robots,
        hil_robots: hil,
        identical_to_native: identical,
        radius,
        radius_recorded,
        contact_distance: contact_distance(radius),
        touch_clearance: touch_clearance(radius),
        range: decimal(run.scenario.params.r),
        dt: run.summary.dt,
        cost_f: finite(run.summary.cost_f),
        collisions: run.summary.collisions,
        warnings: run.summary.warnings.iter().map(ToString::to_string).collect(),
        obstacles: run.scenario.obstacles.iter().map(page_obstacle).collect(),
        decimation: dec.words(),
        thinned: dec.thinned(),
        recorded_frames: dec.recorded_frames,
        steps: rows.iter().map(|m| m.step).collect(),
        t: rows.iter().map(|m| m.t.unwrap_or(f64::from(m.step) * run.summary.dt)).collect(),
        com: rows.iter().map(|m| m.com).collect(),
        target: rows.iter().map(|m| m.target).collect(),
        com_error: rows.iter().map(|m| finite(m.com_error)).collect(),
        f_so_far: dec.frames.iter().map(|&k| f[k]).collect(),
        min_pair_distance: rows.iter().map(|m| m.min_pair_distance.and_then(finite)).collect(),
        colliding_pairs: rows.iter().map(|m| m.colliding_pairs).collect(),
        min_obstacle_clearance: rows.iter().map(|m| m.min_obstacle_clearance.and_then(finite)).collect(),
    };
    // Numbers, maps and strings only: it serialises. `</` is escaped so
    // no string of the run can end the script element.
    let meta = serde_json::to_string(&meta).unwrap_or_default().replace('<', "\\u003c");
    let data = format!("{{\"meta\":{meta},\"q\":[{q}]}}");
    let html = assemble(&data);
    let summary = ViewSummary {
        out: PathBuf::new(),
        bytes: html.len(),
        dimension: d,
        decimation: dec,
        hil_robots: hil,
        radius_recorded,
    };
    Ok((html, summary))
}

/// The page: the template with the style, the data and the script in
/// their places (each marker once, in that order).
fn assemble(data: &str) -> String {
    let mut html = String::with_capacity(TEMPLATE.len() + STYLE.len() + SCRIPT.len() + data.len() + 64);
    html.push_str(PAGE_MARK);
    html.push('\n');
    let mut rest = TEMPLATE;
    for (marker, part) in [("/*STYLE*/", STYLE), ("DATA", data), ("/*SCRIPT*/", SCRIPT)] {
        let (before, after) = rest.split_once(marker).unwrap_or((rest, ""));
        html.push_str(before);
        html.push_str(part);
        rest = after;
    }
    html.push_str(rest);
    html
}

/// Whether a HIL run matched its native twin bit for bit (`None`: not a HIL run, or not said).
fn hil_identical(run_dir: &Path) -> Option<bool> {
    let text = read_text_bounded(&run_dir.join("hil.json"), MAX_RUN_FILE_BYTES).ok()?;
    serde_json::from_str::<serde_json::Value>(&text).ok()?.get("identical_to_native")?.as_bool()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::rundata::RunWriter;
    use crate::run::run_observed;
    use crate::sim::{NoRemote, RunSpec};
    use flocktune_shared::scenario::Scenario;
    use flocktune_shared::Gains;

    /// A 2-D run of 20 robots among obstacles in a folder, every `every`-th step recorded.
    fn run(steps: u32, every: u32) -> (crate::metrics::Summary, tempfile::TempDir) {
        let scenario = Scenario::paper_obstacles();
        let params = scenario.params.validate().unwrap();
        let gains = Gains::paper(20).unwrap().validate().unwrap();
        let spec = RunSpec { steps, ..RunSpec::new(scenario, params, gains, 20) };
        let dir = tempfile::tempdir().unwrap();
        let mut writer = RunWriter::create(dir.path(), 2, true, every).unwrap();
        let summary = run_observed(&spec, &mut NoRemote, &mut writer).unwrap();
        writer.finish(&summary, &spec.as_simulated()).unwrap();
        (summary, dir)
    }

    fn data(html: &str) -> serde_json::Value {
        let start = html.find("id=\"flocktune-data\">").unwrap() + "id=\"flocktune-data\">".len();
        let end = start + html[start..].find("</script>").unwrap();
        serde_json::from_str(&html[start..end]).unwrap()
    }

    #[test]
    fn f_so_far_ends_at_the_runs_f() {
        let (summary, dir) = run(60, 1);
        let loaded = RunData::load(dir.path()).unwrap();
        let f = f_so_far(&loaded.metrics, summary.dt);
        assert_eq!(f[0], None);
        let last = f.last().unwrap().unwrap();
        assert!((last - summary.cost_f).abs() <= 1e-12 * summary.cost_f, "{last} {}", summary.cost_f);
    }

    #[test]
    fn a_page_holds_the_run_thinned_to_its_limits() {
        let (summary, dir) = run(50, 1);
        let limits = ViewLimits { max_frames: 10, max_values: 1_000_000, max_robots: 7, min_frames: 2 };
        let (html, s) = page(dir.path(), &limits).unwrap();
        assert!(html.starts_with(PAGE_MARK));
        assert_eq!(s.decimation.frames.len(), 10);
        assert_eq!((s.decimation.frames[0], s.decimation.frames[9]), (0, 50));
        assert_eq!(s.decimation.robots.len(), 7);
        assert!(s.radius_recorded);
        let v = data(&html);
        let meta = &v["meta"];
        assert_eq!(meta["steps"].as_array().unwrap().len(), 10);
        assert_eq!(meta["steps"][9], 50);
        assert_eq!(v["q"].as_array().unwrap().len(), 10 * 7 * 2);
        assert_eq!(meta["contact_distance"].as_f64(), Some(contact_distance(summary.robot_radius)));
        assert_eq!(meta["range"].as_f64(), Some(7.8));
        assert_eq!(meta["obstacles"].as_array().unwrap().len(), 2);
        assert_eq!(meta["obstacles"][0]["kind"], "sphere");
        assert_eq!(meta["hil_robots"], 0);
        // The page's positions are the CSV's at single precision.
        let loaded = RunData::load(dir.path()).unwrap();
        let at = loaded.positions_at(&[50]).unwrap();
        let robot = s.decimation.robots[3];
        let shown = v["q"][(9 * 7 + 3) * 2 + 1].as_f64().unwrap();
        assert_eq!(shown as f32, at[0][robot][1] as f32);
    }

    #[test]
    fn hil_robots_are_read_from_hil_json_and_checked() {
        let (_, dir) = run(5, 1);
        assert_eq!(hil_robots(dir.path(), 20).unwrap(), 0);
        std::fs::write(dir.path().join("hil.json"), r#"{"mcu_robots": 3, "identical_to_native": true}"#)
            .unwrap();
        assert_eq!(hil_robots(dir.path(), 20).unwrap(), 3);
        let (html, s) = page(dir.path(), &ViewLimits::default()).unwrap();
        assert_eq!(s.hil_robots, 3);
        assert_eq!(data(&html)["meta"]["identical_to_native"], true);
        std::fs::write(dir.path().join("hil.json"), r#"{"mcu_robots": 30}"#).unwrap();
        let e = hil_robots(dir.path(), 20).unwrap_err().to_string();
        assert!(e.contains("30 robots on firmware images, of 20"), "{e}");
        std::fs::write(dir.path().join("hil.json"), "[").unwrap();
        assert!(page(dir.path(), &ViewLimits::default())
            .unwrap_err()
            .to_string()
            .contains("not a HIL report"));
    }

    #[test]
    fn bad_folders_and_outputs_are_refused() {
        let (_, dir) = run(5, 1);
        let limits = ViewLimits::default();
        let absent = dir.path().join("absent");
        assert!(matches!(page(&absent, &limits), Err(ViewError::NotAFolder(_))));
        let e = page(&dir.path().join("metrics.csv"), &limits).unwrap_err();
        assert!(matches!(e, ViewError::NotAFolder(_)));
        let verification = tempfile::tempdir().unwrap();
        std::fs::write(verification.path().join("verification.json"), "{}").unwrap();
        let e = page(verification.path(), &limits).unwrap_err().to_string();
        assert!(e.contains("verification folder") && e.contains("worst/"), "{e}");
        // Never over an input, a folder or a file that is no page; over a page, yes.
        let e = write_viewer(dir.path(), &dir.path().join("summary.json"), &limits).unwrap_err();
        assert!(matches!(e, ViewError::Output(OutputError::NamesInput { .. })), "{e}");
        let e = write_viewer(dir.path(), dir.path(), &limits).unwrap_err();
        assert!(matches!(e, ViewError::NotHtml(_)), "{e}");
        // No run file is written over, even one the run has not.
        let e = write_viewer(dir.path(), &dir.path().join("hil.json"), &limits).unwrap_err();
        assert!(matches!(e, ViewError::NotHtml(_)), "{e}");
        assert!(!dir.path().join("hil.json").exists());
        let folder = dir.path().join("a.html");
        std::fs::create_dir(&folder).unwrap();
        let e = write_viewer(dir.path(), &folder, &limits).unwrap_err();
        assert!(matches!(e, ViewError::NotAPage(_)), "{e}");
        let notes = dir.path().join("notes.html");
        std::fs::write(&notes, "<html>mine</html>").unwrap();
        assert!(matches!(write_viewer(dir.path(), &notes, &limits), Err(ViewError::NotAPage(_))));
        assert_eq!(std::fs::read_to_string(&notes).unwrap(), "<html>mine</html>");
        let out = default_page(dir.path());
        write_viewer(dir.path(), &out, &limits).unwrap();
        let again = write_viewer(dir.path(), &out, &limits).unwrap();
        assert_eq!(again.out, out);
        // Without trajectories, or with a malformed one, a clear error.
        std::fs::rename(dir.path().join("trajectories.csv"), dir.path().join("t.csv")).unwrap();
        assert!(matches!(page(dir.path(), &limits), Err(ViewError::NoTrajectories(_))));
        std::fs::write(dir.path().join("trajectories.csv"), "step,robot,x,y\n0,0,1,oops\n").unwrap();
        let e = page(dir.path(), &limits).unwrap_err().to_string();
        assert!(e.contains("trajectories.csv line 2") && e.contains("`oops` is not a number"), "{e}");
    }

    #[test]
    fn the_script_cannot_end_its_element_and_the_page_needs_no_network() {
        assert!(!SCRIPT.contains("</script") && !STYLE.contains("</style"));
        for part in [TEMPLATE, SCRIPT, STYLE] {
            assert!(!part.contains("http://") && !part.contains("https://") && !part.contains("src="));
        }
        for marker in ["/*STYLE*/", "DATA", "/*SCRIPT*/"] {
            assert_eq!(TEMPLATE.matches(marker).count(), 1, "{marker}");
        }
    }

    #[test]
    fn the_obstacle_touch_threshold_is_the_recorders() {
        use crate::metrics::touches_obstacle;
        let r = 0.5;
        assert!(touches_obstacle(touch_clearance(r) - 1e-9, r));
        assert!(!touches_obstacle(touch_clearance(r), r));
    }
}
