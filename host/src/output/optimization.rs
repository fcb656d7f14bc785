//! An optimisation folder's contents: `history.csv`, `table.md` /
//! `table.csv` beside the paper's Table I, the gain blobs and their TOML
//! twins, a replayed run folder per flock size (`runs/N`, and
//! `runs/N-table-i` for Table I's row on the same layout), the figures and
//! `report.md`.

use super::figures::FigureError;
use super::folders::{finish_optimization, size_run_dir, OptimizationFigures};
use super::report::claims_markdown;
use super::rundata::settings::{Measure, SettingsRecord};
use super::rundata::{DataError, RunWriter};
use crate::files::write_atomic;
use crate::input::GainTwin;
use crate::metrics::Thresholds;
use crate::optimize::fitness::{Evaluation, Problem, Rejections};
use crate::optimize::operators::Ordering;
use crate::optimize::{Algorithm, Constraints, SearchConfig, SearchState};
use crate::run::{run_observed, RunError};
use crate::sim::NoRemote;
use flocktune_firmware::deploy::blob::{self, EncodeError, MAX_BLOB_LEN};
use flocktune_shared::scenario::Scenario;
use flocktune_shared::{GainRecord, Gains};
use std::fmt::{self, Write as _};
use std::path::Path;

/// What an optimisation was run with.
pub struct Settings<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Layouts per string.
    pub layouts: usize,
    /// The run's seed.
    pub seed: u64,
    /// The search's counts and draws.
    pub config: &'a SearchConfig,
    /// The ordering strings obeyed.
    pub ordering: Ordering,
    /// Acceptance thresholds.
    pub thresholds: Thresholds,
    /// Whether safety was required.
    pub require_safe: bool,
    /// The optimiser.
    pub algorithm: Algorithm,
    /// How a string's layouts are combined.
    pub objective: crate::optimize::Objective,
}

/// The `settings.json` of `settings` and the flock sizes of `outcomes` (`None`: no outcome).
pub fn settings_record(settings: &Settings<'_>, outcomes: &[SizeOutcome]) -> Option<SettingsRecord> {
    let first = outcomes.first()?;
    let t = &first.problem.template;
    Some(SettingsRecord {
        measure: Measure {
            scenario: settings.scenario.name.to_string(),
            also_on: first.problem.others.iter().map(|o| o.scenario.name.to_string()).collect(),
            obstacles: settings.scenario.obstacles.len(),
            steps: t.steps,
            dt: t.dt,
            integrator: t.integrator,
            target_term: t.target_term,
            robot: *t.robot.get(),
            disturbance: t.disturbance,
            safety: t.safety,
            world: t.world(),
            start_apart: t.scenario.spawn.apart,
            layouts: settings.layouts,
            objective: settings.objective,
            require_safe: settings.require_safe,
        },
        algorithm: settings.algorithm,
        search: settings.config.clone(),
        ordering: settings.ordering,
        seed: settings.seed,
        flock_sizes: outcomes.iter().map(|r| r.agents).collect(),
    })
}

/// What the GA found for one flock size.
pub struct SizeOutcome {
    /// Flock size.
    pub agents: usize,
    /// The search's final state.
    pub state: SearchState,
    /// The paper's Table I row and its evaluation, where the paper has one.
    pub paper: Option<(Gains, Evaluation)>,
    /// The problem it was tuned on.
    pub problem: Problem,
    /// The verification of the gains shipped, when the run certifies them.
    pub certification: Option<crate::optimize::certify::Certification>,
}

impl SizeOutcome {
    /// The string the run ships: the verified one, else the best.
    pub fn best(&self) -> &crate::optimize::Candidate {
        let i = self.certification.as_ref().map_or(0, |c| c.chosen);
        &self.state.population[i]
    }
}

