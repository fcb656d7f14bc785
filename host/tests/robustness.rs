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
    fails_with(&["optimize", "--paper", "--population", "-1"], &["-1 is not in 3..=10000"]);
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
    fails_with(&["optimize", "--paper", "--agents", "20", "--out", d], &["thesis.tex"]);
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
        &["optimize", "--paper", "--require-safe", "--out", o.to_str().unwrap()],
        &["start layout 0 on `paper-free` has 1 pair of robots already in contact"],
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
        "--paper",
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

// ---- Found by probing the restructured tool ---------------------------

#[test]
fn a_flock_piled_onto_one_point_is_measured_in_bounded_memory() {
    // 3,000 robots at one point: 4.5 million pairs in contact, more than a
    // run tracks; the counts are said to be lower bounds.
    let dir = tempfile::tempdir().unwrap();
    let start = write(dir.path(), "pile.csv", &"1,1\n".repeat(3000));
    let gains = write(
        dir.path(),
        "g.toml",
        "c1a = 41.0\nc2a = 26.0\nc1b = 1200.0\nc2b = 71.0\nc1t = 50.0\nc2t = 43.0\n",
    );
    let out = ok(&["simulate", "--initial-positions", &start, "--gains", &gains, "--steps", "1", "--json"]);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["collisions"], 1_000_000, "{summary}");
    let kinds: Vec<&str> =
        summary["warnings"].as_array().unwrap().iter().map(|w| w["kind"].as_str().unwrap()).collect();
    assert!(kinds.contains(&"contacts-truncated"), "{kinds:?}");
}

#[test]
fn figures_of_values_beyond_any_run_are_drawn_not_hung_on() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&["simulate", "--agents", "20", "--steps", "20", "--out", run.to_str().unwrap()]);
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let mut lines: Vec<String> = metrics.lines().map(str::to_owned).collect();
    let col = lines[0].split(',').position(|c| c == "com_error").unwrap();
    for (k, line) in lines.iter_mut().enumerate().skip(1).take(2) {
        let mut cells: Vec<String> = line.split(',').map(str::to_owned).collect();
        cells[col] = if k == 1 { "1e308".into() } else { "-1e308".into() };
        *line = cells.join(",");
    }
    std::fs::write(run.join("metrics.csv"), lines.join("\n") + "\n").unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_flocktune"))
        .arg("plot")
        .arg(&run)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(started.elapsed() < Duration::from_secs(60), "plot hangs on extreme values");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(child.wait().unwrap().success());
}

#[test]
fn what_was_simulated_is_what_the_folder_records() {
    // A twin carrying its own flocking parameters, and overridden counts.
    let dir = tempfile::tempdir().unwrap();
    let twin =
        "format_version = 1\ndimension = 2\nagents = 45\n[gains]\nc1a = 33.0\nc2a = 24.6\nc1b = 940.0\n\
                c2b = 56.3\nc1t = 46.0\nc2t = 34.6\n[params]\nd = 9.0\nr = 12.0\n";
    let twin = write(dir.path(), "twin.toml", twin);
    let run = dir.path().join("run");
    ok(&[
        "simulate",
        "--gains",
        &twin,
        "--agents",
        "45",
        "--steps",
        "30",
        "--dt",
        "0.01",
        "--out",
        run.to_str().unwrap(),
    ]);
    let scenario: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("scenario.json")).unwrap()).unwrap();
    assert_eq!((scenario["agents"].as_u64(), scenario["steps"].as_u64()), (Some(45), Some(30)));
    assert_eq!((scenario["dt"].as_f64(), scenario["params"]["r"].as_f64()), (Some(0.01), Some(12.0)));
    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(report.contains("| 9 | 12 |"), "the report's parameters are the ones simulated");
}

