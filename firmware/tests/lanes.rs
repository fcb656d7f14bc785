//! The controller on lanes gives each robot the bits of the robot's own
//! scalar controller: random frames in 2-D and 3-D, 4 and 8 lanes, partly
//! filled lane groups, full buffers with items dropped, non-finite inputs,
//! overflowing coordinates, acceleration limits and both target terms.

use flocktune_firmware::control::lanes::ControllerLanes;
use flocktune_firmware::{
    AgentState, Control, ControlLaw, Controller, ObstacleShape, Status, TargetTerm, Vector,
};
use flocktune_shared::{FlockParams, Gains, RobotModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One robot's frame: its state, what it senses and the target.
struct Frame<const D: usize> {
    own: AgentState<D>,
    neighbours: Vec<AgentState<D>>,
    obstacles: Vec<ObstacleShape<D>>,
    target: AgentState<D>,
}

fn vector<const D: usize>(rng: &mut ChaCha8Rng, half_width: f32) -> Vector<D> {
    Vector::<D>::from_fn(|_, _| rng.gen_range(-half_width..half_width))
}

/// A value that is not finite, or so large that u overflows.
fn wild(rng: &mut ChaCha8Rng) -> f32 {
    [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 3e38, -3e38, 1e30][rng.gen_range(0..6)]
}

/// A random frame around a robot near the origin: neighbours inside and a
/// (in half the frames) a little beyond the range r = 8.4, up to `max_neighbours` of them;
/// spheres and walls; now and then a wild coordinate somewhere.
fn frame<const D: usize>(rng: &mut ChaCha8Rng, max_neighbours: usize, max_obstacles: usize) -> Frame<D> {
    let own = AgentState { q: vector(rng, 20.0), p: vector(rng, 3.0) };
    // Half the frames have every neighbour in range, so buffers overflow.
    let spread = if rng.gen_bool(0.5) { 5.0 } else { 9.0 };
    let near = |rng: &mut ChaCha8Rng| AgentState { q: own.q + vector(rng, spread), p: vector(rng, 3.0) };
    let mut f = Frame {
        own,
        neighbours: (0..rng.gen_range(0..=max_neighbours)).map(|_| near(rng)).collect(),
        obstacles: (0..rng.gen_range(0..=max_obstacles))
            .map(|_| {
                if rng.gen_bool(0.5) {
                    ObstacleShape::Sphere {
                        centre: own.q + vector(rng, 12.0),
                        radius: rng.gen_range(0.5..4.0),
                    }
                } else {
                    let normal = vector::<D>(rng, 1.0);
                    let normal = if normal.norm() > 1e-3 {
                        normal.normalize()
                    } else {
                        Vector::<D>::from_fn(|i, _| if i == 0 { 1.0 } else { 0.0 })
                    };
                    ObstacleShape::Wall { point: own.q + vector(rng, 8.0), normal }
                }
            })
            .collect(),
        target: AgentState { q: vector(rng, 40.0), p: vector(rng, 3.0) },
    };
    // Ties in distance now and then: the ranking's order on the state decides.
    if f.neighbours.len() > 2 && rng.gen_bool(0.2) {
        let twin = AgentState { q: f.neighbours[0].q, p: vector(rng, 3.0) };
        f.neighbours[1] = twin;
    }
    if rng.gen_bool(0.12) {
        let c = rng.gen_range(0..D);
        match rng.gen_range(0..5) {
            0 => f.own.q[c] = wild(rng),
            1 => f.own.p[c] = wild(rng),
            2 => f.target.q[c] = wild(rng),
            3 if !f.neighbours.is_empty() => {
                let j = rng.gen_range(0..f.neighbours.len());
                f.neighbours[j].p[c] = wild(rng);
            }
            _ => f.target.p[c] = wild(rng),
        }
    }
    f
}

/// Feeds `frame` to a controller, as the simulator does.
fn feed<const D: usize, const N: usize, const K: usize>(ctl: &mut Controller<D, N, K>, frame: &Frame<D>) {
    ctl.begin(frame.own);
    for nb in &frame.neighbours {
        ctl.sense_neighbour(*nb);
    }
    for ob in &frame.obstacles {
        ctl.sense_obstacle(ob);
    }
}

/// What the statuses, saturation and drops of the compared outputs were.
#[derive(Default)]
struct Seen {
    ok: u32,
    non_finite: u32,
    overflow: u32,
    saturated: u32,
    dropped: u32,
    lanes: u64,
}

fn assert_same_bits<const D: usize>(lanes: &Control<D>, scalar: &Control<D>, case: usize, k: usize) {
    let bits = |c: &Control<D>| c.u.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(lanes), bits(scalar), "case {case}, lane {k}: u {:?} against {:?}", lanes.u, scalar.u);
    assert_eq!(
        (lanes.status, lanes.dropped_neighbours, lanes.dropped_obstacles, lanes.saturated),
        (scalar.status, scalar.dropped_neighbours, scalar.dropped_obstacles, scalar.saturated),
        "case {case}, lane {k}"
    );
}

