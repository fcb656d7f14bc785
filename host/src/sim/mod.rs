//! The simulated world: n robots, each driven by its own firmware controller.
//!
//! One step, as data: positions are binned in a cell list ([`grid`]); each
//! robot's controller is fed its own state, every robot within r and every
//! obstacle within r' (the sensing model), and the target's state, all in
//! `f32` as a robot would sense them; the returned u_i drive the
//! [`integrator`] in `f64`, through the robot's [`actuator`]s. With a
//! disturbance model, what robots sense is noisy, late and lossy
//! ([`sensing`]). Measuring a run is [`crate::metrics`]'s job and
//! running one from start to end [`crate::run`]'s.
//!
//! - [`spec`]: what a run is, validated;
//! - [`layout`]: random start positions;
//! - [`target`], [`world`]: the target's path and the obstacles;
//! - [`grid`]: O(n) neighbour search;
//! - [`remote`]: robots controlled outside the simulator (hardware in the loop);
//! - [`sensing`]: noise, loss and delay of what robots sense;
//! - [`actuator`]: acceleration limit and lag;
//! - [`preset`]: named robots and disturbances;
//! - [`integrator`]: the paper's update and the symplectic one (speed limit).

pub mod actuator;
pub mod grid;
pub mod integrator;
pub mod layout;
pub mod preset;
pub mod remote;
pub mod sensing;
pub mod spec;
pub mod target;
pub mod world;

pub use integrator::{Integrator, IntegratorKind};
pub use remote::{NoRemote, Remote, SensedRobot};
pub use spec::{RunSpec, SpecError};

use crate::limits::MAX_WORLD;
use actuator::Actuators;
use flocktune_firmware::safety::{Outcome, SafetyFilter};
use flocktune_firmware::{AgentState, ControlLaw, Controller, ObstacleShape, Status, Vector};
use flocktune_shared::frame::{FRAME_NEIGHBOURS, FRAME_OBSTACLES};
use flocktune_shared::scenario::TargetPath;
use grid::Grid;
use sensing::{History, Sensing};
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
    actuators: Actuators<D>,
    max_speed: Option<f64>,
    sensing: Sensing,
    /// (r + the noise's reach)^2: beyond it no draw brings a neighbour in range.
    reach2: f64,
    /// With a sensing delay: the past states and a cell list of the delayed positions.
    delayed: Option<(History<D>, Grid<D>)>,
    /// Whether each robot's command or speed hit its limit this step.
    saturated: Vec<bool>,
    /// Robot-steps with a command or speed at its limit, over the run.
    saturated_steps: u64,
    safety: Option<SafetyFilter>,
    /// Commands the safety filter changed, and those it found no safe one for.
    filtered: (u64, u64),
}

impl<const D: usize> Simulation<D> {
    /// A simulation at step 0 with robots at `start`, at rest.
    ///
    /// The spec must have passed [`RunSpec::check`] for dimension `D`.
    pub fn new(spec: &RunSpec, start: Vec<WorldVector<D>>) -> Self {
        let law = ControlLaw::new(spec.params, spec.gains, spec.target_term).for_robot(spec.robot);
        let params = spec.params.get();
        let n = start.len();
        let sensing = Sensing::new(spec.disturbance, spec.seed);
        // Cells wide enough for a neighbour the noise moves into range.
        let cell = f64::from(params.r) + sensing.reach();
        let delay = spec.disturbance.delay;
        let delayed = (delay > 0).then(|| {
            let mut grid = Grid::new(cell);
            grid.rebuild(&start);
            (History::new(delay, &start, &vec![WorldVector::<D>::zeros(); n]), grid)
        });
        let mut sim = Self {
            p: vec![WorldVector::<D>::zeros(); n],
            u: vec![WorldVector::<D>::zeros(); n],
            sensed: Vec::with_capacity(n),
            controllers: vec![Controller::new(law); n],
            obstacles: spec.scenario.obstacles.iter().map(WorldObstacle::new).collect(),
            target: spec.scenario.target.clone(),
            grid: Grid::new(cell),
            // A hair above r' in f64: the controller makes the exact (f32)
            // decision itself.
            obstacle_range: f64::from(params.r_obs) * (1.0 + 1e-5),
            dt: spec.dt,
            integrator: spec.integrator,
            step: 0,
            zeroed_controls: 0,
            last_dropped: (0, 0),
            actuators: Actuators::new(spec.robot, spec.dt, n),
            max_speed: spec.robot.get().max_speed.map(spec::widen),
            sensing,
            reach2: (f64::from(params.r) + sensing.reach()).powi(2),
            delayed,
            saturated: vec![false; n],
            saturated_steps: 0,
            // The spec passed its check, which builds the filter.
            safety: spec.safety_filter().ok().flatten(),
            filtered: (0, 0),
            q: start,
        };
        sim.grid.rebuild(&sim.q);
        sim
    }