/// Why an optimisation folder could not be written.
#[derive(Debug)]
#[non_exhaustive]
pub enum OutputError {
    /// A data file could not be written.
    Data(DataError),
    /// A figure could not be drawn.
    Figure(FigureError),
    /// A gain record was refused by the blob encoder.
    Blob(EncodeError),
    /// A replay could not run.
    Replay(crate::sim::SpecError),
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Data(e) => e.fmt(f),
            Self::Figure(e) => e.fmt(f),
            Self::Blob(e) => e.fmt(f),
            Self::Replay(e) => write!(f, "cannot replay the tuned gains: {e}"),
        }
    }
}

impl std::error::Error for OutputError {}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), OutputError> {
    let path = dir.join(name);
    write_atomic(&path, bytes).map_err(|source| OutputError::Data(DataError::Write { path, source }))
}

/// Rejections by reason, in words: "rejected" where the optimiser redrew
/// them, "infeasible" where it ranked them.
pub fn rejection_summary(r: &Rejections, constraints: Constraints) -> String {
    let verb = match constraints {
        Constraints::Reject => "rejected",
        Constraints::Rank => "infeasible",
    };
    format!(
        "{} {verb} ({} not converged, {} diverged, {} collided, {} touched an obstacle, {} invalid)",
        r.total(),
        r.not_converged,
        r.diverged,
        r.collision,
        r.obstacle,
        r.invalid_gains
    )
}

/// One column of the search's history: counts, or scores and measures.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum HistoryColumn {
    /// Whole numbers (flock sizes, generations, strings).
    Counts(Vec<u64>),
    /// Scores and measures (NaN where a generation has none).
    Values(Vec<f64>),
}

/// The search's history, one row per flock size and generation, as named
/// columns (those of `history.csv`, in its order).
pub fn history_columns(outcomes: &[SizeOutcome]) -> Vec<(&'static str, HistoryColumn)> {
    let rows = || outcomes.iter().flat_map(|r| r.state.history.iter().map(move |h| (r.agents, h)));
    let counts = |f: &dyn Fn(usize, &crate::optimize::state::GenerationRecord) -> u64| {
        HistoryColumn::Counts(rows().map(|(n, h)| f(n, h)).collect())
    };
    let values = |f: &dyn Fn(&crate::optimize::state::GenerationRecord) -> f64| {
        HistoryColumn::Values(rows().map(|(_, h)| f(h)).collect())
    };
    vec![
        ("agents", counts(&|n, _| n as u64)),
        ("generation", counts(&|_, h| u64::from(h.generation))),
        ("best", values(&|h| h.best)),
        ("mean", values(&|h| h.mean)),
        ("worst", values(&|h| h.worst)),
        ("best_worst_layout", values(&|h| h.best_worst_layout)),
        ("evaluations", counts(&|_, h| h.evaluations)),
        ("rejected_not_converged", counts(&|_, h| h.rejections.not_converged)),
        ("rejected_diverged", counts(&|_, h| h.rejections.diverged)),
        ("rejected_collision", counts(&|_, h| h.rejections.collision)),
        ("rejected_obstacle", counts(&|_, h| h.rejections.obstacle)),
        ("rejected_invalid", counts(&|_, h| h.rejections.invalid_gains)),
        ("feasible", counts(&|_, h| h.feasible as u64)),
        ("least_violation", values(&|h| h.least_violation)),
    ]
}

/// `history.csv`: one row per flock size and generation.
pub fn history_csv(outcomes: &[SizeOutcome]) -> String {
    let columns = history_columns(outcomes);
    let names: Vec<&str> = columns.iter().map(|(name, _)| *name).collect();
    let mut history = names.join(",") + "\n";
    let rows = outcomes.iter().map(|r| r.state.history.len()).sum::<usize>();
    for row in 0..rows {
        let cells: Vec<String> = columns
            .iter()
            .map(|(_, c)| match c {
                HistoryColumn::Counts(v) => v[row].to_string(),
                HistoryColumn::Values(v) => v[row].to_string(),
            })
            .collect();
        history += &cells.join(",");
        history.push('\n');
    }
    history
}

