//! Bad, extreme and hostile input as a robot team produces it (hand-edited
//! TOML, CSVs from other tools, folders from last week's runs): each gets
//! a clear error naming what is wrong, or a result that says what cannot
//! be trusted; nothing panics, and no existing output is damaged.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn flocktune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().expect("the binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Runs, expects a clean failure (exit 1 or clap's 2, no panic) whose stderr holds every needle.
fn fails_with(args: &[&str], needles: &[&str]) -> String {
    let out = flocktune(args);
    let err = text(&out.stderr);
    assert!(matches!(out.status.code(), Some(1 | 2)), "{args:?}: status {:?}: {err}", out.status);
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
    err
}

fn ok(args: &[&str]) -> Output {
    let out = flocktune(args);
    assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    out
}

fn write(dir: &Path, name: &str, contents: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p.to_str().unwrap().to_owned()
}

/// Every file under `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().to_owned(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

const SCENARIO: &str = "name = \"t\"\ndimension = 2\nagents = 20\nsteps = 40\ndt = 0.02\n\
    [spawn]\nmin = [0, 0]\nmax = [50, 50]\n[target.line]\nstart = [60, 25]\nvelocity = [10, 0]\n";

// ---- Panics and aborts -------------------------------------------------

#[test]
fn counts_beyond_their_bounds_are_refused_naming_the_limit() {
    fails_with(&["simulate", "--steps", "4294967295"], &["4294967295 is not in 1..=1000000"]);
    fails_with(&["simulate", "--agents", "100000000"], &["100000000 is not in 1..=1000000"]);
    fails_with(&["simulate", "--substeps", "1000000000"], &["1000000000 is not in 1..=10000"]);
    fails_with(&["simulate", "--record-every", "0"], &["0 is not in 1..=1000000"]);
    fails_with(&["stability", "--neighbours", "1000000000"], &["1000000000 is not in 0..=10000"]);
    fails_with(&["hil", "--image", "x", "--mcu", "99"], &["99 is not in 1..=16"]);
    fails_with(&["hil", "--image", "x", "--retries", "4294967295"], &["is not in 0..=100"]);
    // A scenario file may not smuggle the counts past the flags.
    let dir = tempfile::tempdir().unwrap();
    let big = write(dir.path(), "big.toml", &SCENARIO.replace("agents = 20", "agents = 4000000000"));
    fails_with(&["simulate", "--scenario", &big], &["4000000000 robots: a flock may have at most 1000000"]);
}

#[test]
fn negative_numbers_get_the_allowed_range_not_a_parse_error() {
    let err = fails_with(&["simulate", "--steps", "-5"], &["-5 is not in 1..=1000000"]);
    assert!(!err.contains("unexpected argument"), "{err}");
    fails_with(&["optimize", "--population", "-1"], &["-1 is not in 3..=10000"]);
    fails_with(&["simulate", "--agents", "-20"], &["-20 is not in 1..=1000000"]);
}

#[test]
fn input_files_are_read_up_to_a_size_limit() {
    let dir = tempfile::tempdir().unwrap();
    let huge = format!("{SCENARIO}{}", "# padding\n".repeat(120_000));
    let path = write(dir.path(), "huge.toml", &huge);
    fails_with(&["simulate", "--scenario", &path], &["huge.toml is larger than 1048576 bytes"]);
    let gains = write(dir.path(), "huge-gains.toml", &"# x\n".repeat(20_000));
    fails_with(&["simulate", "--gains", &gains], &["huge-gains.toml is larger than 65536 bytes"]);
}

#[test]
fn plot_refuses_a_summary_that_claims_impossible_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&["simulate", "--agents", "20", "--steps", "20", "--out", run.to_str().unwrap()]);
    let path = run.join("summary.json");
    let summary = std::fs::read_to_string(&path).unwrap();
    for (claim, needle) in [
        ("\"agents\": 9223372036854775808", "9223372036854775808 robots: a run has 1 to 1000000"),
        ("\"agents\": 0", "0 robots"),
        ("\"dimension\": 7", "dimension 7"),
    ] {
        let key = claim.split(':').next().unwrap();
        let line = summary.lines().find(|l| l.trim_start().starts_with(key)).unwrap();
        std::fs::write(&path, summary.replacen(line.trim_start().trim_end_matches(','), claim, 1)).unwrap();
        let before = snapshot(&run);
        fails_with(&["plot", run.to_str().unwrap()], &["summary.json", needle]);
        assert_eq!(snapshot(&run), before, "{claim}: a failed plot leaves the folder as it was");
    }
}

// ---- Loss of existing output ------------------------------------------

