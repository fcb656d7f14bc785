//! The sampled barriers (rules S5 to S9 of `docs/robot-model.md`), checked
//! against the motion they are derived for: the least command is the least
//! that keeps the next sample brakeable; braking from a brakeable state
//! keeps the gap open under every update rule and any lag; and two robots
//! that both run the filter, sensing each other late and with bounded
//! noise, never touch whatever their controllers ask; nor does a robot
//! that counts on no neighbour (rule S11) touch one that runs no filter.

use flocktune_firmware::control::safety::memory::{NeighbourMemory, MEMORY_PERIODS};
use flocktune_firmware::control::safety::sampled::{
    least_command, least_command_lagged, Cooperation, Motion, Recall, World,
};
use flocktune_firmware::control::safety::{shield, Outcome, SafetyFilter};
use flocktune_firmware::{AgentState, ControlLaw, Controller, TargetTerm, Vector};
use flocktune_shared::conditions::UpdateRule;
use flocktune_shared::robot::Disturbance;
use flocktune_shared::{FlockParams, Gains, RobotModel};
use proptest::prelude::*;

/// One interval h of the exact motion x'' = a, a' = (u - a) / tau (a = u
/// at once without lag), in closed form.
fn exact_substep(x: &mut f64, v: &mut f64, a: &mut f64, u: f64, h: f64, tau: Option<f64>) {
    match tau {
        None => {
            *x += *v * h + 0.5 * u * h * h;
            *v += u * h;
            *a = u;
        }
        Some(tau) => {
            let one_minus_e = -(-h / tau).exp_m1();
            let d = *a - u;
            *x += *v * h + 0.5 * u * h * h + d * tau * (h - tau * one_minus_e);
            *v += u * h + d * tau * one_minus_e;
            *a = u + d * (1.0 - one_minus_e);
        }
    }
}

fn update_rule() -> impl Strategy<Value = UpdateRule> {
    prop_oneof![Just(UpdateRule::Paper), Just(UpdateRule::Exact), (1u32..20).prop_map(UpdateRule::Symplectic)]
}

fn lag() -> impl Strategy<Value = Option<f32>> {
    prop_oneof![Just(None), (0.005f32..0.5).prop_map(Some)]
}

/// Whether the gap x closing at rate v can still stop at braking K / 2 (the
/// braking set of rule S5), with a relative tolerance for rounding.
fn brakeable(x: f64, v: f64, k: f64, tol: f64) -> bool {
    x >= -tol && (v >= 0.0 || v * v <= k * x.max(0.0) + tol)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    /// Rule S5: the least command keeps the next sample brakeable, and no
    /// command noticeably less does.
    #[test]
    fn the_least_command_is_the_least_that_keeps_the_next_sample_brakeable(
        x in -5.0f32..20.0, v in -60.0f32..60.0, dt in 0.001f32..0.1,
        update in update_rule(), lag in lag(), braking in 10.0f32..400.0,
    ) {
        let m = Motion::of(dt, update, lag);
        let Some(a) = least_command(x, v, &m, braking) else {
            // Only a motion that gives the command no grip has none.
            prop_assert!(!(m.cq > 0.0 && m.cv > 0.0));
            return Ok(());
        };
        let k = 2.0 * f64::from(m.beta) * f64::from(braking);
        let next = |a: f64| {
            let xn = f64::from(x) + f64::from(dt) * f64::from(v) + f64::from(m.cq) * a;
            let vn = f64::from(v) + f64::from(m.cv) * a;
            (xn, vn)
        };
        let scale = 1e-4 * (1.0 + f64::from(x).abs() + f64::from(v).abs() * f64::from(dt) + f64::from(a).abs() * f64::from(m.cq));
        let (xn, vn) = next(f64::from(a));
        prop_assert!(brakeable(xn, vn, k, scale * (1.0 + k)), "a = {a}: next ({xn}, {vn}) not brakeable");
        // A command 1 % (and a little) less leaves it unbrakeable.
        let less = f64::from(a) - 0.01 * f64::from(a).abs() - 1e-2 * (1.0 + f64::from(braking));
        let (xl, vl) = next(less);
        prop_assert!(!brakeable(xl, vl, k, 0.0), "a = {a} is not the least: {less} also keeps ({xl}, {vl})");
    }

    /// Rules S5 and S9: the least command under lag keeps the next sample
    /// brakeable beyond the lag's loss from the applied acceleration it
    /// leaves, and no command noticeably less does.
    #[test]
    fn the_least_lagged_command_is_the_least_that_keeps_the_next_sample_brakeable(
        x in -5.0f32..20.0, v in -60.0f32..60.0, dt in 0.001f32..0.1, a0_share in -1.0f32..1.0,
        update in update_rule(), tau in 0.005f32..0.5, braking in 10.0f32..400.0,
    ) {
        let m = Motion::of(dt, update, Some(tau));
        let a0 = a0_share * braking;
        let Some(a) = least_command_lagged(x, v, a0, 0.0, &m, braking) else {
            prop_assert!(!(m.cq > 0.0 && m.cv > 0.0));
            return Ok(());
        };
        let k = 2.0 * f64::from(m.beta) * f64::from(braking);
        let e = f64::from(m.keep);
        let next = |a: f64| {
            let xn = f64::from(x) + f64::from(dt) * f64::from(v) + f64::from(m.cq) * a + f64::from(m.kq) * f64::from(a0);
            let a1 = e * f64::from(a0) + (1.0 - e) * a;
            let loss = (f64::from(braking) - a1).max(0.0) * f64::from(m.lag_tail);
            let vn = f64::from(v) + f64::from(m.cv) * a + f64::from(m.kv) * f64::from(a0) - loss;
            (xn, vn)
        };
        let scale = 1e-4 * (1.0 + f64::from(x).abs() + f64::from(v).abs() + f64::from(a).abs() * f64::from(dt));
        let (xn, vn) = next(f64::from(a));
        prop_assert!(brakeable(xn, vn, k, scale * (1.0 + k)), "a = {a}: next ({xn}, {vn}) not brakeable");
        let less = f64::from(a) - 0.01 * f64::from(a).abs() - 1e-2 * (1.0 + f64::from(braking));
        let (xl, vl) = next(less);
        prop_assert!(!brakeable(xl, vl, k, 0.0), "a = {a} is not the least: {less} also keeps ({xl}, {vl})");
    }

    /// Rule S5's design, with S9: from a brakeable gap (beyond the lag's
    /// loss), holding the braking command keeps the gap open at every
    /// sample, and between samples within the dip of rule S6, under every
    /// update rule, for any lag and any applied acceleration to start from.
    #[test]
    fn braking_from_a_brakeable_gap_keeps_it_open(
        gap in 0.0f64..10.0, share in 0.0f64..1.0, dt in 0.002f64..0.05,
        update in update_rule(), lag in lag(), braking in 20.0f64..400.0, a0_share in -1.0f64..1.0,
    ) {
        let m = Motion::of(dt as f32, update, lag);
        let unknown = braking; // the fastest closing acceleration to start from
        let k = 2.0 * f64::from(m.beta) * braking;
        let a0 = a0_share * unknown;
        let loss = (braking - a0).max(0.0) * f64::from(m.lag_tail);
        // The fastest closing rate the braking set allows at this gap, times share.
        let v = loss - share * (k * gap).sqrt();
        // Simulate the pair's relative motion along the normal: applied a
        // follows the command through the lag, the update rule moves the gap.
        let (mut x, mut rate, mut a) = (gap, v, a0);
        let tau = lag.map(f64::from);
        let mut lowest = x;
        let periods = 20_000;
        for _ in 0..periods {
            match update {
                UpdateRule::Exact => {
                    let n = 50;
                    let h = dt / f64::from(n);
                    for _ in 0..n {
                        exact_substep(&mut x, &mut rate, &mut a, braking, h, tau);
                        lowest = lowest.min(x);
                    }
                }
                _ => {
                    a = tau.map_or(braking, |t| a + (1.0 - (-dt / t).exp()) * (braking - a));
                    match update {
                        UpdateRule::Paper => {
                            x += dt * rate + 0.5 * dt * dt * a;
                            rate += 0.5 * dt * a;
                        }
                        UpdateRule::Symplectic(s) => {
                            let h = dt / f64::from(s);
                            for _ in 0..s {
                                rate += h * a;
                                x += h * rate;
                                lowest = lowest.min(x);
                            }
                        }
                        UpdateRule::Exact => unreachable!(),
                    }
                }
            }
            lowest = lowest.min(x);
            if rate > 0.0 && a >= 0.0 {
                break;
            }
        }
        // Braking throughout, the gap stays open between samples too.
        prop_assert!(lowest >= -1e-6 * (1.0 + gap), "gap fell to {lowest}");
    }
}

