//! `flocktune view` as a user meets it: runs made with the built command,
//! their pages written by it and opened in a real headless Chromium,
//! driven through the DevTools protocol (`browser`). Chromium absent, the
//! browser tests fail under CI (saying to install it) and are skipped
//! elsewhere.

mod browser;

use browser::Browser;
use flocktune::limits::MAX_VIEW_FRAMES;
use flocktune::output::rundata::RunData;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn flocktune(args: &[&str], cwd: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).current_dir(cwd).output().unwrap()
}

fn ok(out: &std::process::Output) -> (String, String) {
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "failed:\n{stdout}\n{stderr}");
    (stdout, stderr)
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A run folder made by `simulate --out` in `dir`, with `extra` flags.
fn simulate(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let mut args = vec!["simulate", "--out", name];
    if !extra.contains(&"--agents") {
        args.extend(["--agents", "20"]);
    }
    args.extend_from_slice(extra);
    ok(&flocktune(&args, dir));
    dir.join(name)
}

/// `flocktune view RUN` with its page at the default place; the page and stderr.
fn view(run: &Path) -> (PathBuf, String) {
    let (stdout, stderr) = ok(&flocktune(&["view", run.to_str().unwrap()], run.parent().unwrap()));
    let page = run.parent().unwrap().join(stdout.trim());
    assert_eq!(page, run.join("view.html"), "{stdout}");
    assert!(page.is_file());
    (page, stderr)
}

fn url(page: &Path) -> String {
    format!("file://{}", page.canonicalize().unwrap().display())
}

const READY: &str = "!!(window.flocktuneViewer && window.flocktuneViewer.ready)";

/// Largest difference allowed between a coordinate the page holds and the
/// CSV's: the page keeps coordinates at single precision (a relative 6e-8).
fn close(page: f64, csv: f64) -> bool {
    (page - csv).abs() <= 1e-6 * csv.abs().max(1.0)
}

/// Seeks frame `k` and checks the page's positions against the run's CSV
/// at the step the page says that frame is.
fn positions_match_the_csv(b: &mut Browser, s: &str, run: &Path, k: usize) {
    let step = b.evaluate(s, &format!("flocktuneViewer.seek({k})")).unwrap().as_u64().unwrap();
    assert_eq!(b.evaluate(s, "flocktuneViewer.step()").unwrap().as_u64(), Some(step));
    assert_eq!(b.evaluate(s, &format!("flocktuneViewer.stepOf({k})")).unwrap().as_u64(), Some(step));
    let data = RunData::load(run).unwrap();
    let index = data.metrics.iter().position(|m| u64::from(m.step) == step).expect("a recorded step");
    let csv = &data.positions_at(&[index]).unwrap()[0];
    let shown = b.evaluate(s, "flocktuneViewer.positions()").unwrap();
    let robots = b.evaluate(s, "flocktuneViewer.robots()").unwrap();
    let (shown, robots) = (shown.as_array().unwrap(), robots.as_array().unwrap());
    assert_eq!(shown.len(), robots.len());
    assert_eq!(robots.len(), data.summary.agents, "every robot kept");
    let d = data.summary.dimension;
    for (p, i) in shown.iter().zip(robots) {
        let i = i.as_u64().unwrap() as usize;
        let p = p.as_array().unwrap();
        assert_eq!(p.len(), d);
        for c in 0..d {
            let v = p[c].as_f64().unwrap();
            assert!(close(v, csv[i][c]), "step {step} robot {i} axis {c}: page {v}, CSV {}", csv[i][c]);
        }
    }
}

/// The screenshot decodes as a PNG of the viewport, with many colours and
/// much drawn on the background.
fn check_screenshot(png_bytes: &[u8]) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    assert!(channels >= 3, "{:?}", info.color_type);
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks_exact(channels).collect();
    let colours: std::collections::HashSet<[u8; 3]> = pixels.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let drawn = pixels.iter().filter(|p| p[0] < 235 || p[1] < 235 || p[2] < 235).count();
    assert!(colours.len() > 100, "{} colours only", colours.len());
    assert!(drawn * 100 > pixels.len(), "only {drawn} of {} pixels drawn", pixels.len());
    (info.width, info.height)
}

