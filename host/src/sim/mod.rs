//! The simulated world: n robots, each driven by its own firmware controller.
//!
//! One step, as data: positions are binned in a cell list ([`grid`]); each
//! robot's controller is fed its own state, every robot within r and every
//! obstacle within r' (the sensing model), and the target's state, all in
//! `f32` as a robot would sense them; the returned u_i drive the
//! [`integrator`] in `f64`. Measuring a run is [`crate::metrics`]'s job and
//! running one from start to end [`crate::run`]'s.
//!
//! - [`spec`]: what a run is, validated;
//! - [`layout`]: random start positions;
//! - [`target`], [`world`]: the target's path and the obstacles;
//! - [`grid`]: O(n) neighbour search;
//! - [`remote`]: robots controlled outside the simulator (hardware in the loop);
//! - [`integrator`]: the paper's update and the symplectic one.

pub mod grid;
pub mod integrator;
pub mod layout;
pub mod preset;
pub mod remote;
pub mod spec;
pub mod target;
pub mod world;

pub use integrator::{Integrator, IntegratorKind};
pub use remote::{NoRemote, Remote, SensedRobot};
pub use spec::{RunSpec, SpecError};

use crate::limits::MAX_WORLD;
use flocktune_firmware::{AgentState, ControlLaw, Controller, Status, Vector};
use flocktune_shared::frame::{FRAME_NEIGHBOURS, FRAME_OBSTACLES};
use flocktune_shared::scenario::TargetPath;
use grid::Grid;
use target::{target_position, target_velocity, WorldVector};
use world::{sensed_vector, WorldObstacle};

/// Neighbours each simulated robot's controller can hold: as many as a
/// sense frame carries, so a HIL robot is sent everything its simulated
/// twin keeps.
pub const NEIGHBOUR_CAPACITY: usize = FRAME_NEIGHBOURS;
/// Obstacles each simulated robot's controller can hold (as many as a frame carries).
pub const OBSTACLE_CAPACITY: usize = FRAME_OBSTACLES;

/// The controller every simulated robot runs.
pub type RobotController<const D: usize> = Controller<D, NEIGHBOUR_CAPACITY, OBSTACLE_CAPACITY>;

/// A flock of robots in a world, advanced one controller period at a time.
#[derive(Clone)]
pub struct Simulation<const D: usize> {
    q: Vec<WorldVector<D>>,
    p: Vec<WorldVector<D>>,
    u: Vec<WorldVector<D>>,
    sensed: Vec<AgentState<D>>,
    controllers: Vec<RobotController<D>>,
    obstacles: Vec<WorldObstacle<D>>,
    target: TargetPath,
    grid: Grid<D>,
    obstacle_range: f64,
    dt: f64,
    integrator: Integrator,
    step: u32,
    /// Controller outputs zeroed for non-finite input or overflow, over the run.
    zeroed_controls: u64,
    /// Neighbours and obstacles dropped for capacity in the last control step.
    last_dropped: (u32, u32),
}

impl<const D: usize> Simulation<D> {
    /// A simulation at step 0 with robots at `start`, at rest.
    ///
    /// The spec must have passed [`RunSpec::check`] for dimension `D`.
    pub fn new(spec: &RunSpec, start: Vec<WorldVector<D>>) -> Self {
        let law = ControlLaw::new(spec.params, spec.gains, spec.target_term);
        let params = spec.params.get();
        let n = start.len();
        let mut sim = Self {
            p: vec![WorldVector::<D>::zeros(); n],
            u: vec![WorldVector::<D>::zeros(); n],
            sensed: Vec::with_capacity(n),
            controllers: vec![Controller::new(law); n],
            obstacles: spec.scenario.obstacles.iter().map(WorldObstacle::new).collect(),
            target: spec.scenario.target.clone(),
            grid: Grid::new(f64::from(params.r)),
            // A hair above r' in f64: the controller makes the exact (f32)
            // decision itself.
            obstacle_range: f64::from(params.r_obs) * (1.0 + 1e-5),
            dt: spec.dt,
            integrator: spec.integrator,
            step: 0,
            zeroed_controls: 0,
            last_dropped: (0, 0),
            q: start,
        };
        sim.grid.rebuild(&sim.q);
        sim
    }

    /// Start positions for a spec: the given ones, or random from its seed.
    pub fn start_positions(spec: &RunSpec) -> Vec<WorldVector<D>> {
        let row = |r: &Vec<f64>| WorldVector::<D>::from_fn(|k, _| r[k]);
        match &spec.initial_positions {
            Some(rows) => rows.iter().map(row).collect(),
            None => layout::random_layout(&spec.scenario, spec.agents, spec.seed).iter().map(row).collect(),
        }
    }

    /// Current step k.
    pub fn step_index(&self) -> u32 {
        self.step
    }

    /// Time t = k dt.
    pub fn time(&self) -> f64 {
        f64::from(self.step) * self.dt
    }

    /// Positions q_i(k).
    pub fn positions(&self) -> &[WorldVector<D>] {
        &self.q
    }

