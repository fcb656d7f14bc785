//! The simulator: n robots, each driven by its own firmware controller.
//!
//! One step, as data: positions are binned in a spatial hash
//! ([`crate::grid`]); each robot's controller is fed its own state, every
//! robot within r and every obstacle within r' (the sensing model), and the
//! target's state, all in f32 as a robot would sense them; the returned u_i
//! drive the integrator in f64.

use crate::grid::Grid;
use crate::metrics::{Measurement, Recorder, RunOutput};
use crate::target::{target_position, target_velocity, WorldVector};
use crate::world::{sensed_vector, WorldObstacle};
use flocktune_firmware::{AgentState, ControlLaw, Controller, ObstacleShape, Status, TargetTerm};
use flocktune_shared::frame::{ControlFrame, ObstacleFrame, SenseFrame, StateFrame, FRAME_OBSTACLES};
use flocktune_shared::scenario::{Scenario, TargetPath};
use flocktune_shared::{ValidGains, ValidParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;

/// Neighbours each simulated robot's controller can hold.
pub const NEIGHBOUR_CAPACITY: usize = 64;
/// Obstacles each simulated robot's controller can hold.
pub const OBSTACLE_CAPACITY: usize = 8;

/// The controller every simulated robot runs.
pub type RobotController<const D: usize> = Controller<D, NEIGHBOUR_CAPACITY, OBSTACLE_CAPACITY>;

/// How positions and velocities advance over one controller period dt.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// The paper's update (SPEC section 4): q(k+1) = q + dt p + dt^2/2 u,
    /// p(k+1) = (q(k+1) - q(k)) / dt, which makes p(k+1) = p + (dt/2) u.
    Paper,
    /// u held for the controller period dt (zero-order hold) while the
    /// physics advances in `substeps` semi-implicit Euler steps of dt /
    /// substeps: p += h u, then q += h p. Consistent with q' = p, p' = u.
    Symplectic {
        /// Physics sub-steps per controller period, at least 1.
        substeps: u32,
    },
}

impl Integrator {
    /// The name used on the command line and in reports.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Symplectic { .. } => "symplectic",
        }
    }
}

/// Everything a run needs, already validated.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// The scenario (validated).
    pub scenario: Scenario,
    /// Flocking parameters (the scenario's, validated).
    pub params: ValidParams,
    /// Gains.
    pub gains: ValidGains,
    /// Flock size n.
    pub agents: usize,
    /// Iterations Kd.
    pub steps: u32,
    /// Controller period dt.
    pub dt: f64,
    /// Integrator.
    pub integrator: Integrator,
    /// Target term of the control law.
    pub target_term: TargetTerm,
    /// Seed of the random start.
    pub seed: u64,
    /// Start positions overriding the random ones (one per robot).
    pub initial_positions: Option<Vec<Vec<f64>>>,
    /// Robot radius: two robots closer than twice this collide.
    pub robot_radius: f64,
    /// Keep every robot's state at every step.
    pub record_trajectories: bool,
}

/// A run that cannot start.
#[derive(Clone, Debug, PartialEq)]
pub enum SpecError {
    /// `initial_positions` has the wrong number of rows.
    InitialRows {
        /// Rows needed (the flock size).
        expected: usize,
        /// Rows given.
        found: usize,
    },
    /// A start position has the wrong number of coordinates.
    InitialColumns {
        /// 0-based row.
        row: usize,
        /// Coordinates needed (the dimension).
        expected: usize,
        /// Coordinates given.
        found: usize,
    },
    /// A start position is NaN or infinite.
    InitialNotFinite {
        /// 0-based row.
        row: usize,
    },
    /// dt is not a positive finite number.
    Dt,
    /// The robot radius is not a non-negative finite number.
    RobotRadius,
    /// Sub-steps must be at least 1.
    Substeps,
    /// The flock is empty or has no steps.
    Empty,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InitialRows { expected, found } => {
                write!(f, "initial positions: {found} rows for a flock of {expected} robots")
            }
            Self::InitialColumns { row, expected, found } => write!(
                f,
                "initial positions, line {}: {found} coordinates, the scenario is {expected}-D",
                row + 1
            ),
            Self::InitialNotFinite { row } => {
                write!(f, "initial positions, line {}: not a finite number", row + 1)
            }
            Self::Dt => f.write_str("dt must be a positive finite number"),
            Self::RobotRadius => f.write_str("robot radius must be a non-negative finite number"),
            Self::Substeps => f.write_str("sub-steps must be at least 1"),
            Self::Empty => f.write_str("a run needs at least one robot and one step"),
        }
    }
}