/// Extreme finite states (offsets and speeds near f32's range, whose
/// squares overflow) and non-finite inputs give no command that is not
/// finite and no panic: the filter brakes or pushes apart instead.
#[test]
fn extreme_states_give_finite_commands() {
    for update in [UpdateRule::Paper, UpdateRule::Exact, UpdateRule::Symplectic(3)] {
        let m = Motion::of(0.02, update, Some(0.05));
        for (x, v) in [
            (f32::MAX, 0.0),
            (0.0, f32::MAX),
            (-f32::MAX, -f32::MAX),
            (f32::INFINITY, 1.0),
            (f32::NAN, 0.0),
            (1.0, f32::NAN),
        ] {
            for a in [least_command(x, v, &m, 185.0), least_command_lagged(x, v, -200.0, 0.0, &m, 185.0)] {
                assert!(a.is_none_or(f32::is_finite), "{x} {v}: {a:?}");
            }
        }
        let world = World {
            dt: 0.02,
            update,
            disturbance: Disturbance { delay: 2, ..Disturbance::NONE },
            cooperation: Cooperation::Shared,
            sight: None,
        };
        let filter = filter_for(world, Some(0.05));
        let mut ctl = controller(Some(0.05));
        for (far, speed) in [(1e19f32, 0.0f32), (3e38, 1e30), (1.0, 3e38), (2e19, -2e19)] {
            ctl.begin(AgentState { q: Vector::<2>::new(0.0, 0.0), p: Vector::<2>::new(speed, 0.0) });
            ctl.sense_neighbour(AgentState {
                q: Vector::<2>::new(far, 0.0),
                p: Vector::<2>::new(-speed, 0.0),
            });
            let mut recall = Recall::<2>::new();
            for _ in 0..3 {
                let out = filter.filter_recalling(&mut ctl, Vector::<2>::new(50.0, 0.0), Some(&recall));
                assert!(out.u.iter().all(|c| c.is_finite()), "{far} {speed}: {:?}", out);
                recall.remember(&out.u, filter.sampled().unwrap());
            }
        }
    }
}

const MAX_ACCEL: f32 = 100.0;
const RADIUS: f32 = 0.5;
const MARGIN: f32 = 0.2;

/// The simulated world of the two-robot check: what each robot truly does.
#[derive(Clone, Copy, Debug)]
struct Truth {
    q: [f64; 2],
    p: [f64; 2],
    a: [f64; 2],
}

fn filter_for(world: World, lag: Option<f32>) -> SafetyFilter {
    let robot =
        RobotModel { radius: RADIUS, max_accel: Some(MAX_ACCEL), actuator_lag: lag, ..RobotModel::PAPER }
            .validate()
            .unwrap();
    SafetyFilter::new(robot, MARGIN, 1.0).unwrap().in_world(world).unwrap()
}

fn controller(lag: Option<f32>) -> Controller<2, 8, 2> {
    let robot =
        RobotModel { radius: RADIUS, max_accel: Some(MAX_ACCEL), actuator_lag: lag, ..RobotModel::PAPER }
            .validate()
            .unwrap();
    // Sensing far enough that the pair never loses sight of each other (a
    // pair first sensed closing faster than it can stop is beyond any
    // filter's reach).
    let law = ControlLaw::new(
        FlockParams { r: 1000.0, ..FlockParams::PAPER }.validate().unwrap(),
        Gains::paper(20).unwrap().validate().unwrap(),
        TargetTerm::Linear,
    )
    .for_robot(robot);
    Controller::new(law)
}

