//! The optimiser: reproducible across thread counts, resumable after a kill,
//! improving over generations, and careful with existing output.

use flocktune::optimize::fitness::{Problem, Thresholds};
use flocktune::optimize::operators::{is_ordered, SearchBox};
use flocktune::optimize::{Ga, GaConfig, GaState};
use flocktune::sim::{random_layout, RunSpec};
use flocktune_shared::scenario::Scenario;
use flocktune_shared::Gains;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn small_problem(layouts: u64) -> Problem {
    let scenario = Scenario::paper_free();
    let params = scenario.params.validate().unwrap();
    let gains = Gains::paper(20).unwrap().validate().unwrap();
    let template = RunSpec { steps: 120, ..RunSpec::new(scenario.clone(), params, gains, 20) };
    Problem {
        layouts: (0..layouts).map(|s| random_layout(&scenario, 20, 100 + s)).collect(),
        template,
        thresholds: Thresholds { com_distance: 20.0, ..Thresholds::default() },
        require_safe: false,
    }
}

fn run_ga(threads: usize, config: &GaConfig, problem: &Problem) -> GaState {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let ga = Ga::new(config, problem).unwrap();
        let mut state = ga.start(7).unwrap();
        while !ga.finished(&state) {
            ga.step(&mut state).unwrap();
            for c in &state.population {
                assert!(is_ordered(&c.string) && SearchBox::PAPER.contains(&c.string), "{:?}", c.string);
            }
        }
        state
    })
}

#[test]
fn bit_identical_for_one_and_several_threads_and_ordered_throughout() {
    let config = GaConfig { population: 8, keep: 4, generations: 4, ..GaConfig::default() };
    let problem = small_problem(2);
    let one = run_ga(1, &config, &problem);
    let two = run_ga(2, &config, &problem);
    let four = run_ga(4, &config, &problem);
    let json = |s: &GaState| serde_json::to_string(s).unwrap();
    assert_eq!(json(&one), json(&two));
    assert_eq!(json(&one), json(&four));
    assert_eq!(one.history.len(), 5);
    // The best never gets worse.
    for w in one.history.windows(2) {
        assert!(w[1].best <= w[0].best);
    }
}

fn flocktune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().unwrap()
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

const SMALL: [&str; 10] =
    ["optimize", "--agents", "20", "--steps", "80", "--theta2", "30", "--generations", "40", "--seed"];

#[test]
fn a_killed_run_resumes_to_the_uninterrupted_result() {
    let dir = tempfile::tempdir().unwrap();
    let (whole, killed) = (dir.path().join("whole"), dir.path().join("killed"));
    let args = |out: &Path| -> Vec<String> {
        SMALL
            .iter()
            .map(|s| s.to_string())
            .chain(["5".into(), "--out".into(), out.display().to_string()])
            .collect()
    };
    let out = Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args(&whole)).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let mut child = Command::new(env!("CARGO_BIN_EXE_flocktune"))
        .args(args(&killed))
        .args(["--threads", "1"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let checkpoint = killed.join("checkpoint-20.json");
    let started = Instant::now();
    let generation = loop {
        if let Ok(text) = std::fs::read_to_string(&checkpoint) {
            let v: serde_json::Value =
                serde_json::from_str(&text).expect("checkpoints are written atomically");
            let g = v["state"]["generation"].as_u64().unwrap();
            if g >= 3 {
                break g;
            }
        }
        assert!(started.elapsed() < Duration::from_secs(120), "no checkpoint");
        std::thread::sleep(Duration::from_millis(5));
    };
    child.kill().unwrap();
    child.wait().unwrap();
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&checkpoint).unwrap()).unwrap();
    let at_kill = v["state"]["generation"].as_u64().unwrap();
    assert!(
        at_kill >= generation && at_kill < 40,
        "the run must really be interrupted (generation {at_kill})"
    );
    assert!(!killed.join("table.csv").exists());

    // Without --resume the interrupted run is not thrown away.
    let again = Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args(&killed)).output().unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));

    let resumed =
        Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args(&killed)).arg("--resume").output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    for file in ["gains-20.blob", "gains-20.toml", "history.csv", "table.csv", "table.md"] {
        assert_eq!(read(&whole.join(file)), read(&killed.join(file)), "{file}");
    }
    assert!(!checkpoint.exists(), "a finished run removes its checkpoint");
}

