//! Measuring a run step by step: each step's [`StepMetrics`], and the
//! run-wide figures of its [`Summary`].

use super::cost::CostIntegral;
use super::{FaultSummary, StepMetrics, Summary, Warning};
use crate::limits::MAX_TRACKED_CONTACTS;
use crate::sim::faults::Fate;
use crate::sim::target::WorldVector;
use crate::sim::{RunSpec, Simulation};
use std::collections::HashSet;
use std::sync::atomic::{AtomicU32, Ordering};

/// The components of the r-disk graph: a union-find forest that many
/// threads join at once (lock-free; a root is linked under a smaller index
/// by compare-and-swap, so no cycle can form). Which root a component ends
/// with depends on the threads' timing; how many components there are
/// does not.
struct Components {
    parent: Vec<AtomicU32>,
}

impl Components {
    /// A forest for `n` robots, `reset` before use.
    fn new(n: usize) -> Self {
        Self { parent: Vec::with_capacity(n) }
    }

    /// Every robot its own component.
    fn reset(&mut self, n: usize) {
        self.parent.truncate(n);
        for (i, p) in self.parent.iter_mut().enumerate() {
            *p.get_mut() = i as u32;
        }
        let len = self.parent.len();
        self.parent.extend((len..n).map(|i| AtomicU32::new(i as u32)));
    }

    /// The root of `i`'s tree, halving the path on the way.
    fn find(&self, mut i: u32) -> u32 {
        loop {
            let p = self.parent[i as usize].load(Ordering::Acquire);
            if p == i {
                return i;
            }
            let grand = self.parent[p as usize].load(Ordering::Acquire);
            if grand == p {
                return p;
            }
            // Another thread may have moved i meanwhile; then this changes nothing.
            let _ = self.parent[i as usize].compare_exchange(p, grand, Ordering::AcqRel, Ordering::Relaxed);
            i = grand;
        }
    }

    /// Joins the components of `i` and `j`; whether they were apart (over
    /// all threads, exactly one join of two components returns true).
    fn union(&self, i: u32, j: u32) -> bool {
        loop {
            let (a, b) = (self.find(i), self.find(j));
            if a == b {
                return false;
            }
            let (child, root) = (a.max(b), a.min(b));
            let linked = self.parent[child as usize].compare_exchange(
                child,
                root,
                Ordering::AcqRel,
                Ordering::Relaxed,
            );
            if linked.is_ok() {
                return true;
            }
        }
    }
}

/// One block's share of a step's pair scan (see [`crate::sim::grid::Grid::fold_pairs_within`]).
#[derive(Debug, Default)]
struct BlockPairs {
    edges: usize,
    sum: f64,
    sum2: f64,
    min: Option<f64>,
    /// Pairs of slots in contact, in scan order.
    contacts: Vec<(u32, u32)>,
    /// Joins of two components.
    joins: usize,
}

impl BlockPairs {
    /// Empty, keeping the room its contacts took.
    fn start(&mut self) {
        let mut contacts = core::mem::take(&mut self.contacts);
        contacts.clear();
        *self = Self { contacts, ..Self::default() };
    }
}

/// What the pair scan of one step finds over the r-disk graph.
struct Pairs {
    edges: usize,
    sum: f64,
    sum2: f64,
    min: Option<f64>,
    colliding: usize,
    components: usize,
}

impl Pairs {
    /// Tcf (rule M1): the variance of the edge lengths.
    fn formation_variance(&self) -> Option<f64> {
        (self.edges > 0).then(|| {
            let mean = self.sum / self.edges as f64;
            (self.sum2 / self.edges as f64 - mean * mean).max(0.0)
        })
    }
}

/// Collects measurements while a run goes.
pub struct Recorder {
    summary: Summary,
    cost: CostIntegral,
    components: Components,
    /// The pair scan of the step being measured, by block of slots.
    blocks: Vec<BlockPairs>,
    /// Distinct pairs in contact so far (i << 32 | j), at most MAX_TRACKED_CONTACTS.
    collided: HashSet<u64>,
    collided_at_start: HashSet<u64>,
    /// Whether a pair in contact was not tracked for lack of room.
    contacts_truncated: bool,
    /// Of the pairs in contact, those with a live robot at a step of
    /// contact, and those with a robot running no filter (rule F4).
    collided_live: HashSet<u64>,
    collided_unfiltered: HashSet<u64>,
    hit_obstacle: Vec<bool>,
    collision_range: f64,
    range: f64,
    /// The step the window of rule M5 opens at, and the robots' and the
    /// target's positions then (flat, `dimension` per robot).
    rest_from: u32,
    rest_start: Option<(Vec<f64>, Vec<f64>)>,
    last: Option<StepMetrics>,
}