#[test]
fn pages_play_seek_and_turn_in_chromium() {
    let Some(exe) = browser::chromium_or_skip("pages_play_seek_and_turn_in_chromium") else { return };
    let started = Instant::now();
    let work = tempfile::tempdir().unwrap();
    let scenarios = root().join("scenarios");
    let flat = simulate(work.path(), "flat", &["--scenario", "paper-obstacles", "--steps", "300"]);
    let sine = scenarios.join("sine-3d.toml");
    let spatial = simulate(work.path(), "spatial", &["--scenario", sine.to_str().unwrap(), "--steps", "200"]);
    let long = simulate(work.path(), "long", &["--steps", "2600"]);
    let mut b = Browser::launch(&exe, Duration::from_secs(90));

    // 2-D: no error, playing advances over wall time, seek gives the CSV's positions.
    let (page, said) = view(&flat);
    assert!(said.contains("all 301 recorded steps, all 20 robots"), "{said}");
    let s = b.open(&url(&page), READY, 1280, 900).unwrap();
    assert_eq!(b.evaluate(&s, "flocktuneViewer.frames()").unwrap().as_u64(), Some(301));
    assert_eq!(b.evaluate(&s, "flocktuneViewer.step()").unwrap().as_u64(), Some(0));
    b.evaluate(&s, "flocktuneViewer.setSpeed(2); flocktuneViewer.play()").unwrap();
    assert_eq!(b.evaluate(&s, "flocktuneViewer.playing()").unwrap(), Value::Bool(true));
    // Polled, with a deadline that a loaded machine still meets.
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while b.evaluate(&s, "flocktuneViewer.step()").unwrap().as_u64() == Some(0) {
        assert!(std::time::Instant::now() < deadline, "the step did not advance while playing");
        std::thread::sleep(Duration::from_millis(50));
    }
    b.evaluate(&s, "flocktuneViewer.pause()").unwrap();
    let paused = b.evaluate(&s, "flocktuneViewer.step()").unwrap();
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(b.evaluate(&s, "flocktuneViewer.step()").unwrap(), paused, "paused, the step stays");
    // The pairs the page marks in contact are the recorder's, frame by frame.
    let marked = b
        .evaluate(
            &s,
            "(() => { const v = flocktuneViewer, out = []; for (let k = 0; k < v.frames(); k++) { v.seek(k); out.push(v.marked().contacts); } return out; })()",
        )
        .unwrap();
    let recorded: Vec<u64> =
        RunData::load(&flat).unwrap().metrics.iter().map(|m| m.colliding_pairs.unwrap()).collect();
    let marked: Vec<u64> = marked.as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(marked, recorded, "contacts marked against metrics.csv's colliding_pairs");
    assert!(recorded.iter().sum::<u64>() > 0, "the run has contacts to mark");
    positions_match_the_csv(&mut b, &s, &flat, 173);
    positions_match_the_csv(&mut b, &s, &flat, 300);
    b.evaluate(&s, "flocktuneViewer.setOption('trails', true) && flocktuneViewer.setOption('rdisks', true)")
        .unwrap();
    b.evaluate(&s, "flocktuneViewer.seek(150)").unwrap();
    let (w, h) = check_screenshot(&b.screenshot(&s).unwrap());
    assert_eq!((w, h), (1280, 900));

    // 3-D: turned through the API and by dragging, positions are 3-D.
    let (page, _) = view(&spatial);
    let s = b.open(&url(&page), READY, 1280, 900).unwrap();
    assert_eq!(b.evaluate(&s, "flocktuneViewer.info().dimension").unwrap().as_u64(), Some(3));
    let before = b.evaluate(&s, "flocktuneViewer.view()").unwrap();
    assert_eq!(b.evaluate(&s, "flocktuneViewer.rotate(30, -10)").unwrap(), Value::Bool(true));
    let turned = b.evaluate(&s, "flocktuneViewer.view()").unwrap();
    let yaw = |v: &Value| v["yaw"].as_f64().unwrap();
    assert!((yaw(&turned) - yaw(&before) - 30.0).abs() < 1e-9, "{before} {turned}");
    let r = b
        .evaluate(&s, "(() => { const r = document.getElementById('scene').getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2]; })()")
        .unwrap();
    let (x, y) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
    b.mouse(&s, "mousePressed", x, y).unwrap();
    for k in 1..=5 {
        b.mouse(&s, "mouseMoved", x + 20.0 * f64::from(k), y + 6.0 * f64::from(k)).unwrap();
    }
    b.mouse(&s, "mouseReleased", x + 100.0, y + 30.0).unwrap();
    let dragged = b.evaluate(&s, "flocktuneViewer.view()").unwrap();
    assert!(
        (yaw(&dragged) - yaw(&turned)).abs() > 10.0,
        "dragging did not turn the view: {turned} {dragged}"
    );
    positions_match_the_csv(&mut b, &s, &spatial, 120);
    check_screenshot(&b.screenshot(&s).unwrap());

    // A long run: thinned to the frame limit, the first and last step kept.
    let (page, said) = view(&long);
    assert!(said.contains(&format!("{MAX_VIEW_FRAMES} of 2601 recorded steps")), "{said}");
    let s = b.open(&url(&page), READY, 1280, 900).unwrap();
    let frames = b.evaluate(&s, "flocktuneViewer.frames()").unwrap().as_u64().unwrap() as usize;
    assert_eq!(frames, MAX_VIEW_FRAMES);
    assert_eq!(b.evaluate(&s, "flocktuneViewer.stepOf(0)").unwrap().as_u64(), Some(0));
    assert_eq!(
        b.evaluate(&s, &format!("flocktuneViewer.stepOf({})", frames - 1)).unwrap().as_u64(),
        Some(2600)
    );
    assert_eq!(b.evaluate(&s, "flocktuneViewer.info().thinned").unwrap(), Value::Bool(true));
    positions_match_the_csv(&mut b, &s, &long, 1234);

    // A HIL run, where the firmware image is built and QEMU installed: its robots marked.
    let image = root().join("firmware/image/target/thumbv7em-none-eabihf/release/flocktune-image");
    let qemu = Command::new("qemu-system-arm").arg("--version").output().is_ok_and(|o| o.status.success());
    if image.is_file() && qemu {
        let args = ["hil", "--image", image.to_str().unwrap(), "--gains", "paper", "--agents", "20"];
        ok(&flocktune(&[&args[..], &["--steps", "40", "--mcu", "2", "--out", "hil"]].concat(), work.path()));
        let (page, said) = view(&work.path().join("hil"));
        assert!(said.contains("the 2 robots on firmware images (0 to 1) marked"), "{said}");
        let s = b.open(&url(&page), READY, 1280, 900).unwrap();
        assert_eq!(b.evaluate(&s, "flocktuneViewer.hilRobots()").unwrap(), serde_json::json!([0, 1]));
        positions_match_the_csv(&mut b, &s, &work.path().join("hil"), 40);
    } else {
        eprintln!(
            "the HIL page is not checked: no firmware image at {} or no qemu-system-arm",
            image.display()
        );
    }

    let errors = b.errors();
    assert!(errors.is_empty(), "the pages reported errors: {errors:#?}");
    // The harness does see errors: a console error and an uncaught exception.
    b.evaluate(
        &s,
        "console.error('probe-console'); setTimeout(() => { throw new Error('probe-throw'); }, 0); 1",
    )
    .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    loop {
        b.evaluate(&s, "1").unwrap();
        let seen = b.errors().join("\n");
        if seen.contains("probe-console") && seen.contains("probe-throw") {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "the harness missed the probe errors: {seen}");
        std::thread::sleep(Duration::from_millis(50));
    }
    eprintln!("browser test: {:.1?}", started.elapsed());
}