#[test]
fn a_simulate_that_fails_after_starting_leaves_the_old_folder_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&["simulate", "--agents", "20", "--steps", "30", "--out", run.to_str().unwrap()]);
    // A figure's path is taken by a folder: the old code wrote the data
    // files into the folder, then failed on the figures.
    std::fs::remove_file(run.join("snapshots.png")).unwrap();
    std::fs::create_dir(run.join("snapshots.png")).unwrap();
    let before = snapshot(&run);
    fails_with(&["simulate", "--agents", "45", "--out", run.to_str().unwrap()], &["snapshots.png"]);
    assert_eq!(snapshot(&run), before);
}

#[test]
fn a_killed_simulate_leaves_the_old_folder_and_no_litter() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&["simulate", "--agents", "20", "--steps", "30", "--out", run.to_str().unwrap()]);
    let before = snapshot(&run);
    let mut child = Command::new(env!("CARGO_BIN_EXE_flocktune"))
        .args(["simulate", "--agents", "115", "--steps", "1000000", "--out"])
        .arg(&run)
        .stderr(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once it has started writing its (staged) folder.
    let started = Instant::now();
    let staging = || {
        std::fs::read_dir(dir.path()).unwrap().flatten().any(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.starts_with(".run.tmp-") && e.path().join("metrics.csv").exists()
        })
    };
    while !staging() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be killed");
        assert!(started.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(snapshot(&run), before, "the killed run touched the existing folder");
    // The next run clears the dead run's staging folder.
    ok(&["simulate", "--agents", "20", "--steps", "10", "--out", run.to_str().unwrap()]);
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["run"]);
}

#[test]
fn an_output_folder_with_a_users_files_is_refused_not_replaced() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("thesis.tex"), "years of work").unwrap();
    let d = dir.path().to_str().unwrap();
    fails_with(
        &["simulate", "--agents", "20", "--steps", "5", "--out", d],
        &["thesis.tex", "flocktune did not write"],
    );
    fails_with(&["optimize", "--agents", "20", "--out", d], &["thesis.tex"]);
    assert_eq!(std::fs::read_to_string(dir.path().join("thesis.tex")).unwrap(), "years of work");
}

// ---- Silently wrong results -------------------------------------------

#[test]
fn a_diverging_run_says_so_in_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let out = ok(&["simulate", "--agents", "20", "--dt", "5", "--out", run.to_str().unwrap()]);
    let stdout = text(&out.stdout);
    assert!(stdout.contains("warning: the state diverged at step"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert!(summary["diverged_at_step"].as_u64().is_some());
    let kinds: Vec<&str> =
        summary["warnings"].as_array().unwrap().iter().map(|w| w["kind"].as_str().unwrap()).collect();
    assert!(kinds.contains(&"diverged"), "{kinds:?}");
    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(report.contains("## Warnings") && report.contains("the state diverged"), "{report}");
}

#[test]
fn values_that_overflow_are_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let fast =
        write(dir.path(), "fast.toml", &SCENARIO.replace("velocity = [10, 0]", "velocity = [3e38, 0]"));
    fails_with(&["simulate", "--scenario", &fast], &["target path", "exceeds 1e6"]);
    // Within the scenario's bounds, but the target leaves them during the run.
    let far =
        write(dir.path(), "far.toml", &SCENARIO.replace("velocity = [10, 0]", "velocity = [900000, 0]"));
    fails_with(
        &["simulate", "--scenario", &far, "--steps", "100"],
        &["leaves the coordinate bound 1e6 at step 56"],
    );
    let gains = write(
        dir.path(),
        "g.toml",
        "c1a = 1e37\nc2a = 20.0\nc1b = 9e37\nc2b = 50.0\nc1t = 5e37\nc2t = 30.0\n",
    );
    fails_with(
        &["simulate", "--agents", "20", "--gains", &gains],
        &["gain `c1a` exceeds the largest allowed gain 1000000"],
    );
    fails_with(&["simulate", "--dt", "1e300"], &["dt may be at most 1000"]);
    let start = write(dir.path(), "start.csv", &format!("1e300,0\n{}", "1,1\n".repeat(19)));
    fails_with(&["simulate", "--initial-positions", &start], &["start.csv, line 1", "exceeds 1e6"]);
}

#[test]
fn robots_that_start_in_contact_count_as_collisions() {
    let dir = tempfile::tempdir().unwrap();
    let rows: String = (0..19).map(|i| format!("{},{}\n", 5 * (i % 5), 5 * (i / 5))).collect();
    let start = write(dir.path(), "start.csv", &format!("{rows}0,0\n"));
    let run = dir.path().join("run");
    let out =
        ok(&["simulate", "--initial-positions", &start, "--steps", "20", "--out", run.to_str().unwrap()]);
    assert!(text(&out.stdout).contains("1 pair of robots starts in contact"), "{}", text(&out.stdout));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert!(summary["collisions"].as_u64().unwrap() >= 1 && summary["collisions_at_start"] == 1);
    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(report.contains("**Disagrees** with the paper: no two robots collide"), "{report}");
    // The GA's safety requirement cannot be met on such a layout: said at once.
    // (The default run's 45-robot layout has a pair in contact at the start.)
    let o = dir.path().join("out");
    fails_with(
        &["optimize", "--require-safe", "--out", o.to_str().unwrap()],
        &["start layout 0 has 1 pair of robots already in contact"],
    );
}

