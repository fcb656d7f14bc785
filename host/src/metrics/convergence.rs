//! The paper's acceptance test (section III, step 2; `docs/equations.md`,
//! rule G2): a run converges when at some iteration k < Kd the iteration
//! difference, the CoM distance to the target and the formation variance
//! are all within their thresholds; for robots with limits, the CoM
//! distance's threshold widened by the lead no robot could close (rule O6,
//! [`super::reach`]).

use super::reach::{Allowance, Reach};
use super::StepMetrics;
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

impl Thresholds {
    /// Whether step `m` meets all three, Theta2 widened by `allowance`
    /// (rule O6; 0 for the paper's test): e(k-1) <= Theta1,
    /// ||qbar(k) - q_t(k)|| <= Theta2 + allowance and Tcf(k) <= Theta3.
    pub fn met_by(&self, m: &StepMetrics, allowance: f64) -> bool {
        m.iteration_difference.is_some_and(|e| e <= self.iteration_difference)
            && m.com_error <= self.com_distance + allowance
            && m.formation_variance.is_some_and(|v| v <= self.formation_variance)
    }

    /// How far step `m` is from meeting all three, as the largest of
    /// e(k-1) / Theta1, ||qbar(k) - q_t(k)|| / (Theta2 + allowance) and
    /// Tcf(k) / Theta3 (at most 1 exactly when [`Thresholds::met_by`]
    /// holds; infinite where a measure is missing).
    pub fn excess(&self, m: &StepMetrics, allowance: f64) -> f64 {
        let ratio = |x: Option<f64>, bound: f64| x.map_or(f64::INFINITY, |x| x / bound);
        ratio(m.iteration_difference, self.iteration_difference)
            .max(ratio(Some(m.com_error), self.com_distance + allowance))
            .max(ratio(m.formation_variance, self.formation_variance))
    }
}

/// Watches a run's steps for the acceptance test.
#[derive(Clone, Debug)]
pub struct Convergence {
    thresholds: Thresholds,
    steps: u32,
    allowance: Allowance,
    met: bool,
    least_excess: f64,
}

impl Convergence {
    /// For a run of `steps` iterations (Kd) of robots of `reach`: steps
    /// k < Kd count, once a robot could be at its top speed or the target
    /// is within its reach (rule O6).
    pub fn new(thresholds: Thresholds, steps: u32, reach: Reach) -> Self {
        Self { thresholds, steps, allowance: Allowance::new(reach), met: false, least_excess: f64::INFINITY }
    }

    /// Looks at one step's measurements.
    pub fn observe(&mut self, m: &StepMetrics) {
        let (allowance, counts) = self.allowance.observe(m.t, &m.com, &m.target);
        if m.step < self.steps && counts {
            self.met |= self.thresholds.met_by(m, allowance);
            let excess = self.thresholds.excess(m, allowance);
            if excess < self.least_excess {
                self.least_excess = excess;
            }
        }
    }

    /// The tracking shortfall: how far the best step so far stayed from
    /// meeting all three thresholds (its [`Thresholds::excess`] minus 1;
    /// 0 once some step met them; infinite before any step had every measure).
    pub fn shortfall(&self) -> f64 {
        if self.met {
            0.0
        } else {
            (self.least_excess - 1.0).max(0.0)
        }
    }

    /// Whether some step so far met all three thresholds.
    pub fn converged(&self) -> bool {
        self.met
    }
}