/// ` and `B` (each string scored on its layouts on both)` where the job
/// tuned on another scenario `B` too (rule O7), else nothing.
fn also_on_words(outcomes: &[SizeOutcome]) -> String {
    let names: Vec<String> = outcomes
        .first()
        .map(|r| r.problem.others.iter().map(|o| format!("`{}`", o.scenario.name)).collect())
        .unwrap_or_default();
    if names.is_empty() {
        String::new()
    } else {
        format!(" and {} (each string scored on its layouts on each)", names.join(" and "))
    }
}

/// `table.md` and `table.csv`: the tuned gains beside Table I's, same layouts.
pub fn tables(settings: &Settings<'_>, outcomes: &[SizeOutcome]) -> (String, String) {
    let c = settings.config;
    let header =
        "| robots | gains | c1a | c2a | c1t | c2t | c1b | c2b | F (mean) | F (worst layout) | accepted |";
    let mut md = format!(
        "# Tuned gains\n\nScenario `{}`{}, {} layout(s), seed {}, {}, M = {}{}, G = {}, Theta = ({}, {}, {}){}; \
         objective {} over the layouts, constraints {}, sampling {}, ordering {}.\n\
         Each row is simulated by the same simulator on the same layouts; Table I columns in the paper's order.\n\n\
         {header}\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        settings.scenario.name,
        also_on_words(outcomes),
        settings.layouts,
        settings.seed,
        settings.algorithm,
        c.population,
        match settings.algorithm {
            Algorithm::Ga { keep } => format!(", K = {keep}"),
            Algorithm::Cmaes => " samples per generation".to_owned(),
        },
        c.generations,
        settings.thresholds.iteration_difference,
        settings.thresholds.com_distance,
        settings.thresholds.formation_variance,
        if settings.require_safe { ", safety required" } else { "" },
        settings.objective,
        match c.constraints {
            crate::optimize::Constraints::Reject => "reject (the paper's)",
            crate::optimize::Constraints::Rank => "ranked by violation",
        },
        match c.draw.sampling {
            crate::optimize::operators::Sampling::Gaussian => "gaussian (the paper's)",
            crate::optimize::operators::Sampling::Uniform => "uniform",
            crate::optimize::operators::Sampling::LogUniform => "log-uniform",
        },
        match settings.ordering {
            Ordering::Paper => "c_alpha < c_t < c_beta (the paper's)",
            Ordering::None => "none",
        }
    );
    let mut csv = String::from("agents,gains,c1a,c2a,c1t,c2t,c1b,c2b,f_mean,f_worst,verdict\n");
    for r in outcomes {
        let best = *r.best();
        let tuned = settings.algorithm.short_name();
        let rows = std::iter::once((tuned, Gains::from_array(best.string), best.eval))
            .chain(r.paper.map(|(g, e)| ("Table I", g, e)));
        for (label, g, e) in rows {
            let verdict = e.verdict.name();
            let _ = writeln!(
                md,
                "| {} | {label} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {verdict} |",
                r.agents, g.c1a, g.c2a, g.c1t, g.c2t, g.c1b, g.c2b, e.mean, e.worst
            );
            let _ = writeln!(
                csv,
                "{},{label},{},{},{},{},{},{},{},{},{verdict}",
                r.agents, g.c1a, g.c2a, g.c1t, g.c2t, g.c1b, g.c2b, e.mean, e.worst
            );
        }
    }
    md.push('\n');
    for r in outcomes {
        let _ = writeln!(
            md,
            "- {} robots: {} strings simulated, {}.",
            r.agents,
            r.state.evaluations,
            rejection_summary(&r.state.rejections, settings.config.constraints)
        );
    }
    (md, csv)
}

