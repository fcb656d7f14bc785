//! The fitness of a genetic string: F (equation 7) over seeded layouts,
//! with the paper's acceptance conditions (rule G2 of `docs/equations.md`),
//! the objective that combines a string's layouts (rule O1) and its
//! constraint violation (rule O2).

use super::operators::{GeneticString, Ordering};
use crate::metrics::{Convergence, Reach, Summary, Thresholds};
use crate::run::{run_observed, RunError};
use crate::sim::{NoRemote, RunSpec, SpecError};
use flocktune_shared::{Gains, ValidGains};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Whether a string was accepted, and if not, why.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Accepted: its fitness counts.
    Accepted,
    /// On some layout no iteration k < Kd met all three thresholds.
    NotConverged,
    /// On some layout the state became non-finite.
    Diverged,
    /// With `--require-safe`: on some layout two robots were in contact
    /// (closer than twice the robot radius) at some step.
    Collision,
    /// With `--require-safe`: on some layout a robot touched an obstacle.
    Obstacle,
    /// The gains failed validation or the paper's ordering (rule G1), e.g.
    /// a child on the ordering boundary.
    InvalidGains,
}

impl Verdict {
    /// The verdict as `table.csv` writes it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Accepted => "accepted",
            Self::NotConverged => "not-converged",
            Self::Diverged => "diverged",
            Self::Collision => "collision",
            Self::Obstacle => "obstacle",
            Self::InvalidGains => "invalid-gains",
        }
    }
}

/// How strings that break a constraint are treated (`--constraints`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Constraints {
    /// The paper's: a rejected string is replaced by a new random one.
    Reject,
    /// Constraint-domination ranking (rule O3): every string is kept and
    /// ranked, a feasible one above any infeasible one, infeasible ones by
    /// their violation.
    Rank,
}

/// Rejections by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejections {
    /// [`Verdict::NotConverged`].
    pub not_converged: u64,
    /// [`Verdict::Diverged`].
    pub diverged: u64,
    /// [`Verdict::Collision`].
    pub collision: u64,
    /// [`Verdict::Obstacle`].
    pub obstacle: u64,
    /// [`Verdict::InvalidGains`].
    pub invalid_gains: u64,
}

impl Rejections {
    /// Counts one verdict (accepted ones are not counted).
    pub fn count(&mut self, v: Verdict) {
        match v {
            Verdict::Accepted => {}
            Verdict::NotConverged => self.not_converged += 1,
            Verdict::Diverged => self.diverged += 1,
            Verdict::Collision => self.collision += 1,
            Verdict::Obstacle => self.obstacle += 1,
            Verdict::InvalidGains => self.invalid_gains += 1,
        }
    }

    /// All rejections.
    pub fn total(&self) -> u64 {
        self.not_converged + self.diverged + self.collision + self.obstacle + self.invalid_gains
    }
}

/// The fitness of one string over every layout.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The objective over the layouts (rule O1): what feasible strings are ranked by.
    pub score: f64,
    /// Mean of F over the layouts.
    pub mean: f64,
    /// Largest F over the layouts.
    pub worst: f64,
    /// Mean constraint violation over the layouts (rule O2): 0 for a
    /// feasible string; what infeasible strings are ranked by.
    pub violation: f64,
    /// Accepted, or the first reason for rejection.
    pub verdict: Verdict,
}

impl Evaluation {
    /// Whether the string meets every constraint on every layout.
    pub fn feasible(&self) -> bool {
        self.verdict == Verdict::Accepted
    }
}

/// What one string's run on one layout gave.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayoutResult {
    /// Accepted, or why not.
    pub verdict: Verdict,
    /// F of the run (infinite when it did not run or diverged).
    pub cost: f64,
    /// Its constraint violation (rule O2; 0 when accepted).
    pub violation: f64,
}

/// What a string's F over its layouts is combined into (`--objective`, rule O1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// The mean F over the layouts (the paper's single layout, generalised).
    Mean,
    /// The largest F over the layouts.
    Worst,
    /// The conditional value at risk: the mean of the worst `ceil(alpha S)`
    /// of the S layouts' F (`cvar:ALPHA`, 0 < alpha <= 1; alpha = 1 is the mean).
    Cvar(f64),
}