#[test]
fn bad_input_is_refused_with_a_clear_error() {
    let work = tempfile::tempdir().unwrap();
    let run = simulate(work.path(), "run", &["--steps", "40"]);
    let fail = |args: &[&str]| {
        let out = flocktune(args, work.path());
        assert!(!out.status.success(), "{args:?} succeeded");
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!stderr.contains("panicked"), "{stderr}");
        stderr
    };
    let e = fail(&["view", "absent"]);
    assert!(e.contains("absent is not a folder"), "{e}");
    std::fs::create_dir(work.path().join("empty")).unwrap();
    let e = fail(&["view", "empty"]);
    assert!(e.contains("empty is not a run folder") && e.contains("no summary.json"), "{e}");
    // An optimisation folder points at its runs.
    std::fs::create_dir(work.path().join("opt")).unwrap();
    std::fs::write(work.path().join("opt/history.csv"), "agents,generation,best,mean\n").unwrap();
    let e = fail(&["view", "opt"]);
    assert!(e.contains("optimisation folder") && e.contains("runs/N"), "{e}");
    // The page never replaces one of the run's files, nor a file it did not write.
    let metrics = std::fs::read(run.join("metrics.csv")).unwrap();
    let e = fail(&["view", "run", "--out", "run/metrics.csv"]);
    assert!(e.contains("an input of this command"), "{e}");
    assert_eq!(std::fs::read(run.join("metrics.csv")).unwrap(), metrics, "metrics.csv replaced");
    let e = fail(&["view", "run", "--out", "run/report.md"]);
    assert!(e.contains("must end in .html"), "{e}");
    let e = fail(&["view", "run", "--out", "run/hil.json"]);
    assert!(e.contains("must end in .html") && !run.join("hil.json").exists(), "{e}");
    std::fs::write(run.join("mine.html"), "<html>mine</html>").unwrap();
    let e = fail(&["view", "run", "--out", "run/mine.html"]);
    assert!(e.contains("is not a viewer page"), "{e}");
    // A scenario name cannot end the page's data: every `<` is escaped.
    let named = work.path().join("named.toml");
    let builtin = std::fs::read_to_string(root().join("scenarios/circle.toml")).unwrap();
    let renamed: String = builtin
        .lines()
        .map(|l| if l.starts_with("name =") { "name = \"<!--<script>\"".to_owned() } else { l.to_owned() })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&named, renamed).unwrap();
    let odd = simulate(work.path(), "odd", &["--scenario", named.to_str().unwrap(), "--steps", "20"]);
    let (page, _) = view(&odd);
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        !html.contains("<!--<script>") && html.contains("\\u003c!--\\u003cscript>"),
        "the name is escaped"
    );
    // A malformed CSV is named with its line.
    let bad = work.path().join("bad");
    std::fs::create_dir(&bad).unwrap();
    for f in ["summary.json", "scenario.json", "metrics.csv", "trajectories.csv"] {
        std::fs::copy(run.join(f), bad.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(bad.join("trajectories.csv")).unwrap();
    std::fs::write(bad.join("trajectories.csv"), text.replacen(",0,", ",zero,", 1)).unwrap();
    let e = fail(&["view", "bad"]);
    assert!(e.contains("trajectories.csv line 2"), "{e}");
    // --out elsewhere works, and writing the same page again replaces it.
    let out = work.path().join("page.html");
    for _ in 0..2 {
        let (stdout, _) = ok(&flocktune(&["view", "run", "--out", out.to_str().unwrap()], work.path()));
        assert_eq!(stdout.trim(), out.to_str().unwrap());
    }
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.starts_with(flocktune::output::viewer::PAGE_MARK));
    std::fs::remove_file(run.join("mine.html")).unwrap();
    // A view.html of the user's own in a run folder keeps the folder from
    // being replaced (only a viewer page is flocktune's).
    std::fs::write(run.join("view.html"), "<html>my notes</html>").unwrap();
    let e = fail(&["simulate", "--out", "run", "--agents", "20", "--steps", "10"]);
    assert!(e.contains("view.html"), "{e}");
    assert_eq!(std::fs::read_to_string(run.join("view.html")).unwrap(), "<html>my notes</html>");
    assert!(
        !html.contains("http://") && !html.contains("https://") && !html.contains("<script src"),
        "network"
    );
}