#[test]
fn the_default_run_improves_over_the_generations() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = flocktune(&["optimize", "--out", out.to_str().unwrap()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let history = String::from_utf8(read(&out.join("history.csv"))).unwrap();
    let rows: Vec<Vec<f64>> =
        history.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 16, "generation 0 and 15 more");
    let (best, mean) = (|r: &Vec<f64>| r[2], |r: &Vec<f64>| r[3]);
    for w in rows.windows(2) {
        assert!(best(&w[1]) <= best(&w[0]), "the best string is never lost");
    }
    assert!(
        mean(&rows[15]) < 0.8 * mean(&rows[0]),
        "population mean F falls: {} -> {}",
        mean(&rows[0]),
        mean(&rows[15])
    );
    for f in ["gains-45.blob", "gains-45.toml", "table.md", "table.csv"] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The report and its figures (their contents are checked in tests/figures.rs).
    let report = String::from_utf8(read(&out.join("report.md"))).unwrap();
    for f in [
        "fitness.png",
        "com_error.png",
        "runs/45/snapshots.png",
        "runs/45/distances.png",
        "runs/45/report.md",
        "runs/45-table-i/report.md",
    ] {
        assert!(report.contains(f), "report.md links {f}");
        assert!(out.join(f).exists(), "{f}");
    }
    for f in ["fitness.svg", "com_error.svg", "runs/45/com_error.png", "runs/45-table-i/snapshots.svg"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let table = String::from_utf8(read(&out.join("table.md"))).unwrap();
    assert!(table.contains("| 45 | GA |") && table.contains("| 45 | Table I |"));
    let inspect = flocktune(&["inspect", out.join("gains-45.blob").to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&inspect.stdout).unwrap();
    assert_eq!(v["agents"], 45);
    assert_eq!(v["scenario"], "paper-free");
}

#[test]
fn bad_settings_fail_before_touching_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("table.md"), "precious").unwrap();
    let o = out.to_str().unwrap();
    for (args, message) in [
        (vec!["optimize", "--keep", "3", "--out", o], "--keep must be even"),
        (vec!["optimize", "--keep", "16", "--out", o], "below --population"),
        (vec!["optimize", "--layouts", "0", "--out", o], "--layouts must be at least 1"),
        (vec!["optimize", "--theta1", "NaN", "--out", o], "--theta1 must be a positive finite number"),
        (vec!["optimize", "--agents", "20,0", "--out", o], "at least 1 robot"),
        (vec!["optimize", "--threads", "0", "--out", o], "--threads must be at least 1"),
        (vec!["optimize", "--scenario", "nope", "--out", o], "unknown scenario"),
        (vec!["optimize", "--dt", "-1", "--out", o], "dt must be a positive finite number"),
    ] {
        let r = flocktune(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success() && err.contains(message) && !err.contains("panicked"), "{args:?}: {err}");
    }
    assert_eq!(read(&out.join("table.md")), b"precious");
}

#[test]
fn impossible_thresholds_give_up_with_the_rejection_counts() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("out");
    let give_up = |draws: &str| {
        let args =
            ["optimize", "--agents", "20", "--steps", "50", "--theta2", "0.0001", "--max-draws", draws];
        let r = flocktune(&[&args[..], &["--out", o.to_str().unwrap()]].concat());
        assert!(!r.status.success());
        String::from_utf8_lossy(&r.stderr).into_owned()
    };
    let err = give_up("3");
    assert!(err.contains("rejected") && err.contains("not converged"), "{err}");
    assert!(err.contains("its checkpoint is removed"), "{err}");
    // Nothing to resume: the same run with other flags starts afresh (and fails the same way).
    assert!(!o.join("checkpoint-20.json").exists(), "no stale checkpoint");
    let err = give_up("4");
    assert!(!err.contains("--resume"), "{err}");
}
