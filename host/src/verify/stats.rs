//! What a verification's trials add up to: shares of unsafe trials,
//! percentiles of each figure, the worst trials, and the certificate.

use super::trial::TrialResult;
use flocktune_shared::risk::RiskBound;
use serde::{Deserialize, Serialize};

/// Percentiles of one figure over the trials where it is defined.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Trials with a value.
    pub count: usize,
    /// Smallest.
    pub min: f64,
    /// 5th percentile.
    pub p5: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

impl Percentiles {
    /// Of the finite values (nearest-rank percentiles); `None` if there are none.
    pub fn of(values: impl Iterator<Item = f64>) -> Option<Self> {
        let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let rank = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some(Self {
            count: v.len(),
            min: v[0],
            p5: rank(0.05),
            p50: rank(0.5),
            p95: rank(0.95),
            max: v[v.len() - 1],
        })
    }
}

/// [`RiskBound::of`] for counts of any size (beyond u32's, no bound).
fn bound_of(trials: usize, failed: usize) -> Option<RiskBound> {
    RiskBound::of(u32::try_from(trials).ok()?, u32::try_from(failed).ok()?)
}

/// The verification's summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VerifySummary {
    /// Trials run.
    pub trials: usize,
    /// Trials with some pair of robots in contact (the start included).
    pub trials_with_contacts: usize,
    /// Trials in which some pair that did not start in contact came into contact.
    pub trials_with_contacts_after_start: usize,
    /// Trials in which some robot entered an obstacle.
    pub trials_with_obstacle_entries: usize,
    /// Trials that diverged.
    pub trials_diverged: usize,
    /// Trials with a contact, an obstacle entry or a divergence.
    #[serde(default)]
    pub trials_failed: usize,
    /// The 95 % upper bound on the per-run probability of a failed trial
    /// (rule V4), or none for no trials.
    #[serde(default)]
    pub risk_bound: Option<f64>,
    /// With faults: trials with a contact a live robot was in, and trials
    /// with a contact a robot running no filter was in (rule F4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trials_with_live_contacts: Option<usize>,
    /// See `trials_with_live_contacts`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trials_with_unfiltered_contacts: Option<usize>,
    /// Trials that ended as one connected flock.
    pub trials_connected_at_end: usize,
    /// Trials that ended with a live robot at rest while the target moved (rule M5).
    #[serde(default)]
    pub trials_with_robots_at_rest: usize,
    /// F.
    pub cost_f: Option<Percentiles>,
    /// CoM error at k = 180.
    pub com_error_180: Option<Percentiles>,
    /// CoM error at the end.
    pub com_error_end: Option<Percentiles>,
    /// Smallest pair distance.
    pub min_separation: Option<Percentiles>,
    /// Contacts per trial.
    pub contacts: Option<Percentiles>,
    /// Smallest obstacle clearance.
    pub min_clearance: Option<Percentiles>,
    /// Deepest penetration.
    pub deepest_penetration: Option<Percentiles>,
    /// Time spent saturated.
    pub saturated_fraction: Option<Percentiles>,
    /// The worst trials, worst first: smallest separation, then most
    /// contacts, then deepest penetration.
    pub worst: Vec<u32>,
}

impl VerifySummary {
    /// Whether the trials, at least one, were all free of contacts and
    /// obstacle entries, and none diverged: what a certificate made from
    /// them says (`flocktune_shared::Certificate::is_safe`; a diverged
    /// trial makes no certificate at all).
    pub fn is_safe(&self) -> bool {
        self.trials > 0
            && self.trials_with_contacts == 0
            && self.trials_with_obstacle_entries == 0
            && self.trials_diverged == 0
    }

    /// The 95 % upper bound on a run's risk of a contact, obstacle entry or
    /// divergence (rule V4).
    pub fn risk(&self) -> Option<RiskBound> {
        bound_of(self.trials, self.trials_failed)
    }