impl std::error::Error for SpecError {}

impl RunSpec {
    /// A run of a validated `scenario` with `agents` robots and `gains`, and
    /// the defaults of `flocktune simulate`: the scenario's steps, dt and
    /// parameters, the paper's integrator and linear target term, seed 1, a
    /// random start, robot radius 0.5, no trajectories.
    pub fn new(scenario: Scenario, params: ValidParams, gains: ValidGains, agents: usize) -> Self {
        Self {
            params,
            gains,
            agents,
            steps: scenario.steps,
            dt: scenario.dt,
            integrator: Integrator::Paper,
            target_term: TargetTerm::Linear,
            seed: 1,
            initial_positions: None,
            robot_radius: 0.5,
            record_trajectories: false,
            scenario,
        }
    }

    /// Checks what the scenario's own validation does not cover.
    pub fn check(&self) -> Result<(), SpecError> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(SpecError::Dt);
        }
        if !(self.robot_radius.is_finite() && self.robot_radius >= 0.0) {
            return Err(SpecError::RobotRadius);
        }
        if matches!(self.integrator, Integrator::Symplectic { substeps: 0 }) {
            return Err(SpecError::Substeps);
        }
        if self.agents == 0 || self.steps == 0 {
            return Err(SpecError::Empty);
        }
        if let Some(rows) = &self.initial_positions {
            if rows.len() != self.agents {
                return Err(SpecError::InitialRows { expected: self.agents, found: rows.len() });
            }
            let m = usize::from(self.scenario.dimension);
            for (row, r) in rows.iter().enumerate() {
                if r.len() != m {
                    return Err(SpecError::InitialColumns { row, expected: m, found: r.len() });
                }
                if !r.iter().all(|x| x.is_finite()) {
                    return Err(SpecError::InitialNotFinite { row });
                }
            }
        }
        Ok(())
    }
}

/// Random start positions: uniform in the scenario's spawn box, from `seed`,
/// one row of `dimension` coordinates per robot.
pub fn random_layout(scenario: &Scenario, agents: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (lo, hi) = (&scenario.spawn.min, &scenario.spawn.max);
    (0..agents)
        .map(|_| {
            lo.iter()
                .zip(hi)
                .map(|(&l, &h)| f64::from(l) + (f64::from(h) - f64::from(l)) * rng.gen::<f64>())
                .collect()
        })
        .collect()
}

/// Controllers outside the simulator (hardware in the loop) for some robots.
///
/// For each robot it handles, the simulator first runs that robot's native
/// controller's sensing (so the frame holds exactly the neighbours the
/// native controller keeps, nearest first), then hands the frame over. A
/// `None` answer (a failed link) falls back to the native controller's u.
pub trait Remote {
    /// Whether robot `robot` is controlled remotely.
    fn handles(&self, robot: usize) -> bool;
    /// The remote controller's answer to one sense frame.
    fn control(&mut self, robot: usize, step: u32, frame: &SenseFrame) -> Option<ControlFrame>;
}

fn state_frame<const D: usize>(
    q: &flocktune_firmware::Vector<D>,
    p: &flocktune_firmware::Vector<D>,
) -> StateFrame {
    let mut s = StateFrame::default();
    s.q[..D].copy_from_slice(q.as_slice());
    s.p[..D].copy_from_slice(p.as_slice());
    s
}