#[test]
fn flags_that_would_be_ignored_are_refused_or_said() {
    let dir = tempfile::tempdir().unwrap();
    let rows: String = (0..20).map(|i| format!("{},0\n", 5 * i)).collect();
    let start = write(dir.path(), "start.csv", &rows);
    fails_with(
        &["simulate", "--initial-positions", &start, "--seed", "5"],
        &["--seed", "--initial-positions"],
    );
    fails_with(
        &["simulate", "--agents", "20", "--substeps", "7"],
        &["--substeps applies to --integrator symplectic"],
    );
    fails_with(&["simulate", "--agents", "20", "--record-every", "3"], &["--out"]);
    let gains = write(
        dir.path(),
        "g.toml",
        "c1a = 30.0\nc2a = 20.0\nc1b = 900.0\nc2b = 50.0\nc1t = 45.0\nc2t = 30.0\n",
    );
    fails_with(&["stability", "--gains", &gains, "--agents", "7"], &["--agents picks a Table I row"]);
    fails_with(&["simulate", "--seed", "-1"], &["a seed is a whole number from 0 to 18446744073709551615"]);
    fails_with(&["simulate", "--agents", "20", "--dt", "-inf"], &["dt must be a positive finite number"]);
    // Short runs print no NaN for the CoM error at an iteration they do not reach.
    let out = ok(&["simulate", "--agents", "20", "--steps", "50"]);
    assert!(!text(&out.stdout).contains("NaN"), "{}", text(&out.stdout));
    // A scenario file's flock size is what optimize tunes by default.
    let circle = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/circle.toml");
    let o = dir.path().join("o");
    let out = ok(&[
        "optimize",
        "--paper",
        "--scenario",
        circle.to_str().unwrap(),
        "--generations",
        "0",
        "--steps",
        "50",
        "--theta2",
        "1e9",
        "--theta1",
        "1e9",
        "--theta3",
        "1e9",
        "--out",
        o.to_str().unwrap(),
    ]);
    assert!(text(&out.stderr).contains("60 robots: best F"), "{}", text(&out.stderr));
}

#[test]
fn blobs_refuse_what_inspect_could_not_show() {
    let dir = tempfile::tempdir().unwrap();
    let twin =
        "format_version = 1\ndimension = 2\nagents = 45\nfitness = FIT\n[gains]\nc1a = 33.0\nc2a = 24.6\n\
                c1b = 940.0\nc2b = 56.3\nc1t = 46.0\nc2t = 34.6\n";
    let blob = dir.path().join("x.blob");
    for fitness in ["inf", "1e39", "-5"] {
        let t = write(dir.path(), "t.toml", &twin.replace("FIT", fitness));
        fails_with(
            &["pack", &t, "-o", blob.to_str().unwrap()],
            &["fitness must be unknown or a finite, non-negative F"],
        );
    }
    let t = write(dir.path(), "n.toml", &twin.replace("fitness = FIT", "scenario = \"a\\u001b[2Jb\""));
    fails_with(&["pack", &t, "-o", blob.to_str().unwrap()], &["control character"]);
    let scenario = write(dir.path(), "s.toml", &SCENARIO.replace("name = \"t\"", "name = \"a\\u001b[2J\""));
    fails_with(&["simulate", "--scenario", &scenario], &["control characters are not allowed"]);
    // Seeds take every 64-bit value, as certificates record them (a twin
    // writes those TOML's integers cannot hold as strings); one more is refused.
    fails_with(
        &["optimize", "--paper", "--seed", "18446744073709551616"],
        &["from 0 to 18446744073709551615"],
    );
    ok(&["verify", "--agents", "20", "--steps", "20", "--trials", "1", "--seed", "18446744073709551615"]);
}