    /// The summary of `results` (in trial order), listing the `worst` worst trials.
    pub fn of(results: &[TrialResult], worst: usize) -> Self {
        let p = |f: fn(&TrialResult) -> Option<f64>| Percentiles::of(results.iter().filter_map(f));
        let mut order: Vec<&TrialResult> = results.iter().collect();
        order.sort_by(|a, b| {
            let sep = |t: &TrialResult| t.min_separation.unwrap_or(f64::INFINITY);
            sep(a)
                .total_cmp(&sep(b))
                .then(b.contacts.cmp(&a.contacts))
                .then(b.deepest_penetration.total_cmp(&a.deepest_penetration))
                .then(a.trial.cmp(&b.trial))
        });
        let failed =
            results.iter().filter(|t| t.contacts > 0 || t.obstacle_contacts > 0 || t.diverged).count();
        let with_faults = results.iter().any(|t| t.faults.is_some());
        let count_faults = |f: fn(&crate::metrics::FaultSummary) -> usize| {
            with_faults
                .then(|| results.iter().filter(|t| t.faults.as_ref().is_some_and(|s| f(s) > 0)).count())
        };
        Self {
            trials_with_live_contacts: count_faults(|s| s.contacts_with_live_robot),
            trials_with_unfiltered_contacts: count_faults(|s| s.contacts_with_unfiltered_robot),
            trials_failed: failed,
            risk_bound: bound_of(results.len(), failed).map(RiskBound::probability),
            trials: results.len(),
            trials_with_contacts: results.iter().filter(|t| t.contacts > 0).count(),
            trials_with_contacts_after_start: results
                .iter()
                .filter(|t| t.contacts > t.contacts_at_start)
                .count(),
            trials_with_obstacle_entries: results.iter().filter(|t| t.obstacle_contacts > 0).count(),
            trials_diverged: results.iter().filter(|t| t.diverged).count(),
            trials_connected_at_end: results.iter().filter(|t| t.final_components == 1).count(),
            trials_with_robots_at_rest: results.iter().filter(|t| t.robots_at_rest > 0).count(),
            cost_f: p(|t| Some(t.cost_f)),
            com_error_180: p(|t| t.com_error_180),
            com_error_end: p(|t| Some(t.com_error_end)),
            min_separation: p(|t| t.min_separation),
            contacts: p(|t| Some(t.contacts as f64)),
            min_clearance: p(|t| t.min_clearance),
            deepest_penetration: p(|t| Some(t.deepest_penetration)),
            saturated_fraction: p(|t| Some(t.saturated_fraction)),
            worst: order.iter().take(worst).map(|t| t.trial).collect(),
        }
    }

    /// The smallest distance between two robots' centres over `results`,
    /// as a certificate records it: no pair within r in any trial (the
    /// flock never closed in) is not claimed as 0, the sensing range being
    /// a lower bound on the separation, but as `f32::MAX`.
    pub fn worst_separation(results: &[TrialResult]) -> f32 {
        (results.iter().filter_map(|t| t.min_separation).fold(f64::INFINITY, f64::min) as f32).min(f32::MAX)
    }

    /// The smallest obstacle clearance over `results`, if any trial had obstacles.
    pub fn worst_clearance(results: &[TrialResult]) -> Option<f32> {
        results.iter().filter_map(|t| t.min_clearance).reduce(f64::min).map(|c| c as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let p = Percentiles::of((1..=100).map(f64::from).chain([f64::NAN])).unwrap();
        assert_eq!((p.count, p.min, p.p5, p.p50, p.p95, p.max), (100, 1.0, 5.0, 50.0, 95.0, 100.0));
        let one = Percentiles::of([3.0].into_iter()).unwrap();
        assert_eq!((one.min, one.p5, one.p50, one.max), (3.0, 3.0, 3.0, 3.0));
        assert!(Percentiles::of([f64::NAN].into_iter()).is_none());
    }
}
