//! One simulation spread over threads: the same result for any thread count.
//!
//! Every flock here is larger than `PARALLEL_MIN_ROBOTS`, so its robots are
//! stepped in parallel; each run is repeated on pools of 1, 2 and 3
//! threads and must agree to the bit: every step's measurements, every
//! robot's state, and the summary.

use flocktune::input::scenario::parse_scenario;
use flocktune::run::{run_observed, Recording};
use flocktune::sim::{
    preset, Integrator, NoRemote, Remote, RunSpec, SensedRobot, Simulation, LIGHT_PARALLEL_MIN_ROBOTS,
    PARALLEL_MIN_ROBOTS,
};
use flocktune_firmware::Vector;
use flocktune_shared::robot::{RobotModel, SafetySettings};
use flocktune_shared::scenario::{Point, Scenario};
use flocktune_shared::Gains;
use std::process::{Command, Output};

const AGENTS: usize = PARALLEL_MIN_ROBOTS + 300;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap()
}

fn spec(scenario: Scenario, agents: usize, steps: u32) -> RunSpec {
    let params = scenario.params.validate().unwrap();
    let gains = Gains::paper(115).unwrap().validate().unwrap();
    RunSpec { steps, ..RunSpec::new(scenario, params, gains, agents) }
}

/// The run's recording and its summary as JSON, on `threads` threads.
fn recorded<R: Remote + Send>(spec: &RunSpec, threads: usize, remote: &mut R) -> (Recording, String) {
    pool(threads).install(|| {
        let mut recording = Recording::default();
        let summary = run_observed(spec, remote, &mut recording).unwrap();
        (recording, serde_json::to_string(&summary).unwrap())
    })
}

/// Field `name` of a summary's JSON, parsed.
fn field(summary: &str, name: &str) -> serde_json::Value {
    let v: serde_json::Value = serde_json::from_str(summary).expect("a summary is one JSON object");
    v.get(name).cloned().unwrap_or_else(|| panic!("the summary has no `{name}`: {summary}"))
}

fn same_for_any_thread_count(spec: &RunSpec) -> (Recording, String) {
    let one = recorded(spec, 1, &mut NoRemote);
    for threads in [2, 3] {
        let other = recorded(spec, threads, &mut NoRemote);
        assert_eq!(one.1, other.1, "summary on {threads} threads");
        assert!(one.0 == other.0, "steps or states differ on {threads} threads");
    }
    one
}

/// A flock large enough that the step's light maps (binning, the
/// broadcast states) are split over threads too.
#[test]
fn a_flock_whose_light_maps_run_in_parallel_is_the_same_on_any_thread_count() {
    let (recording, _) =
        same_for_any_thread_count(&spec(Scenario::paper_free(), LIGHT_PARALLEL_MIN_ROBOTS + 100, 3));
    assert_eq!(recording.steps.len(), 4);
}

#[test]
fn the_paper_s_world_is_the_same_on_any_thread_count() {
    // Crowded (ten times the paper's density): neighbours are dropped for
    // capacity and bodies touch, so every counter is exercised.
    let (recording, summary) = same_for_any_thread_count(&spec(Scenario::paper_free(), AGENTS, 30));
    assert_eq!(recording.steps.len(), 31);
    assert!(field(&summary, "collisions").as_u64().is_some_and(|c| c > 0), "{summary}");
}

#[test]
fn flocks_far_apart_in_a_folded_cell_list_are_the_same_on_any_thread_count() {
    // Three crowded flocks thousands of metres apart: their bounding box
    // has far more cells than the cell list keeps buckets, so it folds.
    let side = 100.0 * ((AGENTS / 3) as f64 / 115.0).sqrt();
    let centres = [[0.0, 0.0], [4000.0, 0.0], [1300.0, 5200.0]];
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut draw = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let rows: Vec<Vec<f64>> =
        (0..AGENTS).map(|i| centres[i % 3].iter().map(|c| c + side * draw()).collect()).collect();
    let s = RunSpec { initial_positions: Some(rows), ..spec(Scenario::paper_free(), AGENTS, 30) };
    let s = s.checked(2).unwrap();
    let start = Simulation::<2>::start_positions(&s).unwrap();
    assert!(!Simulation::<2>::new(&s, start).grid().is_dense(), "the cell list is folded");
    let (_, summary) = same_for_any_thread_count(&s);
    assert!(field(&summary, "final_components").as_u64().is_some_and(|c| c > 1), "{summary}");
}