fn obstacle_frame<const D: usize>(shape: &ObstacleShape<D>) -> ObstacleFrame {
    let v = |x: &flocktune_firmware::Vector<D>| {
        let mut a = [0.0f32; 3];
        a[..D].copy_from_slice(x.as_slice());
        a
    };
    match shape {
        ObstacleShape::Sphere { centre, radius } => {
            ObstacleFrame::Sphere { centre: v(centre), radius: *radius }
        }
        ObstacleShape::Wall { point, normal } => ObstacleFrame::Wall { point: v(point), normal: v(normal) },
    }
}

/// No remote controllers: every robot runs its native controller.
pub struct NoRemote;

impl Remote for NoRemote {
    fn handles(&self, _: usize) -> bool {
        false
    }
    fn control(&mut self, _: usize, _: u32, _: &SenseFrame) -> Option<ControlFrame> {
        None
    }
}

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
    /// Controller outputs zeroed for non-finite input, over the run.
    non_finite_controls: u64,
    /// Neighbours dropped for capacity in the last control step.
    last_dropped: (u32, u32),
}

impl<const D: usize> Simulation<D> {
    /// A simulation at step 0 with robots at `start`, at rest.
    ///
    /// # Panics
    /// If `D` differs from the scenario's dimension (callers dispatch on it).
    pub fn new(spec: &RunSpec, start: Vec<WorldVector<D>>) -> Self {
        assert_eq!(usize::from(spec.scenario.dimension), D, "dimension mismatch");
        let law = ControlLaw::new(spec.params, spec.gains, spec.target_term);
        let params = spec.params.get();
        let n = start.len();
        let mut sim = Self {
            p: vec![WorldVector::<D>::zeros(); n],
            u: vec![WorldVector::<D>::zeros(); n],
            sensed: Vec::with_capacity(n),
            controllers: (0..n).map(|_| Controller::new(law)).collect(),
            obstacles: spec.scenario.obstacles.iter().map(WorldObstacle::new).collect(),
            target: spec.scenario.target.clone(),
            grid: Grid::new(f64::from(params.r)),
            // A hair above r' in f64: the controller makes the exact (f32)
            // decision itself.
            obstacle_range: f64::from(params.r_obs) * (1.0 + 1e-5),
            dt: spec.dt,
            integrator: spec.integrator,
            step: 0,
            non_finite_controls: 0,
            last_dropped: (0, 0),
            q: start,
        };
        sim.grid.rebuild(&sim.q);
        sim
    }

