//! The `flocktune` binary: outputs, and clear errors (never a panic) on bad input.

use std::path::Path;
use std::process::{Command, Output};

fn flocktune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs, expects failure with a message containing every one of `needles`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let out = flocktune(args);
    let err = stderr(&out);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_owned()
}

const GOOD: &str = r#"
name = "t"
dimension = 2
agents = 20
steps = 50
dt = 0.02
[spawn]
min = [0, 0]
max = [50, 50]
[target.line]
start = [60, 25]
velocity = [10, 0]
[[obstacles]]
sphere = { centre = [120, 25], radius = RADIUS }
"#;

#[test]
fn json_summary_has_the_documented_fields() {
    let out = flocktune(&["simulate", "--agents", "20", "--steps", "200", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "agents",
        "dimension",
        "steps",
        "dt",
        "integrator",
        "cost_f",
        "com_error",
        "min_pair_distance",
        "collisions",
        "min_obstacle_clearance",
        "final_components",
        "max_components",
        "final_formation_variance",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["agents"], 20);
    assert_eq!(v["dimension"], 2);
    assert_eq!(v["integrator"], "paper");
    assert_eq!(v["com_error"].as_array().unwrap().len(), 201);
    assert!(v["min_obstacle_clearance"].is_null());
    assert!(v["cost_f"].as_f64().unwrap() > 0.0);
}

#[test]
fn out_folder_gets_metrics_and_trajectories() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    let out = flocktune(&[
        "simulate",
        "--scenario",
        "paper-obstacles",
        "--agents",
        "20",
        "--steps",
        "30",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let metrics = std::fs::read_to_string(out_dir.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 1 + 31);
    assert!(metrics.starts_with("step,t,com_x,com_y,target_x,target_y,com_error,"));
    let traj = std::fs::read_to_string(out_dir.join("trajectories.csv")).unwrap();
    assert_eq!(traj.lines().count(), 1 + 31 * 20);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["obstacle_clearances"].as_array().unwrap().len(), 2);
}

#[test]
fn initial_positions_override_the_random_start_and_set_the_flock_size() {
    let dir = tempfile::tempdir().unwrap();
    let rows: String = (0..20).map(|i| format!("{},{}\n", 3 * i, 2 * i)).collect();
    let csv = write(dir.path(), "start.csv", &format!("# x,y\n{rows}"));
    let out = flocktune(&["simulate", "--initial-positions", &csv, "--steps", "10", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["agents"], 20);
    // CoM of the given start: (28.5, 19); target at (100, 135).
    let e0 = v["com_error"][0].as_f64().unwrap();
    assert!((e0 - (71.5f64.powi(2) + 116.0f64.powi(2)).sqrt()).abs() < 1e-9);
}

#[test]
fn bad_scenarios_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let malformed = write(d, "malformed.toml", "name = \"x\"\ndimension = [");
    fails_with(
        &["simulate", "--scenario", &malformed, "--gains", "paper", "--agents", "20"],
        &["scenario file", "malformed.toml: malformed", "line 2"],
    );
    let negative = write(d, "negative.toml", &GOOD.replace("RADIUS", "-4"));
    fails_with(&["simulate", "--scenario", &negative], &["negative.toml: invalid", "obstacle 0", "positive"]);
    let nan = write(d, "nan.toml", &GOOD.replace("RADIUS", "nan"));
    fails_with(&["simulate", "--scenario", &nan], &["obstacle 0", "not a finite number"]);
    let unknown_field =
        write(d, "field.toml", &GOOD.replace("RADIUS", "4").replace("dt = 0.02", "dt = 0.02\nspeed = 3"));
    fails_with(&["simulate", "--scenario", &unknown_field], &["field.toml: malformed", "speed"]);
    let bad_params =
        write(d, "params.toml", &format!("{}\n[params]\nr = 5.0\n", GOOD.replace("RADIUS", "4")));
    fails_with(&["simulate", "--scenario", &bad_params], &["r > d"]);
    fails_with(
        &["simulate", "--scenario", "paper-freee"],
        &["unknown scenario `paper-freee`", "paper-free, paper-obstacles"],
    );
    let good = write(d, "good.toml", &GOOD.replace("RADIUS", "4"));
    assert!(flocktune(&["simulate", "--scenario", &good]).status.success());
}

#[test]
fn bad_positions_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let short = write(d, "short.csv", "1,2\n3,4\n");
    fails_with(
        &["simulate", "--agents", "20", "--initial-positions", &short],
        &["2 rows for a flock of 20 robots"],
    );
    let rows: String = (0..19).map(|i| format!("{i},{i}\n")).collect();
    let nan = write(d, "nan.csv", &format!("{rows}NaN,1\n"));
    fails_with(&["simulate", "--initial-positions", &nan], &["line 20", "not a finite number"]);
    let three = write(d, "three.csv", &(0..20).map(|i| format!("{i},{i},{i}\n")).collect::<String>());
    fails_with(&["simulate", "--initial-positions", &three], &["line 1", "3 coordinates", "2-D"]);
    let text = write(d, "text.csv", "1,2\nx,y\n");
    fails_with(&["simulate", "--initial-positions", &text], &["line 2", "not a list of numbers"]);
    fails_with(&["simulate", "--initial-positions", "/nonexistent/start.csv"], &["cannot read"]);
}

