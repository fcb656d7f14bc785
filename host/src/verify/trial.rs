//! What one verification trial measures (rules V1 and V2 of `docs/equations.md`).

use crate::metrics::Summary;
use crate::sim::RunSpec;
use serde::{Deserialize, Serialize};

/// The step whose CoM error the paper's Fig. 2 reads (k = 180).
pub const COM_STEP: usize = 180;

/// One trial: a random start and disturbance stream from `seed`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// Trial number, from 0.
    pub trial: u32,
    /// Its seed: `flocktune simulate --seed` replays it.
    pub seed: u64,
    /// F of equation (7) (NaN if the run diverged).
    pub cost_f: f64,
    /// ||qbar - q_t|| at k = 180, if the run got there.
    pub com_error_180: Option<f64>,
    /// ||qbar - q_t|| at the last step.
    pub com_error_end: f64,
    /// Smallest distance between two robots' centres over the run (among
    /// pairs closer than r; none if no two robots ever were).
    pub min_separation: Option<f64>,
    /// Pairs that came closer than twice the robot radius, the start included.
    pub contacts: usize,
    /// Of those, pairs that started so.
    pub contacts_at_start: usize,
    /// Robots whose body entered an obstacle (clearance below the radius).
    pub obstacle_contacts: usize,
    /// Smallest clearance from a robot's centre to an obstacle surface
    /// (negative inside), if the scenario has obstacles.
    pub min_clearance: Option<f64>,
    /// How deep the deepest robot body went into an obstacle: radius minus
    /// the smallest clearance, 0 if none entered.
    pub deepest_penetration: f64,
    /// Components of the r-disk graph at the end (1: one connected flock).
    pub final_components: usize,
    /// Most components at any step.
    pub max_components: usize,
    /// Share of robot-steps with the command or speed at the robot's limit.
    pub saturated_fraction: f64,
    /// Share of robot-steps whose command the safety filter changed.
    #[serde(default)]
    pub safety_modified_fraction: f64,
    /// Commands for which the safety filter found no safe one (the robot braked).
    #[serde(default)]
    pub safety_infeasible: u64,
    /// Live robots at rest at the end while the target moved (rule M5).
    #[serde(default)]
    pub robots_at_rest: usize,
    /// Whether the run diverged.
    pub diverged: bool,
    /// With faults: what failed and the contacts attributed (rule F4).
    /// Always written (null without faults): an MPI job shares trials in
    /// postcard, which has no field names to skip by.
    #[serde(default)]
    pub faults: Option<crate::metrics::FaultSummary>,
}

impl TrialResult {
    /// The figures of trial `trial`, run as `spec`, from its summary.
    pub fn of(trial: u32, spec: &RunSpec, s: &Summary) -> Self {
        let radius = spec.robot_radius();
        let last = s.com_error.iter().rev().copied().find(|e| e.is_finite()).unwrap_or(f64::NAN);
        Self {
            trial,
            seed: spec.seed,
            cost_f: s.cost_f,
            com_error_180: s.com_error.get(COM_STEP).copied(),
            com_error_end: last,
            min_separation: s.min_pair_distance,
            contacts: s.collisions,
            contacts_at_start: s.collisions_at_start,
            obstacle_contacts: s.robots_hit_obstacles,
            min_clearance: s.min_obstacle_clearance,
            deepest_penetration: s.min_obstacle_clearance.map_or(0.0, |c| (radius - c).max(0.0)),
            final_components: s.final_components,
            max_components: s.max_components,
            saturated_fraction: s.saturated_fraction,
            safety_modified_fraction: s.safety_modified as f64
                / (s.agents as f64 * f64::from(s.steps.max(1))),
            safety_infeasible: s.safety_infeasible,
            robots_at_rest: s.robots_at_rest,
            diverged: s.diverged_at_step.is_some(),
            faults: s.faults,
        }
    }

    /// Whether some pair was in contact, some robot entered an obstacle,
    /// or the trial diverged (no evidence of safety).
    pub fn unsafe_trial(&self) -> bool {
        self.contacts > 0 || self.obstacle_contacts > 0 || self.diverged
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An MPI job gathers trials in postcard: every field is written, so
    /// a trial reads back as it was, with faults and without.
    #[test]
    fn a_trial_reads_back_from_postcard_with_and_without_faults() {
        let trial = TrialResult {
            trial: 3,
            seed: 99,
            cost_f: 0.25,
            com_error_180: Some(1.5),
            com_error_end: 0.5,
            min_separation: Some(1.1),
            contacts: 2,
            contacts_at_start: 0,
            obstacle_contacts: 1,
            min_clearance: None,
            deepest_penetration: 0.0,
            final_components: 1,
            max_components: 4,
            saturated_fraction: 0.1,
            safety_modified_fraction: 0.2,
            safety_infeasible: 7,
            robots_at_rest: 2,
            diverged: false,
            faults: None,
        };
        let faulty = TrialResult {
            faults: Some(crate::metrics::FaultSummary {
                robots_dead: 4,
                silent: true,
                robots_unfiltered: 0,
                contacts_with_live_robot: 1,
                contacts_with_unfiltered_robot: 0,
            }),
            ..trial.clone()
        };
        for t in [trial, faulty] {
            let bytes = postcard::to_allocvec(&[t.clone(), t.clone()]).unwrap();
            let back: [TrialResult; 2] = postcard::from_bytes(&bytes).unwrap();
            assert_eq!(back, [t.clone(), t]);
        }
    }
}