    /// Start positions for a spec: the given ones, or random from its seed.
    pub fn start_positions(spec: &RunSpec) -> Vec<WorldVector<D>> {
        match &spec.initial_positions {
            Some(rows) => rows.iter().map(|r| WorldVector::<D>::from_fn(|k, _| r[k])).collect(),
            None => random_layout(&spec.scenario, spec.agents, spec.seed)
                .iter()
                .map(|r| WorldVector::<D>::from_fn(|k, _| r[k]))
                .collect(),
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

    /// The spatial hash of the current positions.
    pub fn grid(&self) -> &Grid<D> {
        &self.grid
    }

    /// The target's state at the current step.
    pub fn target_state(&self) -> (WorldVector<D>, WorldVector<D>) {
        let t = self.time();
        (target_position::<D>(&self.target, t), target_velocity::<D>(&self.target, t, self.dt))
    }

    /// Controller outputs zeroed for non-finite input so far.
    pub fn non_finite_controls(&self) -> u64 {
        self.non_finite_controls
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
    pub fn compute_controls_with<R: Remote + ?Sized>(&mut self, remote: &mut R) {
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
        let obstacle_range = self.obstacle_range;
        let mut dropped = (0u32, 0u32);
        let mut non_finite = 0u64;
        for (i, (ctl, u)) in self.controllers.iter_mut().zip(self.u.iter_mut()).enumerate() {
            let qi = q[i];
            ctl.begin(AgentState { q: sensed_vector(&qi), p: sensed_vector(&p[i]) });
            // The controller decides who is within r, in f32, as on the robot.
            grid.for_each_candidate_slot(i, |k| {
                ctl.sense_neighbour(sensed[k]);
            });
            // Obstacle frames are built only for robots on a remote link.
            let is_remote = remote.handles(i);
            let mut frame_obstacles = heapless::Vec::<ObstacleFrame, FRAME_OBSTACLES>::new();
            for ob in &self.obstacles {
                if ob.clearance(&qi).abs() < obstacle_range {
                    ctl.sense_obstacle(&ob.sensed);
                    if is_remote {
                        let _ = frame_obstacles.push(obstacle_frame(&ob.sensed));
                    }
                }
            }
            let remote_u = match is_remote {
                true => {
                    let own = sensed_vector(&qi);
                    let frame = SenseFrame {
                        seq: 0,
                        dimension: D as u8,
                        own: state_frame(&own, &sensed_vector(&p[i])),
                        target: state_frame(&target.q, &target.p),
                        neighbours: ctl.neighbours().iter().map(|n| state_frame(&n.q, &n.p)).collect(),
                        obstacles: frame_obstacles,
                    };
                    remote.control(i, self.step, &frame)
                }
                false => None,
            };
            let out = ctl.control(&target);
            non_finite += u64::from(out.status != Status::Ok);
            dropped.0 += u32::from(out.dropped_neighbours);
            dropped.1 += u32::from(out.dropped_obstacles);
            *u = match remote_u {
                Some(reply) => flocktune_firmware::Vector::<D>::from_fn(|k, _| reply.u[k]).cast::<f64>(),
                None => out.u.cast::<f64>(),
            };
        }
        self.last_dropped = dropped;
        self.non_finite_controls += non_finite;
    }

    /// Advances positions and velocities by dt under the current u, rebins
    /// the robots, and returns the paper's iteration difference
    /// e(k) = sum ||q_i(k+1) - q_i(k)|| / sum ||q_i(k+1)||.
    pub fn integrate(&mut self) -> f64 {
        let dt = self.dt;
        let (mut moved, mut magnitude) = (0.0, 0.0);
        for ((q, p), u) in self.q.iter_mut().zip(self.p.iter_mut()).zip(&self.u) {
            let before = *q;
            match self.integrator {
                Integrator::Paper => {
                    *q += *p * dt + *u * (0.5 * dt * dt);
                    *p = (*q - before) / dt;
                }
                Integrator::Symplectic { substeps } => {
                    let h = dt / f64::from(substeps);
                    for _ in 0..substeps {
                        *p += *u * h;
                        *q += *p * h;
                    }
                }
            }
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

    /// Whether every position and velocity is finite.
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(&self.p).all(|v| v.iter().all(|x| x.is_finite()))
    }
}

/// Runs a whole experiment, measuring every step.
pub fn run(spec: &RunSpec) -> Result<RunOutput, SpecError> {
    run_with(spec, &mut NoRemote)
}

/// Runs a whole experiment with some robots controlled by `remote`.
pub fn run_with<R: Remote + ?Sized>(spec: &RunSpec, remote: &mut R) -> Result<RunOutput, SpecError> {
    spec.check()?;
    Ok(match spec.scenario.dimension {
        2 => run_in::<2, R>(spec, remote),
        _ => run_in::<3, R>(spec, remote),
    })
}

fn run_in<const D: usize, R: Remote + ?Sized>(spec: &RunSpec, remote: &mut R) -> RunOutput {
    let mut sim = Simulation::<D>::new(spec, Simulation::<D>::start_positions(spec));
    let mut recorder = Recorder::new(spec, D);
    let mut measurement = Measurement::new(sim.positions().len());
    recorder.record(&mut measurement, &sim, None);
    for _ in 0..spec.steps {
        sim.compute_controls_with(remote);
        let e = sim.integrate();
        if !sim.is_finite() {
            recorder.diverged(sim.step_index());
            break;
        }
        recorder.record(&mut measurement, &sim, Some(e));
    }
    recorder.finish(&sim)
}