    /// Start positions for a spec: the given ones, or drawn from its seed
    /// (bodies apart when the scenario asks for it).
    pub fn start_positions(spec: &RunSpec) -> Result<Vec<WorldVector<D>>, SpecError> {
        let row = |r: &Vec<f64>| WorldVector::<D>::from_fn(|k, _| r[k]);
        Ok(match &spec.initial_positions {
            Some(rows) => rows.iter().map(row).collect(),
            None => layout::start_layout(&spec.scenario, spec.agents, spec.seed, spec.robot_radius())
                .ok_or(SpecError::CrowdedStart {
                    coverage: layout::body_coverage(&spec.scenario, spec.agents, spec.robot_radius()),
                    limit: layout::max_apart_coverage(spec.scenario.dimension),
                })?
                .iter()
                .map(row)
                .collect(),
        })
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

    /// Robot-steps whose command or speed hit the robot's limit so far.
    pub fn saturated_steps(&self) -> u64 {
        self.saturated_steps
    }

    /// The accelerations the actuators applied in the last period.
    pub fn applied_accelerations(&self) -> &[WorldVector<D>] {
        self.actuators.applied()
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
        // What the robots act on: the state `delay` periods ago (rule D3).
        let observed = self.step.saturating_sub(self.sensing.model().delay);
        let t = f64::from(observed) * self.dt;
        let (qt, pt) =
            (target_position::<D>(&self.target, t), target_velocity::<D>(&self.target, t, self.dt));
        let (q, p, grid) = match &self.delayed {
            Some((history, grid)) => {
                let (q, p) = history.delayed();
                (q, p, grid)
            }
            None => (&self.q[..], &self.p[..], &self.grid),
        };
        // What each robot broadcasts, in f32, laid out in the grid's bucket
        // order so that scanning a cell reads contiguous memory.
        self.sensed.clear();
        self.sensed.extend(grid.order().iter().map(|&j| {
            let j = j as usize;
            AgentState { q: sensed_vector(&q[j]), p: sensed_vector(&p[j]) }
        }));
        let world = World {
            sensed: &self.sensed,
            q,
            p,
            grid,
            obstacles: &self.obstacles,
            obstacle_range: self.obstacle_range,
            sensing: &self.sensing,
            reach2: self.reach2,
            observed,
            target: (qt, pt),
        };
        let (step, safety) = (self.step, self.safety);
        let mut filtered = (0u64, 0u64);
        let mut dropped = (0u32, 0u32);
        let mut zeroed = 0u64;
        let robots = self.controllers.iter_mut().zip(self.u.iter_mut()).zip(self.saturated.iter_mut());
        for (i, ((ctl, u), saturated)) in robots.enumerate() {
            let target = world.sense(i, ctl);
            let remote_u = if remote.handles(i) {
                let obstacles = remote::nearest_shapes(ctl.own(), world.obstacle_shapes(i));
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
            let mut out = ctl.control(&target);
            if let Some(outcome) = safety.as_ref().and_then(|filter| filter.apply(ctl, &mut out)) {
                filtered.0 += u64::from(outcome != Outcome::Unchanged);
                filtered.1 += u64::from(outcome == Outcome::Infeasible);
            }
            zeroed += u64::from(out.status != Status::Ok);
            dropped.0 += u32::from(out.dropped_neighbours);
            dropped.1 += u32::from(out.dropped_obstacles);
            *saturated = out.saturated;
            *u = remote_u.unwrap_or(out.u).cast::<f64>();
        }
        self.last_dropped = dropped;
        self.zeroed_controls += zeroed;
        self.filtered.0 += filtered.0;
        self.filtered.1 += filtered.1;
    }

    /// Commands the safety filter changed, and of those the ones for which
    /// no safe command existed (the robot braked), over the run.
    pub fn filtered_commands(&self) -> (u64, u64) {
        self.filtered
    }

    /// Advances positions and velocities by dt under the current u, through
    /// the actuators and within the speed limit, rebins the robots, and
    /// returns the paper's iteration difference
    /// e(k) = sum ||q_i(k+1) - q_i(k)|| / sum ||q_i(k+1)|| (rule E1).
    pub fn integrate(&mut self) -> f64 {
        let dt = self.dt;
        let (mut moved, mut magnitude) = (0.0, 0.0);
        let robots = self.q.iter_mut().zip(self.p.iter_mut()).zip(&self.u).zip(self.saturated.iter_mut());
        for (i, (((q, p), u), saturated)) in robots.enumerate() {
            let before = *q;
            let (a, accel_limited) = self.actuators.actuate(i, u);
            let speed_limited = self.integrator.advance(q, p, &a, dt, self.max_speed);
            *saturated |= accel_limited | speed_limited;
            self.saturated_steps += u64::from(*saturated);
            moved += (*q - before).norm();
            magnitude += q.norm();
        }
        self.step += 1;
        self.grid.rebuild(&self.q);
        if let Some((history, grid)) = &mut self.delayed {
            history.push(&self.q, &self.p);
            grid.rebuild(history.delayed().0);
        }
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

/// What the robots sense this step, borrowed from the simulation.
struct World<'a, const D: usize> {
    sensed: &'a [AgentState<D>],
    q: &'a [WorldVector<D>],
    p: &'a [WorldVector<D>],
    grid: &'a Grid<D>,
    obstacles: &'a [WorldObstacle<D>],
    obstacle_range: f64,
    sensing: &'a Sensing,
    /// (r + the noise's reach)^2.
    reach2: f64,
    /// The step whose state the robots act on.
    observed: u32,
    target: (WorldVector<D>, WorldVector<D>),
}

impl<const D: usize> World<'_, D> {
    /// Feeds robot `i`'s controller its own state, its neighbours and its
    /// obstacles; returns the target's state as it senses it.
    #[inline]
    fn sense(&self, i: usize, ctl: &mut RobotController<D>) -> AgentState<D> {
        let (sensing, k) = (self.sensing, self.observed);
        ctl.begin(AgentState { q: sensed_vector(&self.q[i]), p: sensed_vector(&self.p[i]) });
        // The controller decides who is within r, in f32, as on the robot.
        if sensing.perturbs() {
            let order = self.grid.order();
            let qi = self.q[i];
            self.grid.for_each_candidate_slot(i, |slot| {
                let j = order[slot] as usize;
                // Beyond r + reach no draw can bring it in range (to 6 sigma).
                if (self.q[j] - qi).norm_squared() < self.reach2 && !sensing.lost(i, k, j) {
                    let (q, p) = sensing.neighbour(i, k, j, &self.q[j], &self.p[j]);
                    ctl.sense_neighbour(AgentState { q: sensed_vector(&q), p: sensed_vector(&p) });
                }
            });
        } else {
            self.grid.for_each_candidate_slot(i, |slot| {
                ctl.sense_neighbour(self.sensed[slot]);
            });
        }
        for shape in self.obstacle_shapes(i) {
            ctl.sense_obstacle(&shape);
        }
        let (qt, pt) = if sensing.perturbs() {
            sensing.target(i, k, &self.target.0, &self.target.1)
        } else {
            self.target
        };
        AgentState { q: sensed_vector(&qt), p: sensed_vector(&pt) }
    }

    /// The obstacles robot `i` senses, as it senses them: those near it
    /// (every one under position noise, whose draw may bring one in range).
    fn obstacle_shapes(&self, i: usize) -> impl Iterator<Item = ObstacleShape<D>> + Clone + '_ {
        let qi = self.q[i];
        let noisy = self.sensing.model().position_noise > 0.0;
        self.obstacles.iter().enumerate().filter_map(move |(k, ob)| {
            if noisy {
                Some(ob.displaced(&self.sensing.obstacle::<D>(i, self.observed, k)))
            } else {
                (ob.clearance(&qi).abs() < self.obstacle_range).then_some(ob.sensed)
            }
        })
    }
}