/// Advances one robot by a period under command u (rule U4, U1 or U2 of
/// `docs/equations.md`, through the lag of rule R2), in f64.
#[allow(clippy::needless_range_loop)] // the coordinates of q, p, a and u side by side
fn advance(t: &mut Truth, u: [f64; 2], dt: f64, update: UpdateRule, lag: Option<f64>) {
    match update {
        UpdateRule::Exact => {
            // The exact solution of q'' = a, a' = (u - a) / tau over each
            // of 20 sub-intervals (the positions between samples seen too).
            let n = 20;
            let h = dt / f64::from(n);
            for _ in 0..n {
                for k in 0..2 {
                    exact_substep(&mut t.q[k], &mut t.p[k], &mut t.a[k], u[k], h, lag);
                }
            }
        }
        _ => {
            for k in 0..2 {
                t.a[k] = lag.map_or(u[k], |tau| t.a[k] + (1.0 - (-dt / tau).exp()) * (u[k] - t.a[k]));
            }
            match update {
                UpdateRule::Paper => {
                    for k in 0..2 {
                        t.q[k] += dt * t.p[k] + 0.5 * dt * dt * t.a[k];
                        t.p[k] += 0.5 * dt * t.a[k];
                    }
                }
                UpdateRule::Symplectic(s) => {
                    let h = dt / f64::from(s);
                    for _ in 0..s {
                        for k in 0..2 {
                            t.p[k] += h * t.a[k];
                            t.q[k] += h * t.p[k];
                        }
                    }
                }
                UpdateRule::Exact => unreachable!(),
            }
        }
    }
}

fn distance(a: &Truth, b: &Truth) -> f64 {
    ((a.q[0] - b.q[0]).powi(2) + (a.q[1] - b.q[1]).powi(2)).sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Rules S5 to S9 and S13 together: two robots that each run the filter
    /// derived for their world (update rule, lag, a delay of up to 3
    /// periods, noise bounded by the filter's k sigma, messages lost up to
    /// 8 periods in a row), remembering their own commands or not, and
    /// whose controllers ask for
    /// anything within the acceleration limit (here: full speed at each
    /// other), never come closer than 2 x radius from a start the filter
    /// can hold (at rest, apart by the braking the margins need).
    #[test]
    fn two_filtered_robots_sensing_late_and_noisily_never_touch(
        update in update_rule(), lag in lag(), delay in 0u32..4, noise in 0.0f32..0.05,
        dt in 0.005f32..0.03, heading in 0.0f64..std::f64::consts::TAU, aim in -0.5f64..0.5, seed in any::<u64>(),
        remembering in any::<bool>(), loss in prop_oneof![Just(0.0f64), 0.0f64..0.8],
    ) {
        let disturbance = Disturbance { position_noise: noise, velocity_noise: noise, delay, loss: loss as f32 };
        let world = World { dt, update, disturbance, cooperation: Cooperation::Shared, sight: None };
        let filter = filter_for(world, lag);
        let mut ctl = controller(lag);
        // With `remembering`, each robot keeps its own commands (rules S7, S9).
        let mut recalls = [Recall::<2>::new(); 2];
        // Each remembers the other's last message (rule S13); a message is
        // lost with probability `loss`, at most MEMORY_PERIODS in a row.
        let mut memories = [NeighbourMemory::<2, 2>::new(), NeighbourMemory::<2, 2>::new()];
        let mut lost_in_a_row = [0u32; 2];
        let mut losing = uniform_draws(seed ^ 0x5DEE_CE66);
        let (dtf, lagf) = (f64::from(dt), lag.map(f64::from));
        // Far enough apart for the margins at rest: the design's reach.
        let start = 6.5;
        let mut robots = [
            Truth { q: [0.0, 0.0], p: [0.0, 0.0], a: [0.0, 0.0] },
            Truth { q: [start * heading.cos(), start * heading.sin()], p: [0.0, 0.0], a: [0.0, 0.0] },
        ];
        let mut history = vec![robots; delay as usize + 1];
        let mut draw = uniform_draws(seed);
        let mut closest = f64::INFINITY;
        let mut infeasible = 0;
        let steps = (3.0 / dtf) as usize;
        for period in 0..steps as u32 {
            let seen = history[0];
            let mut commands = [[0.0f64; 2]; 2];
            for i in 0..2 {
                let j = 1 - i;
                // Noise within the bound the filter covers (k sigma in norm).
                let bound = f64::from(noise) * 5.0 / 2f64.sqrt();
                let own = state_of(&seen[i], 0.0, &mut draw);
                let other = state_of(&seen[j], bound, &mut draw);
                ctl.begin(own);
                // The first message is heard: a neighbour never heard is
                // no neighbour remembered (rule S13 covers the ones it
                // lost; S12 what it has not sensed yet).
                let lost = period > 0 && 0.5 * (losing() + 1.0) < loss && lost_in_a_row[i] < MEMORY_PERIODS;
                if lost {
                    lost_in_a_row[i] += 1;
                } else {
                    lost_in_a_row[i] = 0;
                    ctl.sense_neighbour(other);
                    let _ = memories[i].hear(j as u32, other, None, period);
                }
                memories[i].forget(period);
                // Full acceleration at the other robot, turned by aim.
                let (dx, dy) = (other.q.x - own.q.x, other.q.y - own.q.y);
                let (c, s) = (aim.cos() as f32, aim.sin() as f32);
                let dir = Vector::<2>::new(c * dx - s * dy, s * dx + c * dy);
                let want = dir * (MAX_ACCEL * 0.99 / dir.norm().max(1e-6));
                let recall = remembering.then_some(&recalls[i]);
                let out = filter.filter_remembering(&mut ctl, want, recall, memories[i].unheard(period));
                recalls[i].remember(&out.u, filter.sampled().unwrap());
                if out.outcome == Outcome::Infeasible {
                    infeasible += 1;
                }
                commands[i] = [f64::from(out.u.x), f64::from(out.u.y)];
            }
            for i in 0..2 {
                advance(&mut robots[i], commands[i], dtf, update, lagf);
            }
            closest = closest.min(distance(&robots[0], &robots[1]));
            history.remove(0);
            history.push(robots);
        }
        prop_assert!(closest >= f64::from(2.0 * RADIUS), "closest {closest} (infeasible steps {infeasible})");
    }
}