fn compare<const D: usize, const N: usize, const K: usize, const L: usize>(seed: u64, cases: usize) -> Seen {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut seen = Seen::default();
    for case in 0..cases {
        let params = FlockParams::PAPER.validate().unwrap();
        let gains = Gains::paper([20, 45, 115][rng.gen_range(0..3)]).unwrap().validate().unwrap();
        let term = if rng.gen_bool(0.5) { TargetTerm::Linear } else { TargetTerm::Bounded };
        let mut law = ControlLaw::new(params, gains, term);
        if rng.gen_bool(0.5) {
            let robot = RobotModel { max_accel: Some(rng.gen_range(0.5..30.0)), ..RobotModel::PAPER };
            law = law.for_robot(robot.validate().unwrap());
        }
        let mut lanes: ControllerLanes<D, N, K, L> = ControllerLanes::new(law);
        let mut scalar: Controller<D, N, K> = Controller::new(law);
        // Some groups run with fewer robots than lanes.
        let n = if rng.gen_bool(0.3) { rng.gen_range(1..=L) } else { L };
        let frames: Vec<Frame<D>> = (0..n).map(|_| frame(&mut rng, N + 6, K + 2)).collect();
        for (k, f) in frames.iter().enumerate() {
            feed(lanes.robot(k).unwrap(), f);
        }
        let targets: Vec<AgentState<D>> = frames.iter().map(|f| f.target).collect();
        let mut out = vec![scalar.control(&targets[0]); L];
        assert_eq!(lanes.control(&targets, &mut out), n);
        for (k, f) in frames.iter().enumerate() {
            feed(&mut scalar, f);
            let alone = scalar.control(&f.target);
            assert_same_bits(&out[k], &alone, case, k);
            match alone.status {
                Status::Ok => seen.ok += 1,
                Status::NonFiniteInput => seen.non_finite += 1,
                Status::Overflow => seen.overflow += 1,
            }
            seen.saturated += u32::from(alone.saturated);
            seen.dropped += u32::from(alone.dropped_neighbours > 0 || alone.dropped_obstacles > 0);
            seen.lanes += 1;
        }
    }
    seen
}

/// Every status, saturated and unsaturated outputs, and full buffers
/// were among the frames compared.
fn assert_every_case_met(seen: &Seen, what: &str) {
    assert!(seen.ok > seen.lanes as u32 / 2, "{what}: {} of {} robots ok", seen.ok, seen.lanes);
    assert!(seen.non_finite > 20, "{what}: {} non-finite", seen.non_finite);
    assert!(seen.overflow > 5, "{what}: {} overflowed", seen.overflow);
    assert!(seen.saturated > 20, "{what}: {} saturated", seen.saturated);
    assert!(seen.dropped > 20, "{what}: {} with items dropped", seen.dropped);
}

#[test]
fn lanes_give_the_scalar_controllers_bits_in_2d() {
    let seen = compare::<2, 8, 2, 8>(1, 1_500);
    assert_every_case_met(&seen, "2-D, 8 lanes, N = 8");
    let seen = compare::<2, 64, 8, 4>(2, 400);
    assert_every_case_met(&seen, "2-D, 4 lanes, N = 64");
}

#[test]
fn lanes_give_the_scalar_controllers_bits_in_3d() {
    let seen = compare::<3, 8, 2, 8>(3, 1_500);
    assert_every_case_met(&seen, "3-D, 8 lanes, N = 8");
    let seen = compare::<3, 64, 8, 8>(4, 300);
    assert_every_case_met(&seen, "3-D, 8 lanes, N = 64");
}