#[test]
fn bad_gains_and_numbers_are_named() {
    fails_with(&["simulate", "--agents", "50"], &["no gains for 50 robots", "20, 45, 60, 90, 115"]);
    let dir = tempfile::tempdir().unwrap();
    let gains = write(
        dir.path(),
        "gains.toml",
        "c1a = 30.0\nc2a = 20.0\nc1b = 900.0\nc2b = 50.0\nc1t = 0.0\nc2t = 30.0\n",
    );
    fails_with(
        &["simulate", "--agents", "20", "--gains", &gains],
        &["invalid gains", "gain `c1t` must be positive"],
    );
    fails_with(&["simulate", "--agents", "20", "--dt", "NaN"], &["dt must be a positive finite number"]);
    fails_with(&["simulate", "--agents", "20", "--dt", "-0.1"], &["dt must be a positive finite number"]);
    fails_with(&["simulate", "--agents", "20", "--robot-radius", "-1"], &["robot radius"]);
    fails_with(
        &["simulate", "--agents", "20", "--integrator", "symplectic", "--substeps", "0"],
        &["--substeps", "1..=10000"],
    );
    let good = write(
        dir.path(),
        "good.toml",
        "c1a = 30.0\nc2a = 20.0\nc1b = 900.0\nc2b = 50.0\nc1t = 45.0\nc2t = 30.0\n",
    );
    fails_with(&["simulate", "--agents", "0", "--gains", &good], &["--agents", "0 is not in 1..=1000000"]);
    let out = flocktune(&["simulate", "--agents", "30", "--steps", "20", "--gains", &good]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn a_failed_run_leaves_existing_output_alone() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    std::fs::create_dir(&out_dir).unwrap();
    std::fs::write(out_dir.join("metrics.csv"), "precious").unwrap();
    fails_with(&["simulate", "--agents", "50", "--out", out_dir.to_str().unwrap()], &["no gains"]);
    assert_eq!(std::fs::read_to_string(out_dir.join("metrics.csv")).unwrap(), "precious");
}

#[test]
fn same_seed_same_result_other_seed_other_start() {
    let run = |seed: &str| {
        flocktune(&["simulate", "--agents", "20", "--steps", "50", "--seed", seed, "--json"]).stdout
    };
    assert_eq!(run("7"), run("7"));
    assert_ne!(run("7"), run("8"));
}

#[test]
fn every_example_scenario_file_runs() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut seen = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = flocktune(&[
                "simulate",
                "--scenario",
                path.to_str().unwrap(),
                "--agents",
                "20",
                "--steps",
                "20",
            ]);
            assert!(out.status.success(), "{}: {}", path.display(), stderr(&out));
            seen += 1;
        }
    }
    assert!(seen >= 5);
}