impl Objective {
    /// The objective of the layouts' F (any infinite F makes it infinite).
    pub fn of(self, costs: &[f64]) -> f64 {
        if costs.is_empty() {
            return f64::INFINITY;
        }
        match self {
            Self::Mean => costs.iter().sum::<f64>() / costs.len() as f64,
            Self::Worst => costs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Self::Cvar(alpha) => {
                let mut sorted = costs.to_vec();
                sorted.sort_by(|a, b| b.total_cmp(a));
                let tail = ((alpha * costs.len() as f64).ceil() as usize).clamp(1, costs.len());
                sorted[..tail].iter().sum::<f64>() / tail as f64
            }
        }
    }
}

impl fmt::Display for Objective {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Mean => f.write_str("mean"),
            Self::Worst => f.write_str("worst"),
            Self::Cvar(a) => write!(f, "cvar:{a}"),
        }
    }
}

/// An `--objective` that cannot be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ObjectiveError {
    /// Neither `mean`, `worst` nor `cvar:ALPHA`.
    Unknown,
    /// `cvar:ALPHA` with ALPHA not a number in (0, 1].
    Alpha,
}

impl fmt::Display for ObjectiveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Unknown => "expected mean, worst or cvar:ALPHA",
            Self::Alpha => "cvar:ALPHA needs ALPHA in (0, 1], e.g. cvar:0.2 for the mean of the worst fifth",
        })
    }
}

impl std::error::Error for ObjectiveError {}

impl std::str::FromStr for Objective {
    type Err = ObjectiveError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "mean" => Ok(Self::Mean),
            "worst" => Ok(Self::Worst),
            _ => {
                let alpha = s.strip_prefix("cvar:").ok_or(ObjectiveError::Unknown)?;
                match alpha.parse::<f64>() {
                    Ok(a) if a > 0.0 && a <= 1.0 => Ok(Self::Cvar(a)),
                    _ => Err(ObjectiveError::Alpha),
                }
            }
        }
    }
}

/// Why strings could not be evaluated.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum EvaluationError {
    /// A run could not start.
    Spec(SpecError),
    /// Another process of an MPI job failed, or the exchange with it did.
    Cluster(crate::cluster::ClusterError),
}