impl Recorder {
    /// A recorder for `spec` in `dimension` dimensions.
    pub fn new(spec: &RunSpec, dimension: usize) -> Self {
        Self {
            summary: Summary {
                scenario: spec.scenario.name.as_str().to_owned(),
                agents: spec.agents,
                dimension,
                steps: spec.steps,
                dt: spec.dt,
                integrator: spec.integrator.kind(),
                substeps: spec.integrator.substeps(),
                target_term: spec.target_term,
                seed: spec.seed,
                gains: *spec.gains.get(),
                cost_f: f64::NAN,
                com_error: Vec::with_capacity(spec.steps as usize + 1),
                min_pair_distance: None,
                robot_radius: spec.robot_radius(),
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
                collisions_at_start: 0,
                robots_started_in_obstacles: 0,
                robot: *spec.robot.get(),
                disturbance: spec.disturbance,
                saturated_steps: 0,
                saturated_fraction: 0.0,
                safety: spec.safety,
                safety_barriers: spec.safety.map(|_| spec.barriers),
                safety_cooperation: spec.world().map(|w| w.cooperation),
                safety_sight: spec.world().and_then(|w| w.sight),
                safety_modified: 0,
                safety_infeasible: 0,
                robots_at_rest: 0,
                // Known before the run: the target outruns these robots (rule O6).
                warnings: super::Reach::of(spec)
                    .outrun_by(spec)
                    .map(|(target, robot)| Warning::TargetOutruns { target, robot })
                    .into_iter()
                    .collect(),
                faults: None,
            },
            cost: CostIntegral::new(spec.dt),
            components: Components::new(spec.agents),
            blocks: Vec::new(),
            collided: HashSet::new(),
            collided_at_start: HashSet::new(),
            contacts_truncated: false,
            collided_live: HashSet::new(),
            collided_unfiltered: HashSet::new(),
            hit_obstacle: vec![false; spec.agents],
            collision_range: super::contact_distance(spec.robot_radius()),
            range: f64::from(spec.params.get().r),
            rest_from: spec.steps - (spec.steps / AT_REST_WINDOW).max(1).min(spec.steps),
            rest_start: None,
            last: None,
        }
    }

    /// Measures the simulation's current step; `e` is the iteration
    /// difference of the step that led here (`None` at the start).
    pub fn record<const D: usize>(&mut self, sim: &Simulation<D>, e: Option<f64>) -> &StepMetrics {
        let q = sim.positions();
        let n = q.len();
        let (qt, _) = sim.target_state();
        let com = q.iter().sum::<WorldVector<D>>() / n as f64;
        let target_distance_sum: f64 = q.iter().map(|x| (x - qt).norm()).sum();
        let pairs = self.scan_pairs(sim);
        let min_clearance = self.scan_obstacles(sim);
        let step = sim.step_index();
        let com_error = (com - qt).norm();
        self.cost.add(target_distance_sum);
        self.update_summary(step, com_error, &pairs, min_clearance);
        if step == self.rest_from {
            self.rest_start =
                Some((q.iter().flat_map(|x| x.iter().copied()).collect(), qt.iter().copied().collect()));
        }
        let dropped = if e.is_some() { sim.last_dropped() } else { (0, 0) };
        self.last.insert(StepMetrics {
            step,
            t: sim.time(),
            com: com.iter().copied().collect(),
            target: qt.iter().copied().collect(),
            com_error,
            target_distance_sum,
            min_pair_distance: pairs.min,
            colliding_pairs: pairs.colliding,
            min_obstacle_clearance: min_clearance,
            edges: pairs.edges,
            components: pairs.components,
            formation_variance: pairs.formation_variance(),
            iteration_difference: e,
            dropped_neighbours: dropped.0,
            dropped_obstacles: dropped.1,
        })
    }

