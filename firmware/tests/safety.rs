//! The on-board safety filter: robots on collision courses keep their
//! distance, a robot driven at an obstacle stops outside it, and over
//! random neighbourhoods the filtered command meets every barrier (or the
//! filter says it cannot) and leaves a command that meets them alone.

use flocktune_firmware::control::obstacle::ObstacleShape;
use flocktune_firmware::control::safety::barrier::{neighbour_barrier, obstacle_barrier};
use flocktune_firmware::control::safety::{Outcome, SafetyFilter};
use flocktune_firmware::{AgentState, ControlLaw, Controller, TargetTerm, Vector};
use flocktune_shared::{FlockParams, Gains, RobotModel, ValidRobot};
use proptest::prelude::*;

const MAX_ACCEL: f32 = 100.0;
const MARGIN: f32 = 0.2;
const GAMMA: f32 = 1.0;

fn robot() -> ValidRobot {
    RobotModel { max_accel: Some(MAX_ACCEL), ..RobotModel::PAPER }.validate().unwrap()
}

fn controller() -> Controller<2, 64, 8> {
    let law = ControlLaw::new(
        FlockParams::PAPER.validate().unwrap(),
        Gains::paper(45).unwrap().validate().unwrap(),
        TargetTerm::Linear,
    )
    .for_robot(robot());
    Controller::new(law)
}

fn state(q: (f32, f32), p: (f32, f32)) -> AgentState<2> {
    AgentState { q: Vector::<2>::new(q.0, q.1), p: Vector::<2>::new(p.0, p.1) }
}

/// A command to cruise at `velocity`, as hard as the robot allows,
/// ignoring everything in the way.
fn cruise(s: &AgentState<2>, velocity: Vector<2>) -> Vector<2> {
    let u = (velocity - s.p) * 20.0;
    let n = u.norm();
    if n > MAX_ACCEL {
        u * (MAX_ACCEL / n)
    } else {
        u
    }
}

/// Advances a robot by dt under u (u held: p += dt u, q += dt p).
fn step(s: &mut AgentState<2>, u: Vector<2>, dt: f32) {
    s.p += u * dt;
    s.q += s.p * dt;
}

#[test]
fn two_robots_on_a_head_on_course_never_come_closer_than_the_bound() {
    let filter = SafetyFilter::new(robot(), MARGIN, GAMMA).unwrap();
    // Closing speeds up to 40: the robots sense each other at r = 7.8, and
    // sqrt(2 x 2 brake (r - 1.2)) = 49 is the fastest closing they can stop
    // from there.
    for (speed, offset) in [(10.0, 0.0), (20.0, 0.0), (20.0, 0.3), (5.0, 0.05)] {
        let mut a = state((0.0, 0.0), (speed, 0.0));
        let mut b = state((20.0, offset), (-speed, 0.0));
        let (goal_a, goal_b) = (Vector::<2>::new(speed, 0.0), Vector::<2>::new(-speed, 0.0));
        let mut closest = f32::INFINITY;
        let (mut ca, mut cb) = (controller(), controller());
        for _ in 0..400 {
            ca.begin(a);
            ca.sense_neighbour(b);
            cb.begin(b);
            cb.sense_neighbour(a);
            let ua = filter.filter(&mut ca, cruise(&a, goal_a));
            let ub = filter.filter(&mut cb, cruise(&b, goal_b));
            assert_ne!(
                ua.outcome,
                Outcome::Infeasible,
                "speed {speed}: a {a:?} b {b:?} d {}",
                (a.q - b.q).norm()
            );
            assert!(ua.u.norm() <= MAX_ACCEL * (1.0 + 1e-5) && ub.u.norm() <= MAX_ACCEL * (1.0 + 1e-5));
            step(&mut a, ua.u, 0.02);
            step(&mut b, ub.u, 0.02);
            closest = closest.min((a.q - b.q).norm());
        }
        // Contact is 2 x radius = 1; the filter aims for 1.2.
        assert!(closest >= 1.0, "speed {speed}, offset {offset}: closest {closest}");
        // Unfiltered, the same pulls drive them through each other.
        let (mut a, mut b) = (state((0.0, 0.0), (speed, 0.0)), state((20.0, offset), (-speed, 0.0)));
        let mut unfiltered = f32::INFINITY;
        for _ in 0..400 {
            let (ua, ub) = (cruise(&a, goal_a), cruise(&b, goal_b));
            step(&mut a, ua, 0.02);
            step(&mut b, ub, 0.02);
            unfiltered = unfiltered.min((a.q - b.q).norm());
        }
        assert!(unfiltered < 1.0, "the course is a collision course: {unfiltered}");
    }
}