    /// Velocities p_i(k).
    pub fn velocities(&self) -> &[WorldVector<D>] {
        &self.p
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &[WorldObstacle<D>] {
        &self.obstacles
    }

    /// The cell list of the current positions.
    pub fn grid(&self) -> &Grid<D> {
        &self.grid
    }

    /// The target's state at the current step.
    pub fn target_state(&self) -> (WorldVector<D>, WorldVector<D>) {
        let t = self.time();
        (target_position::<D>(&self.target, t), target_velocity::<D>(&self.target, t, self.dt))
    }

    /// Controller outputs zeroed for non-finite input or overflow so far.
    pub fn zeroed_controls(&self) -> u64 {
        self.zeroed_controls
    }

    /// Neighbours and obstacles dropped for capacity by all robots in the last step.
    pub fn last_dropped(&self) -> (u32, u32) {
        self.last_dropped
    }

    /// Neighbours and obstacles dropped for capacity over the run, all robots.
    pub fn total_dropped(&self) -> (u64, u64) {
        self.controllers.iter().fold((0, 0), |(a, b), c| {
            (a + u64::from(c.total_dropped_neighbours()), b + u64::from(c.total_dropped_obstacles()))
        })
    }

    /// Runs every robot's controller on what it senses now (fills u).
    pub fn compute_controls(&mut self) {
        self.compute_controls_with(&mut NoRemote);
    }

    /// Like [`Simulation::compute_controls`], with some robots controlled by `remote`.
    pub fn compute_controls_with<R: Remote>(&mut self, remote: &mut R) {
        let (qt, pt) = self.target_state();
        let target = AgentState { q: sensed_vector(&qt), p: sensed_vector(&pt) };
        // What each robot broadcasts, in f32, laid out in the grid's bucket
        // order so that scanning a cell reads contiguous memory.
        self.sensed.clear();
        self.sensed.extend(self.grid.order().iter().map(|&j| {
            let j = j as usize;
            AgentState { q: sensed_vector(&self.q[j]), p: sensed_vector(&self.p[j]) }
        }));
        let (q, p, sensed, grid) = (&self.q, &self.p, &self.sensed, &self.grid);
        let (obstacles, obstacle_range, step) = (&self.obstacles, self.obstacle_range, self.step);
        let mut dropped = (0u32, 0u32);
        let mut zeroed = 0u64;
        for (i, (ctl, u)) in self.controllers.iter_mut().zip(self.u.iter_mut()).enumerate() {
            let qi = q[i];
            ctl.begin(AgentState { q: sensed_vector(&qi), p: sensed_vector(&p[i]) });
            // The controller decides who is within r, in f32, as on the robot.
            grid.for_each_candidate_slot(i, |k| {
                ctl.sense_neighbour(sensed[k]);
            });
            let near = obstacles.iter().filter(|ob| ob.clearance(&qi).abs() < obstacle_range);
            for ob in near.clone() {
                ctl.sense_obstacle(&ob.sensed);
            }
            let remote_u = if remote.handles(i) {
                let obstacles = remote::nearest_shapes(ctl.own(), near.map(|ob| ob.sensed));
                remote.control(SensedRobot {
                    robot: i,
                    step,
                    controller: ctl,
                    target: &target,
                    obstacles: &obstacles,
                })
            } else {
                None
            };
            let out = ctl.control(&target);
            zeroed += u64::from(out.status != Status::Ok);
            dropped.0 += u32::from(out.dropped_neighbours);
            dropped.1 += u32::from(out.dropped_obstacles);
            *u = remote_u.unwrap_or(out.u).cast::<f64>();
        }
        self.last_dropped = dropped;
        self.zeroed_controls += zeroed;
    }

    /// Advances positions and velocities by dt under the current u, rebins
    /// the robots, and returns the paper's iteration difference
    /// e(k) = sum ||q_i(k+1) - q_i(k)|| / sum ||q_i(k+1)|| (rule E1).
    pub fn integrate(&mut self) -> f64 {
        let dt = self.dt;
        let (mut moved, mut magnitude) = (0.0, 0.0);
        for ((q, p), u) in self.q.iter_mut().zip(self.p.iter_mut()).zip(&self.u) {
            let before = *q;
            self.integrator.advance(q, p, u, dt);
            moved += (*q - before).norm();
            magnitude += q.norm();
        }
        self.step += 1;
        self.grid.rebuild(&self.q);
        moved / magnitude
    }

    /// One controller period: controls, then integration.
    pub fn step(&mut self) -> f64 {
        self.compute_controls();
        self.integrate()
    }

    /// Whether every velocity is finite and every position finite and
    /// within [`MAX_WORLD`] of the origin (beyond it the run has diverged).
    pub fn within_world(&self) -> bool {
        self.q.iter().all(|v| v.iter().all(|x| x.abs() <= MAX_WORLD))
            && self.p.iter().all(|v| v.iter().all(|x| x.is_finite()))
    }
}

/// Converts a robot's command to the world's precision (used by remotes).
pub fn command<const D: usize>(u: &Vector<D>) -> WorldVector<D> {
    u.cast::<f64>()
}