#[test]
fn a_robot_s_world_with_obstacles_disturbances_and_the_filter_is_the_same_on_any_thread_count() {
    let mut scenario = Scenario::paper_obstacles();
    let side = 100.0 * (AGENTS as f32 / 115.0).sqrt();
    scenario.spawn.max = Point::from_slice(&[side, side]).unwrap();
    let mut s = spec(scenario, AGENTS, 25);
    s.robot = preset::SMALL_GROUND_ROBOT.validate().unwrap();
    s.disturbance = preset::REALISTIC_SENSING;
    s.disturbance.delay = 2;
    s.integrator = Integrator::Symplectic { substeps: 4 };
    s.safety = Some(SafetySettings::DEFAULT);
    let (_, summary) = same_for_any_thread_count(&s);
    assert!(
        field(&summary, "safety_modified").as_u64().is_some_and(|c| c > 0),
        "the filter acted: {summary}"
    );
}

#[test]
fn three_dimensions_and_a_lagging_actuator_are_the_same_on_any_thread_count() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/sine-3d.toml")).unwrap();
    let mut s = spec(parse_scenario(&text).unwrap(), AGENTS, 20);
    s.robot = RobotModel { max_accel: Some(80.0), actuator_lag: Some(0.05), ..RobotModel::PAPER }
        .validate()
        .unwrap();
    let (_, summary) = same_for_any_thread_count(&s);
    assert_eq!(field(&summary, "dimension").as_u64(), Some(3));
}

/// Answers for a few robots with a command of its own, and notes what it
/// was shown.
#[derive(Default)]
struct Echo {
    seen: Vec<(usize, u32, usize)>,
}

impl Echo {
    const ROBOTS: [usize; 3] = [0, 7, AGENTS - 1];
}

impl Remote for Echo {
    fn handles(&self, robot: usize) -> bool {
        Self::ROBOTS.contains(&robot)
    }
    fn control<const D: usize>(&mut self, sensed: SensedRobot<'_, D>) -> Option<Vector<D>> {
        self.seen.push((sensed.robot, sensed.step, sensed.controller.neighbours().len()));
        // Brake: the opposite of the robot's velocity.
        Some(-sensed.controller.own().p)
    }
}

#[test]
fn remote_robots_are_served_in_order_and_override_their_command_on_any_thread_count() {
    let s = spec(Scenario::paper_free(), AGENTS, 10);
    let (mut one, mut two) = (Echo::default(), Echo::default());
    let a = recorded(&s, 1, &mut one);
    let b = recorded(&s, 2, &mut two);
    assert_eq!(a.1, b.1);
    assert!(a.0 == b.0);
    assert_eq!(one.seen, two.seen);
    // Each step, the three robots in robot order, shown their neighbours.
    assert_eq!(one.seen.len(), 3 * 10);
    for (k, chunk) in one.seen.chunks(3).enumerate() {
        let robots: Vec<usize> = chunk.iter().map(|s| s.0).collect();
        assert_eq!(robots, Echo::ROBOTS);
        assert!(chunk.iter().all(|s| s.1 == k as u32), "{chunk:?}");
        assert!(chunk.iter().map(|s| s.2).sum::<usize>() > 0, "{chunk:?}");
    }
    // The remote's commands were used: without it the run differs.
    assert_ne!(a.1, recorded(&s, 2, &mut NoRemote).1);
}

fn flocktune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().expect("the binary runs")
}

fn stdout_with_threads(args: &[&str], threads: &str) -> String {
    let mut all = args.to_vec();
    all.extend(["--threads", threads, "--json"]);
    let out = flocktune(&all);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn simulate_and_verify_print_the_same_json_for_one_and_two_threads() {
    // Table I's 115-robot row, for a flock of any size.
    let gains = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/data/table1-115.toml");
    let agents = AGENTS.to_string();
    let simulate = ["simulate", "--agents", &agents, "--steps", "20", "--gains", gains];
    assert_eq!(stdout_with_threads(&simulate, "1"), stdout_with_threads(&simulate, "2"));
    let verify = ["verify", "--agents", &agents, "--steps", "15", "--trials", "3", "--gains", gains];
    assert_eq!(stdout_with_threads(&verify, "1"), stdout_with_threads(&verify, "2"));
}