#[cfg(unix)]
#[test]
fn outputs_never_replace_links_devices_or_pipes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let twin =
        "format_version = 1\ndimension = 2\nagents = 45\n[gains]\nc1a = 33.0\nc2a = 24.6\nc1b = 940.0\n\
                c2b = 56.3\nc1t = 46.0\nc2t = 34.6\n";
    let t = write(d, "t.toml", twin);
    std::fs::write(d.join("real.blob"), "keep").unwrap();
    std::os::unix::fs::symlink(d.join("real.blob"), d.join("link.blob")).unwrap();
    fails_with(&["pack", &t, "-o", d.join("link.blob").to_str().unwrap()], &["is not a regular file"]);
    assert!(std::fs::symlink_metadata(d.join("link.blob")).unwrap().file_type().is_symlink());
    assert_eq!(std::fs::read_to_string(d.join("real.blob")).unwrap(), "keep");
    fails_with(&["pack", &t, "-o", "/dev/null"], &["/dev/null exists and is not a regular file"]);
    // A folder reached through a link is written through it; the link stays.
    let real = d.join("realrun");
    ok(&["simulate", "--agents", "20", "--steps", "10", "--out", real.to_str().unwrap()]);
    std::os::unix::fs::symlink(&real, d.join("linkrun")).unwrap();
    ok(&["plot", d.join("linkrun").to_str().unwrap()]);
    ok(&["simulate", "--agents", "20", "--steps", "12", "--out", d.join("linkrun").to_str().unwrap()]);
    assert!(std::fs::symlink_metadata(d.join("linkrun")).unwrap().file_type().is_symlink());
    let summary = std::fs::read_to_string(real.join("summary.json")).unwrap();
    assert!(summary.contains("\"steps\": 12"), "the run went into the link's folder");
}

#[test]
fn an_optimisation_keeps_what_it_did_not_write() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("o");
    let args = [
        "optimize",
        "--paper",
        "--agents",
        "20",
        "--generations",
        "0",
        "--steps",
        "60",
        "--theta2",
        "30",
        "--out",
    ];
    ok(&[&args[..], &[o.to_str().unwrap()]].concat());
    std::fs::write(o.join("runs/NOTES.txt"), "mine").unwrap();
    fails_with(&[&args[..], &[o.to_str().unwrap()]].concat(), &["NOTES.txt", "flocktune did not write"]);
    std::fs::remove_file(o.join("runs/NOTES.txt")).unwrap();
    std::fs::create_dir(o.join("runs/0045")).unwrap();
    fails_with(&[&args[..], &[o.to_str().unwrap()]].concat(), &["0045"]);
    std::fs::remove_dir(o.join("runs/0045")).unwrap();
    // Another run's checkpoint beside the folder survives this run's success.
    let other = dir.path().join(".o.checkpoints/checkpoint-45.ftck");
    std::fs::create_dir_all(other.parent().unwrap()).unwrap();
    std::fs::write(&other, "another run's").unwrap();
    ok(&[&args[..], &[o.to_str().unwrap()]].concat());
    assert_eq!(std::fs::read_to_string(&other).unwrap(), "another run's");
}

#[test]
fn long_folder_names_and_bad_obstacles_are_handled() {
    let dir = tempfile::tempdir().unwrap();
    let long = dir.path().join("r".repeat(250));
    ok(&["simulate", "--agents", "20", "--steps", "5", "--out", long.to_str().unwrap()]);
    assert!(long.join("summary.json").exists());
    let extra = write(
        dir.path(),
        "x.toml",
        &format!("{SCENARIO}[[obstacles]]\nsphere = {{ centre = [0, 0], radius = 1 }}\nspeed = 3\n"),
    );
    fails_with(&["simulate", "--scenario", &extra], &["obstacle 0 has the keys `speed`, `sphere`"]);
    let two = write(
        dir.path(),
        "two.toml",
        &format!("{SCENARIO}[target.sine]\norigin = [0, 0]\nspeed = 1\namplitude = 1\nomega = 1\n"),
    );
    fails_with(&["simulate", "--scenario", &two], &["target has the keys `line`, `sine`"]);
    let bom = write(
        dir.path(),
        "bom.csv",
        &format!(
            "\u{feff}{}",
            "1,1\n".to_owned() + &(0..19).map(|i| format!("{},5\n", 5 * i)).collect::<String>()
        ),
    );
    ok(&["simulate", "--initial-positions", &bom, "--steps", "5"]);
}

#[test]
fn a_pipe_or_device_given_as_an_input_is_refused_not_waited_on() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("positions.csv");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let fifo = fifo.to_str().unwrap();
    fails_with(&["simulate", "--initial-positions", fifo], &["is not a regular file"]);
    fails_with(&["simulate", "--scenario", fifo], &["is not a regular file"]);
    fails_with(&["simulate", "--gains", "/dev/zero"], &["is not a regular file"]);
}
