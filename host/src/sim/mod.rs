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
//! Robots are stepped in parallel (rayon, on the pool the caller
//! installs), and the results do not depend on the thread count: each
//! robot's control and integration depend only on the state before the
//! step, and every sum over robots or pairs is taken afterwards, in a
//! fixed order.
//!
//! - [`spec`]: what a run is, validated;
//! - [`layout`]: random start positions;
//! - [`target`], [`world`]: the target's path and the obstacles;
//! - [`grid`]: O(n) neighbour search;
//! - [`remote`]: robots controlled outside the simulator (hardware in the loop);
//! - [`sensing`]: noise, loss and delay of what robots sense;
//! - [`actuator`]: acceleration limit and lag;
//! - [`faults`]: robots that die or run without the filter;
//! - [`preset`]: named robots and disturbances;
//! - [`integrator`]: the paper's update, the symplectic one and a real robot's exact motion (speed limit).

pub mod actuator;
pub mod faults;
pub mod grid;
pub mod integrator;
pub mod layout;
mod perception;
pub mod preset;
pub mod remote;
pub mod sensing;
pub mod spec;
pub mod target;
pub mod world;

pub use integrator::{Integrator, IntegratorKind};
pub use remote::{NoRemote, Remote, SensedRobot};
pub use spec::{Barriers, CheckedSpec, Cooperation, RunSpec, SpecError};

use crate::limits::MAX_WORLD;
use actuator::Actuator;
use core::fmt;
use flocktune_firmware::control::lanes::ControllerLanes;
use flocktune_firmware::control::safety::memory::NeighbourMemory;
use flocktune_firmware::control::safety::sampled::Recall;
use flocktune_firmware::control::safety::SafetyFilter;
use flocktune_firmware::{AgentState, Control, ControlLaw, Controller, Status, Vector};
use flocktune_shared::frame::{FRAME_NEIGHBOURS, FRAME_OBSTACLES};
use flocktune_shared::scenario::TargetPath;
use grid::Grid;
use perception::{filter_robot, Own, Perception, Tally};
use rayon::prelude::*;
use sensing::{History, Sensing};
use target::{target_position, target_velocity, WorldVector};
use world::{sensed_vector, WorldObstacle};

/// Neighbours each simulated robot's controller can hold: as many as a
/// sense frame carries, so a HIL robot is sent everything its simulated
/// twin keeps.
pub const NEIGHBOUR_CAPACITY: usize = FRAME_NEIGHBOURS;
/// Obstacles each simulated robot's controller can hold (as many as a frame carries).
pub const OBSTACLE_CAPACITY: usize = FRAME_OBSTACLES;

/// What each simulated robot remembers of its neighbours (rule S13).
type Memory<const D: usize> = NeighbourMemory<D, NEIGHBOUR_CAPACITY>;

/// Each robot's memory, `memories` by robot, in the slot order of `order`
/// (slot to robot); all `None` where robots keep none.
fn memories_in_slot_order<'a, const D: usize>(
    memories: &'a mut [Memory<D>],
    order: &[u32],
) -> Vec<Option<&'a mut Memory<D>>> {
    if memories.is_empty() {
        return order.iter().map(|_| None).collect();
    }
    let mut by_robot: Vec<Option<&mut Memory<D>>> = memories.iter_mut().map(Some).collect();
    order.iter().map(|&i| by_robot.get_mut(i as usize).and_then(Option::take)).collect()
}

/// The controller every simulated robot runs.
pub type RobotController<const D: usize> = Controller<D, NEIGHBOUR_CAPACITY, OBSTACLE_CAPACITY>;

/// How many robots' control laws a step computes at once, on lanes
/// (`flocktune_firmware::control::lanes`): eight `f32` lanes fill two SSE
/// or one AVX register.
pub const CONTROL_LANES: usize = 8;

/// The controllers of [`CONTROL_LANES`] robots, stepped together.
type RobotLanes<const D: usize> = ControllerLanes<D, NEIGHBOUR_CAPACITY, OBSTACLE_CAPACITY, CONTROL_LANES>;

/// What each group of robots' step reads: the world sensed, the filter,
/// the robots' recalls, the step and the slots' robots.
struct Stepping<'a, const D: usize> {
    world: &'a Perception<'a, D>,
    safety: Option<&'a SafetyFilter>,
    recalls: &'a [Recall<D>],
    step: u32,
    order: &'a [u32],
}