#[test]
fn a_robot_driven_at_an_obstacle_stops_outside_it() {
    let filter = SafetyFilter::new(robot(), MARGIN, GAMMA).unwrap();
    let shapes = [
        ObstacleShape::Wall { point: Vector::<2>::new(10.0, 0.0), normal: Vector::<2>::new(-1.0, 0.0) },
        ObstacleShape::Sphere { centre: Vector::<2>::new(13.0, 0.0), radius: 3.0 },
    ];
    for shape in shapes {
        let clearance = |q: &Vector<2>| match shape {
            ObstacleShape::Wall { point, normal } => normal.dot(&(q - point)),
            ObstacleShape::Sphere { centre, radius } => (q - centre).norm() - radius,
        };
        // Sensed at r' = 4.68: 20 is slower than sqrt(2 brake (r' - 0.7)) = 27.
        let mut a = state((0.0, 0.0), (20.0, 0.0));
        let mut ctl = controller();
        let mut least = f32::INFINITY;
        for _ in 0..400 {
            ctl.begin(a);
            ctl.sense_obstacle(&shape);
            let out = filter.filter(&mut ctl, cruise(&a, Vector::<2>::new(20.0, 0.0)));
            assert_ne!(out.outcome, Outcome::Infeasible);
            step(&mut a, out.u, 0.02);
            least = least.min(clearance(&a.q));
        }
        // The body (radius 0.5) stays out; it comes to rest near radius + margin.
        assert!(least >= 0.5, "{shape:?}: least clearance {least}");
        assert!(
            clearance(&a.q) < 1.5 && a.p.norm() < 0.5,
            "{shape:?}: stopped at {} moving {}",
            clearance(&a.q),
            a.p.norm()
        );
    }
}

#[test]
fn when_no_command_is_safe_the_robot_brakes_as_documented() {
    let filter = SafetyFilter::new(robot(), MARGIN, GAMMA).unwrap();
    let mut ctl = controller();
    // Four neighbours inside the safe distance on every side: each demands
    // a push away from it, together impossible.
    ctl.begin(state((0.0, 0.0), (3.0, 4.0)));
    for (x, y) in [(0.9, 0.0), (-0.9, 0.0), (0.0, 0.9), (0.0, -0.9)] {
        ctl.sense_neighbour(state((x, y), (0.0, 0.0)));
    }
    let out = filter.filter(&mut ctl, Vector::<2>::new(10.0, 0.0));
    assert_eq!(out.outcome, Outcome::Infeasible);
    // Braking against the velocity (3, 4) at the octagon's apothem.
    let brake = filter.brake::<2>();
    assert!((out.u - Vector::<2>::new(-0.6, -0.8) * brake).norm() < 1e-3, "{}", out.u);
    assert!((brake - MAX_ACCEL * 0.923_879_5).abs() < 1e-3);
}

/// The paper's 45-robot law for the test robot, and its safety filter.
fn law_and_filter() -> (ControlLaw, SafetyFilter) {
    let law = ControlLaw::new(
        FlockParams::PAPER.validate().unwrap(),
        Gains::paper(45).unwrap().validate().unwrap(),
        TargetTerm::Linear,
    )
    .for_robot(robot());
    (law, SafetyFilter::new(robot(), MARGIN, GAMMA).unwrap())
}

