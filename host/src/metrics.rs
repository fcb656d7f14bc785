//! What a run measures (SPEC section 5), step by step and over the run.

use crate::sim::{RunSpec, Simulation};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// Measurements of one step k (the state q(k), p(k)).
#[derive(Clone, Debug, Serialize)]
pub struct StepMetrics {
    /// Step k.
    pub step: u32,
    /// Time t = k dt.
    pub t: f64,
    /// Centre of mass qbar (equation 6).
    pub com: Vec<f64>,
    /// Target position q_t.
    pub target: Vec<f64>,
    /// Tracking error ||qbar - q_t||.
    pub com_error: f64,
    /// sum_i ||q_i - q_t||, the integrand of equation (7).
    pub target_distance_sum: f64,
    /// Smallest distance between two robots closer than r (`None`: no pair within r).
    pub min_pair_distance: Option<f64>,
    /// Pairs closer than twice the robot radius.
    pub colliding_pairs: usize,
    /// Smallest signed clearance of a robot to an obstacle surface (`None`: no obstacles).
    pub min_obstacle_clearance: Option<f64>,
    /// Edges |E| of the r-disk graph.
    pub edges: usize,
    /// Connected components of the r-disk graph.
    pub components: usize,
    /// Tcf: mean of (||q_i - q_j|| - mean edge length)^2 over E (`None`: no edges).
    pub formation_variance: Option<f64>,
    /// The paper's iteration difference e(k-1) that led to this step (`None` at k = 0).
    pub iteration_difference: Option<f64>,
    /// Neighbours dropped for buffer capacity, all robots, in the control step that led here.
    pub dropped_neighbours: u32,
    /// Obstacles dropped for buffer capacity, all robots, in the control step that led here.
    pub dropped_obstacles: u32,
}

/// Reusable scratch space for measuring a step in O(n + |E|).
pub struct Measurement {
    parent: Vec<u32>,
}

impl Measurement {
    /// Scratch space for `n` robots.
    pub fn new(n: usize) -> Self {
        Self { parent: Vec::with_capacity(n) }
    }

    fn find(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let grand = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = grand;
            i = grand;
        }
        i
    }
}

/// JSON writes non-finite numbers as `null`; read them back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// As [`nan_if_null`], for each element.
fn nans_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}

/// The summary of a run, as `simulate --json` prints it and `summary.json` holds it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Flock size n.
    pub agents: usize,
    /// Dimension m.
    pub dimension: usize,
    /// Iterations Kd requested.
    pub steps: u32,
    /// Controller period.
    pub dt: f64,
    /// Integrator name.
    pub integrator: String,
    /// Physics sub-steps per period (1 for the paper integrator).
    pub substeps: u32,
    /// Target term, `linear` or `bounded`.
    pub target_term: String,
    /// Seed of the random start.
    pub seed: u64,
    /// Gains (c1a, c2a, c1b, c2b, c1t, c2t).
    pub gains: flocktune_shared::Gains,
    /// Cost F of equation (7), trapezoid rule over k = 0..Kd.
    #[serde(deserialize_with = "nan_if_null")]
    pub cost_f: f64,
    /// ||qbar - q_t|| for k = 0..=steps.
    #[serde(deserialize_with = "nans_if_null")]
    pub com_error: Vec<f64>,
    /// Smallest distance between two robots over the run, among pairs closer than r.
    pub min_pair_distance: Option<f64>,
    /// Robot radius used for collisions.
    pub robot_radius: f64,
    /// Distinct pairs that came closer than twice the robot radius.
    pub collisions: usize,
    /// Of those, pairs that were not already that close at step 0: the
    /// collisions the controller caused (what `optimize --require-safe` rejects).
    pub collisions_after_start: usize,
    /// First step with a collision.
    pub first_collision_step: Option<u32>,
    /// Smallest signed clearance to any obstacle over the run (negative: inside).
    pub min_obstacle_clearance: Option<f64>,
    /// Smallest clearance per obstacle over the run, in scenario order.
    pub obstacle_clearances: Vec<f64>,
    /// Robots whose body touched or entered an obstacle (clearance below
    /// the robot radius) at some step.
    pub robots_hit_obstacles: usize,
    /// Components of the r-disk graph at the last step.
    pub final_components: usize,
    /// Most components at any step.
    pub max_components: usize,
    /// Tcf at the last step.
    pub final_formation_variance: Option<f64>,
    /// Neighbours dropped for buffer capacity, over the run.
    pub dropped_neighbours: u64,
    /// Obstacles dropped for buffer capacity, over the run.
    pub dropped_obstacles: u64,
    /// Controller outputs zeroed because of non-finite input or overflow.
    pub non_finite_controls: u64,
    /// Step at which some state became non-finite (the run stopped there).
    pub diverged_at_step: Option<u32>,
}

