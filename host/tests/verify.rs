//! Robots with limits and disturbed sensing, and their Monte-Carlo verification.

use flocktune::metrics::StepMetrics;
use flocktune::run::{run_observed, Observer};
use flocktune::sim::{preset, RunSpec, Simulation};
use flocktune::verify::{trial_seed, verify, VerifySummary};
use flocktune_shared::robot::{Disturbance, RobotModel};
use flocktune_shared::scenario::Scenario;
use flocktune_shared::Gains;
use std::process::{Command, Output};

fn flocktune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().expect("the binary runs")
}

fn spec(agents: usize, scenario: Scenario) -> RunSpec {
    let params = scenario.params.validate().unwrap();
    let gains = Gains::paper(45).unwrap().validate().unwrap();
    RunSpec { steps: 120, ..RunSpec::new(scenario, params, gains, agents) }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap()
}

#[test]
fn a_stopped_verification_stops_and_an_unstopped_one_is_verifys() {
    use flocktune::verify::{verify_until, VerifyError};
    use std::sync::atomic::{AtomicBool, Ordering};
    let s = spec(20, Scenario::paper_free());
    let stop = AtomicBool::new(false);
    let whole = verify_until(&s, 4, 9, &pool(2), &|_| {}, &stop).unwrap();
    assert_eq!(whole, verify(&s, 4, 9, &pool(2), &|_| {}).unwrap());
    // Stopped once the first trial is done: the rest end within a step.
    let stopped = verify_until(&s, 40, 9, &pool(2), &|_| stop.store(true, Ordering::Relaxed), &stop);
    assert_eq!(stopped, Err(VerifyError::Stopped));
}

#[test]
fn a_verification_is_the_same_for_one_and_two_threads() {
    let mut s = spec(20, Scenario::paper_obstacles());
    s.robot = preset::SMALL_GROUND_ROBOT.validate().unwrap();
    s.disturbance = preset::REALISTIC_SENSING;
    let one = verify(&s, 6, 9, &pool(1), &|_| {}).unwrap();
    let two = verify(&s, 6, 9, &pool(2), &|_| {}).unwrap();
    assert_eq!(one, two);
    assert_eq!(VerifySummary::of(&one, 3), VerifySummary::of(&two, 3));
    // Each trial is the run `simulate --seed` makes with its seed.
    let replay = run_observed(
        &RunSpec { seed: trial_seed(9, 4), ..s.clone() },
        &mut flocktune::sim::NoRemote,
        &mut (),
    )
    .unwrap();
    assert_eq!(one[4].cost_f.to_bits(), replay.cost_f.to_bits());
    assert_eq!(one[4].contacts, replay.collisions);
    // Trials differ from each other (fresh layout and disturbance stream).
    assert_ne!(one[0].cost_f, one[1].cost_f);
}

/// Checks every step that no robot exceeds the robot's limits.
struct Limits {
    max_speed: f64,
    max_accel: f64,
    steps: usize,
    saturated_seen: bool,
}

impl Observer for Limits {
    type Error = std::convert::Infallible;
    fn observe<const D: usize>(&mut self, _: &StepMetrics, sim: &Simulation<D>) -> Result<(), Self::Error> {
        for v in sim.velocities() {
            assert!(v.norm() <= self.max_speed * (1.0 + 1e-12), "speed {} > {}", v.norm(), self.max_speed);
        }
        for a in sim.applied_accelerations() {
            assert!(
                a.norm() <= self.max_accel * (1.0 + 1e-12),
                "acceleration {} > {}",
                a.norm(),
                self.max_accel
            );
            self.saturated_seen |= a.norm() > 0.99 * self.max_accel;
        }
        self.steps += 1;
        Ok(())
    }
}

#[test]
fn no_robot_ever_exceeds_its_limits() {
    for (speed, accel, lag) in [(60.0, 100.0, Some(0.05)), (20.0, 500.0, None), (5.0, 30.0, Some(0.2))] {
        let mut s = spec(45, Scenario::paper_free());
        s.robot =
            RobotModel { radius: 0.5, max_speed: Some(speed), max_accel: Some(accel), actuator_lag: lag }
                .validate()
                .unwrap();
        s.disturbance = preset::REALISTIC_SENSING;
        let mut check = Limits {
            max_speed: f64::from(speed),
            max_accel: f64::from(accel),
            steps: 0,
            saturated_seen: false,
        };
        let summary = run_observed(&s, &mut flocktune::sim::NoRemote, &mut check).unwrap();
        assert_eq!(check.steps, 121);
        // The paper's gains command far more than these robots can: the limits bind.
        assert!(check.saturated_seen && summary.saturated_fraction > 0.5, "{}", summary.saturated_fraction);
    }
}

#[test]
fn the_ideal_world_is_the_paper_s_bit_for_bit() {
    // Defaults reproduce the paper: an explicit ideal robot and no disturbance change nothing.
    let s = spec(45, Scenario::paper_free());
    let explicit =
        RunSpec { robot: RobotModel::PAPER.validate().unwrap(), disturbance: Disturbance::NONE, ..s.clone() };
    let (a, b) = (
        run_observed(&s, &mut flocktune::sim::NoRemote, &mut ()).unwrap(),
        run_observed(&explicit, &mut flocktune::sim::NoRemote, &mut ()).unwrap(),
    );
    assert_eq!(a.cost_f.to_bits(), b.cost_f.to_bits());
    assert_eq!(a.saturated_steps, 0);
    // A disturbance changes the run, deterministically.
    let noisy =
        RunSpec { disturbance: Disturbance { position_noise: 0.05, ..Disturbance::NONE }, ..s.clone() };
    let (c, d) = (
        run_observed(&noisy, &mut flocktune::sim::NoRemote, &mut ()).unwrap(),
        run_observed(&noisy, &mut flocktune::sim::NoRemote, &mut ()).unwrap(),
    );
    assert_ne!(a.cost_f, c.cost_f);
    assert_eq!(c.cost_f.to_bits(), d.cost_f.to_bits());
    // A delay of one period changes it too; a lost message is not sensed.
    let late = RunSpec { disturbance: Disturbance { delay: 1, ..Disturbance::NONE }, ..s.clone() };
    assert_ne!(run_observed(&late, &mut flocktune::sim::NoRemote, &mut ()).unwrap().cost_f, a.cost_f);
    let deaf = RunSpec { disturbance: Disturbance { loss: 1.0, ..Disturbance::NONE }, ..s };
    let alone = run_observed(&deaf, &mut flocktune::sim::NoRemote, &mut ()).unwrap();
    // Without neighbours every robot runs to the target alone: they pile up on it.
    assert!(alone.collisions > a.collisions, "{} vs {}", alone.collisions, a.collisions);
}