#[test]
fn extreme_finite_states_still_give_a_finite_command() {
    use flocktune_firmware::link::hil::Responder;
    use flocktune_shared::frame::{ControlStatus, ObstacleFrame, SenseFrame, StateFrame};
    // Found by fuzzing the image's frame path (fuzz/regressions/frame_decode):
    // a speed of 3.7e19, whose square overflows f32, made the braking
    // command infinite.
    let (law, filter) = law_and_filter();
    let mut responder: Responder<64, 8> = Responder::new(Some(law), Some(filter));
    let frame = SenseFrame {
        seq: 1,
        dimension: 3,
        own: StateFrame { q: [3.910_723e-22, 4.9599e-41, 4.646_876e-38], p: [8.5e-44, 3.689_349e19, 0.0] },
        target: StateFrame {
            q: [2.369_427_8e-38, 2.378_396e-38, 2.369_427_8e-38],
            p: [2.369_427_8e-38, 2.351_060_7e-38, 2.372_871_7e-38],
        },
        neighbours: [StateFrame {
            q: [2.351_060_7e-38, 4.429_986_8e-38, 2.369_427_8e-38],
            p: [2.369_427_8e-38, 7.320_747_5e-19, 2.369_445_5e-38],
        }]
        .into_iter()
        .collect(),
        obstacles: [ObstacleFrame::Wall { point: [0.0; 3], normal: [4.160_012_4e-31, 0.0, 7.18e-42] }]
            .into_iter()
            .collect(),
    };
    let reply = responder.respond(&frame);
    assert!(reply.u.iter().all(|u| u.is_finite()), "{reply:?}");
    assert_eq!(reply.status, ControlStatus::Braking);
    // Braking against the velocity (along y), at the cube's apothem.
    let brake = filter.brake::<3>();
    assert!((reply.u[1] + brake).abs() < 1e-3 * brake && reply.u[0].abs() < 1e-3, "{reply:?}");
    // The braking command for the largest finite speeds, in every direction, is finite too.
    let mut ctl = controller();
    for p in [(f32::MAX, f32::MAX), (-f32::MAX, 1.0), (1e-45, -f32::MAX)] {
        ctl.begin(state((0.0, 0.0), p));
        for (x, y) in [(0.9, 0.0), (-0.9, 0.0), (0.0, 0.9), (0.0, -0.9)] {
            ctl.sense_neighbour(state((x, y), (0.0, 0.0)));
        }
        let out = filter.filter(&mut ctl, Vector::<2>::new(1.0, 0.0));
        assert!(out.u.iter().all(|u| u.is_finite()) && out.u.norm() <= MAX_ACCEL, "{p:?}: {}", out.u);
    }
    // Tiny speeds, down to the smallest subnormal, brake at the apothem too.
    for p in [(1e-10, 0.0), (0.0, -1e-20), (1e-30, 1e-30), (1e-45, 0.0)] {
        ctl.begin(state((0.0, 0.0), p));
        for (x, y) in [(0.9, 0.0), (-0.9, 0.0), (0.0, 0.9), (0.0, -0.9)] {
            ctl.sense_neighbour(state((x, y), (0.0, 0.0)));
        }
        let out = filter.filter(&mut ctl, Vector::<2>::new(1.0, 0.0));
        assert_eq!(out.outcome, Outcome::Infeasible);
        let brake = filter.brake::<2>();
        assert!((out.u.norm() - brake).abs() < 1e-3 * brake, "{p:?}: {}", out.u);
    }
}

#[test]
fn a_filter_needs_a_braking_limit_and_valid_settings() {
    use flocktune_firmware::control::safety::SafetyError;
    assert_eq!(SafetyFilter::new(ValidRobot::PAPER, MARGIN, GAMMA), Err(SafetyError::NoAccelLimit));
    assert_eq!(SafetyFilter::new(robot(), f32::NAN, GAMMA), Err(SafetyError::Margin));
    assert_eq!(SafetyFilter::new(robot(), MARGIN, 0.0), Err(SafetyError::Gamma));
}