    /// Edges, distances, contacts and components of the r-disk graph.
    ///
    /// Blocks of slots are scanned in parallel; their sums are then added
    /// in block order and their contacts tracked in scan order, so the
    /// result does not depend on the thread count.
    fn scan_pairs<const D: usize>(&mut self, sim: &Simulation<D>) -> Pairs {
        let q = sim.positions();
        let step = sim.step_index();
        self.components.reset(q.len());
        let (components, collision_range) = (&self.components, self.collision_range);
        let used =
            sim.grid().fold_pairs_within(self.range, &mut self.blocks, BlockPairs::start, |b, k, l, dist| {
                b.edges += 1;
                b.sum += dist;
                b.sum2 += dist * dist;
                b.min = Some(b.min.map_or(dist, |m: f64| m.min(dist)));
                if dist < collision_range {
                    b.contacts.push((k as u32, l as u32));
                }
                // Components over slots: neighbouring robots, neighbouring memory.
                b.joins += usize::from(components.union(k as u32, l as u32));
            });
        let mut p = Pairs { edges: 0, sum: 0.0, sum2: 0.0, min: None, colliding: 0, components: q.len() };
        let order = sim.grid().order();
        let fates = sim.fates();
        for b in &self.blocks[..used] {
            p.edges += b.edges;
            p.sum += b.sum;
            p.sum2 += b.sum2;
            p.min = match (p.min, b.min) {
                (Some(m), Some(x)) => Some(m.min(x)),
                (m, x) => m.or(x),
            };
            p.components -= b.joins;
            p.colliding += b.contacts.len();
            for &(k, l) in &b.contacts {
                let (i, j) = (order[k as usize], order[l as usize]);
                let pair = u64::from(i.min(j)) << 32 | u64::from(i.max(j));
                if self.collided.len() < MAX_TRACKED_CONTACTS || self.collided.contains(&pair) {
                    self.collided.insert(pair);
                    if step == 0 {
                        self.collided_at_start.insert(pair);
                    }
                    if let (Some(a), Some(b)) = (fates.get(i as usize), fates.get(j as usize)) {
                        if !(a.dead_at(step) && b.dead_at(step)) {
                            self.collided_live.insert(pair);
                        }
                        if *a == Fate::Unfiltered || *b == Fate::Unfiltered {
                            self.collided_unfiltered.insert(pair);
                        }
                    }
                } else {
                    self.contacts_truncated = true;
                }
            }
        }
        p
    }

    /// The smallest clearance to any obstacle (`None` without obstacles);
    /// marks robots whose body touches one.
    fn scan_obstacles<const D: usize>(&mut self, sim: &Simulation<D>) -> Option<f64> {
        let q = sim.positions();
        let radius = self.summary.robot_radius;
        let mut min_clearance: Option<f64> = None;
        let mut started_inside = 0;
        for (k, ob) in sim.obstacles().iter().enumerate() {
            let mut c = f64::INFINITY;
            for (x, hit) in q.iter().zip(self.hit_obstacle.iter_mut()) {
                let clearance = ob.clearance(x);
                *hit |= super::touches_obstacle(clearance, radius);
                c = c.min(clearance);
            }
            self.summary.obstacle_clearances[k] = self.summary.obstacle_clearances[k].min(c);
            min_clearance = Some(min_clearance.map_or(c, |m| m.min(c)));
        }
        if sim.step_index() == 0 {
            started_inside = self.hit_obstacle.iter().filter(|h| **h).count();
        }
        self.summary.robots_started_in_obstacles += started_inside;
        min_clearance
    }

    fn update_summary(&mut self, step: u32, com_error: f64, pairs: &Pairs, min_clearance: Option<f64>) {
        let s = &mut self.summary;
        s.com_error.push(com_error);
        if let Some(m) = pairs.min {
            s.min_pair_distance = Some(s.min_pair_distance.map_or(m, |old| old.min(m)));
        }
        if pairs.colliding > 0 && s.first_collision_step.is_none() {
            s.first_collision_step = Some(step);
        }
        if let Some(c) = min_clearance {
            s.min_obstacle_clearance = Some(s.min_obstacle_clearance.map_or(c, |old| old.min(c)));
        }
        s.max_components = s.max_components.max(pairs.components);
    }

    /// The measurements of the last recorded step.
    pub fn last(&self) -> Option<&StepMetrics> {
        self.last.as_ref()
    }

    /// Notes that the state became non-finite at `step`.
    pub fn diverged(&mut self, step: u32) {
        self.summary.diverged_at_step = Some(step);
    }

    /// Closes the run: computes F, the run-wide figures and the warnings.
    pub fn finish<const D: usize>(mut self, sim: &Simulation<D>) -> Summary {
        let s = &mut self.summary;
        s.cost_f = self.cost.value();
        s.collisions = self.collided.len();
        s.collisions_after_start = self.collided.difference(&self.collided_at_start).count();
        s.collisions_at_start = self.collided_at_start.len();
        s.robots_hit_obstacles = self.hit_obstacle.iter().filter(|h| **h).count();
        if let Some(last) = &self.last {
            s.final_components = last.components;
            s.final_formation_variance = last.formation_variance;
        }
        (s.dropped_neighbours, s.dropped_obstacles) = sim.total_dropped();
        s.non_finite_controls = sim.zeroed_controls();
        let controls = s.agents as u64 * u64::from(sim.step_index().max(1));
        s.saturated_steps = sim.saturated_steps();
        (s.safety_modified, s.safety_infeasible) = sim.filtered_commands();
        s.saturated_fraction = s.saturated_steps as f64 / controls as f64;
        s.robots_at_rest = self.rest_start.as_ref().map_or(0, |(q, qt)| robots_at_rest(sim, q, qt));
        let known = std::mem::take(&mut s.warnings);
        s.warnings = warnings(s, controls);
        s.warnings.extend(known);
        if let Some(why) = self.cost.gap() {
            s.warnings.push(Warning::CostUndefined { why });
        }
        if self.contacts_truncated {
            s.warnings.push(Warning::ContactsTruncated { tracked: MAX_TRACKED_CONTACTS });
        }
        let fates = sim.fates();
        if !fates.is_empty() {
            s.faults = Some(FaultSummary {
                robots_dead: fates.iter().filter(|f| f.dead_at(sim.step_index())).count(),
                silent: sim.dead_are_silent(),
                robots_unfiltered: fates.iter().filter(|f| **f == Fate::Unfiltered).count(),
                contacts_with_live_robot: self.collided_live.len(),
                contacts_with_unfiltered_robot: self.collided_unfiltered.len(),
            });
        }
        self.summary
    }
}