#[test]
fn verify_prints_json_writes_its_folder_and_certifies_a_blob() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let out = dir.join("v");
    let r = flocktune(&[
        "verify",
        "--agents",
        "20",
        "--steps",
        "60",
        "--trials",
        "4",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["sets"][0]["summary"]["trials"], 4);
    assert_eq!(v["sets"][0]["trials"].as_array().unwrap().len(), 4);
    for f in [
        "report.md",
        "trials.csv",
        "verification.json",
        "separation.png",
        "fitness.svg",
        "worst/snapshots.png",
        "worst/distances.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // Two robots settle at the lattice distance: their certificate is clean.
    let twin = dir.join("two.toml");
    std::fs::write(&twin, format!("dimension = 2\nagents = 2\nscenario = \"paper-free\"\n{GAINS}")).unwrap();
    let blob = dir.join("two.blob");
    let packed = flocktune(&["pack", twin.to_str().unwrap(), "-o", blob.to_str().unwrap()]);
    assert!(packed.status.success(), "{}", String::from_utf8_lossy(&packed.stderr));
    let certified = dir.join("two-certified.blob");
    let r = flocktune(&["verify", "--certify", blob.to_str().unwrap(), "-o", certified.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let inspected = flocktune(&["inspect", certified.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&inspected.stdout).unwrap();
    println!("{v}");
    assert_eq!(v["certificate"]["scenarios"][0]["trials"], 100);
    assert_eq!(v["certificate"]["scenarios"][0]["trials-with-contacts"], 0);
    let r = flocktune(&[
        "verify",
        "--certify",
        blob.to_str().unwrap(),
        "--agents",
        "45",
        "-o",
        certified.to_str().unwrap(),
    ]);
    assert!(!r.status.success() && String::from_utf8_lossy(&r.stderr).contains("the gains are for 2 robots"));
}

/// Table I's 20-robot row as a gains table.
const GAINS: &str = "[gains]\nc1a = 31.99\nc2a = 23.32\nc1b = 919.9\nc2b = 52.58\nc1t = 45.06\nc2t = 32.92\n";

#[test]
fn verify_refuses_bad_requests_clearly() {
    for (args, needle) in [
        (vec!["verify", "--trials", "0"], "0 is not in 1..="),
        (vec!["verify", "--loss", "1.5"], "loss must be a probability"),
        (vec!["verify", "--noise-position", "nan"], "position-noise"),
        (vec!["verify", "--delay", "1000"], "1000 is not in 0..=100"),
        (vec!["verify", "--max-accel", "-1"], "max-accel"),
        (vec!["verify", "--certify", "/nonexistent.blob", "-o", "/tmp/x.blob"], "nonexistent"),
    ] {
        let r = flocktune(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success() && !err.contains("panicked") && err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn certification_refuses_what_would_certify_nothing_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_owned()
    };
    let twin = write("g.toml", &format!("dimension = 2\nagents = 20\nscenario = \"paper-free\"\n{GAINS}"));
    let b = dir.join("g.blob").to_str().unwrap().to_owned();
    assert!(flocktune(&["pack", &twin, "-o", &b]).status.success());
    let one_twin =
        write("one.toml", &format!("dimension = 2\nagents = 1\nscenario = \"paper-free\"\n{GAINS}"));
    let one = dir.join("one.blob").to_str().unwrap().to_owned();
    assert!(flocktune(&["pack", &one_twin, "-o", &one]).status.success());
    let o = dir.join("c.blob").to_str().unwrap().to_owned();
    std::fs::copy(&b, &o).unwrap();
    let older = std::fs::read(&o).unwrap();
    let line = "[target.line]\nstart = [0, 0]\nvelocity = [1, 0]\n";
    // A scenario of its own whose dt of 0.5 makes every trial diverge.
    let fast = write(
        "fast.toml",
        &format!("name = \"fast\"\ndimension = 2\nagents = 20\nsteps = 30\ndt = 0.5\n[spawn]\nmin = [0, 0]\nmax = [50, 50]\n{line}"),
    );
    let named = write(
        "named.toml",
        &format!("name = \"paper-free\"\ndimension = 2\nagents = 20\nsteps = 400\ndt = 0.02\n[spawn]\nmin = [0, 0]\nmax = [9, 9]\n{line}"),
    );
    let fast_twin = write("f.toml", &format!("dimension = 2\nagents = 20\nscenario = \"fast\"\n{GAINS}"));
    let bf = dir.join("f.blob").to_str().unwrap().to_owned();
    assert!(flocktune(&["pack", &fast_twin, "-o", &bf]).status.success());
    for (blob, extra, needle) in [
        (&bf, vec!["--scenario", &fast, "--trials", "3"], "3 of 3 trials diverged"),
        (&b, vec!["--robot-radius", "0", "--trials", "3"], "radius 0 never comes into contact"),
        (&b, vec!["--steps", "5"], "its trials are shorter than the scenario's run"),
        (&b, vec!["--target-term", "bounded"], "another target term than the linear one robots run"),
        (&b, vec!["--scenario", &named], "named `paper-free` like the built-in one but differs"),
        (
            &b,
            vec!["--scenario", "paper-obstacles"],
            "are for scenario `paper-free` and the trials run `paper-obstacles`",
        ),
        (&b, vec!["--dt", "0.01", "--trials", "3"], "another controller period than the scenario's"),
        (&b, vec!["--dt", "1e-30", "--trials", "3"], "must be at least"),
        (&one, vec![], "no pair to keep apart"),
        // A folder that cannot be written is refused before the trials; the blob is not written either.
        (&b, vec!["--trials", "3", "--out", &b], "is not a folder"),
    ] {
        let mut args = vec!["verify", "--certify", blob, "-o", &o];
        args.extend(extra);
        let r = flocktune(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success() && err.contains(needle), "{args:?}: {err}");
        assert_eq!(std::fs::read(&o).unwrap(), older, "{args:?} wrote the blob");
    }
    // Another update rule or start rule is recorded, not refused.
    let r = flocktune(&[
        "verify",
        "--certify",
        &b,
        "-o",
        &o,
        "--trials",
        "3",
        "--integrator",
        "symplectic",
        "--substeps",
        "4",
        "--start",
        "apart",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let json: serde_json::Value =
        serde_json::from_slice(&flocktune(&["inspect", &o, "--json"]).stdout).unwrap();
    assert_eq!(json["format_version"], 6);
    assert_eq!(
        json["certificate"]["conditions"],
        serde_json::json!({"dt": f64::from(0.02f32), "update": {"symplectic": 4}, "target": "linear", "start": "apart"})
    );
    assert_eq!(
        json["certificate"]["scenarios"][0]["scenario-facts"],
        serde_json::json!({"steps": 400, "dt": f64::from(0.02f32), "obstacles": 0})
    );
    assert_eq!(json["verification"], "unsafe", "Table I's 20-robot gains collide");
    assert!(json["safety"].is_null());
    // An output that cannot be written is refused before the trials, and no folder is written.
    let folder = dir.join("v");
    let r = flocktune(&[
        "verify",
        "--certify",
        &b,
        "-o",
        "/nonexistent/x.blob",
        "--out",
        folder.to_str().unwrap(),
    ]);
    assert!(!r.status.success() && String::from_utf8_lossy(&r.stderr).contains("its folder does not exist"));
    assert!(!folder.exists());
    // A preset's limit can be removed with `none`; anything else is refused.
    let r =
        flocktune(&["simulate", "--steps", "5", "--robot", "small-ground", "--max-speed", "none", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!((v["robot"]["max-speed"].is_null(), v["robot"]["max-accel"].as_f64()), (true, Some(100.0)));
    let r = flocktune(&["simulate", "--max-speed", "fast"]);
    assert!(
        !r.status.success() && String::from_utf8_lossy(&r.stderr).contains("neither a number nor `none`")
    );
    // Contacts are searched within r: a radius above r / 2 is refused, as is noise wider than r.
    for (args, needle) in [
        (vec!["simulate", "--robot-radius", "10"], "may be at most r / 2"),
        (vec!["verify", "--noise-position", "1000"], "at most the sensing range"),
        (vec!["pack", &b, "-o", &o], "is already a gain blob"),
        (vec!["pack", &twin, "-o", &twin], "an output never replaces an input"),
    ] {
        let r = flocktune(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success() && err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn a_worst_trial_s_replay_command_reproduces_it() {
    let base = [
        "verify",
        "--agents",
        "20",
        "--steps",
        "60",
        "--trials",
        "4",
        "--worst",
        "1",
        "--json",
        "--robot",
        "small-ground",
        "--disturbance",
        "realistic",
    ];
    replays_reproduce(&base);
    // The start rule and the safety filter travel with the command too.
    let filtered: Vec<&str> = base.iter().copied().chain(["--start", "apart", "--safety-filter"]).collect();
    replays_reproduce(&filtered);
}

#[test]
fn starts_apart_put_no_bodies_in_contact_and_a_crowded_box_is_refused() {
    let out = flocktune(&["simulate", "--agents", "45", "--steps", "2", "--start", "apart", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s["collisions_at_start"], 0);
    let out =
        flocktune(&["simulate", "--agents", "115", "--robot-radius", "3", "--start", "apart", "--json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("cannot start apart"), "{err}");
    assert!(!err.contains("panicked"));
}

fn replays_reproduce(args: &[&str]) {
    let r = flocktune(args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    for set in v["sets"].as_array().unwrap() {
        let worst = set["summary"]["worst"][0].as_u64().unwrap() as usize;
        let trial = &set["trials"][worst];
        let replay = set["replays"][0].as_str().unwrap();
        let args: Vec<&str> = replay.split(' ').skip(1).chain(["--json"]).collect();
        let out = flocktune(&args);
        assert!(out.status.success(), "{replay}: {}", String::from_utf8_lossy(&out.stderr));
        let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(s["cost_f"], trial["cost_f"], "{replay}");
        assert_eq!(s["collisions"], trial["contacts"], "{replay}");
    }
}

#[test]
fn the_ground_robots_scenario_is_the_realistic_preset_spelled_out() {
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/ground-robots.toml");
    let run = |args: &[&str]| -> serde_json::Value {
        let out = flocktune(&[&["simulate", "--steps", "60", "--json"], args].concat());
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let (mut a, mut b) = (
        run(&["--scenario", file.to_str().unwrap()]),
        run(&[
            "--scenario",
            "paper-obstacles",
            "--agents",
            "45",
            "--robot",
            "small-ground",
            "--disturbance",
            "realistic",
        ]),
    );
    assert_eq!(a["robot"]["max-accel"], 100.0);
    assert!(a["saturated_fraction"].as_f64().unwrap() > 0.5);
    a.as_object_mut().unwrap().remove("scenario");
    b.as_object_mut().unwrap().remove("scenario");
    assert_eq!(a, b);
}

#[test]
fn the_safety_filter_prevents_new_contacts_where_its_model_holds() {
    // Double integrators (the symplectic update), exact sensing, an acceleration limit.
    let run = |filter: bool| -> serde_json::Value {
        let mut args = vec![
            "verify",
            "--agents",
            "45",
            "--trials",
            "10",
            "--max-accel",
            "100",
            "--integrator",
            "symplectic",
            "--json",
        ];
        if filter {
            args.push("--safety-filter");
        }
        let out = flocktune(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let (with, without) = (run(true), run(false));
    let new_contacts =
        |v: &serde_json::Value| v["sets"][0]["summary"]["trials_with_contacts_after_start"].as_u64().unwrap();
    assert_eq!(new_contacts(&without), 10, "the paper's gains collide in every trial");
    assert_eq!(new_contacts(&with), 0, "{}", with["sets"][0]["summary"]);
    assert!(with["sets"][0]["trials"][0]["safety_modified_fraction"].as_f64().unwrap() > 0.0);
    // A filter needs an acceleration limit.
    let out = flocktune(&["simulate", "--safety-filter"]);
    assert!(
        !out.status.success()
            && String::from_utf8_lossy(&out.stderr).contains("needs the robot's acceleration limit")
    );
}

#[test]
fn a_certificate_is_signed_only_when_its_trials_run_again_give_what_it_says() {
    use flocktune_firmware::deploy::blob;
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n).to_str().unwrap().to_owned();
    let ok = |args: &[&str]| {
        let out = flocktune(args);
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        out
    };
    // An honest certificate: the main job's 20-robot gains verified with starts apart.
    ok(&[
        "optimize",
        "--agents",
        "20",
        "--generations",
        "0",
        "--population",
        "4",
        "--layouts",
        "1",
        "--certify-trials",
        "0",
        "--theta2",
        "1000",
        "--out",
        &p("tuned"),
    ]);
    ok(&[
        "verify",
        "--certify",
        &p("tuned/gains-20.blob"),
        "--start",
        "apart",
        "--trials",
        "100",
        "-o",
        &p("honest.blob"),
    ]);
    ok(&["keygen", "-o", &p("lab"), "--fleet", "lab"]);
    let honest = blob::decode(&std::fs::read(p("honest.blob")).unwrap()).unwrap();
    let c = honest.record().certificate.clone().unwrap();
    // Its counts made up, the digest computed again as anyone can: a
    // certificate the policy takes for a clean one.
    let mut forged_cert = c.clone();
    for part in &mut forged_cert.scenarios {
        part.trials_with_contacts = 0;
        part.trials_with_obstacle_entries = 0;
        part.worst_separation = part.worst_separation.max(1.0) + 0.25;
    }
    let forged = blob::certify(honest.record().clone(), forged_cert);
    let mut bytes = [0u8; blob::MAX_BLOB_LEN];
    let n = blob::encode(&forged, &mut bytes).unwrap();
    std::fs::write(p("forged.blob"), &bytes[..n]).unwrap();
    let inspected = ok(&["inspect", &p("forged.blob")]);
    assert!(String::from_utf8_lossy(&inspected.stdout).contains("certified"), "the policy cannot tell");
    // sign runs the trials again: the honest one holds, the forged one does not.
    let sign = |blob: &str, out: &str, extra: &[&str]| {
        let args = ["sign", "--gains", blob, "--key", &p("lab.key"), "--sequence", "1", "-o", out];
        flocktune(&[&args[..], extra].concat())
    };
    if c.trials_with_contacts() == 0 && c.trials_with_obstacle_entries() == 0 {
        let out = sign(&p("honest.blob"), &p("honest.signed"), &[]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(String::from_utf8_lossy(&out.stderr).contains("run again, give what it says"));
    }
    let out = sign(&p("forged.blob"), &p("forged.signed"), &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a forged certificate was signed");
    assert!(
        err.contains("the certificate does not hold") && err.contains("worst separation recorded"),
        "{err}"
    );
    assert!(!tmp.path().join("forged.signed").exists());
    // --no-replay signs it, saying it was not checked.
    let out = sign(&p("forged.blob"), &p("forged.signed"), &["--no-replay"]);
    assert!(
        out.status.success()
            && String::from_utf8_lossy(&out.stderr).contains("not checked against its trials")
    );
}

#[test]
fn a_blob_is_verified_in_the_conditions_it_was_made_and_certified_for_unless_a_flag_says_otherwise() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n).to_str().unwrap().to_owned();
    let run = |args: &[&str]| {
        let out = flocktune(args);
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        out
    };
    // Gains for 20 small ground robots with the filter, certified under the
    // realistic disturbances with starts apart.
    let cheap = ["--generations", "0", "--population", "4", "--layouts", "1", "--theta2", "1000"];
    let tune =
        ["optimize", "--agents", "20", "--robot", "small-ground", "--safety-filter", "--certify-trials", "0"];
    run(&[&tune[..], &cheap, &["--out", &p("tuned")]].concat());
    run(&[
        "verify",
        "--certify",
        &p("tuned/gains-20.blob"),
        "--disturbance",
        "realistic",
        "--start",
        "apart",
        "--trials",
        "3",
        "-o",
        &p("certified.blob"),
    ]);
    // Verified with no flag: its own flock, robot, motion, disturbances, filter and starts.
    let out = run(&["verify", "--gains", &p("certified.blob"), "--trials", "2", "--json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("departs") && !err.contains("warning"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["agents"], 20);
    assert_eq!(v["robot"]["max-accel"], 100.0);
    assert_eq!(v["disturbance"]["delay"], 1);
    let replay = v["sets"][0]["replays"][0].as_str().unwrap();
    for flag in ["--integrator exact", "--safety-filter", "--start apart", "--delay 1", "--agents 20"] {
        assert!(replay.contains(flag), "`{flag}` not in {replay}");
    }
    // Each flag that overrides one is named with the blob's own value.
    let out = run(&[
        "simulate",
        "--gains",
        &p("certified.blob"),
        "--agents",
        "25",
        "--no-safety-filter",
        "--integrator",
        "paper",
        "--scenario",
        "paper-obstacles",
        "--steps",
        "5",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    for said in [
        "robots 25 (the blob's: 20)",
        "scenario paper-obstacles (the blob's: paper-free)",
        "update paper (the blob's: exact)",
        "safety filter off (the blob's: margin",
        "warning: the gains' certificate covers scenario `paper-free` only",
    ] {
        assert!(err.contains(said), "`{said}` not in {err}");
    }
    // A scenario file named: each of its values the blob's conditions replace is named.
    let circle = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/circle.toml");
    let out = run(&["simulate", "--gains", &p("certified.blob"), "--scenario", circle, "--dt", "0.02"]);
    let err = String::from_utf8_lossy(&out.stderr);
    for said in [
        "robots 20 (the scenario's: 60)",
        "steps 400 (the scenario's: 1000)",
        "start apart (the scenario's: uniform)",
    ] {
        assert!(err.contains(said), "`{said}` not in {err}");
    }
    // Another dimension is a departure; a scenario named like the certificate's but not it is warned of.
    let sine = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/sine-3d.toml");
    let out = run(&["simulate", "--gains", &p("certified.blob"), "--scenario", sine, "--steps", "5"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("dimension 3-D (the blob's: 2-D)"));
    let fake = tmp.path().join("fake.toml");
    let text = std::fs::read_to_string(circle).unwrap().replace("name = \"circle\"", "name = \"paper-free\"");
    std::fs::write(&fake, text).unwrap();
    let out = run(&[
        "simulate",
        "--gains",
        &p("certified.blob"),
        "--scenario",
        fake.to_str().unwrap(),
        "--steps",
        "5",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("named `paper-free` like the one the gains' certificate covers"), "{err}");
    // --silent needs dying robots.
    let out = flocktune(&["simulate", "--steps", "5", "--silent"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("it needs --dying"));
}

#[test]
fn dying_and_unfiltered_robots_come_from_the_seed_and_their_contacts_are_attributed() {
    let base = [
        "verify",
        "--agents",
        "20",
        "--trials",
        "4",
        "--steps",
        "150",
        "--robot",
        "small-ground",
        "--safety-filter",
        "--start",
        "apart",
        "--dying",
        "0.2",
        "--unfiltered",
        "0.1",
        "--json",
    ];
    let run = |extra: &[&str]| {
        let out = flocktune(&[&base[..], extra].concat());
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        out.stdout
    };
    let one = run(&["--threads", "1"]);
    assert_eq!(one, run(&["--threads", "2"]), "faults do not depend on the thread count");
    let v: serde_json::Value = serde_json::from_slice(&one).unwrap();
    let set = &v["sets"][0];
    let s = &set["summary"];
    let live = s["trials_with_live_contacts"].as_u64().expect("attributed");
    let unfiltered = s["trials_with_unfiltered_contacts"].as_u64().expect("attributed");
    assert!(live <= s["trials_with_contacts"].as_u64().unwrap() && unfiltered <= live);
    for t in set["trials"].as_array().unwrap() {
        let f = &t["faults"];
        assert_eq!((f["robots_dead"].as_u64(), f["robots_unfiltered"].as_u64()), (Some(4), Some(2)), "{f}");
        assert!(f["contacts_with_live_robot"].as_u64() <= t["contacts"].as_u64());
    }
    // A trial's replay gives its faults back.
    let replay = set["replays"][0].as_str().unwrap().to_owned();
    assert!(replay.contains("--dying 0.2 --unfiltered 0.1"), "{replay}");
    let worst = set["summary"]["worst"][0].as_u64().unwrap() as usize;
    let args: Vec<&str> = replay.split(' ').skip(1).chain(["--json"]).collect();
    let out = flocktune(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let sim: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(sim["faults"], set["trials"][worst]["faults"], "{replay}");
    // Silent dead robots change what the others sense.
    let silent = run(&["--silent"]);
    assert_ne!(silent, one);
    // Bad shares, unfiltered robots without a filter, and certificates of faults are refused.
    for (args, said) in [
        (vec!["simulate", "--dying", "1.5"], "--dying"),
        (
            vec![
                "simulate",
                "--dying",
                "0.6",
                "--unfiltered",
                "0.6",
                "--safety-filter",
                "--max-accel",
                "100",
            ],
            "together exceed",
        ),
        (vec!["simulate", "--unfiltered", "0.1"], "--unfiltered needs"),
    ] {
        let out = flocktune(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(said) && !err.contains("panicked"), "{args:?}: {err}");
    }
    let tmp = tempfile::tempdir().unwrap();
    let record = flocktune_shared::GainRecord {
        dimension: 2,
        agents: 20,
        params: flocktune_shared::FlockParams::PAPER,
        gains: flocktune_shared::Gains::paper(20).unwrap(),
        scenario: heapless::String::try_from("paper-free").unwrap(),
        fitness: 0.1,
        seed: 1,
        robot: flocktune_shared::RobotModel::PAPER,
        safety: None,
        world: None,
        certificate: None,
    };
    let mut bytes = [0u8; flocktune_firmware::deploy::blob::MAX_BLOB_LEN];
    let n = flocktune_firmware::deploy::blob::encode(&record, &mut bytes).unwrap();
    let blob = tmp.path().join("g.blob");
    std::fs::write(&blob, &bytes[..n]).unwrap();
    let out_blob = tmp.path().join("c.blob");
    let out = flocktune(&[
        "verify",
        "--certify",
        blob.to_str().unwrap(),
        "--dying",
        "0.1",
        "--trials",
        "2",
        "-o",
        out_blob.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("a certificate records no failed robots"), "{err}");
    assert!(!out_blob.exists());
}

#[test]
fn a_dead_robot_comes_to_rest_and_stays_whatever_its_update_and_lag() {
    use flocktune::sim::faults::Faults;
    use flocktune::sim::target::WorldVector;
    use flocktune::sim::{Integrator, Simulation};
    for integrator in [Integrator::Exact, Integrator::Paper, Integrator::Symplectic { substeps: 10 }] {
        for lag in [None, Some(0.05), Some(1.0)] {
            let robot = flocktune_shared::RobotModel {
                radius: 0.5,
                max_speed: Some(60.0),
                max_accel: Some(100.0),
                actuator_lag: lag,
            };
            let mut s = spec(1, Scenario::paper_free());
            s.steps = 3000;
            s.integrator = integrator;
            s.robot = robot.validate().unwrap();
            // Every robot dies; the run's seed puts its death at some step.
            s.faults = Faults { dying: 1.0, silent: false, unfiltered: 0.0 };
            let checked = s.checked(2).unwrap();
            let mut sim = Simulation::<2>::new(&checked, vec![WorldVector::<2>::new(50.0, 50.0)]);
            let died = match sim.fates()[0] {
                flocktune::sim::faults::Fate::Dies { step } => step,
                other => panic!("{other:?}"),
            };
            let mut at_death = None;
            let mut fastest_after = 0.0f64;
            for k in 0..s.steps {
                if k == died {
                    at_death = Some(sim.positions()[0]);
                }
                sim.compute_controls();
                sim.integrate();
                if k > died + 1500 {
                    fastest_after = fastest_after.max(sim.velocities()[0].norm());
                }
            }
            let what = format!("{integrator:?}, lag {lag:?}, died at {died}");
            assert!(died + 1500 < s.steps, "{what}");
            assert!(fastest_after < 1e-3, "{what}: still moving at {fastest_after}");
            let strayed = (sim.positions()[0] - at_death.unwrap()).norm();
            // From at most 60 it stops within the braking distance, plus
            // what the lag lets it cover before the brake takes hold.
            let tau = f64::from(lag.unwrap_or(0.0));
            let bound = 60.0 * 60.0 / (2.0 * 100.0) + 60.0 * tau + 100.0 * tau * tau + 5.0;
            assert!(strayed < bound, "{what}: strayed {strayed} > {bound}");
        }
    }
}

/// Rules S5 to S9 in a flock: Table I's 45-robot gains with the filter,
/// robots sensing one period late (starts apart, exact motion,
/// acceleration at most 100): the continuous barriers leave contacts in
/// most trials, the barriers derived for the delay in none
/// (`docs/results.md`, the one-departure table: 45 and 0 of 50).
#[test]
fn barriers_derived_for_a_delay_keep_a_flock_sensing_late_apart() {
    let mut scenario = Scenario::paper_free();
    scenario.spawn.apart = true;
    let mut s = RunSpec { steps: 400, ..spec(45, scenario) };
    s.robot = RobotModel { max_accel: Some(100.0), ..RobotModel::PAPER }.validate().unwrap();
    s.integrator = flocktune::sim::Integrator::Exact;
    s.disturbance = Disturbance { delay: 1, ..Disturbance::NONE };
    s.safety = Some(flocktune_shared::SafetySettings::DEFAULT);
    let continuous = verify(&s, 8, 1000, &pool(2), &|_| {}).unwrap();
    let sampled = RunSpec { barriers: flocktune::sim::Barriers::Sampled, ..s };
    let derived = verify(&sampled, 8, 1000, &pool(2), &|_| {}).unwrap();
    let with_contacts = |t: &[flocktune::verify::TrialResult]| t.iter().filter(|t| t.contacts > 0).count();
    assert!(with_contacts(&continuous) >= 4, "continuous: {} of 8", with_contacts(&continuous));
    assert_eq!(with_contacts(&derived), 0, "sampled barriers: contacts in {} of 8", with_contacts(&derived));
}

/// Rule S12 in a flock: Table I's 45-robot gains with the sampled barriers
/// on `paper-obstacles` (starts apart, exact motion, acceleration at most
/// 100): robots first sense an obstacle inside their braking distance and
/// enter it; kept within sight, none does (`docs/results.md`).
#[test]
fn barriers_kept_within_sight_keep_a_flock_out_of_obstacles() {
    let mut scenario = Scenario::paper_obstacles();
    scenario.spawn.apart = true;
    let mut s = RunSpec { steps: 400, ..spec(45, scenario) };
    s.robot = RobotModel { max_accel: Some(100.0), ..RobotModel::PAPER }.validate().unwrap();
    s.integrator = flocktune::sim::Integrator::Exact;
    s.safety = Some(flocktune_shared::SafetySettings::DEFAULT);
    s.barriers = flocktune::sim::Barriers::Sampled;
    let unseen = verify(&s, 4, 1000, &pool(2), &|_| {}).unwrap();
    let kept = RunSpec { sight: Some(s.sensing_range()), ..s };
    let within = verify(&kept, 4, 1000, &pool(2), &|_| {}).unwrap();
    let entered = |t: &[flocktune::verify::TrialResult]| t.iter().filter(|t| t.obstacle_contacts > 0).count();
    let touched = |t: &[flocktune::verify::TrialResult]| t.iter().filter(|t| t.contacts > 0).count();
    assert!(entered(&unseen) >= 2, "without sight: entries in {} of 4", entered(&unseen));
    assert_eq!((entered(&within), touched(&within)), (0, 0), "kept within sight");
}

#[test]
fn the_sampled_barriers_settings_are_refused_without_them_or_out_of_range() {
    let out = flocktune(&[
        "simulate",
        "--uncooperative-neighbours",
        "0",
        "--safety-filter",
        "--max-accel",
        "100",
        "--steps",
        "5",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("--uncooperative-neighbours applies to sampled barriers"));
    let out = flocktune(&[
        "simulate",
        "--keep-within-sight",
        "--safety-filter",
        "--max-accel",
        "100",
        "--steps",
        "5",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--keep-within-sight applies to sampled barriers"));
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    for flag in [&["--keep-within-sight"][..], &["--uncooperative-neighbours", "0"]] {
        let mut args =
            vec!["optimize", "--safety-filter", "--max-accel", "100", "--out", out_dir.to_str().unwrap()];
        args.extend_from_slice(flag);
        let out = flocktune(&args);
        assert!(!out.status.success(), "{flag:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("applies to sampled barriers"), "{flag:?}");
        assert!(!out_dir.exists());
    }
    for bad in ["60", "-1", "NaN"] {
        let out = flocktune(&[
            "verify",
            "--barriers",
            "sampled",
            "--safety-filter",
            "--max-accel",
            "100",
            "--uncooperative-neighbours",
            bad,
            "--trials",
            "1",
            "--steps",
            "5",
        ]);
        assert!(!out.status.success(), "{bad}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(
                "uncooperative neighbour's acceleration must be at least 0 and below max-accel / sqrt(3)"
            ),
            "{bad}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn sampled_barriers_are_refused_where_no_filter_runs() {
    let out = flocktune(&["simulate", "--barriers", "sampled", "--steps", "5"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no safety filter runs"));
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    let out = flocktune(&[
        "optimize",
        "--barriers",
        "sampled",
        "--max-accel",
        "100",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--barriers sampled: no safety filter runs"), "{err}");
    assert!(!out_dir.exists());
}

#[test]
fn a_blob_tuned_under_sampled_barriers_carries_them_and_runs_under_them() {
    let dir = tempfile::tempdir().unwrap();
    let tuned = dir.path().join("tuned");
    let out = flocktune(&[
        "optimize",
        "--agents",
        "20",
        "--generations",
        "0",
        "--population",
        "4",
        "--layouts",
        "1",
        "--certify-trials",
        "2",
        "--theta2",
        "1000",
        "--robot",
        "small-ground",
        "--disturbance",
        "realistic",
        "--safety-filter",
        "--barriers",
        "sampled",
        "--uncooperative-neighbours",
        "1",
        "--keep-within-sight",
        "--out",
        tuned.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let blob = tuned.join("gains-20.blob");
    let shown = flocktune(&["inspect", blob.to_str().unwrap()]);
    let shown = String::from_utf8_lossy(&shown.stdout);
    assert!(
        shown.contains("barriers       sampled (rules S5 to S13) for dt 0.02 and Exact motion, neighbours not counted on (pull up to 1), kept within sight 7.8; sensing noise 0.05 and 0.05, delay 1, loss 0.05 (images do not run them: the gains' sampled barriers remember lost messages (rule S13)"),
        "{shown}"
    );
    let inspected = flocktune(&["inspect", blob.to_str().unwrap(), "--json"]);
    assert!(inspected.status.success(), "{}", String::from_utf8_lossy(&inspected.stderr));
    let v: serde_json::Value = serde_json::from_slice(&inspected.stdout).unwrap();
    let world = &v["world"];
    assert_eq!(world["cooperation"]["alone"]["neighbour_accel"], 1.0, "{v}");
    // Kept within r = 7.8 on paper-free, as f32.
    assert_eq!(world["sight"].as_f64().map(|s| s as f32), Some(7.8), "{v}");
    assert_eq!(world["update"], "exact", "{v}");
    assert_eq!(world["disturbance"], v["certificate"]["disturbance"], "{v}");
    // The twin packs back to the same bytes.
    let packed = dir.path().join("packed.blob");
    let p =
        flocktune(&["pack", tuned.join("gains-20.toml").to_str().unwrap(), "-o", packed.to_str().unwrap()]);
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    assert_eq!(std::fs::read(&packed).unwrap(), std::fs::read(&blob).unwrap());
    // Verified with no other flag: under its own sampled barriers, departing from nothing.
    let run = |extra: &[&str]| {
        let args = [
            &["verify", "--gains", blob.to_str().unwrap(), "--trials", "1", "--steps", "20", "--json"][..],
            extra,
        ]
        .concat();
        let out = flocktune(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        (v, String::from_utf8_lossy(&out.stderr).into_owned())
    };
    let (own, err) = run(&[]);
    let f = |x: &serde_json::Value| x.as_f64().map(|x| x as f32);
    assert_eq!(own["world"]["cooperation"], v["world"]["cooperation"], "{own}");
    assert_eq!(own["world"]["update"], "exact", "{own}");
    assert_eq!(f(&own["world"]["sight"]), Some(7.8), "{own}");
    assert_eq!(f(&own["world"]["dt"]), f(&v["world"]["dt"]), "{own}");
    assert!(!err.contains("barriers"), "{err}");
    // Overridden, the departure is named.
    let (other, err) = run(&["--barriers", "continuous"]);
    assert_eq!(other["world"], serde_json::Value::Null, "{other}");
    assert_eq!(other["safety"], own["safety"], "{other}");
    assert!(err.contains("barriers continuous (the blob's: sampled, neighbours not counted on"), "{err}");
}

#[test]
fn an_uncertified_sampled_blob_names_departures_from_its_world_and_images_refuse_lossy_ones() {
    let dir = tempfile::tempdir().unwrap();
    let tuned = dir.path().join("tuned");
    let out = flocktune(&[
        "optimize",
        "--agents",
        "20",
        "--generations",
        "0",
        "--population",
        "4",
        "--layouts",
        "1",
        "--certify-trials",
        "0",
        "--theta2",
        "1000",
        "--robot",
        "small-ground",
        "--disturbance",
        "realistic",
        "--safety-filter",
        "--barriers",
        "sampled",
        "--out",
        tuned.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let blob = tuned.join("gains-20.blob");
    let b = blob.to_str().unwrap();
    // No certificate: the world's own period, update rule and disturbances
    // are what the run departs from.
    let out = flocktune(&["simulate", "--gains", b, "--steps", "5", "--dt", "0.01", "--delay", "3"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("dt 0.01 (the blob's: 0.02)"), "{err}");
    assert!(err.contains("delay 3") && err.contains("(the blob's:"), "{err}");
    // Its own world: no departure named.
    let out = flocktune(&["simulate", "--gains", b, "--steps", "5"]);
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("departs"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // S11 and S12 flags without a filter are refused, not ignored.
    let out =
        flocktune(&["simulate", "--gains", b, "--steps", "5", "--no-safety-filter", "--keep-within-sight"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no safety filter runs"));
    // The realistic world loses messages: no image runs its barriers, and flash says why.
    if let Some(image) = std::env::var_os("FLOCKTUNE_IMAGE") {
        let p = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
        let ok = |args: &[&str]| {
            let out = flocktune(args);
            assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        };
        ok(&["keygen", "-o", &p("lab"), "--fleet", "lab"]);
        ok(&[
            "sign",
            "--no-replay",
            "--allow-unverified",
            "--gains",
            b,
            "--key",
            &p("lab.key"),
            "--sequence",
            "1",
            "-o",
            &p("signed.blob"),
        ]);
        let elf = dir.path().join("robot.elf");
        let out = flocktune(&[
            "flash",
            "--image",
            image.to_str().unwrap(),
            "--trust",
            &p("lab.pub"),
            "--gains",
            &p("signed.blob"),
            "--allow-unverified",
            "-o",
            elf.to_str().unwrap(),
        ]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("remember lost messages (rule S13)"), "{err}");
        assert!(!elf.exists());
    }
}

/// Rule S14 in a flock: Table I's 115-robot gains under the realistic
/// preset (exact motion, lag, noise, a period of delay, 5 % loss), the
/// sampled barriers kept within sight and the braking check: no contact
/// after the start in any trial, and the check brakes robots (the
/// fallback is exercised, not idle).
#[test]
fn the_braking_check_keeps_a_realistic_flock_apart() {
    let mut scenario = Scenario::paper_free();
    scenario.spawn.apart = true;
    let mut s = RunSpec { steps: 200, ..spec(115, scenario) };
    s.robot = preset::SMALL_GROUND_ROBOT.validate().unwrap();
    s.disturbance = preset::REALISTIC_SENSING;
    s.integrator = flocktune::sim::Integrator::Exact;
    s.safety = Some(flocktune_shared::SafetySettings::DEFAULT);
    s.barriers = flocktune::sim::Barriers::Sampled;
    s.cooperation = flocktune::sim::Cooperation::Braking;
    s.sight = Some(s.sensing_range());
    let trials = verify(&s, 3, 1000, &pool(2), &|_| {}).unwrap();
    for t in &trials {
        assert_eq!(t.contacts, t.contacts_at_start, "trial {}: contacts after the start", t.trial);
        assert!(t.safety_infeasible > 0, "trial {}: the check never braked", t.trial);
    }
}

/// Rule S15: the same realistic flock (45 robots) with each robot sending
/// the acceleration it applies: no contact after the start, and the check
/// brakes robots in fewer steps than when a neighbour's acceleration is
/// bounded instead of sent, on the same trials.
#[test]
fn sent_accelerations_keep_a_realistic_flock_apart_and_braking_less() {
    let mut scenario = Scenario::paper_free();
    scenario.spawn.apart = true;
    let mut s = RunSpec { steps: 200, ..spec(45, scenario) };
    s.robot = preset::SMALL_GROUND_ROBOT.validate().unwrap();
    s.disturbance = preset::REALISTIC_SENSING;
    s.integrator = flocktune::sim::Integrator::Exact;
    s.safety = Some(flocktune_shared::SafetySettings::DEFAULT);
    s.barriers = flocktune::sim::Barriers::Sampled;
    s.sight = Some(s.sensing_range());
    let braked = |cooperation| {
        let s = RunSpec { cooperation, ..s.clone() };
        let trials = verify(&s, 3, 1000, &pool(2), &|_| {}).unwrap();
        for t in &trials {
            assert_eq!(t.contacts, t.contacts_at_start, "trial {}: contacts after the start", t.trial);
        }
        trials.iter().map(|t| t.safety_infeasible).sum::<u64>()
    };
    let (bounded, sent) = (
        braked(flocktune::sim::Cooperation::Braking),
        braked(flocktune::sim::Cooperation::BrakingWithAccelerations),
    );
    println!("robot-steps braking: {sent} with accelerations sent, {bounded} without");
    assert!(sent < bounded, "robot-steps braking: {sent} with accelerations sent, {bounded} without");
    // Only with the braking check.
    let out = flocktune(&["simulate", "--send-accelerations", "--steps", "5"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--braking-check"));
}

#[test]
fn the_braking_check_is_refused_where_it_does_not_apply() {
    // Without the sampled barriers.
    let out =
        flocktune(&["simulate", "--braking-check", "--safety-filter", "--max-accel", "100", "--steps", "5"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--braking-check applies to sampled barriers"));
    // Under another update rule than the exact motion.
    let out = flocktune(&[
        "simulate",
        "--braking-check",
        "--barriers",
        "sampled",
        "--safety-filter",
        "--max-accel",
        "100",
        "--integrator",
        "symplectic",
        "--steps",
        "5",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the braking check (rule S14) is derived for the exact motion"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // With neighbours not counted on: the two are exclusive.
    let out = flocktune(&[
        "simulate",
        "--braking-check",
        "--uncooperative-neighbours",
        "0",
        "--barriers",
        "sampled",
        "--safety-filter",
        "--max-accel",
        "100",
        "--steps",
        "5",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be used with"));
}