/// The registers each group of robots' step is built for (the sensing,
/// ranking and control law of eight robots on lanes): the widest the CPU
/// has, or narrower where the environment variable [`REGISTERS_VARIABLE`]
/// names narrower ones. Every build gives the same bits; the variable is
/// there to check that on one machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
#[non_exhaustive]
pub enum Registers {
    /// The architecture's baseline (SSE2 on x86-64): four f32 lanes a register.
    Baseline,
    /// AVX: eight f32 lanes a register.
    Avx,
    /// AVX2: AVX with eight-lane integer operations.
    Avx2,
}

/// The environment variable that narrows [`Registers`]: `baseline`,
/// `avx` or `avx2` (never wider than the CPU's).
pub const REGISTERS_VARIABLE: &str = "FLOCKTUNE_SIMD";

/// A value of [`REGISTERS_VARIABLE`] that cannot be followed.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum RegistersError {
    /// The value names no [`Registers`]; it is the value the variable holds.
    Unknown(std::ffi::OsString),
    /// The variable asks for other registers than those this process's
    /// steps were fixed to by its first step ([`Registers::checked`]).
    Changed {
        /// The registers the process's steps use.
        fixed: Registers,
        /// The registers the variable names now (`None`: it is unset or empty).
        named: Option<Registers>,
        /// The registers that asks for on this CPU (the CPU's widest for
        /// `None`, otherwise `named` narrowed to the CPU's).
        chosen: Registers,
    },
}

impl fmt::Display for RegistersError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unknown(value) => {
                // A value of any length and bytes, shown escaped and cut short.
                let shown = format!("{value:?}");
                let cut: String = shown.chars().take(40).collect();
                let shown = if cut.len() < shown.len() { cut + "...\"" } else { shown };
                write!(f, "{REGISTERS_VARIABLE}={shown} names no registers: use baseline, avx or avx2")
            }
            Self::Changed { fixed, named, chosen } => {
                match named {
                    None => write!(
                        f,
                        "{REGISTERS_VARIABLE} is unset now (the CPU's widest registers, {})",
                        chosen.name()
                    )?,
                    Some(n) if n == chosen => write!(f, "{REGISTERS_VARIABLE} now names {}", n.name())?,
                    Some(n) => write!(
                        f,
                        "{REGISTERS_VARIABLE} now names {} ({} on this CPU)",
                        n.name(),
                        chosen.name()
                    )?,
                }
                write!(
                    f,
                    ", but this process's steps were fixed to {} by its first step (or that of the process it \
                     was forked from): set the variable before the first run, or run in a new process",
                    fixed.name()
                )
            }
        }
    }
}

impl std::error::Error for RegistersError {}

impl Registers {
    /// The widest registers this CPU has.
    pub fn of_cpu() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                return Self::Avx2;
            }
            if std::arch::is_x86_feature_detected!("avx") {
                return Self::Avx;
            }
        }
        Self::Baseline
    }

    /// The registers [`REGISTERS_VARIABLE`] names (`None` where it is unset
    /// or empty).
    fn named() -> Result<Option<Self>, RegistersError> {
        let Some(value) = std::env::var_os(REGISTERS_VARIABLE) else { return Ok(None) };
        match value.to_str() {
            Some("") => Ok(None),
            Some("baseline") => Ok(Some(Self::Baseline)),
            Some("avx") => Ok(Some(Self::Avx)),
            Some("avx2") => Ok(Some(Self::Avx2)),
            _ => Err(RegistersError::Unknown(value)),
        }
    }

    /// The registers [`REGISTERS_VARIABLE`] asks for: the CPU's widest,
    /// narrowed to those it names where it is set and not empty.
    pub fn chosen() -> Result<Self, RegistersError> {
        Self::named().map(Self::narrowed)
    }

    /// The registers `named` asks for on this CPU: the CPU's widest for
    /// `None`, otherwise those named, never wider than the CPU's.
    fn narrowed(named: Option<Self>) -> Self {
        let cpu = Self::of_cpu();
        named.map_or(cpu, |named| named.min(cpu))
    }

    /// The value of [`REGISTERS_VARIABLE`] that names these registers.
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx => "avx",
            Self::Avx2 => "avx2",
        }
    }

    /// The registers the next step uses: [`Registers::chosen`], refused
    /// where this process's steps were fixed to others already (by its
    /// first step, which fixes them for the process). Fixes nothing. The
    /// command line calls it at its start and the Python package before
    /// each run; a library caller that steps should too, since a step
    /// itself cannot refuse.
    ///
    /// # Errors
    ///
    /// [`RegistersError::Unknown`] for a value that names no registers;
    /// [`RegistersError::Changed`] for registers other than those fixed.
    pub fn checked() -> Result<Self, RegistersError> {
        let named = Self::named()?;
        let chosen = Self::narrowed(named);
        match PROCESS_REGISTERS.get() {
            Some(&fixed) if fixed != chosen => Err(RegistersError::Changed { fixed, named, chosen }),
            _ => Ok(chosen),
        }
    }

    /// The registers of this process's steps, fixed by the first:
    /// [`Registers::chosen`] then (a value it refuses, which
    /// [`Registers::checked`] refuses first, leaves the CPU's widest).
    fn of_process() -> Self {
        *PROCESS_REGISTERS.get_or_init(|| Self::chosen().unwrap_or_else(|_| Self::of_cpu()))
    }
}