const TWIN: &str = r#"
dimension = 2
agents = 20
scenario = "hand-tuned"
[gains]
c1a = 30.0
c2a = 20.0
c1b = 900.0
c2b = 50.0
c1t = 45.0
c2t = 30.0
"#;

#[test]
fn pack_inspect_and_simulate_with_a_blob() {
    let dir = tempfile::tempdir().unwrap();
    let twin = write(dir.path(), "twin.toml", TWIN);
    let blob = dir.path().join("g.blob");
    let b = blob.to_str().unwrap();
    let out = flocktune(&["pack", &twin, "-o", b]);
    assert!(out.status.success(), "{}", stderr(&out));
    let bytes = std::fs::read(&blob).unwrap();
    assert!(bytes.starts_with(b"FTGB"));

    let text = flocktune(&["inspect", b]);
    let shown = String::from_utf8_lossy(&text.stdout);
    assert!(text.status.success());
    for needle in [
        "format version 6",
        "CRC ok",
        "20 robots in 2-D",
        "`hand-tuned`",
        "fitness F      unknown",
        "c1b 900",
        "r_obs 4.68",
        "robot          radius 0.5  max-speed none  max-accel none  actuator-lag none (the paper's)",
        "verification   UNVERIFIED gains: the blob carries no verification certificate\n",
    ] {
        assert!(shown.contains(needle), "{needle} not in {shown}");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&flocktune(&["inspect", b, "--json"]).stdout).unwrap();
    assert_eq!(json["gains"]["c2b"], 50.0);
    assert_eq!(json["agents"], 20);
    assert!(json["fitness"].is_null());
    assert_eq!(json["format_version"], 6);
    assert_eq!(json["robot_stored"], true);
    assert_eq!(json["robot"]["radius"], 0.5);
    assert!(json["robot"]["max-accel"].is_null());
    assert!(json["certificate"].is_null());
    assert_eq!(json["verification"], "unverified");

    // A blob runs in the flock it was made for unless told otherwise.
    let sim = flocktune(&["simulate", "--gains", b, "--steps", "20", "--json"]);
    assert!(sim.status.success(), "{}", stderr(&sim));
    let v: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    assert_eq!(v["gains"]["c1t"], 45.0);
    assert_eq!(v["agents"], 20);
    assert!(!stderr(&sim).contains("departs"), "{}", stderr(&sim));
    let sim = flocktune(&["simulate", "--gains", b, "--steps", "20", "--agents", "115", "--json"]);
    assert!(sim.status.success(), "{}", stderr(&sim));
    let v: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    assert_eq!(v["agents"], 115);
    assert!(
        stderr(&sim).contains("robots 115 (the blob's: 20)"),
        "an override is pointed out: {}",
        stderr(&sim)
    );
}