/// The record the tuned gains of one flock size ship in: for the robot
/// they were tuned for, certified where the run verified them, else
/// unverified (the optimiser's acceptance test is not a verification).
pub fn gain_record(settings: &Settings<'_>, r: &SizeOutcome) -> GainRecord {
    let best = *r.best();
    let record = GainRecord {
        dimension: settings.scenario.dimension,
        agents: r.agents as u32,
        params: settings.scenario.params,
        gains: Gains::from_array(best.string),
        scenario: settings.scenario.name.clone(),
        fitness: best.eval.mean as f32,
        seed: settings.seed,
        robot: *r.problem.template.robot.get(),
        safety: r.problem.template.safety,
        world: r.problem.template.world(),
        certificate: None,
    };
    match (&r.certification, Gains::from_array(best.string).validate()) {
        // The job checked before tuning that its trials can certify (a
        // diverged trial would have made the certification fail first).
        (Some(c), Ok(gains)) => {
            let per = r.problem.layout_seeds.len().max(1);
            let specs: Vec<_> = (0..=c.others.len()).map(|k| r.problem.spec(gains, k * per)).collect();
            let mut runs = vec![crate::verify::Verified {
                spec: &specs[0],
                results: &c.trials,
                summary: &c.summary,
                seed: c.seed,
            }];
            for (o, spec) in c.others.iter().zip(&specs[1..]) {
                runs.push(crate::verify::Verified {
                    spec,
                    results: &o.trials,
                    summary: &o.summary,
                    seed: o.seed,
                });
            }
            crate::verify::certified(record.clone(), &runs).unwrap_or(record)
        }
        _ => record,
    }
}

/// `gains-N.blob` and its twin `gains-N.toml`.
fn write_gains(dir: &Path, settings: &Settings<'_>, r: &SizeOutcome) -> Result<(), OutputError> {
    let record = gain_record(settings, r);
    let mut slot = [0u8; MAX_BLOB_LEN];
    let len = blob::encode(&record, &mut slot).map_err(OutputError::Blob)?;
    let blob_name = format!("gains-{}.blob", r.agents);
    write(dir, &blob_name, &slot[..len])?;
    write(dir, &format!("gains-{}.toml", r.agents), GainTwin::of(&record).to_toml(&blob_name).as_bytes())
}

/// Replays the tuned gains and Table I's (where the paper has a row) on the
/// first start layout into `runs/N` and `runs/N-table-i`.
fn write_replays(dir: &Path, r: &SizeOutcome) -> Result<(), OutputError> {
    let Ok(tuned) = Gains::from_array(r.best().string).validate() else {
        return Ok(());
    };
    let runs = std::iter::once((tuned, false))
        .chain(r.paper.and_then(|(g, _)| g.validate().ok()).map(|g| (g, true)));
    for (gains, table_i) in runs {
        let spec = r.problem.spec(gains, 0);
        let folder = size_run_dir(dir, r.agents, table_i);
        let mut writer = RunWriter::create(&folder, usize::from(spec.scenario.dimension), true, 1)
            .map_err(OutputError::Data)?;
        let summary = run_observed(&spec, &mut NoRemote, &mut writer).map_err(|e| match e {
            RunError::Spec(e) => OutputError::Replay(e),
            RunError::Observer(e) => OutputError::Data(e),
        })?;
        writer.finish(&summary, &spec.as_simulated()).map_err(OutputError::Data)?;
    }
    Ok(())
}

/// Writes everything into `dir` (a staging folder): data, gains, replays,
/// figures and `report.md`.
pub fn write_optimization(
    dir: &Path,
    settings: &Settings<'_>,
    outcomes: &[SizeOutcome],
    gif: bool,
) -> Result<OptimizationFigures, OutputError> {
    let (md, csv) = tables(settings, outcomes);
    write(dir, "history.csv", history_csv(outcomes).as_bytes())?;
    write(dir, "table.md", md.as_bytes())?;
    write(dir, "table.csv", csv.as_bytes())?;
    if let Some(record) = settings_record(settings, outcomes) {
        let json = serde_json::to_string_pretty(&record).unwrap_or_default();
        write(dir, "settings.json", format!("{json}\n").as_bytes())?;
    }
    for r in outcomes {
        write_gains(dir, settings, r)?;
        write_replays(dir, r)?;
    }
    let figures = finish_optimization(dir, dir, gif, true).map_err(OutputError::Figure)?;
    write(dir, "report.md", report(settings, outcomes, &md, &figures)?.as_bytes())?;
    Ok(figures)
}