/// The registers this process's steps use, fixed by its first step.
static PROCESS_REGISTERS: std::sync::OnceLock<Registers> = std::sync::OnceLock::new();

/// A build of [`Stepping::group`] with a target feature enabled (the
/// group's steps inlined into it, so they take its registers).
macro_rules! group_with_feature {
    ($name:ident, $feature:literal) => {
        #[doc = concat!("[`Stepping::group`] with ", $feature, " enabled.")]
        ///
        /// # Safety
        ///
        #[doc = concat!("The CPU must have ", $feature, ".")]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        unsafe fn $name(
            &self,
            lanes: &mut RobotLanes<D>,
            first: usize,
            outs: &mut [(WorldVector<D>, bool)],
            memories: &mut [Option<&mut Memory<D>>],
        ) -> Tally {
            self.group_inline(lanes, first, outs, memories)
        }
    };
}

impl<const D: usize> Stepping<'_, D> {
    /// The step of the robots in slots `first..`, one per element of
    /// `outs` (their commands) and `memories`: each senses into a lane of
    /// `lanes`, the control law runs on the lanes, then each robot's
    /// safety filter; returns what they count towards the step's tally.
    ///
    /// Compiled for AVX2 or AVX where the CPU has it (eight lanes in one
    /// register instead of two, the sensing and ranking with them; see
    /// [`Registers`]): the same operations in the same order, so the same
    /// bits (Rust fuses no multiply and add).
    fn group(
        &self,
        lanes: &mut RobotLanes<D>,
        first: usize,
        outs: &mut [(WorldVector<D>, bool)],
        memories: &mut [Option<&mut Memory<D>>],
    ) -> Tally {
        match Registers::of_process() {
            // SAFETY: the registers chosen are never wider than the CPU's.
            #[cfg(target_arch = "x86_64")]
            Registers::Avx2 => unsafe { self.group_avx2(lanes, first, outs, memories) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Registers::Avx => unsafe { self.group_avx(lanes, first, outs, memories) },
            _ => self.group_inline(lanes, first, outs, memories),
        }
    }

    group_with_feature!(group_avx2, "avx2");
    group_with_feature!(group_avx, "avx");

    /// The body of [`Stepping::group`], inlined into each of its builds.
    #[inline(always)]
    fn group_inline(
        &self,
        lanes: &mut RobotLanes<D>,
        first: usize,
        outs: &mut [(WorldVector<D>, bool)],
        memories: &mut [Option<&mut Memory<D>>],
    ) -> Tally {
        let (world, fates) = (self.world, self.world.fates);
        // Which of the group's robots run a controller, by lane.
        let mut live = heapless::Vec::<(usize, usize), CONTROL_LANES>::new();
        let mut targets = [AgentState { q: Vector::<D>::zeros(), p: Vector::<D>::zeros() }; CONTROL_LANES];
        for (m, memory) in memories.iter_mut().enumerate() {
            let slot = first + m;
            let i = self.order[slot] as usize;
            // Rule F1: a dead robot runs no controller (it brakes, below).
            if fates.get(i).is_some_and(|f| f.dead_at(self.step)) {
                outs[m] = (WorldVector::<D>::zeros(), false);
                continue;
            }
            // A group has at most CONTROL_LANES robots, so a lane for each.
            let lane = live.len();
            if let Some(ctl) = lanes.robot(lane) {
                targets[lane] = world.sense(i, slot, ctl, memory.as_deref_mut());
                let _ = live.push((m, i));
            }
        }
        let mut controls = [idle_control::<D>(); CONTROL_LANES];
        lanes.control(&targets[..live.len()], &mut controls);
        let mut tally = Tally::default();
        for (lane, &(m, i)) in live.iter().enumerate() {
            // Rule F3: some robots run no filter.
            let unfiltered = fates.get(i) == Some(&faults::Fate::Unfiltered);
            let filter = if unfiltered { None } else { self.safety };
            let own = Own { recall: self.recalls.get(i), memory: memories[m].as_deref_mut() };
            if let Some(ctl) = lanes.robot(lane) {
                let (u, saturated, counted) = filter_robot(world, filter, own, ctl, controls[lane]);
                outs[m] = (u, saturated);
                tally = tally + counted;
            }
        }
        tally
    }
}