#[test]
fn bad_blobs_are_refused_with_the_defect_named() {
    let dir = tempfile::tempdir().unwrap();
    let twin = write(dir.path(), "twin.toml", TWIN);
    let good = dir.path().join("g.blob");
    assert!(flocktune(&["pack", &twin, "-o", good.to_str().unwrap()]).status.success());
    let bytes = std::fs::read(&good).unwrap();
    let variant = |name: &str, b: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, b).unwrap();
        p.to_str().unwrap().to_owned()
    };
    let mut corrupt = bytes.clone();
    corrupt[20] ^= 0xff;
    let mut version = bytes.clone();
    version[4] = 9;
    let mut trailing = bytes.clone();
    trailing.push(7);
    for (file, needle) in [
        (variant("corrupt.blob", &corrupt), "corrupt gain blob: CRC"),
        (variant("short.blob", &bytes[..30]), "truncated gain blob"),
        (variant("version.blob", &version), "version 9 is not supported"),
        (variant("trailing.blob", &trailing), "1 trailing bytes"),
    ] {
        fails_with(&["inspect", &file], &[needle]);
        fails_with(&["simulate", "--gains", &file, "--steps", "5"], &[needle]);
    }
    let text = variant("text.blob", b"hello world, not a blob");
    fails_with(&["inspect", &text], &["bad magic"]);
    fails_with(
        &["simulate", "--gains", &text, "--steps", "5"],
        &["gains file", "text.blob: malformed", "line 1"],
    );
    fails_with(&["inspect", "/nonexistent.blob"], &["cannot read"]);
    let negative = write(dir.path(), "bad.toml", &TWIN.replace("c1t = 45.0", "c1t = -45.0"));
    fails_with(&["pack", &negative, "-o", good.to_str().unwrap()], &["gain `c1t` must be positive"]);
    let robot = write(dir.path(), "robot.toml", &format!("{TWIN}[robot]\nmax-accel = 0.0\n"));
    fails_with(&["pack", &robot, "-o", good.to_str().unwrap()], &["robot max-accel must be"]);
    let cert = write(
        dir.path(),
        "cert.toml",
        &format!(
            "{TWIN}[certificate]\nsubject = \"00000000000000000000000000000000\"\n\
             [[certificate.scenarios]]\nscenario = \"paper-free\"\nsteps = 400\ntrials = 5\nseed = 1\n\
             trials-with-contacts = 6\ntrials-with-obstacle-entries = 0\nworst-separation = 1.0\n\
             [certificate.scenarios.scenario-facts]\nsteps = 400\ndt = 0.02\nobstacles = 0\n\
             [certificate.conditions]\ndt = 0.02\nupdate = \"paper\"\ntarget = \"linear\"\nstart = \"apart\"\n\
             [certificate.disturbance]\n"
        ),
    );
    fails_with(
        &["pack", &cert, "-o", good.to_str().unwrap()],
        &["6 trials with contacts, more than the trials run"],
    );
    let wrong_dim = write(dir.path(), "dim.toml", &TWIN.replace("dimension = 2", "dimension = 5"));
    fails_with(&["pack", &wrong_dim, "-o", good.to_str().unwrap()], &["dimension 5"]);
    // A refused pack leaves the existing blob alone.
    assert_eq!(std::fs::read(&good).unwrap(), bytes);
}