#[test]
fn a_twin_that_pack_refuses_is_refused_by_simulate_too() {
    let dir = tempfile::tempdir().unwrap();
    let twin = "format_version = 1\ndimension = 5\nagents = 45\n[gains]\nc1a = 33.0\nc2a = 24.6\n\
                c1b = 940.0\nc2b = 56.3\nc1t = 46.0\nc2t = 34.6\n";
    let five = write(dir.path(), "five.toml", twin);
    let zero = write(
        dir.path(),
        "zero.toml",
        &twin.replace("dimension = 5", "dimension = 2").replace("agents = 45", "agents = 0"),
    );
    for (file, needle) in [(&five, "dimension 5"), (&zero, "flock size is zero")] {
        let blob = dir.path().join("x.blob");
        fails_with(&["pack", file, "-o", blob.to_str().unwrap()], &[needle]);
        fails_with(&["simulate", "--gains", file, "--agents", "20", "--steps", "5"], &[needle]);
    }
}

// ---- Unclear errors ---------------------------------------------------

#[test]
fn a_plain_gains_file_gets_its_own_parse_error() {
    let dir = tempfile::tempdir().unwrap();
    let gains = write(
        dir.path(),
        "g.toml",
        "c1a = 30.0\nc2a = \"twenty\"\nc1b = 900.0\nc2b = 50.0\nc1t = 45.0\nc2t = 30.0\n",
    );
    let err = fails_with(&["simulate", "--agents", "20", "--gains", &gains], &["g.toml", "line 2", "c2a"]);
    assert!(!err.contains("unknown field `c1a`"), "{err}");
}

#[test]
fn csv_errors_name_the_files_line() {
    let dir = tempfile::tempdir().unwrap();
    let rows: String = (0..19).map(|i| format!("{i},{i}\n")).collect();
    let start = write(dir.path(), "start.csv", &format!("# x, y\n\n{rows}\n# the last one\n1,2,3\n"));
    fails_with(
        &["simulate", "--initial-positions", &start],
        &["start.csv, line 24: 3 coordinates, the scenario is 2-D"],
    );
}

#[test]
fn too_many_obstacles_name_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let obstacles: String = (0..65)
        .map(|k| format!("[[obstacles]]\nsphere = {{ centre = [{}, 200], radius = 1 }}\n", 10 * k))
        .collect();
    let path = write(dir.path(), "many.toml", &format!("{SCENARIO}{obstacles}"));
    fails_with(&["simulate", "--scenario", &path], &["65 obstacles; a scenario holds at most 64"]);
}

#[test]
fn a_resumed_checkpoint_that_does_not_fit_is_refused() {
    use flocktune::optimize::checkpoint::Checkpoint;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let cp = dir.path().join(".out.checkpoints/checkpoint-20.ftck");
    let args = [
        "optimize",
        "--agents",
        "20",
        "--steps",
        "60",
        "--theta2",
        "30",
        "--generations",
        "30",
        "--threads",
        "1",
    ];
    let mut child = Command::new(env!("CARGO_BIN_EXE_flocktune"))
        .args(args)
        .arg("--out")
        .arg(&out)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !cp.exists() {
        assert!(started.elapsed() < Duration::from_secs(60), "no checkpoint");
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let good = Checkpoint::decode(&std::fs::read(&cp).unwrap()).unwrap();
    let resume = |bytes: Vec<u8>, needle: &str| {
        std::fs::write(&cp, bytes).unwrap();
        let mut a: Vec<&str> = args.to_vec();
        let o = out.to_str().unwrap();
        a.extend(["--out", o, "--resume"]);
        fails_with(&a, &["checkpoint-20.ftck", needle]);
    };
    let mut empty = good.clone();
    empty.state.population.clear();
    resume(empty.encode(), "its population does not have --population strings");
    let mut few = good.clone();
    few.state.population.truncate(5);
    resume(few.encode(), "its population does not have --population strings");
    let mut ahead = good.clone();
    ahead.state.generation = 1000;
    resume(ahead.encode(), "beyond --generations");
    let mut bytes = good.encode();
    let n = bytes.len();
    bytes[n / 2] ^= 0x40;
    resume(bytes, "damaged checkpoint (CRC mismatch)");
    resume(good.encode()[..20].to_vec(), "truncated checkpoint");
    resume(b"{\"state\": {}}".to_vec(), "not a flocktune checkpoint");
}