/// A control output before any robot's is computed (overwritten by each).
fn idle_control<const D: usize>() -> Control<D> {
    Control {
        u: Vector::<D>::zeros(),
        status: Status::Ok,
        dropped_neighbours: 0,
        dropped_obstacles: 0,
        saturated: false,
    }
}

/// Flocks smaller than this are stepped on the calling thread: below it
/// handing robots to other threads costs more than it saves.
pub const PARALLEL_MIN_ROBOTS: usize = 512;

/// Robots per parallel work item (at least).
const PARALLEL_GRAIN: usize = 128;

/// The fewest robots for which the light maps of a step (binning the
/// positions, converting the broadcast states: a few nanoseconds a robot)
/// are split over threads: below it, handing the work over costs more
/// than it saves.
pub const LIGHT_PARALLEL_MIN_ROBOTS: usize = 16_384;

/// Robots per parallel work item of the light maps (at least).
const LIGHT_PARALLEL_GRAIN: usize = 4_096;

/// The fewest robots a parallel work item takes in a flock of `n`: all of
/// them (one item, on the calling thread) below [`PARALLEL_MIN_ROBOTS`].
pub(crate) const fn grain(n: usize) -> usize {
    if n >= PARALLEL_MIN_ROBOTS {
        PARALLEL_GRAIN
    } else if n == 0 {
        1
    } else {
        n
    }
}

/// The fewest robots a work item of a light map takes in a flock of `n`
/// (see [`LIGHT_PARALLEL_MIN_ROBOTS`]): all of them below it.
pub(crate) const fn light_grain(n: usize) -> usize {
    if n >= LIGHT_PARALLEL_MIN_ROBOTS {
        LIGHT_PARALLEL_GRAIN
    } else if n == 0 {
        1
    } else {
        n
    }
}

/// Fills `sensed` with what each robot broadcasts, in f32, in the grid's
/// slot order (scanning a cell then reads contiguous memory); whether all
/// of it is finite.
fn broadcast<const D: usize>(
    q: &[WorldVector<D>],
    p: &[WorldVector<D>],
    grid: &Grid<D>,
    sensed: &mut Vec<AgentState<D>>,
) -> bool {
    let state = |&j: &u32| {
        let j = j as usize;
        AgentState { q: sensed_vector(&q[j]), p: sensed_vector(&p[j]) }
    };
    let n = q.len();
    sensed.resize(n, AgentState { q: Vector::<D>::zeros(), p: Vector::<D>::zeros() });
    sensed
        .par_iter_mut()
        .zip(grid.order().par_iter())
        .with_min_len(light_grain(n))
        .map(|(s, j)| {
            *s = state(j);
            s.q.iter().chain(s.p.iter()).all(|x| x.is_finite())
        })
        .reduce(|| true, |a, b| a && b)
}