#[test]
fn an_undefined_cost_is_a_warning_and_a_gap_never_a_number() {
    // Every robot on the target at t = 0: F divides by their distance then.
    let dir = tempfile::tempdir().unwrap();
    let rows: String = (0..20).map(|_| "100,135\n").collect();
    let csv = write(dir.path(), "on-target.csv", &rows);
    let out_dir = dir.path().join("run");
    let out = flocktune(&[
        "simulate",
        "--initial-positions",
        &csv,
        "--steps",
        "5",
        "--json",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["cost_f"].is_null(), "{v}");
    let warned = v["warnings"].as_array().unwrap();
    assert!(
        warned.iter().any(|w| w["kind"] == "cost-undefined" && w["why"] == "starts-on-target"),
        "{warned:?}"
    );
    assert!(stderr(&out).contains("the cost F is undefined"), "{}", stderr(&out));
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(
        report.contains("| cost F (equation 7) | undefined (every robot started on the target"),
        "{report}"
    );
    assert!(!report.contains("NaN"), "{report}");
    // The text summary says so too.
    let text = flocktune(&["simulate", "--initial-positions", &csv, "--steps", "5"]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("cost F (eq. 7)            undefined"));
    // A dt that moves nothing is refused before the run.
    let tiny = flocktune(&["simulate", "--dt", "1e-30", "--steps", "5"]);
    assert!(!tiny.status.success() && stderr(&tiny).contains("dt"), "{}", stderr(&tiny));
}

#[test]
fn an_output_folder_that_holds_an_input_is_never_replaced() {
    // An input saved under a name the output folder owns would be lost when
    // the folder is replaced: each writer of a folder refuses it.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let folder = |name: &str| d.join(name).to_str().unwrap().to_owned();
    let (run, verified, tuned) = (folder("run"), folder("verified"), folder("tuned"));
    let small = ["--agents", "20", "--steps", "20"];
    let ok = |args: &[&str]| {
        let out = flocktune(args);
        assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    };
    ok(&[&["simulate", "--out", &run][..], &small].concat());
    ok(&[&["verify", "--trials", "2", "--worst", "1", "--out", &verified][..], &small].concat());
    let tune = ["--paper", "--agents", "20", "--steps", "20", "--generations", "0", "--theta2", "1000"];
    ok(&[&["optimize", "--out", &tuned][..], &tune].concat());
    // A scenario file kept where each folder has a file of that name.
    let scenario =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/circle.toml")).unwrap();
    for (kept, args) in [
        (format!("{run}/scenario.json"), vec!["simulate", "--out", &run]),
        (format!("{verified}/worst/scenario.json"), vec!["verify", "--trials", "2", "--out", &verified]),
        (format!("{tuned}/runs/20/scenario.json"), vec!["optimize", "--out", &tuned]),
    ] {
        std::fs::write(&kept, &scenario).unwrap();
        let mut args = args.clone();
        args.extend(["--scenario", &kept]);
        if args[0] == "optimize" {
            args.extend(tune);
        } else {
            args.extend(small);
        }
        fails_with(&args, &["an input of this command", "the output folder would replace it"]);
        assert_eq!(std::fs::read_to_string(&kept).unwrap(), scenario, "{args:?} replaced its input");
    }
    // Start positions kept in a run folder, and gains kept in a verification's.
    let positions = format!("{run}/trajectories.csv");
    std::fs::write(&positions, (0..20).map(|i| format!("{i},{i}\n")).collect::<String>()).unwrap();
    fails_with(
        &["simulate", "--initial-positions", &positions, "--steps", "5", "--out", &run],
        &["an input"],
    );
    assert!(std::fs::read_to_string(&positions).unwrap().starts_with("0,0\n"));
}

#[test]
fn compare_draws_only_where_a_figure_may_go() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tuned = d.join("tuned").to_str().unwrap().to_owned();
    let tune = ["--paper", "--agents", "20", "--steps", "20", "--generations", "1", "--theta2", "1000"];
    let out = flocktune(&[&["optimize", "--out", &tuned][..], &tune].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    // A user's file where the PNG would go: refused, unless --force.
    let notes = write(d, "notes.png", "my notes");
    let stem = d.join("notes").to_str().unwrap().to_owned();
    fails_with(
        &["compare", &tuned, "-o", &stem],
        &["notes.png", "holds a file flocktune did not write", "--force"],
    );
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "my notes");
    let out = flocktune(&["compare", &tuned, "-o", &stem, "--force"]);
    assert!(out.status.success(), "{}", stderr(&out));
    // Nor into a folder it reads, over that folder's own figures.
    let own = std::fs::read(format!("{tuned}/fitness.png")).unwrap();
    fails_with(&["compare", &tuned, "-o", &format!("{tuned}/fitness")], &["a folder this command reads"]);
    assert_eq!(std::fs::read(format!("{tuned}/fitness.png")).unwrap(), own);
    // Its own figures it replaces, and a paper run beside a safe one is
    // named as measured differently.
    let safe = d.join("safe").to_str().unwrap().to_owned();
    let cheap =
        ["--agents", "20", "--steps", "20", "--generations", "0", "--population", "4", "--layouts", "2"];
    let out = flocktune(
        &[&["optimize", "--out", &safe, "--certify-trials", "0", "--theta2", "1000"][..], &cheap].concat(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let out = flocktune(&["compare", &format!("paper={tuned}"), &format!("safe={safe}"), "-o", &stem]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("measured F differently") && err.contains("layouts"), "{err}");
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("paper-free, 1 layout, uniform starts")
            && table.contains("paper-free, 2 layouts, starts apart"),
        "{table}"
    );
    // A history whose F is negative was not written by an optimisation: refused, naming the row.
    let history = format!("{tuned}/history.csv");
    let text = std::fs::read_to_string(&history).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut cells: Vec<String> = lines[2].split(',').map(str::to_owned).collect();
    cells[2] = "-0.25".into();
    lines[2] = cells.join(",");
    std::fs::write(&history, lines.join("\n") + "\n").unwrap();
    fails_with(&["compare", &tuned, "-o", &stem], &["history.csv", "line 3", "non-negative"]);
}

#[test]
fn every_file_a_command_writes_is_read_back_by_the_command_that_takes_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = |name: &str| d.join(name).to_str().unwrap().to_owned();
    let ok = |args: &[&str]| {
        let out = flocktune(args);
        assert!(out.status.success(), "{args:?}: {}", stderr(&out));
        out
    };
    // Keys: keygen's pair signs and trusts.
    ok(&["keygen", "-o", &p("lab"), "--fleet", "lab"]);
    for seed in ["1", "977", "9223372036854775807"] {
        // An optimisation's blob and twin (whose certificate seed may exceed
        // what TOML's integers hold): the twin packs to the blob, byte for byte.
        let tuned = p(&format!("tuned-{seed}"));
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
            "2",
            "--theta2",
            "1000",
            "--seed",
            seed,
            "--out",
            &tuned,
        ]);
        let blob = format!("{tuned}/gains-20.blob");
        let packed = p(&format!("packed-{seed}.blob"));
        ok(&["pack", &format!("{tuned}/gains-20.toml"), "-o", &packed]);
        assert_eq!(
            std::fs::read(&blob).unwrap(),
            std::fs::read(&packed).unwrap(),
            "seed {seed}: the twin packs to the blob"
        );
        let inspected = ok(&["inspect", &blob, "--json"]);
        let v: serde_json::Value = serde_json::from_slice(&inspected.stdout).unwrap();
        assert_eq!(v["agents"], 20, "{v}");
        // The blob verifies as gains; the signed blob inspects under its key.
        ok(&["verify", "--gains", &blob, "--agents", "20", "--steps", "20", "--trials", "1"]);
        let signed = p(&format!("signed-{seed}.ftsg"));
        ok(&[
            "sign",
            "--gains",
            &blob,
            "--key",
            &p("lab.key"),
            "--sequence",
            "1",
            "-o",
            &signed,
            "--allow-unverified",
        ]);
        ok(&["inspect", &signed, "--trust", &p("lab.pub")]);
        // The folder redraws from its own files.
        ok(&["plot", &tuned]);
        ok(&["plot", &format!("{tuned}/runs/20")]);
    }
    // A run folder and a verification's worst trial redraw from theirs.
    ok(&["simulate", "--agents", "20", "--steps", "20", "--out", &p("run")]);
    ok(&["plot", &p("run")]);
    ok(&["verify", "--agents", "20", "--steps", "20", "--trials", "2", "--worst", "1", "--out", &p("v")]);
    ok(&["plot", &p("v/worst")]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("v/verification.json")).unwrap()).unwrap();
    assert_eq!(json["sets"][0]["summary"]["trials"], 2);
}