/// What the uncooperative neighbour of rule S11's check does.
#[derive(Clone, Copy, Debug)]
enum Neighbour {
    /// Runs away from the robot at full acceleration (turned by `aim`) for
    /// `flee` periods, then dies: brakes to rest as hard as it can (rule F1),
    /// then creeps back towards the robot at the bound.
    FleesThenDies { flee: usize, aim: f64 },
    /// Accelerates straight at the robot at the bound from the start.
    Pulls,
}

/// The command that brings velocity `p` to rest as fast as `max_accel`
/// allows without reversing it, under an update whose velocity gains `gain`
/// times the command over a period.
fn braking_to_rest(p: [f64; 2], gain: f64, max_accel: f64) -> [f64; 2] {
    let speed = p[0].hypot(p[1]);
    if speed == 0.0 {
        return [0.0, 0.0];
    }
    let a = (speed / gain).min(max_accel);
    [-a * p[0] / speed, -a * p[1] / speed]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Rule S11: a robot that counts on no neighbour (it takes each pair's
    /// constraint whole, braking alone) and whose controller drives it at
    /// its neighbour with full acceleration never touches a neighbour that
    /// runs no filter and stays within the rule's model: one that flees,
    /// then brakes to rest as hard as it can (a dead robot) and creeps back
    /// at the bound, or pulls at the robot at the bound throughout; sensed
    /// up to 3 periods late and with bounded noise, under every update rule
    /// and the robot's lag (the neighbour's actuators without lag, so that
    /// its braking stops at rest).
    #[test]
    fn a_robot_alone_never_touches_a_neighbour_that_flees_dies_or_pulls(
        update in update_rule(), lag in lag(), delay in 0u32..4, noise in 0.0f32..0.05,
        dt in 0.005f32..0.03, heading in 0.0f64..std::f64::consts::TAU,
        toward in 0.0f32..50.0, pulls in any::<bool>(), flee in 1usize..60, aim in -1.0f64..1.0,
        seed in any::<u64>(),
    ) {
        let disturbance = Disturbance { position_noise: noise, velocity_noise: noise, delay, loss: 0.0 };
        let cooperation = Cooperation::Alone { neighbour_accel: toward };
        let world = World { dt, update, disturbance, cooperation, sight: None };
        let filter = filter_for(world, lag);
        let mut ctl = controller(lag);
        let mut recall = Recall::<2>::new();
        let (dtf, lagf) = (f64::from(dt), lag.map(f64::from));
        let behaviour = if pulls { Neighbour::Pulls } else { Neighbour::FleesThenDies { flee, aim } };
        // The velocity gain of a period's command without lag (the paper's dt / 2).
        let gain = if update == UpdateRule::Paper { 0.5 * dtf } else { dtf };
        let start = 6.5;
        let mut robots = [
            Truth { q: [0.0, 0.0], p: [0.0, 0.0], a: [0.0, 0.0] },
            Truth { q: [start * heading.cos(), start * heading.sin()], p: [0.0, 0.0], a: [0.0, 0.0] },
        ];
        let mut history = vec![robots; delay as usize + 1];
        let mut noise_draw = uniform_draws(seed);
        let bound = f64::from(noise) * 5.0 / 2f64.sqrt();
        let mut closest = f64::INFINITY;
        let mut infeasible = 0;
        for step in 0..(3.0 / dtf) as usize {
            let seen = history[0];
            let own = state_of(&seen[0], 0.0, &mut noise_draw);
            let other = state_of(&seen[1], bound, &mut noise_draw);
            ctl.begin(own);
            ctl.sense_neighbour(other);
            let at = Vector::<2>::new(other.q.x - own.q.x, other.q.y - own.q.y);
            let want = at * (MAX_ACCEL * 0.99 / at.norm().max(1e-6));
            let out = filter.filter_recalling(&mut ctl, want, Some(&recall));
            recall.remember(&out.u, filter.sampled().unwrap());
            if out.outcome == Outcome::Infeasible {
                infeasible += 1;
            }
            // The neighbour acts on the truth.
            let (r, n) = (&robots[0], &robots[1]);
            let (dx, dy) = (r.q[0] - n.q[0], r.q[1] - n.q[1]);
            let d = dx.hypot(dy);
            let pull = f64::from(toward) * 0.99;
            let at_robot = [pull * dx / d, pull * dy / d];
            let theirs = match behaviour {
                Neighbour::Pulls => at_robot,
                Neighbour::FleesThenDies { flee, aim } if step < flee => {
                    let (c, s) = (aim.cos(), aim.sin());
                    let a = f64::from(MAX_ACCEL) * 0.99 / d;
                    [-a * (c * dx - s * dy), -a * (s * dx + c * dy)]
                }
                Neighbour::FleesThenDies { .. } if n.p[0].hypot(n.p[1]) > 1e-9 => {
                    braking_to_rest(n.p, gain, f64::from(MAX_ACCEL))
                }
                Neighbour::FleesThenDies { .. } => at_robot,
            };
            advance(&mut robots[0], [f64::from(out.u.x), f64::from(out.u.y)], dtf, update, lagf);
            advance(&mut robots[1], theirs, dtf, update, None);
            closest = closest.min(distance(&robots[0], &robots[1]));
            history.remove(0);
            history.push(robots);
        }
        prop_assert!(closest >= f64::from(2.0 * RADIUS), "closest {closest} (infeasible steps {infeasible})");
    }
}

/// Uniform draws in [-1, 1] from `seed` (xorshift64*).
fn uniform_draws(seed: u64) -> impl FnMut() -> f64 {
    let mut rng = seed | 1;
    move || {
        rng ^= rng >> 12;
        rng ^= rng << 25;
        rng ^= rng >> 27;
        let x = rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        2.0 * (x as f64 / (1u64 << 53) as f64) - 1.0
    }
}

/// A robot's state as sensed, each coordinate off by up to `bound`.
fn state_of(t: &Truth, bound: f64, draw: &mut impl FnMut() -> f64) -> AgentState<2> {
    let mut off = || (bound * draw()) as f32;
    AgentState {
        q: Vector::<2>::new(t.q[0] as f32 + off(), t.q[1] as f32 + off()),
        p: Vector::<2>::new(t.p[0] as f32 + off(), t.p[1] as f32 + off()),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Rule S12 (with S11: a robot at rest does not share the braking): a
    /// robot that keeps its speed within sight, driven by its controller at
    /// full acceleration along a line, never touches a robot at rest on
    /// that line that it senses only within `sight` (first seen
    /// at the edge of its range, however far it started), under every
    /// update rule, its lag and up to 3 periods of delay; without the rule
    /// the same drive runs into it.
    #[test]
    fn a_robot_that_keeps_within_sight_stops_for_what_it_first_sees_at_its_edge(
        update in update_rule(), lag in lag(), delay in 0u32..4, dt in 0.005f32..0.03,
        sight in 5.0f32..12.0, far in 20.0f64..200.0, off_axis in -0.5f64..0.5,
    ) {
        let kept = closest_on_a_line(update, lag, delay, dt, Some(sight), far, off_axis);
        prop_assert!(kept >= f64::from(2.0 * RADIUS), "closest {kept} keeping within sight");
    }
}

/// The closest a robot driven at full acceleration along +x comes to a
/// robot at rest at (`far`, `off_axis`) that it senses only within `sight`
/// of where it senses itself (always, with no sight), over 6 s.
fn closest_on_a_line(
    update: UpdateRule,
    lag: Option<f32>,
    delay: u32,
    dt: f32,
    sight: Option<f32>,
    far: f64,
    off_axis: f64,
) -> f64 {
    let disturbance = Disturbance { delay, ..Disturbance::NONE };
    let world =
        World { dt, update, disturbance, cooperation: Cooperation::Alone { neighbour_accel: 0.0 }, sight };
    let filter = filter_for(world, lag);
    let mut ctl = controller(lag);
    let mut recall = Recall::<2>::new();
    let (dtf, lagf) = (f64::from(dt), lag.map(f64::from));
    let still = Truth { q: [far, off_axis], p: [0.0, 0.0], a: [0.0, 0.0] };
    let mut robot = Truth { q: [0.0, 0.0], p: [0.0, 0.0], a: [0.0, 0.0] };
    let mut history = vec![robot; delay as usize + 1];
    let mut closest = f64::INFINITY;
    let mut never = || 0.0;
    for _ in 0..(6.0 / dtf) as usize {
        let seen = history[0];
        ctl.begin(state_of(&seen, 0.0, &mut never));
        if sight.is_none_or(|s| distance(&seen, &still) <= f64::from(s)) {
            ctl.sense_neighbour(state_of(&still, 0.0, &mut never));
        }
        let want = Vector::<2>::new(MAX_ACCEL * 0.99, 0.0);
        let out = filter.filter_recalling(&mut ctl, want, Some(&recall));
        recall.remember(&out.u, filter.sampled().unwrap());
        advance(&mut robot, [f64::from(out.u.x), f64::from(out.u.y)], dtf, update, lagf);
        closest = closest.min(distance(&robot, &still));
        history.remove(0);
        history.push(robot);
    }
    closest
}

/// The contrast of rule S12's check: without the rule the same drive, with
/// the robot at rest sensed from the start, reaches a speed it cannot stop
/// from and runs into it.
#[test]
fn without_sight_the_drive_runs_into_what_it_sees_too_late() {
    let kept = closest_on_a_line(UpdateRule::Exact, None, 1, 0.02, Some(8.0), 150.0, 0.0);
    assert!(kept >= f64::from(2.0 * RADIUS), "{kept}");
    // Sensed only within 8 and no speed kept: first seen too late.
    let world = World {
        dt: 0.02,
        update: UpdateRule::Exact,
        disturbance: Disturbance { delay: 1, ..Disturbance::NONE },
        cooperation: Cooperation::Alone { neighbour_accel: 0.0 },
        sight: None,
    };
    let filter = filter_for(world, None);
    let mut ctl = controller(None);
    let mut robot = Truth { q: [0.0, 0.0], p: [0.0, 0.0], a: [0.0, 0.0] };
    let still = Truth { q: [150.0, 0.0], p: [0.0, 0.0], a: [0.0, 0.0] };
    let mut never = || 0.0;
    let mut closest = f64::INFINITY;
    for _ in 0..300 {
        ctl.begin(state_of(&robot, 0.0, &mut never));
        if distance(&robot, &still) <= 8.0 {
            ctl.sense_neighbour(state_of(&still, 0.0, &mut never));
        }
        let out = filter.filter(&mut ctl, Vector::<2>::new(MAX_ACCEL * 0.99, 0.0));
        advance(&mut robot, [f64::from(out.u.x), f64::from(out.u.y)], 0.02, UpdateRule::Exact, None);
        closest = closest.min(distance(&robot, &still));
    }
    assert!(closest < f64::from(2.0 * RADIUS), "{closest}");
}

/// The command a dead robot brakes with (rule F1 under the exact motion):
/// z = p + tau a to rest, -z / dt at most max-accel.
fn dead_braking(t: &Truth, dt: f64, lag: Option<f64>) -> [f64; 2] {
    let tau = lag.unwrap_or(0.0);
    let z = [t.p[0] + tau * t.a[0], t.p[1] + tau * t.a[1]];
    braking_to_rest(z, dt, f64::from(MAX_ACCEL))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Rule S14 with any number of neighbours: up to 8 robots under the
    /// braking check, each driven at full acceleration at another robot (or
    /// the flock's middle), sensing each other up to 3 periods late with
    /// noise within the k-sigma bound, messages lost (each robot
    /// remembering the others' last, S13), actuators lagging, up to two
    /// dying mid-run and braking to rest (rule F1, still broadcasting),
    /// never come closer than 2 x radius + margin, from starts at rest at
    /// least 2 apart; where the candidates fail, the robot brakes to rest,
    /// and that is safe by the check's design (under the shared barriers
    /// alone the same drive finds contacts at once); so too where robots
    /// send the accelerations they apply (rule S15).
    #[test]
    fn robots_under_the_braking_check_never_touch(
        n in 3usize..=8, lag in prop_oneof![Just(None), (0.005f32..0.2).prop_map(Some)], delay in 0u32..4,
        noise in 0.0f32..0.05, dt in 0.005f32..0.03, spacing in 2.0f64..8.0, seed in any::<u64>(),
        loss in prop_oneof![Just(0.0f64), 0.0f64..0.5], dying in 0usize..3, middle in any::<bool>(),
        sends in any::<bool>(),
    ) {
        let disturbance = Disturbance { position_noise: noise, velocity_noise: noise, delay, loss: loss as f32 };
        let cooperation = if sends { Cooperation::BrakingWithAccelerations } else { Cooperation::Braking };
        let world = World { dt, update: UpdateRule::Exact, disturbance, cooperation, sight: None };
        let filter = filter_for(world, lag);
        let mut ctl = controller(lag);
        let mut recalls = [Recall::<2>::new(); 8];
        let mut memories: Vec<NeighbourMemory<2, 8>> = (0..8).map(|_| NeighbourMemory::new()).collect();
        let mut lost_in_a_row = [[0u32; 8]; 8];
        let mut draw = uniform_draws(seed);
        let (dtf, lagf) = (f64::from(dt), lag.map(f64::from));
        // Starts at rest, each pair at least `spacing` apart.
        let mut robots = Vec::new();
        let side = spacing * (n as f64).sqrt() * 2.0;
        while robots.len() < n {
            let q = [side * draw(), side * draw()];
            if robots.iter().all(|r: &Truth| ((r.q[0] - q[0]).powi(2) + (r.q[1] - q[1]).powi(2)).sqrt() >= spacing) {
                robots.push(Truth { q, p: [0.0, 0.0], a: [0.0, 0.0] });
            }
        }
        let steps = (3.0 / dtf) as usize;
        let deaths: Vec<(usize, usize)> = (0..dying.min(n - 1))
            .map(|k| (k, ((0.5 * (draw() + 1.0)) * steps as f64) as usize))
            .collect();
        let aims: Vec<usize> = (0..n).map(|i| (i + 1 + ((0.5 * (draw() + 1.0)) * (n - 1) as f64) as usize % (n - 1)) % n).collect();
        let mut history = vec![robots.clone(); delay as usize + 1];
        let mut closest = f64::INFINITY;
        let mut infeasible = 0;
        let bound = f64::from(noise) * 5.0 / 2f64.sqrt();
        for period in 0..steps {
            let seen = history[0].clone();
            let mut commands = vec![[0.0f64; 2]; n];
            for i in 0..n {
                if deaths.iter().any(|&(k, at)| k == i && period >= at) {
                    commands[i] = dead_braking(&robots[i], dtf, lagf);
                    continue;
                }
                let own = state_of(&seen[i], 0.0, &mut draw);
                ctl.begin(own);
                for j in (0..n).filter(|&j| j != i) {
                    let other = state_of(&seen[j], bound, &mut draw);
                    let lost = period > 0 && 0.5 * (draw() + 1.0) < loss && lost_in_a_row[i][j] < MEMORY_PERIODS;
                    if lost {
                        lost_in_a_row[i][j] += 1;
                    } else {
                        lost_in_a_row[i][j] = 0;
                        // Rule S15: the acceleration j applied when sensed, where
                        // robots send it (a dead one sends none).
                        // Dead by the step sensed, as the simulator has it.
                        let dead = deaths.iter().any(|&(k, at)| k == j && period >= at + delay as usize);
                        // Remembered with its state, as the simulator does.
                        let sent = (sends && !dead).then(|| Vector::<2>::new(seen[j].a[0] as f32, seen[j].a[1] as f32));
                        match sent {
                            Some(a) => ctl.sense_neighbour_sending(other, a),
                            None => ctl.sense_neighbour(other),
                        };
                        let _ = memories[i].hear(j as u32, other, sent, period as u32);
                    }
                }
                memories[i].forget(period as u32);
                let goal = if middle {
                    let (sx, sy) = seen.iter().fold((0.0, 0.0), |(x, y), r| (x + r.q[0], y + r.q[1]));
                    [sx / n as f64, sy / n as f64]
                } else {
                    seen[aims[i]].q
                };
                let dir = Vector::<2>::new((goal[0] - seen[i].q[0]) as f32, (goal[1] - seen[i].q[1]) as f32);
                let want = dir * (MAX_ACCEL * 0.99 / dir.norm().max(1e-6));
                let out = filter.filter_remembering(&mut ctl, want, Some(&recalls[i]), memories[i].unheard(period as u32));
                recalls[i].remember(&out.u, filter.sampled().unwrap());
                if out.outcome == Outcome::Infeasible {
                    infeasible += 1;
                }
                commands[i] = [f64::from(out.u.x), f64::from(out.u.y)];
            }
            for i in 0..n {
                advance(&mut robots[i], commands[i], dtf, UpdateRule::Exact, lagf);
            }
            for i in 0..n {
                for j in i + 1..n {
                    closest = closest.min(distance(&robots[i], &robots[j]));
                }
            }
            history.remove(0);
            history.push(robots.clone());
        }
        prop_assert!(closest >= f64::from(2.0 * RADIUS + MARGIN) - 1e-3, "closest {closest} (infeasible steps {infeasible})");
    }
}

/// A point in the disc of radius `r` from two uniform draws in [-1, 1].
fn in_disc(r: f64, x: f64, y: f64) -> [f64; 2] {
    let (rho, theta) = (r * (0.5 * (x + 1.0)).sqrt(), std::f64::consts::PI * y);
    [rho * theta.cos(), rho * theta.sin()]
}

/// The least gap along `n`, less `safe`, of two robots from the next
/// sample on: each holding its command of `commands` over the coming
/// period, then braking z to rest at its own of `brakes` (rule S14),
/// integrated in f64 through the lag.
fn truest_gap(
    (mut own, mut other): (Truth, Truth),
    mut commands: ([f64; 2], [f64; 2]),
    brakes: (f64, f64),
    n: [f64; 2],
    safe: f64,
    dt: f64,
    lag: Option<f64>,
) -> f64 {
    let gap = |a: &Truth, b: &Truth| n[0] * (a.q[0] - b.q[0]) + n[1] * (a.q[1] - b.q[1]) - safe;
    let sub = 20;
    let h = dt / f64::from(sub);
    let mut truest = f64::INFINITY;
    let periods = ((80.0 / brakes.0 + 10.0 * lag.unwrap_or(0.0)) / dt) as usize + 2;
    for period in 0..periods {
        for _ in 0..sub {
            for c in 0..2 {
                exact_substep(&mut own.q[c], &mut own.p[c], &mut own.a[c], commands.0[c], h, lag);
                exact_substep(&mut other.q[c], &mut other.p[c], &mut other.a[c], commands.1[c], h, lag);
            }
            if period > 0 {
                truest = truest.min(gap(&own, &other));
            }
        }
        if period == 0 {
            truest = truest.min(gap(&own, &other));
        }
        commands = (braking_z(&own, dt, lag, brakes.0), braking_z(&other, dt, lag, brakes.1));
    }
    truest
}

/// The command braking z = p + tau a to rest at `b` (rule S14): -b z / |z|,
/// at most |z| / dt.
fn braking_z(t: &Truth, dt: f64, lag: Option<f64>, b: f64) -> [f64; 2] {
    let tau = lag.unwrap_or(0.0);
    braking_to_rest([t.p[0] + tau * t.a[0], t.p[1] + tau * t.a[1]], dt, b)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// Rule S14's bound: for a robot that knows its own state and a
    /// neighbour sensed exactly whose applied acceleration is unknown, the
    /// least gap the check computes is at most the gap along the pair's
    /// normal at every time from the next sample on, whatever the
    /// neighbour commands over the period within max-accel and whatever it
    /// brakes at from its braking to max-accel, both braking z to rest
    /// after (integrated in f64 through the lag).
    #[test]
    fn the_braking_checks_least_gap_bounds_the_gap(
        dt in 0.005f32..0.03, lag in prop_oneof![Just(None), (0.005f32..0.2).prop_map(Some)],
        draws in proptest::collection::vec(-1.0f64..1.0, 16), distance in 1.2f64..12.0,
        speed_i in 0.0f64..40.0, speed_j in 0.0f64..40.0, decel in 0.0f64..1.0,
    ) {
        let world = World { dt, update: UpdateRule::Exact, disturbance: Disturbance::NONE, cooperation: Cooperation::Braking, sight: None };
        let filter = filter_for(world, lag);
        let sampled = filter.sampled().unwrap();
        let brake = f64::from(filter.brake::<2>());
        let (dtf, lagf) = (f64::from(dt), lag.map(f64::from));
        let a_max = f64::from(MAX_ACCEL);
        // The robot: at the origin, its actuators brought to an applied
        // acceleration by three commands it recalls.
        let mut own = Truth { q: [0.0, 0.0], p: in_disc(speed_i, draws[0], draws[1]), a: [0.0, 0.0] };
        let mut recall = Recall::<2>::new();
        for k in 0..3 {
            let u = in_disc(brake, draws[2 + 2 * k], draws[3 + 2 * k]);
            let uf = Vector::<2>::new(u[0] as f32, u[1] as f32);
            let (mut x, mut v, mut a) = (own.q, own.p, own.a);
            for c in 0..2 {
                exact_substep(&mut x[c], &mut v[c], &mut a[c], f64::from(uf[c]), dtf, lagf);
            }
            own = Truth { q: [0.0, 0.0], p: v, a };
            recall.remember(&uf, sampled);
        }
        let heading = std::f64::consts::PI * draws[8];
        let other = Truth {
            q: [distance * heading.cos(), distance * heading.sin()],
            p: in_disc(speed_j, draws[9], draws[10]),
            a: in_disc(a_max, draws[11], draws[12]),
        };
        let u_i = in_disc(brake, draws[13], draws[14]);
        let u_j = in_disc(a_max, draws[15], draws[0] * draws[9]);
        let b_j = brake + decel * (a_max - brake);
        let f = |t: &Truth| AgentState {
            q: Vector::<2>::new(t.q[0] as f32, t.q[1] as f32),
            p: Vector::<2>::new(t.p[0] as f32, t.p[1] as f32),
        };
        let (seen_i, seen_j) = (f(&own), f(&other));
        let (margins, q, p, applied) = sampled.own_state(filter.brake::<2>(), &seen_i.q, &seen_i.p, Some(&recall));
        prop_assert!((applied.unwrap() - Vector::<2>::new(own.a[0] as f32, own.a[1] as f32)).norm() < 1e-2);
        let uf = Vector::<2>::new(u_i[0] as f32, u_i[1] as f32);
        let mine = shield::Own::at(sampled, &margins, &q, &p, applied.as_ref(), Some(&uf), true);
        let safe = 2.0 * RADIUS + MARGIN;
        let Some(least) = shield::neighbour_gap(sampled, &margins, &mine, &q, Some(&seen_i.q), (&seen_j.q, &seen_j.p, None), (true, true), safe) else {
            return Ok(());
        };
        // The gap along the normal from the next sample on, in f64.
        let n = [-heading.cos(), -heading.sin()];
        let truest = truest_gap((own, other), (u_i, u_j), (brake, b_j), n, f64::from(safe), dtf, lagf);
        prop_assert!(
            truest >= f64::from(least) - 1e-4 * (1.0 + truest.abs()),
            "the check's least gap {least} above the true {truest}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// Rule S14's bound under sensing delay and noise: the robot senses
    /// its own state `delay` periods late and predicts it from the commands
    /// it recalls (S7, S9); it senses the neighbour's state as late, off by
    /// noise within the check's bound (5 standard deviations along any
    /// direction), while the neighbour commands anything within max-accel
    /// over the delay and the coming period. The least gap the check
    /// computes is at most the true gap along the normal it uses (the
    /// sensed offset's) at every time from the next sample on, both
    /// braking z to rest after (integrated in f64 through the lag). Where
    /// robots send their accelerations (rule S15), with the one the
    /// neighbour applied when sensed. Half the cases take the neighbour as
    /// remembered (rule S13): its last message `age` periods older still,
    /// the check's margins aged and its normal the predicted offset's, as
    /// the check takes a neighbour whose messages were lost.
    #[test]
    fn the_braking_checks_least_gap_bounds_the_gap_under_delay_and_noise(
        dt in 0.005f32..0.03, lag in prop_oneof![Just(None), (0.005f32..0.2).prop_map(Some)],
        delay in 0u32..4, noise in (0.0f32..0.05, 0.0f32..0.05), sends in any::<bool>(), bang in any::<bool>(),
        age in prop_oneof![Just(0u32), 1u32..=MEMORY_PERIODS],
        draws in proptest::collection::vec(-1.0f64..1.0, 32), distance in 1.2f64..12.0,
        speed_i in 0.0f64..40.0, speed_j in 0.0f64..40.0, decel in 0.0f64..1.0,
    ) {
        let disturbance = Disturbance { position_noise: noise.0, velocity_noise: noise.1, delay, loss: 0.0 };
        let cooperation = if sends { Cooperation::BrakingWithAccelerations } else { Cooperation::Braking };
        // Rule S15 needs a lag (without one z is p and nothing is sent).
        let lag = if sends { lag.or(Some(0.05)) } else { lag };
        let world = World { dt, update: UpdateRule::Exact, disturbance, cooperation, sight: None };
        let filter = filter_for(world, lag);
        let sampled = filter.sampled().unwrap();
        let brake = f64::from(filter.brake::<2>());
        let (dtf, lagf) = (f64::from(dt), lag.map(f64::from));
        let a_max = f64::from(MAX_ACCEL);
        let period = |t: &mut Truth, u: [f64; 2]| {
            for (c, uc) in u.iter().enumerate() {
                exact_substep(&mut t.q[c], &mut t.p[c], &mut t.a[c], *uc, dtf, lagf);
            }
        };
        let f = |t: &Truth| AgentState {
            q: Vector::<2>::new(t.q[0] as f32, t.q[1] as f32),
            p: Vector::<2>::new(t.p[0] as f32, t.p[1] as f32),
        };
        // The robot: three commands, then the `delay` it recalls since the
        // state it senses now (f32 commands, as it issued them).
        let mut own = Truth { q: [0.0, 0.0], p: in_disc(speed_i, draws[0], draws[1]), a: [0.0, 0.0] };
        let mut recall = Recall::<2>::new();
        let mut seen_i = f(&own);
        for k in 0..3 + delay as usize {
            if k == 3 {
                seen_i = f(&own);
            }
            let u = in_disc(brake, draws[2 + k % 6], draws[8 + k % 6]);
            let uf = Vector::<2>::new(u[0] as f32, u[1] as f32);
            period(&mut own, [f64::from(uf[0]), f64::from(uf[1])]);
            recall.remember(&uf, sampled);
        }
        if delay == 0 {
            seen_i = f(&own);
        }
        // The neighbour as sensed (`delay` periods ago, off by noise within
        // the bound), then its commands over the delay.
        let heading = std::f64::consts::PI * draws[14];
        let mut other = Truth {
            q: [own.q[0] + distance * heading.cos(), own.q[1] + distance * heading.sin()],
            p: in_disc(speed_j, draws[15], draws[16]),
            a: in_disc(a_max, draws[17], draws[18]),
        };
        // `bang`: the extremes the bound must hold at, the neighbour's
        // acceleration at the limit and every command of the delay and the
        // coming period full at the robot.
        let at_robot = [-heading.cos() * a_max, -heading.sin() * a_max];
        if bang {
            let theta = std::f64::consts::PI * draws[17];
            other.a = [a_max * theta.cos() * 0.9999, a_max * theta.sin() * 0.9999];
        }
        let bound = |sigma: f32| f64::from(5.0 * sigma) * 0.999;
        let (eq, ev) = (in_disc(bound(noise.0), draws[19], draws[20]), in_disc(bound(noise.1), draws[21], draws[22]));
        let seen_j = AgentState {
            q: Vector::<2>::new((other.q[0] + eq[0]) as f32, (other.q[1] + eq[1]) as f32),
            p: Vector::<2>::new((other.p[0] + ev[0]) as f32, (other.p[1] + ev[1]) as f32),
        };
        let sent = sends.then(|| Vector::<2>::new(other.a[0] as f32, other.a[1] as f32));
        for k in 0..(delay + age) as usize {
            period(&mut other, if bang { at_robot } else { in_disc(a_max, draws[23 + k % 4], draws[27 + k % 4]) });
        }
        let (margins, q, p, applied) = sampled.own_state(filter.brake::<2>(), &seen_i.q, &seen_i.p, Some(&recall));
        // Predicted from the recalled commands: the robot's true state now.
        prop_assert!((q - Vector::<2>::new(own.q[0] as f32, own.q[1] as f32)).norm() < 1e-2 * (1.0 + distance as f32));
        let u_i = in_disc(brake, draws[31], draws[0] * draws[14]);
        let u_j = if bang { at_robot } else { in_disc(a_max, draws[1] * draws[15], draws[2] * draws[16]) };
        let b_j = brake + decel * (a_max - brake);
        let uf = Vector::<2>::new(u_i[0] as f32, u_i[1] as f32);
        let mine = shield::Own::at(sampled, &margins, &q, &p, applied.as_ref(), Some(&uf), true);
        let safe = 2.0 * RADIUS + MARGIN;
        // A remembered neighbour: the margins aged, no sensed position to
        // lead from (`shield::Check::passes`).
        let (theirs, from) = if age > 0 { (sampled.aged(&margins, age), None) } else { (margins, Some(&seen_i.q)) };
        let Some(least) = shield::neighbour_gap(sampled, &theirs, &mine, &q, from, (&seen_j.q, &seen_j.p, sent.as_ref()), (true, true), safe) else {
            return Ok(());
        };
        // The normal the check uses: the sensed offset's, or for a
        // remembered neighbour the predicted one's.
        let sensed = if age > 0 { q - (seen_j.q + seen_j.p * theirs.horizon) } else { seen_i.q - seen_j.q };
        let norm = f64::from(sensed.norm());
        prop_assume!(norm > 1e-3);
        let n = [f64::from(sensed[0]) / norm, f64::from(sensed[1]) / norm];
        let truest = truest_gap((own, other), (u_i, u_j), (brake, b_j), n, f64::from(safe), dtf, lagf);
        prop_assert!(
            truest >= f64::from(least) - 1e-4 * (1.0 + truest.abs()),
            "the check's least gap {least} above the true {truest}"
        );
    }
}