/// A finished run: summary, per-step metrics and (optionally) trajectories.
pub struct RunOutput {
    /// The summary.
    pub summary: Summary,
    /// One row per recorded step.
    pub steps: Vec<StepMetrics>,
    /// Per step, per robot: q then p (2 D values), if recorded.
    pub trajectories: Option<Vec<f64>>,
}

/// Collects measurements while a run goes.
pub struct Recorder {
    summary: Summary,
    steps: Vec<StepMetrics>,
    trajectories: Option<Vec<f64>>,
    collided: BTreeSet<(u32, u32)>,
    collided_at_start: BTreeSet<(u32, u32)>,
    hit_obstacle: Vec<bool>,
    collision_range: f64,
    range: f64,
}

impl Recorder {
    /// A recorder for `spec` in `dimension` dimensions.
    pub fn new(spec: &RunSpec, dimension: usize) -> Self {
        let substeps = match spec.integrator {
            crate::sim::Integrator::Symplectic { substeps } => substeps,
            crate::sim::Integrator::Paper => 1,
        };
        Self {
            summary: Summary {
                scenario: spec.scenario.name.as_str().to_owned(),
                agents: spec.agents,
                dimension,
                steps: spec.steps,
                dt: spec.dt,
                integrator: spec.integrator.name().to_owned(),
                substeps,
                target_term: match spec.target_term {
                    flocktune_firmware::TargetTerm::Linear => "linear",
                    flocktune_firmware::TargetTerm::Bounded => "bounded",
                }
                .to_owned(),
                seed: spec.seed,
                gains: *spec.gains.get(),
                cost_f: f64::NAN,
                com_error: Vec::with_capacity(spec.steps as usize + 1),
                min_pair_distance: None,
                robot_radius: spec.robot_radius,
                collisions: 0,
                collisions_after_start: 0,
                first_collision_step: None,
                min_obstacle_clearance: None,
                obstacle_clearances: vec![f64::INFINITY; spec.scenario.obstacles.len()],
                robots_hit_obstacles: 0,
                final_components: 0,
                max_components: 0,
                final_formation_variance: None,
                dropped_neighbours: 0,
                dropped_obstacles: 0,
                non_finite_controls: 0,
                diverged_at_step: None,
            },
            steps: Vec::with_capacity(spec.steps as usize + 1),
            trajectories: spec.record_trajectories.then(Vec::new),
            collided: BTreeSet::new(),
            collided_at_start: BTreeSet::new(),
            hit_obstacle: vec![false; spec.agents],
            collision_range: 2.0 * spec.robot_radius,
            range: f64::from(spec.params.get().r),
        }
    }