/// A lane group's outputs do not depend on which lanes the robots are in
/// or on what the other lanes hold (a robot's sums are its own).
#[test]
fn a_robots_output_is_the_same_in_any_lane() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let law = ControlLaw::new(
        FlockParams::PAPER.validate().unwrap(),
        Gains::paper(45).unwrap().validate().unwrap(),
        TargetTerm::Linear,
    );
    for case in 0..300 {
        let frames: Vec<Frame<2>> = (0..8).map(|_| frame(&mut rng, 70, 10)).collect();
        let mut lanes: ControllerLanes<2, 64, 8, 8> = ControllerLanes::new(law);
        for (k, f) in frames.iter().enumerate() {
            feed(lanes.robot(k).unwrap(), f);
        }
        let targets: Vec<AgentState<2>> = frames.iter().map(|f| f.target).collect();
        let mut first = vec![lanes.robot(0).unwrap().control(&targets[0]); 8];
        lanes.control(&targets, &mut first);
        // The same robots, rotated by one lane.
        let mut rotated = ControllerLanes::<2, 64, 8, 8>::new(law);
        for (k, f) in frames.iter().enumerate() {
            feed(rotated.robot((k + 1) % 8).unwrap(), f);
        }
        let mut turned: Vec<AgentState<2>> = targets.clone();
        turned.rotate_right(1);
        let mut second = first.clone();
        rotated.control(&turned, &mut second);
        for k in 0..8 {
            assert_same_bits(&second[(k + 1) % 8], &first[k], case, k);
        }
    }
}

/// Lanes whose robots were given controllers of other laws (gains, target
/// terms, limits) each compute with their own robot's law.
#[test]
fn each_lane_computes_with_its_own_robots_law() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for case in 0..300 {
        let laws: Vec<ControlLaw> = (0..8)
            .map(|_| {
                let gains =
                    Gains::paper([20, 45, 60, 90, 115][rng.gen_range(0..5)]).unwrap().validate().unwrap();
                let term = if rng.gen_bool(0.5) { TargetTerm::Linear } else { TargetTerm::Bounded };
                let law = ControlLaw::new(FlockParams::PAPER.validate().unwrap(), gains, term);
                let robot = RobotModel { max_accel: Some(rng.gen_range(0.5..30.0)), ..RobotModel::PAPER };
                if rng.gen_bool(0.5) {
                    law.for_robot(robot.validate().unwrap())
                } else {
                    law
                }
            })
            .collect();
        let mut lanes: ControllerLanes<2, 8, 2, 8> = ControllerLanes::new(laws[0]);
        let frames: Vec<Frame<2>> = (0..8).map(|_| frame(&mut rng, 14, 4)).collect();
        for (k, f) in frames.iter().enumerate() {
            let robot = lanes.robot(k).unwrap();
            *robot = Controller::new(laws[k]);
            feed(robot, f);
        }
        let targets: Vec<AgentState<2>> = frames.iter().map(|f| f.target).collect();
        let mut out = vec![lanes.robot(0).unwrap().control(&targets[0]); 8];
        lanes.control(&targets, &mut out);
        for (k, f) in frames.iter().enumerate() {
            let mut alone: Controller<2, 8, 2> = Controller::new(laws[k]);
            feed(&mut alone, f);
            assert_same_bits(&out[k], &alone.control(&f.target), case, k);
        }
    }
}

/// The range test on lanes flags what the scalar test flags, at random
/// and at the range's edge (r^2 reached exactly, and a few ulps either
/// side), in 2-D and 3-D.
#[test]
fn the_range_test_on_lanes_is_the_scalar_one() {
    fn check<const D: usize>(seed: u64) -> (u32, u32) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let law = ControlLaw::new(
            FlockParams::PAPER.validate().unwrap(),
            Gains::paper(45).unwrap().validate().unwrap(),
            TargetTerm::Linear,
        );
        let r = FlockParams::PAPER.r;
        let mut ctl: Controller<D, 8, 2> = Controller::new(law);
        let (mut near, mut far) = (0, 0);
        for _ in 0..20_000 {
            let own = AgentState { q: vector(&mut rng, 50.0), p: Vector::<D>::zeros() };
            ctl.begin(own);
            let mut q = [flocktune_firmware::control::lanes::Lanes::<8>::splat(0.0); D];
            let mut points = [Vector::<D>::zeros(); 8];
            for (k, point) in points.iter_mut().enumerate() {
                *point = match rng.gen_range(0..3) {
                    0 => own.q + vector(&mut rng, 12.0),
                    // On an axis at r, nudged by up to 4 ulps.
                    _ => {
                        let mut d = Vector::<D>::zeros();
                        let c = rng.gen_range(0..D);
                        d[c] = f32::from_bits((r.to_bits() as i32 + rng.gen_range(-4..=4)) as u32);
                        own.q + d
                    }
                };
                for c in 0..D {
                    q[c].0[k] = point[c];
                }
            }
            let flags = ctl.out_of_range_lanes(&q);
            for (k, point) in points.iter().enumerate() {
                assert_eq!(flags[k], ctl.out_of_range(point), "{point:?} from {:?}", own.q);
                if flags[k] {
                    far += 1;
                } else {
                    near += 1;
                }
            }
        }
        (near, far)
    }
    for (near, far) in [check::<2>(7), check::<3>(8)] {
        assert!(near > 10_000 && far > 10_000, "{near} in range, {far} out");
    }
}
