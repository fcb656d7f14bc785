//! The fitness of a genetic string: F (equation 7) over seeded layouts,
//! with the paper's acceptance conditions (SPEC section 6, step 2).

use super::operators::GeneticString;
use crate::metrics::RunOutput;
use crate::sim::{run, RunSpec, SpecError};
use flocktune_shared::Gains;
use serde::{Deserialize, Serialize};

/// The acceptance thresholds Theta1..Theta3.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// Theta1: bound on the iteration difference e(k).
    pub iteration_difference: f64,
    /// Theta2: bound on the CoM distance ||qbar - q_t||.
    pub com_distance: f64,
    /// Theta3: bound on the formation variance Tcf.
    pub formation_variance: f64,
}

impl Default for Thresholds {
    /// Theta1 = 0.01, Theta2 = 2.0, Theta3 = 4.0: met by every Table I row
    /// on `paper-free` well before iteration 400 (e(k) about 0.004,
    /// ||qbar - q_t|| below 2 after about 170 iterations, Tcf about 3).
    fn default() -> Self {
        Self { iteration_difference: 0.01, com_distance: 2.0, formation_variance: 4.0 }
    }
}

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
    /// With `--require-safe`: on some layout two robots collided that were
    /// not already that close in the random start.
    Collision,
    /// With `--require-safe`: on some layout a robot touched an obstacle.
    Obstacle,
    /// The gains failed validation (e.g. a child on the ordering boundary).
    InvalidGains,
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
    /// Start positions, one set per layout.
    pub layouts: Vec<Vec<Vec<f64>>>,
    /// The acceptance thresholds.
    pub thresholds: Thresholds,
    /// Reject strings whose runs collide or touch an obstacle.
    pub require_safe: bool,
}

/// The paper's acceptance test on one run: some iteration k < Kd with
/// e(k-1) <= Theta1, ||qbar(k) - q_t(k)|| <= Theta2 and Tcf(k) <= Theta3.
pub fn converged(out: &RunOutput, t: &Thresholds) -> bool {
    let kd = out.summary.steps;
    out.steps.iter().take_while(|m| m.step < kd).any(|m| {
        m.iteration_difference.is_some_and(|e| e <= t.iteration_difference)
            && m.com_error <= t.com_distance
            && m.formation_variance.is_some_and(|v| v <= t.formation_variance)
    })
}

impl Problem {
    /// The verdict and F of one string on one layout.
    pub fn run_one(&self, string: &GeneticString, layout: usize) -> (Verdict, f64) {
        let Ok(gains) = Gains::from_array(*string).validate() else {
            return (Verdict::InvalidGains, f64::INFINITY);
        };
        let Ok(out) = run(&self.spec(gains, layout, false)) else {
            return (Verdict::InvalidGains, f64::INFINITY);
        };
        let s = &out.summary;
        let verdict = if s.diverged_at_step.is_some() || !s.cost_f.is_finite() {
            Verdict::Diverged
        } else if !converged(&out, &self.thresholds) {
            Verdict::NotConverged
        } else if self.require_safe && s.collisions_after_start > 0 {
            Verdict::Collision
        } else if self.require_safe && s.robots_hit_obstacles > 0 {
            Verdict::Obstacle
        } else {
            Verdict::Accepted
        };
        (verdict, s.cost_f)
    }

    /// The run of `gains` on start layout `layout` with every robot's state
    /// recorded: the run [`Problem::run_one`] scored for that layout.
    pub fn replay(&self, gains: flocktune_shared::ValidGains, layout: usize) -> Result<RunOutput, SpecError> {
        run(&self.spec(gains, layout, true))
    }

    /// The template run with `gains` from start layout `layout`.
    fn spec(&self, gains: flocktune_shared::ValidGains, layout: usize, record_trajectories: bool) -> RunSpec {
        RunSpec {
            gains,
            initial_positions: self.layouts.get(layout).cloned(),
            record_trajectories,
            ..self.template.clone()
        }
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