impl fmt::Display for EvaluationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Spec(e) => e.fmt(f),
            Self::Cluster(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for EvaluationError {}

/// What every evaluation shares: the run template and the layouts.
#[derive(Clone, Debug)]
pub struct Problem {
    /// Scenario, flock size, steps, dt, integrator, ...; gains and start are replaced.
    pub template: RunSpec,
    /// The same run on each other scenario the gains are tuned and
    /// certified for (rule O7): every string is scored on the layouts of
    /// each, as on the template's.
    pub others: Vec<RunSpec>,
    /// The seeds of the random start layouts, one per layout: each run
    /// draws its start from its seed (`sim::layout::random_layout`), so no
    /// layout is kept in memory between runs.
    pub layout_seeds: Vec<u64>,
    /// The acceptance thresholds.
    pub thresholds: Thresholds,
    /// Reject strings whose runs put robots in contact or touch an obstacle.
    pub require_safe: bool,
    /// How a string's layouts are combined.
    pub objective: Objective,
    /// The ordering a string must meet to be simulated, and new strings
    /// are drawn in (the one place the run's ordering is kept).
    pub ordering: Ordering,
}

/// The verdict on one run's summary, given whether it converged.
pub fn verdict(summary: &Summary, converged: bool, require_safe: bool) -> Verdict {
    if summary.diverged_at_step.is_some() || !summary.cost_f.is_finite() {
        Verdict::Diverged
    } else if !converged {
        Verdict::NotConverged
    } else if require_safe && summary.collisions > 0 {
        Verdict::Collision
    } else if require_safe && summary.robots_hit_obstacles > 0 {
        Verdict::Obstacle
    } else {
        Verdict::Accepted
    }
}

/// A run's constraint violation (rule O2 of `docs/equations.md`): the
/// tracking shortfall (how far the best step stayed from meeting all three
/// thresholds, as a fraction of them), plus, when safety is required, the
/// deepest contact (2 rho minus the smallest pair distance) and the deepest
/// obstacle penetration (rho minus the smallest clearance), both in units
/// of the lattice distance d. Infinite for a diverged run; 0 exactly when
/// the run is accepted.
pub fn violation(summary: &Summary, shortfall: f64, require_safe: bool, lattice_distance: f64) -> f64 {
    if summary.diverged_at_step.is_some() || !summary.cost_f.is_finite() {
        return f64::INFINITY;
    }
    let mut v = shortfall.max(0.0);
    if require_safe {
        let rho = summary.robot_radius;
        if summary.collisions > 0 {
            let closest = summary.min_pair_distance.unwrap_or(0.0);
            // A contact counts even where its depth rounds to nothing.
            v += ((2.0 * rho - closest) / lattice_distance).max(f64::MIN_POSITIVE);
        }
        if summary.robots_hit_obstacles > 0 {
            let clearance = summary.min_obstacle_clearance.unwrap_or(0.0);
            v += ((rho - clearance) / lattice_distance).max(f64::MIN_POSITIVE);
        }
    }
    v
}

/// How far a string is from the paper's ordering c_alpha < c_t < c_beta
/// (rule G1): the sum of the relative excesses of its four inequalities,
/// plus 1 so that it outweighs any simulated violation's shortfall part.
pub fn ordering_violation(s: &GeneticString) -> f64 {
    let excess = |lo: f32, hi: f32| (f64::from(lo) - f64::from(hi)).max(0.0) / f64::from(hi).abs().max(1e-9);
    1.0 + excess(s[0], s[4]) + excess(s[4], s[2]) + excess(s[1], s[5]) + excess(s[5], s[3])
}

impl Problem {
    /// The verdict, F and violation of one string on one layout.
    pub fn run_one(&self, string: &GeneticString, layout: usize) -> Result<LayoutResult, SpecError> {
        let candidate = Gains::from_array(*string);
        let Ok(gains) = candidate.validate() else {
            return Ok(LayoutResult {
                verdict: Verdict::InvalidGains,
                cost: f64::INFINITY,
                violation: f64::INFINITY,
            });
        };
        if self.ordering == Ordering::Paper && !candidate.is_paper_ordered() {
            let violation = ordering_violation(string);
            return Ok(LayoutResult { verdict: Verdict::InvalidGains, cost: f64::INFINITY, violation });
        }
        let spec = self.spec(gains, layout);
        let mut convergence = Convergence::new(self.thresholds, spec.steps, Reach::of(&spec));
        let s = match run_observed(&spec, &mut NoRemote, &mut convergence) {
            Ok(s) => s,
            Err(RunError::Spec(e)) => return Err(e),
            Err(RunError::Observer(never)) => match never {},
        };
        let verdict = verdict(&s, convergence.converged(), self.require_safe);
        let lattice = f64::from(spec.scenario.params.d);
        let violation = match verdict {
            Verdict::Accepted => 0.0,
            _ => violation(&s, convergence.shortfall(), self.require_safe, lattice),
        };
        // An undefined F (a run that stopped at its start) ranks as the worst, never as NaN.
        let cost = if s.cost_f.is_finite() { s.cost_f } else { f64::INFINITY };
        Ok(LayoutResult { verdict, cost, violation })
    }

    /// Simulates every string on every layout, in parallel (on the calling
    /// thread pool, and over the processes of an MPI job:
    /// [`crate::cluster::map_ordered`]), the results in string order.
    pub fn evaluate(&self, strings: &[GeneticString]) -> Result<Vec<Evaluation>, EvaluationError> {
        let layouts = self.layouts().max(1);
        let runs: Vec<LayoutResult> = crate::cluster::map_ordered(
            strings.len() * layouts,
            |i| self.run_one(&strings[i / layouts], i % layouts).map_err(EvaluationError::Spec),
            EvaluationError::Cluster,
        )?;
        Ok(runs.chunks(layouts).map(|r| self.combine(r)).collect())
    }

    /// The template, then the other scenarios' runs.
    pub fn templates(&self) -> impl Iterator<Item = &RunSpec> {
        std::iter::once(&self.template).chain(&self.others)
    }

    /// The layouts each string is scored on: each start layout on each scenario.
    pub fn layouts(&self) -> usize {
        self.layout_seeds.len() * (1 + self.others.len())
    }

    /// The run with `gains` from start layout `layout`: the run
    /// [`Problem::run_one`] scores for that layout (layouts 0 to S - 1 on
    /// the template's scenario, the next S on the first other one, ...).
    pub fn spec(&self, gains: ValidGains, layout: usize) -> RunSpec {
        let per = self.layout_seeds.len().max(1);
        let template = match layout / per {
            0 => &self.template,
            k => self.others.get(k - 1).unwrap_or(&self.template),
        };
        let seed = self.layout_seeds.get(layout % per).copied().unwrap_or(template.seed);
        RunSpec { gains, seed, initial_positions: None, ..template.clone() }
    }

    /// Combines the per-layout results of one string (in layout order).
    pub fn combine(&self, results: &[LayoutResult]) -> Evaluation {
        let verdict =
            results.iter().map(|r| r.verdict).find(|v| *v != Verdict::Accepted).unwrap_or(Verdict::Accepted);
        let costs: Vec<f64> = results.iter().map(|r| r.cost).collect();
        let n = results.len().max(1) as f64;
        Evaluation {
            score: self.objective.of(&costs),
            mean: costs.iter().sum::<f64>() / n,
            worst: costs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            violation: results.iter().map(|r| r.violation).sum::<f64>() / n,
            verdict,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flocktune_shared::scenario::Scenario;

    #[test]
    fn a_run_that_cannot_start_is_an_error_not_a_verdict_on_the_gains() {
        let scenario = Scenario::paper_free();
        let params = scenario.params.validate().unwrap();
        let gains = Gains::paper(20).unwrap();
        let template = RunSpec { steps: 0, ..RunSpec::new(scenario, params, gains.validate().unwrap(), 20) };
        let problem = Problem {
            template,
            others: Vec::new(),
            layout_seeds: vec![],
            thresholds: Thresholds::default(),
            require_safe: false,
            objective: Objective::Mean,
            ordering: Ordering::Paper,
        };
        assert_eq!(problem.run_one(&gains.to_array(), 0), Err(SpecError::NoSteps));
        // Gains the validation refuses are a verdict on the string.
        let bad = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        let r = problem.run_one(&bad, 0).unwrap();
        assert_eq!((r.verdict, r.cost), (Verdict::InvalidGains, f64::INFINITY));
        // 1 + (1 - 1)/1 ... : on the ordering's boundary, the violation is its floor.
        assert_eq!(r.violation, 1.0);
    }

    #[test]
    fn each_scenario_has_its_own_run_of_every_start_layout() {
        let free = Scenario::paper_free();
        let params = free.params.validate().unwrap();
        let gains = Gains::paper(20).unwrap().validate().unwrap();
        let template = RunSpec::new(free, params, gains, 20);
        let other = RunSpec::new(Scenario::paper_obstacles(), params, gains, 20);
        let problem = Problem {
            template,
            others: vec![other],
            layout_seeds: vec![11, 12, 13],
            thresholds: Thresholds::default(),
            require_safe: false,
            objective: Objective::Mean,
            ordering: Ordering::None,
        };
        assert_eq!(problem.layouts(), 6);
        let runs: Vec<(String, u64)> =
            (0..6).map(|l| problem.spec(gains, l)).map(|s| (s.scenario.name.to_string(), s.seed)).collect();
        let named = |n: &str, seed| (n.to_owned(), seed);
        assert_eq!(
            runs,
            [
                named("paper-free", 11),
                named("paper-free", 12),
                named("paper-free", 13),
                named("paper-obstacles", 11),
                named("paper-obstacles", 12),
                named("paper-obstacles", 13)
            ]
        );
    }

    #[test]
    fn objectives_combine_the_layouts() {
        let f = [0.3, 0.1, 0.5, 0.2];
        assert_eq!(Objective::Mean.of(&f), 0.275);
        assert_eq!(Objective::Worst.of(&f), 0.5);
        // The worst quarter of four layouts is one layout; the worst half, two.
        assert_eq!(Objective::Cvar(0.25).of(&f), 0.5);
        assert_eq!(Objective::Cvar(0.5).of(&f), 0.4);
        assert_eq!(Objective::Cvar(1.0).of(&f), Objective::Mean.of(&f));
        assert_eq!(Objective::Mean.of(&[0.1, f64::INFINITY]), f64::INFINITY);
        assert_eq!("cvar:0.2".parse(), Ok(Objective::Cvar(0.2)));
        assert_eq!("worst".parse(), Ok(Objective::Worst));
        assert_eq!("cvar:0".parse::<Objective>(), Err(ObjectiveError::Alpha));
        assert_eq!("cvar:1.5".parse::<Objective>(), Err(ObjectiveError::Alpha));
        assert_eq!("median".parse::<Objective>(), Err(ObjectiveError::Unknown));
    }

    #[test]
    fn ordering_violation_grows_with_the_excess() {
        let ordered = [10.0, 5.0, 500.0, 500.0, 20.0, 10.0];
        let slightly = [25.0, 5.0, 500.0, 500.0, 20.0, 10.0];
        let badly = [80.0, 5.0, 500.0, 500.0, 20.0, 10.0];
        assert_eq!(ordering_violation(&ordered), 1.0);
        assert!(ordering_violation(&slightly) > 1.0);
        assert!(ordering_violation(&badly) > ordering_violation(&slightly));
    }
}