/// A robot is at rest when it moved less than this share of the target's
/// displacement over the run's last steps (rule M5): a flock tracking the
/// target keeps up with it.
pub const AT_REST_SHARE: f64 = 0.05;

/// The window of rule M5: the last 1 / `AT_REST_WINDOW` of the run's
/// steps (at least one), long enough that a robot slowing for a moment
/// within the lattice is not counted.
pub const AT_REST_WINDOW: u32 = 10;

/// The live robots of `sim` that moved less than [`AT_REST_SHARE`] of the
/// target's displacement since the window opened with the robots at `q`
/// and the target at `qt` (rule M5); none where the target did not move.
fn robots_at_rest<const D: usize>(sim: &Simulation<D>, q: &[f64], qt: &[f64]) -> usize {
    let gap = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    let target_moved = gap(sim.target_state().0.as_slice(), qt);
    if target_moved.is_nan() || target_moved <= 0.0 {
        return 0;
    }
    let (fates, k) = (sim.fates(), sim.step_index());
    sim.positions()
        .iter()
        .zip(q.chunks_exact(D))
        .enumerate()
        .filter(|(i, (now, then))| {
            !fates.get(*i).is_some_and(|f| f.dead_at(k))
                && gap(now.as_slice(), then) < AT_REST_SHARE * target_moved
        })
        .count()
}

/// The warnings a finished summary calls for.
fn warnings(s: &Summary, controls: u64) -> Vec<Warning> {
    let mut w = Vec::new();
    if let Some(step) = s.diverged_at_step {
        w.push(Warning::Diverged { step });
    }
    if s.non_finite_controls > 0 {
        w.push(Warning::ControlsZeroed { count: s.non_finite_controls, of: controls });
    }
    if s.dropped_neighbours > 0 {
        w.push(Warning::DroppedNeighbours { count: s.dropped_neighbours });
    }
    if s.dropped_obstacles > 0 {
        w.push(Warning::DroppedObstacles { count: s.dropped_obstacles });
    }
    if s.collisions_at_start > 0 {
        w.push(Warning::StartedInContact { pairs: s.collisions_at_start });
    }
    if s.robots_started_in_obstacles > 0 {
        w.push(Warning::StartedInObstacles { robots: s.robots_started_in_obstacles });
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rayon::prelude::*;

    /// Components of a graph by depth-first search.
    fn components_by_search(n: usize, edges: &[(u32, u32)]) -> usize {
        let mut adjacent = vec![Vec::new(); n];
        for &(i, j) in edges {
            adjacent[i as usize].push(j as usize);
            adjacent[j as usize].push(i as usize);
        }
        let (mut seen, mut count) = (vec![false; n], 0);
        for start in 0..n {
            if seen[start] {
                continue;
            }
            count += 1;
            let mut stack = vec![start];
            seen[start] = true;
            while let Some(i) = stack.pop() {
                for &j in &adjacent[i] {
                    if !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        count
    }

    #[test]
    fn joins_from_many_threads_count_the_components() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut forest = Components::new(0);
        for round in 0..20 {
            let n = rng.gen_range(1..3000);
            let m = rng.gen_range(0..2 * n);
            let edges: Vec<(u32, u32)> =
                (0..m).map(|_| (rng.gen_range(0..n) as u32, rng.gen_range(0..n) as u32)).collect();
            let expected = components_by_search(n, &edges);
            for threads in [1, 2, 4] {
                forest.reset(n);
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let joins: usize = pool.install(|| {
                    edges.par_iter().with_max_len(8).map(|&(i, j)| usize::from(forest.union(i, j))).sum()
                });
                assert_eq!(n - joins, expected, "round {round}, {threads} threads");
                // Every robot ends under the root of its component.
                let roots: HashSet<u32> = (0..n as u32).map(|i| forest.find(i)).collect();
                assert_eq!(roots.len(), expected);
            }
        }
    }
}