/// Writes `docs/figures/viewer.png`: the scenario with obstacles, passing
/// them, trails and r-disks on, zoomed to the flock (`cargo test -p flocktune --test viewer -- --ignored`).
#[test]
#[ignore = "writes docs/figures/viewer.png"]
fn docs_screenshot() {
    let exe = browser::find().expect("Chromium: apt-get install -y chromium");
    let work = tempfile::tempdir().unwrap();
    let run =
        simulate(work.path(), "run", &["--scenario", "paper-obstacles", "--agents", "45", "--steps", "1500"]);
    let (page, _) = view(&run);
    let mut b = Browser::launch(&exe, Duration::from_secs(60));
    let s = b.open(&url(&page), READY, 1280, 820).unwrap();
    for option in ["trails", "rdisks", "follow"] {
        b.evaluate(&s, &format!("flocktuneViewer.setOption('{option}', true)")).unwrap();
    }
    // Every step is kept: the frame is the step index nearest the obstacles.
    let passing = RunData::load(&run).unwrap().passing_step();
    b.evaluate(&s, &format!("flocktuneViewer.seek({passing})")).unwrap();
    let png = b.screenshot(&s).unwrap();
    check_screenshot(&png);
    assert!(b.errors().is_empty(), "{:?}", b.errors());
    std::fs::write(root().join("docs/figures/viewer.png"), png).unwrap();
}

#[test]
fn a_viewed_run_folder_is_still_redrawn_and_replaced() {
    let work = tempfile::tempdir().unwrap();
    let run = simulate(work.path(), "run", &["--steps", "30"]);
    view(&run);
    // view.html is one of a run folder's own files: plot and simulate --out still take the folder.
    ok(&flocktune(&["plot", "run"], work.path()));
    assert!(run.join("view.html").is_file());
    simulate(work.path(), "run", &["--steps", "30", "--seed", "2"]);
    assert!(!run.join("view.html").exists(), "the old run's page went with it");
}