#[test]
fn a_run_that_diverged_is_not_said_to_agree_with_the_paper() {
    let dir = tempfile::tempdir().unwrap();
    let gains =
        write(dir.path(), "g.toml", "c1a = 1e6\nc2a = 1e6\nc1b = 1e6\nc2b = 1e6\nc1t = 1e6\nc2t = 1e6\n");
    let run = dir.path().join("run");
    let out = flocktune(&[
        "simulate",
        "--agents",
        "20",
        "--steps",
        "100",
        "--dt",
        "1",
        "--gains",
        &gains,
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("diverged"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(!report.contains("Agrees with the paper"), "{report}");
    assert!(report.contains("Cannot judge against the paper: no two robots collide"), "{report}");
    assert!(report.contains("**Disagrees** with the paper: the closed loop stays bounded"), "{report}");
}

#[cfg(unix)]
#[test]
fn output_piped_into_a_reader_that_stops_ends_quietly() {
    // `flocktune inspect BLOB | head -1`: the reader closes the pipe after
    // a line; inspect must end there (by SIGPIPE, as Unix tools do), not panic.
    let dir = tempfile::tempdir().unwrap();
    let twin = write(dir.path(), "t.toml", TWIN);
    let blob = dir.path().join("t.blob");
    let packed = flocktune(&["pack", &twin, "-o", blob.to_str().unwrap()]);
    assert!(packed.status.success(), "{}", String::from_utf8_lossy(&packed.stderr));
    let mut child = Command::new(env!("CARGO_BIN_EXE_flocktune"))
        .args(["inspect", blob.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked") && out.status.code() != Some(101), "{err}");
    // The commands that write files end so too, with their files written
    // first: sign, keyset, optimize and plot.
    let closed = |args: &[&str]| {
        let mut child = Command::new(env!("CARGO_BIN_EXE_flocktune"))
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!err.contains("panicked") && out.status.code() != Some(101), "{args:?}: {err}");
    };
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let key = flocktune(&["keygen", "-o", &path("k")]);
    assert!(key.status.success(), "{}", String::from_utf8_lossy(&key.stderr));
    let signed = path("t.signed");
    closed(&[
        "sign",
        "--gains",
        blob.to_str().unwrap(),
        "--key",
        &path("k.key"),
        "--sequence",
        "1",
        "-o",
        &signed,
        "--allow-unverified",
    ]);
    assert!(Path::new(&signed).is_file());
    let set = path("set.keys");
    closed(&[
        "keyset",
        "--trust",
        &path("k.pub"),
        "--sign",
        &path("k.key"),
        "--epoch",
        "2",
        "--threshold",
        "1",
        "-o",
        &set,
    ]);
    assert!(Path::new(&set).is_file());
    let tuned = path("tuned");
    closed(&[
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
        "--out",
        &tuned,
    ]);
    assert!(Path::new(&tuned).join("gains-20.blob").is_file());
    closed(&["plot", &tuned]);
}

/// `keystore` writes the key sector's bytes for its keys, which a robot
/// reads back as those keys, their fleet and policy; it never writes over
/// one of its keys, nor without `--force` over a file of another kind, and
/// names what is wrong with the keys it is given.
#[test]
fn keystore_writes_the_key_sector_a_robot_reads() {
    use flocktune_firmware::deploy::trust::TrustedKeys;
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    for k in ["a", "b"] {
        let out = flocktune(&["keygen", "-o", &path(k), "--fleet", "lab"]);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    let store = path("keys.bin");
    let args = ["keystore", "--trust", &path("a.pub"), "--trust", &path("b.pub"), "--threshold", "2"];
    let out = flocktune(&[&args[..], &["--min-trials", "300", "--epoch", "3", "-o", &store]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("key store of epoch 3 for fleet lab"));
    let read =
        TrustedKeys::read(&std::fs::read(&store).unwrap()).unwrap().expect("a key store, not erased flash");
    assert_eq!(read.keys().len(), 2);
    assert_eq!((read.fleet().name(), read.epoch(), read.threshold()), ("lab", 3, 2));
    assert_eq!(read.policy().min_trials(), 300);
    let shown = flocktune(&["inspect", &store, "--json"]);
    assert!(shown.status.success(), "{}", stderr(&shown));
    let v: serde_json::Value = serde_json::from_slice(&shown.stdout).unwrap();
    assert_eq!(
        (v["key_store"].as_bool(), v["fleet"].as_str(), v["epoch"].as_u64()),
        (Some(true), Some("lab"), Some(3))
    );
    assert_eq!(v["keys"].as_array().map(Vec::len), Some(2));
    let mut torn = std::fs::read(&store).unwrap();
    torn.truncate(40);
    let torn_path = dir.path().join("torn.bin");
    std::fs::write(&torn_path, &torn).unwrap();
    fails_with(&["inspect", torn_path.to_str().unwrap()], &["is not a valid key store", "truncated"]);
    // Written again over itself, as its kind: fine.
    let out = flocktune(&[&args[..], &["-o", &store]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    // Never over a key it reads, nor over another kind of file unasked.
    let a_pub = std::fs::read(path("a.pub")).unwrap();
    fails_with(&[&args[..], &["-o", &path("a.pub")]].concat(), &["an input of this command"]);
    assert_eq!(std::fs::read(path("a.pub")).unwrap(), a_pub);
    let notes = write(dir.path(), "notes.txt", "mine");
    fails_with(&[&args[..], &["-o", &notes]].concat(), &["a file flocktune did not write", "--force"]);
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "mine");
    // A threshold above the key count is named, and nothing is written.
    fails_with(
        &["keystore", "--trust", &path("a.pub"), "--threshold", "2", "-o", &path("one.bin")],
        &["the keys cannot make a key store", "threshold"],
    );
    assert!(!dir.path().join("one.bin").exists());
}

#[test]
fn robot_maps_a_robots_figures_and_says_what_does_not_fit() {
    // The realistic preset's robot in SI (one unit as 10 cm): its own flags back.
    let preset = [
        "robot",
        "--rate",
        "50",
        "--radius",
        "0.05",
        "--spacing",
        "0.65",
        "--max-speed",
        "6",
        "--max-accel",
        "10",
        "--lag",
        "0.05",
        "--position-noise",
        "0.005",
        "--velocity-noise",
        "0.005",
        "--latency",
        "0.02",
        "--loss",
        "0.05",
    ];
    let out = flocktune(&preset);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("1 unit = 0.1000 m"), "{text}");
    assert!(
        text.contains(
            "--dt 0.02 --robot-radius 0.5 --max-speed 60 --max-accel 100 --actuator-lag 0.05 \
             --noise-position 0.05 --noise-velocity 0.05 --delay 1 --loss 0.05"
        ),
        "{text}"
    );
    assert!(text.contains("caution       braking"), "{text}");
    let mut json = preset.to_vec();
    json.push("--json");
    let out = flocktune(&json);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["findings"].as_array().map(Vec::len), Some(6));
    assert_eq!(v["mapping"]["disturbance"]["delay"], 1);
    // Too slow for the target: named, and a non-zero exit.
    let mut slow = preset.to_vec();
    slow[8] = "1";
    fails_with(&slow, &["does not fit this robot: speed"]);
    let out = flocktune(&slow);
    assert!(String::from_utf8_lossy(&out.stdout).contains("the flock cannot keep up"));
    // Figures no robot has.
    fails_with(&["robot", "--rate", "0", "--radius", "0.05", "--spacing", "0.65"], &["control rate"]);
    fails_with(&["robot", "--rate", "50", "--radius", "0.05", "--spacing", "0.65", "--loss", "2"], &["loss"]);
    fails_with(
        &["robot", "--rate", "50", "--radius", "0.05", "--spacing", "0.65", "--latency", "9"],
        &["at most 100 control periods"],
    );
    fails_with(&["robot", "--rate", "50", "--radius", "0.05"], &["--spacing"]);
}