/// The fitness over the generations, per flock size.
fn fitness_section(outcomes: &[SizeOutcome]) -> String {
    let mut md =
        String::from("\n## Fitness per generation (Fig. 2(a))\n\n![Fitness per generation](fitness.png)\n\n");
    for r in outcomes {
        let h = &r.state.history;
        // A generation without a feasible string has no F (NaN in history.csv).
        let (Some(first), Some(last)) = (h.iter().find(|g| g.best.is_finite()), h.last()) else {
            let _ = writeln!(md, "- {} robots: no generation had a feasible string.", r.agents);
            continue;
        };
        let change = |a: f64, b: f64| 100.0 * (b - a) / a;
        let since = if first.generation == 0 {
            "in generation 0".to_owned()
        } else {
            format!("in generation {} (the first with a feasible string)", first.generation)
        };
        let _ = writeln!(
            md,
            "- {} robots: best F {:.6} {since}, {:.6} in generation {} ({:+.2} %); population mean {:.4} -> {:.4} ({:+.1} %).",
            r.agents,
            first.best,
            last.best,
            last.generation,
            change(first.best, last.best),
            first.mean,
            last.mean,
            change(first.mean, last.mean)
        );
    }
    md.push_str(
        "\nThe paper's Fig. 2(a) shows the fitness falling over the generations. Where the best F above \
         changes by less than 0.1 %, the best string was already in the initial population and the run \
         does not reproduce that fall for the best; the population mean is what falls.\n",
    );
    md
}

/// What verifying the shipped gains found, and what safety cost in F.
fn verification_section(c: &crate::optimize::certify::Certification) -> String {
    let s = &c.summary;
    let median = |p: &Option<crate::verify::Percentiles>| p.as_ref().map_or(f64::NAN, |p| p.p50);
    let safe = c.is_safe();
    let mut md = format!(
        "### Verification: {} trials the tuning never saw\n\n\
         The shipped gains (string {} of the final population, the {} verified) had contacts in {} and \
         obstacle entries in {} of {} trials (median F {:.5}, smallest pair distance {:.4} at worst): {}. \
         Those trials bound the risk of a contact, obstacle entry or divergence in one run: {} \
         (95 % confidence, Clopper-Pearson).\n\n",
        s.trials,
        c.chosen + 1,
        match c.tried {
            0 | 1 => "first".to_owned(),
            2 => "second".to_owned(),
            3 => "third".to_owned(),
            n => format!("{n}th"),
        },
        s.trials_with_contacts,
        s.trials_with_obstacle_entries,
        s.trials,
        median(&s.cost_f),
        s.min_separation.as_ref().map_or(f64::NAN, |p| p.min),
        if safe {
            "the blob is certified and `flash` accepts it"
        } else {
            "**no string verified was safe**; the blob's certificate says so and `flash` refuses it"
        },
        c.risk().map_or_else(|| "nothing (no trials)".to_owned(), |b| format!("at most {b}"))
    );
    for o in &c.others {
        let _ = writeln!(
            md,
            "On `{}`, the other scenario they were tuned for, {} trials of their own (seed {}): contacts in {} \
             and obstacle entries in {} (median F {:.5}, smallest pair distance {:.4}); the bound above is the \
             larger of the two scenarios' own.\n",
            o.name,
            o.summary.trials,
            o.seed,
            o.summary.trials_with_contacts,
            o.summary.trials_with_obstacle_entries,
            median(&o.summary.cost_f),
            o.summary.min_separation.as_ref().map_or(f64::NAN, |p| p.min),
        );
    }
    if let Some(t) = &c.table_i {
        let (ours, theirs) = (median(&s.cost_f), median(&t.cost_f));
        let table_safe = t.is_safe();
        // A cost of safety only where the shipped gains are safe and Table I's are not.
        let cost = match (safe, table_safe) {
            (true, false) if ours <= theirs => "Safety cost nothing in F here: F",
            (true, false) => "What safety cost: F",
            (false, false) => "The shipped gains are not safe either, so this is no cost of safety: F",
            (false, true) => "The shipped gains are not safe, and Table I's are: F",
            (true, true) => "Both are safe here: F",
        };
        let against = if table_safe { "Table I's gains" } else { "Table I's (unsafe) gains" };
        let change = 100.0 * (ours - theirs) / theirs;
        let compared = if change.is_finite() {
            format!("{cost} {change:+.1} % against {against}.")
        } else {
            "No finite median F on one side: F cannot be compared.".to_owned()
        };
        let _ = writeln!(
            md,
            "On the same trials Table I's row had contacts in {} and obstacle entries in {} of {} trials, \
             median F {theirs:.5}. {compared}\n",
            t.trials_with_contacts, t.trials_with_obstacle_entries, t.trials,
        );
    }
    md
}