    /// Measures the simulation's current step.
    pub fn record<const D: usize>(&mut self, scratch: &mut Measurement, sim: &Simulation<D>, e: Option<f64>) {
        let q = sim.positions();
        let n = q.len();
        let (qt, _) = sim.target_state();
        let com = q.iter().sum::<crate::target::WorldVector<D>>() / n as f64;
        let target_distance_sum: f64 = q.iter().map(|x| (x - qt).norm()).sum();
        scratch.parent.clear();
        scratch.parent.extend(0..n as u32);
        let (mut edges, mut sum, mut sum2) = (0usize, 0.0f64, 0.0f64);
        let mut min_pair: Option<f64> = None;
        let mut colliding = 0usize;
        let step = sim.step_index();
        let mut components = n;
        sim.grid().for_each_pair_within(q, self.range, |i, j, dist| {
            edges += 1;
            sum += dist;
            sum2 += dist * dist;
            min_pair = Some(min_pair.map_or(dist, |m: f64| m.min(dist)));
            if dist < self.collision_range {
                colliding += 1;
                let pair = (i as u32, j as u32);
                self.collided.insert(pair);
                if step == 0 {
                    self.collided_at_start.insert(pair);
                }
            }
            let (a, b) = (scratch.find(i as u32), scratch.find(j as u32));
            if a != b {
                scratch.parent[a as usize] = b;
                components -= 1;
            }
        });
        let formation_variance = (edges > 0).then(|| {
            let mean = sum / edges as f64;
            (sum2 / edges as f64 - mean * mean).max(0.0)
        });
        let mut min_clearance: Option<f64> = None;
        for (k, ob) in sim.obstacles().iter().enumerate() {
            let mut c = f64::INFINITY;
            for (x, hit) in q.iter().zip(self.hit_obstacle.iter_mut()) {
                let clearance = ob.clearance(x);
                *hit |= clearance < self.summary.robot_radius;
                c = c.min(clearance);
            }
            self.summary.obstacle_clearances[k] = self.summary.obstacle_clearances[k].min(c);
            min_clearance = Some(min_clearance.map_or(c, |m| m.min(c)));
        }
        let s = &mut self.summary;
        s.com_error.push((com - qt).norm());
        if let Some(m) = min_pair {
            s.min_pair_distance = Some(s.min_pair_distance.map_or(m, |old| old.min(m)));
        }
        if colliding > 0 && s.first_collision_step.is_none() {
            s.first_collision_step = Some(step);
        }
        if let Some(c) = min_clearance {
            s.min_obstacle_clearance = Some(s.min_obstacle_clearance.map_or(c, |old| old.min(c)));
        }
        s.max_components = s.max_components.max(components);
        let dropped = if e.is_some() { sim.last_dropped() } else { (0, 0) };
        self.steps.push(StepMetrics {
            step,
            t: sim.time(),
            com: com.iter().copied().collect(),
            target: qt.iter().copied().collect(),
            com_error: (com - qt).norm(),
            target_distance_sum,
            min_pair_distance: min_pair,
            colliding_pairs: colliding,
            min_obstacle_clearance: min_clearance,
            edges,
            components,
            formation_variance,
            iteration_difference: e,
            dropped_neighbours: dropped.0,
            dropped_obstacles: dropped.1,
        });
        if let Some(traj) = &mut self.trajectories {
            for (x, v) in q.iter().zip(sim.velocities()) {
                traj.extend(x.iter().chain(v.iter()));
            }
        }
    }

    /// Notes that the state became non-finite at `step`.
    pub fn diverged(&mut self, step: u32) {
        self.summary.diverged_at_step = Some(step);
    }

    /// Closes the run: computes F and the run-wide figures.
    pub fn finish<const D: usize>(mut self, sim: &Simulation<D>) -> RunOutput {
        let s = &mut self.summary;
        s.cost_f = cost_f(&self.steps.iter().map(|m| m.target_distance_sum).collect::<Vec<_>>(), s.dt);
        s.collisions = self.collided.len();
        s.collisions_after_start = self.collided.difference(&self.collided_at_start).count();
        s.robots_hit_obstacles = self.hit_obstacle.iter().filter(|h| **h).count();
        if let Some(last) = self.steps.last() {
            s.final_components = last.components;
            s.final_formation_variance = last.formation_variance;
        }
        (s.dropped_neighbours, s.dropped_obstacles) = sim.total_dropped();
        s.non_finite_controls = sim.non_finite_controls();
        RunOutput { summary: self.summary, steps: self.steps, trajectories: self.trajectories }
    }
}

/// Cost F of equation (7): the integral of sum_i ||q_i - q_t|| over the run
/// by the trapezoid rule on the iterations, over T times its value at t = 0.
///
/// `distance_sums[k]` is sum_i ||q_i(k) - q_t(k)||; T = dt (len - 1).
///
/// ```
/// // A flock whose total distance falls linearly from 10 to 0 has F = 1/2.
/// let sums: Vec<f64> = (0..=10).map(|k| 10.0 - k as f64).collect();
/// assert!((flocktune::metrics::cost_f(&sums, 0.1) - 0.5).abs() < 1e-12);
/// ```
pub fn cost_f(distance_sums: &[f64], dt: f64) -> f64 {
    let Some((&first, _)) = distance_sums.split_first() else { return f64::NAN };
    if distance_sums.len() < 2 {
        return f64::NAN;
    }
    let integral: f64 = distance_sums.windows(2).map(|w| 0.5 * dt * (w[0] + w[1])).sum();
    let total_time = dt * (distance_sums.len() - 1) as f64;
    integral / (total_time * first)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cost_of_a_constant_distance_is_one() {
        assert_eq!(cost_f(&[3.0, 3.0, 3.0], 0.5), 1.0);
        assert!(cost_f(&[3.0], 0.5).is_nan());
    }
}