/// A flock of robots in a world, advanced one controller period at a time.
#[derive(Clone)]
pub struct Simulation<const D: usize> {
    q: Vec<WorldVector<D>>,
    p: Vec<WorldVector<D>>,
    sensed: Vec<AgentState<D>>,
    /// The control law every robot runs (each step's controllers are scratch).
    law: ControlLaw,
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
    /// Neighbours and obstacles dropped for capacity over the run.
    total_dropped: (u64, u64),
    actuator: Actuator,
    /// The acceleration each robot's actuators apply now.
    applied: Vec<WorldVector<D>>,
    /// Scratch controllers of the remote robots (one each, all sensed at once).
    remote_controllers: Vec<RobotController<D>>,
    /// Scratch controllers of a flock stepped on the calling thread (below
    /// PARALLEL_MIN_ROBOTS), kept from step to step: each step begins them
    /// afresh (their own states, buffers and counts of the step), and all
    /// were made with `law`, which a simulation never changes.
    lanes: Option<Box<RobotLanes<D>>>,
    /// The last step's commands and saturation flags, in the grid's slot order.
    by_slot: Vec<(WorldVector<D>, bool)>,
    /// Per robot, the last step's ||q(k+1) - q(k)|| and ||q(k+1)||.
    motion: Vec<(f64, f64)>,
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
    /// Each robot's fate (empty: no faults).
    fates: Vec<faults::Fate>,
    /// What each robot remembers of its own commands, by robot, under
    /// sampled barriers (rules S7 and S9); empty otherwise.
    recalls: Vec<Recall<D>>,
    /// What each robot remembers of its neighbours' last messages, by
    /// robot, under sampled barriers (rule S13); empty otherwise.
    memories: Vec<Memory<D>>,
    /// Whether dead robots stop broadcasting.
    silent: bool,
    /// By robot: whether its neighbours no longer sense it (a silent dead robot).
    hidden: Vec<bool>,
}

