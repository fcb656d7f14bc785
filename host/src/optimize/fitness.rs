//! The fitness of a genetic string: F (equation 7) over seeded layouts,
//! with the paper's acceptance conditions (rule G2 of `docs/equations.md`).

use super::operators::GeneticString;
use crate::metrics::{Convergence, Summary, Thresholds};
use crate::run::{run_observed, RunError};
use crate::sim::{NoRemote, RunSpec, SpecError};
use flocktune_shared::{Gains, ValidGains};
use serde::{Deserialize, Serialize};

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
    /// Mean of F over the layouts (what strings are ranked by).
    pub mean: f64,
    /// Largest F over the layouts.
    pub worst: f64,
    /// Accepted, or the first reason for rejection.
    pub verdict: Verdict,
}

/// What every evaluation shares: the run template and the layouts.
#[derive(Clone, Debug)]
pub struct Problem {
    /// Scenario, flock size, steps, dt, integrator, ...; gains and start are replaced.
    pub template: RunSpec,
    /// The seeds of the random start layouts, one per layout: each run
    /// draws its start from its seed (`sim::layout::random_layout`), so no
    /// layout is kept in memory between runs.
    pub layout_seeds: Vec<u64>,
    /// The acceptance thresholds.
    pub thresholds: Thresholds,
    /// Reject strings whose runs put robots in contact or touch an obstacle.
    pub require_safe: bool,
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

impl Problem {
    /// The verdict and F of one string on one layout.
    pub fn run_one(&self, string: &GeneticString, layout: usize) -> Result<(Verdict, f64), SpecError> {
        let candidate = Gains::from_array(*string);
        let Ok(gains) = candidate.validate() else {
            return Ok((Verdict::InvalidGains, f64::INFINITY));
        };
        if !candidate.is_paper_ordered() {
            return Ok((Verdict::InvalidGains, f64::INFINITY));
        }
        let spec = self.spec(gains, layout);
        let mut convergence = Convergence::new(self.thresholds, spec.steps);
        let s = match run_observed(&spec, &mut NoRemote, &mut convergence) {
            Ok(s) => s,
            Err(RunError::Spec(e)) => return Err(e),
            Err(RunError::Observer(never)) => match never {},
        };
        Ok((verdict(&s, convergence.converged(), self.require_safe), s.cost_f))
    }

    /// The template run with `gains` from start layout `layout`: the run
    /// [`Problem::run_one`] scores for that layout.
    pub fn spec(&self, gains: ValidGains, layout: usize) -> RunSpec {
        let seed = self.layout_seeds.get(layout).copied().unwrap_or(self.template.seed);
        RunSpec { gains, seed, initial_positions: None, ..self.template.clone() }
    }

    /// Combines the per-layout results of one string (in layout order).
    pub fn combine(results: &[(Verdict, f64)]) -> Evaluation {
        let verdict =
            results.iter().map(|r| r.0).find(|v| *v != Verdict::Accepted).unwrap_or(Verdict::Accepted);
        let mean = results.iter().map(|r| r.1).sum::<f64>() / results.len() as f64;
        let worst = results.iter().map(|r| r.1).fold(f64::NEG_INFINITY, f64::max);
        Evaluation { mean, worst, verdict }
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
            layout_seeds: vec![],
            thresholds: Thresholds::default(),
            require_safe: false,
        };
        assert_eq!(problem.run_one(&gains.to_array(), 0), Err(SpecError::NoSteps));
        // Gains the validation refuses are a verdict on the string.
        let bad = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        assert_eq!(problem.run_one(&bad, 0), Ok((Verdict::InvalidGains, f64::INFINITY)));
    }
}