fn neighbourhood() -> impl Strategy<Value = (AgentState<2>, Vec<AgentState<2>>, Vec<f32>, Vector<2>)> {
    let pair = || (-20.0f32..20.0, -20.0f32..20.0);
    let neighbour = (1.3f32..7.5, 0.0f32..std::f32::consts::TAU, pair())
        .prop_map(|(d, angle, (vx, vy))| state((d * angle.cos(), d * angle.sin()), (vx, vy)));
    (
        pair(),
        proptest::collection::vec(neighbour, 0..10),
        proptest::collection::vec(1.0f32..4.0, 0..3),
        (-150.0f32..150.0, -150.0f32..150.0),
    )
        .prop_map(|((vx, vy), nbs, walls, (ux, uy))| {
            (state((0.0, 0.0), (vx, vy)), nbs, walls, Vector::<2>::new(ux, uy))
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn the_filtered_command_meets_every_barrier_or_says_it_cannot(
        (own, nbs, walls, u) in neighbourhood()
    ) {
        let filter = SafetyFilter::new(robot(), MARGIN, GAMMA).unwrap();
        let mut ctl = controller();
        ctl.begin(own);
        for nb in &nbs {
            ctl.sense_neighbour(*nb);
        }
        // Walls at the given distances, facing the robot from the +x, +y and -x sides.
        let normals = [(-1.0, 0.0), (0.0, -1.0), (1.0, 0.0)];
        for (k, d) in walls.iter().enumerate() {
            let (nx, ny) = normals[k];
            let shape = ObstacleShape::Wall { point: Vector::<2>::new(-nx * d, -ny * d), normal: Vector::<2>::new(nx, ny) };
            ctl.sense_obstacle(&shape);
        }
        let brake = filter.brake::<2>();
        let mut barriers: Vec<_> = ctl
            .neighbours()
            .filter_map(|nb| neighbour_barrier(&own.q, &own.p, &nb.q, &nb.p, 1.0 + MARGIN, brake, GAMMA))
            .collect();
        barriers.extend(ctl.beta_agents().filter_map(|b| obstacle_barrier(&own.q, &own.p, &b.q, 0.5 + MARGIN, brake, GAMMA)));
        let meets = |v: &Vector<2>, tol: f32| {
            barriers.iter().all(|c| c.a[0] * v.x + c.a[1] * v.y <= c.b + tol * (1.0 + c.b.abs() + v.norm()))
        };
        let out = filter.filter(&mut ctl, u);
        // Within each face of the octagon (rule S3), to the rounding the
        // filter's programme allows (a relative 1e-5, `qp::nearest_feasible`).
        let within_polygon = |v: &Vector<2>| {
            (0..8).all(|k| {
                let angle = k as f32 * std::f32::consts::FRAC_PI_4;
                angle.cos() * v.x + angle.sin() * v.y <= brake + 1e-5 * (1.0 + brake + v.norm())
            })
        };
        match out.outcome {
            Outcome::Unchanged => {
                prop_assert_eq!(out.u, u);
                prop_assert!(meets(&u, 0.0) && within_polygon(&u));
            }
            Outcome::Modified => {
                prop_assert!(meets(&out.u, 1e-4), "{} violates a barrier", out.u);
                prop_assert!(within_polygon(&out.u), "{} leaves the polygon", out.u);
            }
            Outcome::Infeasible => {
                let expected = if own.p.norm() > 0.0 { brake } else { 0.0 };
                prop_assert!((out.u.norm() - expected).abs() < 1e-2, "braking {}", out.u.norm());
            }
        }
        // A command that meets every barrier and lies well inside the polygon is left alone.
        if meets(&u, 0.0) && u.norm() < brake * 0.9 {
            prop_assert_eq!(out.outcome, Outcome::Unchanged);
        }
    }
}

#[test]
fn a_responder_answers_each_dimension_the_same_whatever_came_before() {
    use flocktune_firmware::link::hil::Responder;
    use flocktune_shared::frame::{ObstacleFrame, SenseFrame, StateFrame};
    let (law, filter) = law_and_filter();
    let frame = |dimension: u8| {
        let mut f = SenseFrame {
            seq: 7,
            dimension,
            own: StateFrame { q: [0.0, 0.0, 0.0], p: [1.0, 0.0, 0.0] },
            target: StateFrame { q: [40.0, 5.0, 0.0], p: [1.0, 0.0, 0.0] },
            neighbours: heapless::Vec::new(),
            obstacles: heapless::Vec::new(),
        };
        for k in 0..12 {
            let z = if dimension == 3 { 0.3 } else { 0.0 };
            let q = [1.2 * (k % 4) as f32 - 1.5, 1.1 * (k / 4) as f32 - 1.0, z];
            f.neighbours.push(StateFrame { q, p: [0.4, -0.2, 0.0] }).unwrap();
        }
        f.obstacles.push(ObstacleFrame::Wall { point: [2.0, 0.0, 0.0], normal: [-1.0, 0.0, 0.0] }).unwrap();
        f
    };
    // This build (the crate's default features) serves both dimensions.
    assert!(Responder::<8, 2>::serves(2) && Responder::<8, 2>::serves(3));
    assert!(!Responder::<8, 2>::serves(1) && !Responder::<8, 2>::serves(4));
    let (planar, spatial) = (frame(2), frame(3));
    let mut fresh2: Responder<8, 2> = Responder::new(Some(law), Some(filter));
    let mut fresh3: Responder<8, 2> = Responder::new(Some(law), Some(filter));
    let first2 = fresh2.respond(&planar);
    let first3 = fresh3.respond(&spatial);
    assert_ne!(first2.u, [0.0; 3]);
    assert_ne!(first3.u, [0.0; 3]);
    // One responder switching between dimensions answers each frame as a
    // fresh one does (its controller is replaced, nothing carried over).
    let mut switching: Responder<8, 2> = Responder::new(Some(law), Some(filter));
    for _ in 0..3 {
        assert_eq!(switching.respond(&spatial), first3);
        assert_eq!(switching.respond(&planar), first2);
    }
    let mut bad = planar.clone();
    bad.dimension = 4;
    assert_eq!(switching.respond(&bad).status, flocktune_shared::frame::ControlStatus::BadDimension);
    assert_eq!(switching.respond(&planar), first2);
}

#[test]
fn under_sampled_barriers_a_responder_remembers_each_period_s_command_once() {
    use flocktune_firmware::control::safety::sampled::{Cooperation, Recall, World};
    use flocktune_firmware::link::hil::Responder;
    use flocktune_shared::conditions::UpdateRule;
    use flocktune_shared::frame::{SenseFrame, StateFrame};
    use flocktune_shared::robot::Disturbance;
    let (law, filter) = law_and_filter();
    // A delay of two periods: the robot predicts itself from its last two commands.
    let world = World {
        dt: 0.02,
        update: UpdateRule::Exact,
        disturbance: Disturbance { delay: 2, ..Disturbance::NONE },
        cooperation: Cooperation::Shared,
        sight: None,
    };
    let sampled = filter.in_world(world).unwrap();
    let frame = |seq: u32| {
        let x = 0.3 * seq as f32;
        let mut f = SenseFrame {
            seq,
            dimension: 2,
            own: StateFrame { q: [x, 0.0, 0.0], p: [8.0, 0.0, 0.0] },
            target: StateFrame { q: [60.0, 0.0, 0.0], p: [8.0, 0.0, 0.0] },
            neighbours: heapless::Vec::new(),
            obstacles: heapless::Vec::new(),
        };
        f.neighbours.push(StateFrame { q: [x + 3.0, 0.1, 0.0], p: [0.0, 0.0, 0.0] }).unwrap();
        f
    };
    // What the simulator does for one robot: filter with what it recalls,
    // then remember the command applied.
    let mut ctl: Controller<2, 64, 8> = Controller::new(law);
    let mut recall = Recall::<2>::new();
    let mut expected = Vec::new();
    for seq in 1..=6 {
        let f = frame(seq);
        ctl.begin(state((f.own.q[0], f.own.q[1]), (f.own.p[0], f.own.p[1])));
        ctl.sense_neighbour(state((f.neighbours[0].q[0], f.neighbours[0].q[1]), (0.0, 0.0)));
        let mut out = ctl.control(&state((f.target.q[0], f.target.q[1]), (8.0, 0.0)));
        sampled.apply_recalling(&mut ctl, &mut out, Some(&recall));
        recall.remember(&out.u, sampled.sampled().unwrap());
        expected.push([out.u[0], out.u[1], 0.0]);
    }
    let mut plain: Responder<64, 8> = Responder::new(Some(law), Some(sampled));
    let answers: Vec<[f32; 3]> = (1..=6).map(|seq| plain.respond(&frame(seq)).u).collect();
    assert_eq!(answers, expected);
    // The same periods with frames sent again (their answers lost): each
    // answered as the first time, and the later ones as without the repeats.
    let mut resent: Responder<64, 8> = Responder::new(Some(law), Some(sampled));
    for seq in 1..=6 {
        let first = resent.respond(&frame(seq)).u;
        for _ in 0..(seq % 3) {
            assert_eq!(resent.respond(&frame(seq)).u, first, "frame {seq} sent again");
        }
        assert_eq!(first, expected[seq as usize - 1], "frame {seq}");
    }
    // The commands differ from what a robot that forgot them would answer.
    let mut forgetful: Responder<64, 8> = Responder::new(Some(law), Some(sampled));
    let forgot: Vec<[f32; 3]> = (1..=6)
        .map(|seq| {
            forgetful = Responder::new(Some(law), Some(sampled));
            forgetful.respond(&frame(seq)).u
        })
        .collect();
    assert_ne!(forgot, expected, "the test shows nothing: recalling changed no command");
    let modified = (1..=6)
        .filter(|&seq| {
            plain.respond(&frame(seq + 10)).status == flocktune_shared::frame::ControlStatus::Filtered
        })
        .count();
    assert!(modified > 0, "the filter never changed a command: the test shows little");
}

#[test]
fn a_barrier_nearly_along_an_axis_is_met_where_it_meets_the_polygon() {
    // Found by the property above: a neighbour almost straight behind a
    // robot backing into it, a command straight up. The corner of the
    // barrier and the polygon's top face was found along a direction set
    // by rounding (a basis vector nearly along the barrier's normal), 0.018
    // inside the barrier.
    let own = state((0.0, 0.0), (-12.470152, 0.0));
    let nb = state((-1.8062736, 0.002680635), (0.0, 15.4382105));
    let u = Vector::<2>::new(0.0, 105.826256);
    let filter = SafetyFilter::new(robot(), MARGIN, GAMMA).unwrap();
    let mut ctl = controller();
    ctl.begin(own);
    ctl.sense_neighbour(nb);
    let brake = filter.brake::<2>();
    let c = neighbour_barrier(&own.q, &own.p, &nb.q, &nb.p, 1.0 + MARGIN, brake, GAMMA).unwrap();
    let out = filter.filter(&mut ctl, u);
    assert_eq!(out.outcome, Outcome::Modified);
    let excess = c.a[0] * out.u.x + c.a[1] * out.u.y - c.b;
    assert!(excess <= 1e-5 * (1.0 + c.b.abs() + out.u.norm()), "{} is {excess} inside the barrier", out.u);
    assert!((out.u.y - brake).abs() < 1e-3, "{}", out.u);
}