impl<const D: usize> Simulation<D> {
    /// A simulation at step 0 with robots at `start`, at rest.
    ///
    /// A simulation of `spec` (checked for dimension `D`) from `start`.
    pub fn new(spec: &CheckedSpec<'_>, start: Vec<WorldVector<D>>) -> Self {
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
            let zeros = vec![WorldVector::<D>::zeros(); n];
            (History::new(delay, &start, &zeros, &zeros), grid)
        });
        let mut sim = Self {
            p: vec![WorldVector::<D>::zeros(); n],
            sensed: Vec::with_capacity(n),
            law,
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
            total_dropped: (0, 0),
            actuator: Actuator::new(spec.robot, spec.dt),
            applied: vec![WorldVector::<D>::zeros(); n],
            motion: vec![(0.0, 0.0); n],
            by_slot: Vec::with_capacity(n),
            remote_controllers: Vec::new(),
            lanes: None,
            max_speed: spec.robot.get().max_speed.map(spec::widen),
            sensing,
            reach2: (f64::from(params.r) + sensing.reach()).powi(2),
            delayed,
            saturated: vec![false; n],
            saturated_steps: 0,
            recalls: if spec.safety().is_some_and(|f| f.sampled().is_some()) {
                vec![Recall::new(); n]
            } else {
                Vec::new()
            },
            // Rule S13: a robot that may lose messages remembers the last ones.
            memories: if spec.safety().and_then(|f| f.world().copied()).is_some_and(|w| w.loses_messages()) {
                vec![Memory::new(); n]
            } else {
                Vec::new()
            },
            safety: spec.safety(),
            filtered: (0, 0),
            fates: if spec.faults.any() { spec.faults.fates(n, spec.steps, spec.seed) } else { Vec::new() },
            silent: spec.faults.silent,
            hidden: Vec::new(),
            q: start,
        };
        sim.grid.rebuild(&sim.q);
        sim
    }

    /// Start positions for a spec: the given ones, or drawn from its seed
    /// (bodies apart when the scenario asks for it).
    pub fn start_positions(spec: &CheckedSpec<'_>) -> Result<Vec<WorldVector<D>>, SpecError> {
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
        &self.applied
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
        self.total_dropped
    }

    /// Runs every robot's controller on what it senses now (the commands
    /// the next [`Simulation::integrate`] applies).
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
        let (q, p, applied, grid) = match &self.delayed {
            Some((history, grid)) => {
                let (q, p, a) = history.delayed();
                (q, p, a, grid)
            }
            None => (&self.q[..], &self.p[..], &self.applied[..], &self.grid),
        };
        let sensed_finite = broadcast(q, p, grid, &mut self.sensed);
        // Rule F2: a silent robot dead at the step sensed is sensed by none.
        if self.silent {
            self.hidden.clear();
            self.hidden.extend(self.fates.iter().map(|f| f.dead_at(observed)));
        }
        // Rule S15: robots send the accelerations their actuators applied
        // (a dead robot sends nothing of its own: it runs no controller).
        let sends =
            self.safety.as_ref().and_then(|f| f.world()).is_some_and(|w| w.cooperation.sends_accelerations());
        let world = Perception {
            hidden: &self.hidden,
            sensed: &self.sensed,
            sensed_finite,
            p,
            applied: sends.then_some(applied),
            fates: &self.fates,
            grid,
            obstacles: &self.obstacles,
            obstacle_range: self.obstacle_range,
            sensing: &self.sensing,
            reach2: self.reach2,
            observed,
            target: (qt, pt),
        };
        let (law, safety) = (self.law, self.safety);
        let (order, n) = (grid.order(), q.len());
        let (step, recalls) = (self.step, &self.recalls);
        // Each robot's memory of its neighbours, in slot order (none: no
        // sampled barriers).
        let mut memories = memories_in_slot_order(&mut self.memories, order);
        // Robots in slot order, so that neighbouring work items read
        // neighbouring memory; `integrate` takes each robot's command from
        // its slot.
        let slots = &mut self.by_slot;
        slots.resize(n, (WorldVector::<D>::zeros(), false));
        // Robots in groups of CONTROL_LANES neighbouring slots, whose
        // control law is computed on lanes (each robot's bits its own).
        let stepping = Stepping { world: &world, safety: safety.as_ref(), recalls, step, order };
        let tally = if n < PARALLEL_MIN_ROBOTS {
            // One work item: the simulation's own lanes, not built anew.
            let lanes = self.lanes.get_or_insert_with(|| Box::new(RobotLanes::<D>::new(law)));
            slots.chunks_mut(CONTROL_LANES).zip(memories.chunks_mut(CONTROL_LANES)).enumerate().fold(
                Tally::default(),
                |tally, (group, (outs, memories))| {
                    tally + stepping.group(lanes, group * CONTROL_LANES, outs, memories)
                },
            )
        } else {
            slots
                .par_chunks_mut(CONTROL_LANES)
                .zip(memories.par_chunks_mut(CONTROL_LANES))
                .enumerate()
                .with_min_len(grain(n).div_ceil(CONTROL_LANES))
                .map_init(
                    || Box::new(RobotLanes::<D>::new(law)),
                    |lanes, (group, (outs, memories))| {
                        stepping.group(lanes, group * CONTROL_LANES, outs, memories)
                    },
                )
                .reduce(Tally::default, |a, b| a + b)
        };
        control_remote(remote, &world, grid, law, &mut self.remote_controllers, slots, self.step);
        self.brake_the_dead();
        self.remember_commands();
        self.count(tally);
    }

    /// Each robot remembers the command it applies this period (rules S7
    /// and S9), as it keeps it: in f32.
    fn remember_commands(&mut self) {
        let Some(world) = self.safety.as_ref().and_then(|f| f.sampled()) else { return };
        let grid = self.delayed.as_ref().map_or(&self.grid, |(_, grid)| grid);
        for (i, recall) in self.recalls.iter_mut().enumerate() {
            let slot = grid.slots()[i] as usize;
            let u = self.by_slot[slot].0.cast::<f32>();
            recall.remember(&u, world);
        }
    }

    /// Rule F1: a robot dead at this step brakes to a stop within its
    /// limit, whatever its controller would have done.
    fn brake_the_dead(&mut self) {
        if self.fates.is_empty() {
            return;
        }
        let momentum = self.momentum();
        let grid = self.delayed.as_ref().map_or(&self.grid, |(_, grid)| grid);
        for (i, fate) in self.fates.iter().enumerate() {
            if fate.dead_at(self.step) {
                let slot = grid.slots()[i] as usize;
                // The robot's own state, as it knows it: its true velocity
                // and the acceleration its actuators apply.
                let u = faults::braking_to_rest(
                    &self.p[i],
                    &self.applied[i],
                    momentum,
                    self.actuator.max_accel(),
                );
                self.by_slot[slot] = (u, false);
            }
        }
    }

    /// How velocity and applied acceleration answer a command under this
    /// run's update and lag (rule F1).
    fn momentum(&self) -> faults::Momentum {
        let dt = self.dt;
        let b = self.actuator.blend();
        match self.integrator {
            Integrator::Exact => faults::Momentum { lambda: self.actuator.lag().unwrap_or(0.0), gain: dt },
            Integrator::Paper => faults::Momentum { lambda: dt * (1.0 - b) / (2.0 * b), gain: dt / 2.0 },
            Integrator::Symplectic { .. } => faults::Momentum { lambda: dt * (1.0 - b) / b, gain: dt },
        }
    }

    /// Each robot's fate in the run (empty: no faults).
    pub fn fates(&self) -> &[faults::Fate] {
        &self.fates
    }

    /// Whether dead robots stop broadcasting (rule F2).
    pub fn dead_are_silent(&self) -> bool {
        self.silent
    }

    /// Adds one step's tally to the run's counters.
    fn count(&mut self, tally: Tally) {
        let narrow = |x: u64| u32::try_from(x).unwrap_or(u32::MAX);
        self.last_dropped = (narrow(tally.dropped.0), narrow(tally.dropped.1));
        self.total_dropped.0 += tally.dropped.0;
        self.total_dropped.1 += tally.dropped.1;
        self.zeroed_controls += tally.zeroed;
        self.filtered.0 += tally.filtered.0;
        self.filtered.1 += tally.filtered.1;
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
        let (dt, integrator, max_speed, actuator) = (self.dt, self.integrator, self.max_speed, self.actuator);
        // The commands are in the slot order of the grid the robots sensed with.
        let sensed_with = self.delayed.as_ref().map_or(&self.grid, |(_, grid)| grid);
        let (commands, slots) = (&self.by_slot, sensed_with.slots());
        type Robot<'a, const D: usize> = (
            (((&'a mut WorldVector<D>, &'a mut WorldVector<D>), &'a u32), &'a mut WorldVector<D>),
            (&'a mut bool, &'a mut (f64, f64)),
        );
        let robot = |((((q, p), &slot), a), (saturated, motion)): Robot<'_, D>| {
            let (u, command_saturated) =
                commands.get(slot as usize).copied().unwrap_or((WorldVector::<D>::zeros(), false));
            let before = *q;
            let (accel_limited, speed_limited) = if integrator == Integrator::Exact {
                // Rule U4: the lag integrated within the period.
                let (u, limited) = actuator.saturate(&u);
                (limited, integrator::advance_exact(q, p, a, &u, dt, actuator.lag(), max_speed))
            } else {
                let (a, limited) = actuator.actuate(a, &u);
                (limited, integrator.advance(q, p, &a, dt, max_speed))
            };
            *saturated = command_saturated | accel_limited | speed_limited;
            *motion = ((*q - before).norm(), q.norm());
        };
        let n = self.q.len();
        self.q
            .par_iter_mut()
            .zip(self.p.par_iter_mut())
            .zip(slots.par_iter())
            .zip(self.applied.par_iter_mut())
            .zip(self.saturated.par_iter_mut().zip(self.motion.par_iter_mut()))
            .with_min_len(grain(n))
            .for_each(robot);
        // Sums in robot order, whatever the thread count.
        let (mut moved, mut magnitude) = (0.0, 0.0);
        for &(m, r) in &self.motion {
            moved += m;
            magnitude += r;
        }
        self.saturated_steps += self.saturated.iter().filter(|s| **s).count() as u64;
        self.step += 1;
        self.grid.rebuild(&self.q);
        if let Some((history, grid)) = &mut self.delayed {
            history.push(&self.q, &self.p, &self.applied);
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

/// Remote robots, all at once, in robot order: sensed again, their
/// command (in `slots`) replaced by the remote's unless its link failed.
fn control_remote<R: Remote, const D: usize>(
    remote: &mut R,
    world: &Perception<'_, D>,
    grid: &Grid<D>,
    law: ControlLaw,
    controllers: &mut Vec<RobotController<D>>,
    slots: &mut [(WorldVector<D>, bool)],
    step: u32,
) {
    let n = slots.len();
    let handled: Vec<usize> = (0..n).filter(|&i| remote.handles(i)).collect();
    if !handled.is_empty() {
        controllers.resize_with(handled.len(), || Controller::new(law));
        let sensed: Vec<_> = handled
            .iter()
            .zip(controllers.iter_mut())
            .map(|(&i, ctl)| {
                let slot = grid.slots()[i] as usize;
                let target = world.sense(i, slot, ctl, None);
                (target, remote::nearest_shapes(ctl.own(), world.obstacle_shapes(i, slot)))
            })
            .collect();
        let robots = handled.iter().zip(controllers.iter_mut()).zip(&sensed);
        let robots = robots
            .map(|((&robot, controller), (target, obstacles))| SensedRobot {
                robot,
                step,
                controller,
                target,
                obstacles,
            })
            .collect();
        for (&i, answer) in handled.iter().zip(remote.control_all(robots)) {
            if let Some(u) = answer {
                slots[grid.slots()[i] as usize].0 = u.cast::<f64>();
            }
        }
    }
}