/// One flock size's section: F against Table I, its run's figures and claims.
fn size_section(r: &SizeOutcome, figures: &OptimizationFigures) -> Result<String, OutputError> {
    let mut md = format!("\n## {} robots\n\n", r.agents);
    if let Some((_, paper)) = r.paper {
        let best = r.best().eval.mean;
        let _ = writeln!(
            md,
            "Tuned F {best:.5} against Table I's {:.5} in this simulator: {:.1} % {}.\n",
            paper.mean,
            100.0 * (best - paper.mean).abs() / paper.mean,
            if best <= paper.mean { "lower" } else { "higher" }
        );
    }
    if let Some(c) = &r.certification {
        md.push_str(&verification_section(c));
    }
    let run = &figures
        .runs
        .iter()
        .find(|f| f.size.agents == r.agents && !f.size.table_i)
        .ok_or_else(|| OutputError::Figure(FigureError::Missing(format!("runs/{}", r.agents))))?
        .data;
    let rel = |name: &str| format!("runs/{}/{name}", r.agents);
    let _ = writeln!(
        md,
        "The tuned gains' run: [report]({}), layout 0.\n\n![Robots, {} robots]({})\n\n![Distances, {} robots]({})\n",
        rel("report.md"),
        r.agents,
        rel("snapshots.png"),
        r.agents,
        rel("distances.png")
    );
    if r.paper.is_some() {
        let _ = writeln!(md, "Table I's run: [report](runs/{}-table-i/report.md).\n", r.agents);
    }
    md.push_str(&claims_markdown(run));
    Ok(md)
}

/// `report.md` of the optimisation folder.
fn report(
    settings: &Settings<'_>,
    outcomes: &[SizeOutcome],
    table: &str,
    figures: &OptimizationFigures,
) -> Result<String, OutputError> {
    let mut md = format!(
        "# Optimisation report: `{}`, {} robots\n\n",
        settings.scenario.name,
        outcomes.iter().map(|r| r.agents.to_string()).collect::<Vec<_>>().join(", ")
    );
    md.push_str(table.trim_start_matches("# Tuned gains\n\n"));
    md.push_str(&fitness_section(outcomes));
    md.push_str(
        "\n## CoM tracking error per flock size (Fig. 2(b))\n\n![CoM tracking error](com_error.png)\n\n",
    );
    md.push_str(
        "Solid: the tuned gains; dashed: Table I's, on the same start layout (the first of --layouts).\n",
    );
    for r in outcomes {
        md.push_str(&size_section(r, figures)?);
    }
    Ok(md)
}
