//! The optimiser: reproducible across thread counts, resumable after a kill,
//! improving over generations, and careful with existing output.

use flocktune::metrics::Thresholds;
use flocktune::optimize::checkpoint::Checkpoint;
use flocktune::optimize::fitness::Problem;
use flocktune::optimize::operators::Ordering;
use flocktune::optimize::operators::{is_ordered, SearchBox};
use flocktune::optimize::Objective;
use flocktune::optimize::{Algorithm, Constraints, Ga, Search, SearchConfig, SearchError, SearchState};
use flocktune::sim::RunSpec;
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
        layout_seeds: (0..layouts).map(|s| 100 + s).collect(),
        template,
        others: Vec::new(),
        thresholds: Thresholds { com_distance: 20.0, ..Thresholds::default() },
        require_safe: false,
        objective: Objective::Mean,
        ordering: Ordering::Paper,
    }
}

fn run_ga(threads: usize, config: &SearchConfig, problem: &Problem) -> SearchState {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let ga = Ga::new(config, 4, problem).unwrap();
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
    let config = SearchConfig { population: 8, generations: 4, ..SearchConfig::default() };
    let problem = small_problem(2);
    let one = run_ga(1, &config, &problem);
    let two = run_ga(2, &config, &problem);
    let four = run_ga(4, &config, &problem);
    let json = |s: &SearchState| serde_json::to_string(s).unwrap();
    assert_eq!(json(&one), json(&two));
    assert_eq!(json(&one), json(&four));
    assert_eq!(one.history.len(), 5);
    // The best never gets worse.
    for w in one.history.windows(2) {
        assert!(w[1].best <= w[0].best);
    }
}

fn run_search(
    threads: usize,
    algorithm: Algorithm,
    config: &SearchConfig,
    problem: &Problem,
    seed: u64,
) -> SearchState {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let search = Search::new(algorithm, config, problem).unwrap();
        let mut state = search.start(seed).unwrap();
        while !search.finished(&state) {
            search.step(&mut state).unwrap();
        }
        state
    })
}

fn ranked_config() -> SearchConfig {
    SearchConfig { population: 8, generations: 3, constraints: Constraints::Rank, ..SearchConfig::default() }
}

const GA: Algorithm = Algorithm::Ga { keep: 4 };

#[test]
fn cmaes_is_bit_identical_for_any_thread_count_and_spends_the_gas_budget() {
    let config = ranked_config();
    let problem = small_problem(2);
    let json = |s: &SearchState| serde_json::to_string(s).unwrap();
    let one = run_search(1, Algorithm::Cmaes, &config, &problem, 11);
    let two = run_search(2, Algorithm::Cmaes, &config, &problem, 11);
    let three = run_search(3, Algorithm::Cmaes, &config, &problem, 11);
    assert_eq!(json(&one), json(&two));
    assert_eq!(json(&one), json(&three));
    assert_ne!(json(&one), json(&run_search(2, Algorithm::Cmaes, &config, &problem, 12)), "the seed matters");
    // M strings in each of the G + 1 generations, as the GA ranking every string.
    let ga = run_search(2, GA, &config, &problem, 11);
    assert_eq!(one.evaluations, 8 * 4);
    assert_eq!(ga.evaluations, one.evaluations);
    // The archive is ranked, best first, and the best never gets worse.
    let mut ranked = one.population.clone();
    flocktune::optimize::rank(&mut ranked);
    assert_eq!(ranked, one.population);
    for w in one.history.windows(2) {
        // NaN while nothing is feasible; once something is, it only falls.
        assert!(w[0].best.is_nan() || w[1].best <= w[0].best, "{} then {}", w[0].best, w[1].best);
    }
    let d = one.distribution.as_ref().expect("CMA-ES keeps its distribution");
    assert_eq!(d.updates, 4);
    assert!(ga.distribution.is_none());
}

#[test]
fn a_resumed_cmaes_state_continues_exactly() {
    let config = ranked_config();
    let problem = small_problem(1);
    let search = Search::new(Algorithm::Cmaes, &config, &problem).unwrap();
    let mut state = search.start(5).unwrap();
    search.step(&mut state).unwrap();
    let saved = Checkpoint { fingerprint: fingerprint_for(&problem, &config), state: state.clone() }.encode();
    let mut resumed = Checkpoint::decode(&saved).unwrap().state;
    search.check_state(&resumed).unwrap();
    while !search.finished(&state) {
        search.step(&mut state).unwrap();
        search.step(&mut resumed).unwrap();
    }
    assert_eq!(serde_json::to_string(&state).unwrap(), serde_json::to_string(&resumed).unwrap());
    // A GA cannot take it up, nor CMA-ES a GA's.
    let ga = Search::new(GA, &config, &problem).unwrap();
    assert!(ga.check_state(&state).is_err());
    let ga_state = ga.start(5).unwrap();
    assert!(search.check_state(&ga_state).is_err());
}

fn fingerprint_for(problem: &Problem, config: &SearchConfig) -> flocktune::optimize::checkpoint::Fingerprint {
    flocktune::optimize::checkpoint::Fingerprint::of(problem, config, Algorithm::Cmaes, 5)
}

#[test]
fn ranking_keeps_every_string_where_rejection_redraws() {
    // Thresholds no string meets in 80 steps: rejection gives up, ranking
    // keeps every string (no redraw, exactly M (G + 1) simulated), ranked
    // by how far each stayed from the thresholds.
    let mut problem = small_problem(1);
    problem.template.steps = 80;
    problem.thresholds.com_distance = 1e-6;
    let reject = SearchConfig { max_draws: 3, constraints: Constraints::Reject, ..ranked_config() };
    let err = Ga::new(&reject, 4, &problem).unwrap().start(1).unwrap_err();
    assert!(err.to_string().contains("3 strings in a row were rejected"), "{err}");
    let state = run_search(2, GA, &ranked_config(), &problem, 1);
    assert_eq!(state.evaluations, 8 * 4);
    assert_eq!(state.rejections.not_converged, 8 * 4);
    assert!(state.population.iter().all(|c| !c.eval.feasible() && c.eval.violation > 0.0));
    assert!(state.population.windows(2).all(|w| w[0].eval.violation <= w[1].eval.violation));
    let h = state.history.last().unwrap();
    assert_eq!(h.feasible, 0);
    assert!(h.best.is_nan());
    assert_eq!(h.least_violation, state.population[0].eval.violation);
    // The least violation never grows (elitism over the ranking).
    assert!(state.history.windows(2).all(|w| w[1].least_violation <= w[0].least_violation));
}

#[test]
fn cmaes_refuses_rejection_and_the_gas_own_flags() {
    let config = SearchConfig { population: 8, generations: 3, ..SearchConfig::default() };
    let problem = small_problem(1);
    assert!(matches!(Search::new(Algorithm::Cmaes, &config, &problem), Err(SearchError::CmaesRejects)));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = flocktune(&[
        "optimize",
        "--algorithm",
        "cmaes",
        "--constraints",
        "reject",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--constraints rank"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = flocktune(&[
        "optimize",
        "--algorithm",
        "cmaes",
        "--constraints",
        "rank",
        "--keep",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--keep is the GA's"));
    for (flag, value, says) in [
        ("--objective", "cvar:2", "ALPHA in (0, 1]"),
        ("--bound", "c9a=1:2", "unknown gene"),
        ("--bound", "c1a=5:2", "0 < LO < HI"),
        ("--bound", "c1a=200:300", "paper's ordering"),
    ] {
        let o = flocktune(&["optimize", "--paper", flag, value, "--out", out.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "{flag} {value}: {err}");
        assert!(!out.exists());
    }
}

fn flocktune(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flocktune")).args(args).output().unwrap()
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

const SMALL: [&str; 11] = [
    "optimize",
    "--paper",
    "--agents",
    "20",
    "--steps",
    "80",
    "--theta2",
    "30",
    "--generations",
    "40",
    "--seed",
];

fn small_args(out: &Path) -> Vec<String> {
    SMALL
        .iter()
        .map(|s| s.to_string())
        .chain(["5".into(), "--out".into(), out.display().to_string()])
        .collect()
}

/// The generation of the checkpoint at `path`, if it is there.
fn checkpoint_generation(path: &Path) -> Option<u32> {
    let bytes = std::fs::read(path).ok()?;
    Some(Checkpoint::decode(&bytes).expect("checkpoints are written atomically").state.generation)
}

/// Starts a one-thread run into `out` and kills it (SIGKILL) once `ready` holds.
fn kill_when(out: &Path, ready: impl Fn() -> bool) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_flocktune"))
        .args(small_args(out))
        .args(["--threads", "1"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !ready() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before the kill point");
        assert!(started.elapsed() < Duration::from_secs(120), "the kill point never came");
        std::thread::sleep(Duration::from_micros(500));
    }
    child.kill().unwrap();
    child.wait().unwrap();
}

/// The staging folder of a run into `out`, if one exists.
fn staging_of(out: &Path) -> bool {
    let name = format!(".{}.tmp-", out.file_name().unwrap().to_string_lossy());
    std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .flatten()
        .any(|e| e.file_name().to_string_lossy().starts_with(&name))
}

#[test]
fn a_killed_run_resumes_to_the_uninterrupted_result_from_every_kill_point() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    let out = flocktune(&small_args(&whole).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let files = [
        "gains-20.blob",
        "gains-20.toml",
        "history.csv",
        "table.csv",
        "table.md",
        "report.md",
        "runs/20/metrics.csv",
        "runs/20/trajectories.csv",
        "runs/20-table-i/summary.json",
    ];
    // An older folder at the target: an interrupted run must leave it byte for byte.
    let older = dir.path().join("older");
    let o = small_args(&older);
    let mut args: Vec<&str> = o.iter().map(String::as_str).collect();
    args[9] = "2";
    assert!(flocktune(&args).status.success());
    let killed = dir.path().join("killed");
    let checkpoint = dir.path().join(".killed.checkpoints/checkpoint-20.ftck");
    type KillPoint<'a> = (&'a str, Box<dyn Fn() -> bool + 'a>);
    let points: [KillPoint; 3] = [
        ("after the initial population", Box::new(|| checkpoint_generation(&checkpoint).is_some())),
        ("mid-run", Box::new(|| checkpoint_generation(&checkpoint).is_some_and(|g| g >= 3))),
        ("while the outputs are written", Box::new(|| staging_of(&killed))),
    ];
    for (point, ready) in points {
        let _ = std::fs::remove_dir_all(&killed);
        let _ = std::fs::remove_dir_all(checkpoint.parent().unwrap());
        copy_tree(&older, &killed);
        kill_when(&killed, ready);
        let at_kill = checkpoint_generation(&checkpoint).expect("a checkpoint survives the kill");
        assert!(at_kill <= 40, "{point}: generation {at_kill}");
        for f in files {
            assert_eq!(read(&older.join(f)), read(&killed.join(f)), "{point}: {f} changed by the killed run");
        }
        // Without --resume the interrupted run is not thrown away.
        let again = flocktune(&small_args(&killed).iter().map(String::as_str).collect::<Vec<_>>());
        assert!(
            !again.status.success() && String::from_utf8_lossy(&again.stderr).contains("--resume"),
            "{point}"
        );
        let mut resume = small_args(&killed);
        resume.push("--resume".into());
        // Resuming with another robot is refused, naming what differs; the checkpoint stays.
        let mut other = resume.clone();
        other.extend(["--max-accel".into(), "50".into()]);
        let refused = flocktune(&other.iter().map(String::as_str).collect::<Vec<_>>());
        let err = String::from_utf8_lossy(&refused.stderr);
        // A robot with limits moves as a real robot does: the integrator differs with it.
        assert!(!refused.status.success() && err.contains("differing: integrator, robot"), "{point}: {err}");
        assert!(checkpoint.exists(), "{point}: a refused resume keeps the checkpoint");
        let resumed = flocktune(&resume.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(resumed.status.success(), "{point}: {}", String::from_utf8_lossy(&resumed.stderr));
        for f in files {
            assert_eq!(read(&whole.join(f)), read(&killed.join(f)), "{point}: {f}");
        }
        assert!(!checkpoint.exists(), "{point}: a finished run removes its checkpoints");
        assert!(!staging_of(&killed), "{point}: no staging folder is left");
    }
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn the_papers_run_improves_over_the_generations() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = flocktune(&["optimize", "--paper", "--out", out.to_str().unwrap()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let history = String::from_utf8(read(&out.join("history.csv"))).unwrap();
    let rows: Vec<Vec<f64>> =
        history.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 16, "generation 0 and 15 more");
    // The run is deterministic: pin what it measures (docs/results.md reports it).
    // The best string is already in generation 0 and improves only in the
    // ninth digit, at generation 12; the population mean falls by a third.
    let cells =
        |g: usize| history.lines().nth(1 + g).unwrap().split(',').take(7).collect::<Vec<_>>().join(",");
    assert_eq!(
        cells(0),
        "45,0,0.11764825255867528,0.27011859782565234,0.5098643598442021,0.11764825255867528,16"
    );
    assert_eq!(cells(11).split(',').nth(2), Some("0.11764825255867528"));
    assert_eq!(cells(12).split(',').nth(2), Some("0.11764825113303977"));
    assert_eq!(
        cells(15),
        "45,15,0.11764825113303977,0.17696481380468485,0.47421901043877096,0.11764825113303977,244"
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
fn the_main_job_ships_certified_gains_that_flash_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = flocktune(&["optimize", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("over 600 unseen trials") && err.contains("(certified;"), "{err}");
    assert!(err.contains("risk per run at most 0.50 %, 95 % confidence"), "{err}");
    let bytes = read(&out.join("gains-45.blob"));
    let valid = flocktune_firmware::deploy::blob::decode(&bytes).unwrap();
    assert_eq!(valid.version(), 6);
    let c = valid.verification().certificate().cloned().expect("certified");
    assert_eq!((c.trials(), c.trials_with_contacts(), c.trials_with_obstacle_entries()), (600, 0, 0));
    // Rule V4: 600 clean trials bound a run's risk at 0.5 % or below.
    let bound = c.risk_bound().unwrap();
    assert!(bound <= flocktune_shared::risk::RiskBound::at_most(0.005).unwrap(), "{bound}");
    assert_eq!(flocktune::jobs::optimize::DEFAULT_CERTIFY_TRIALS, c.trials());
    assert!(c.worst_separation() >= 1.0, "{}", c.worst_separation());
    assert_eq!(c.conditions.start, flocktune_shared::conditions::StartRule::Apart);
    // The robot's own policy accepts it, and flash's checks too for the robot it was made for.
    let policy = flocktune_firmware::deploy::policy::GainPolicy::DEFAULT;
    assert_eq!(policy.judge(&valid).map(|_| ()), Ok(()));
    let refused = flocktune::image::refusals(&valid, valid.robot(), &policy);
    assert_eq!(refused, vec![]);
    // Its twin packs back into the same bytes (a seed beyond TOML's integers is a string).
    let twin = out.join("gains-45.toml");
    let packed = dir.path().join("packed.blob");
    let run = flocktune(&["pack", twin.to_str().unwrap(), "-o", packed.to_str().unwrap()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert_eq!(read(&packed), bytes, "the twin packs into the blob it is the twin of");
    // The report says what safety cost against Table I's gains on the same trials.
    let report = String::from_utf8(read(&out.join("report.md"))).unwrap();
    assert!(report.contains("### Verification: 600 trials the tuning never saw"), "{report}");
    assert!(report.contains("had contacts in 0 and obstacle entries in 0 of 600 trials"), "{report}");
    assert!(report.contains("in one run: at most 0.50 % (95 % confidence"), "{report}");
    assert!(report.contains("What safety cost: F"), "{report}");
    let table = String::from_utf8(read(&out.join("table.md"))).unwrap();
    assert!(table.contains("| 45 | CMA-ES |") && table.contains("safety required"), "{table}");
}

#[test]
fn gains_tuned_for_two_scenarios_carry_a_certificate_of_each() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("two");
    let quick = [
        "optimize",
        "--agents",
        "20",
        "--population",
        "6",
        "--generations",
        "1",
        "--layouts",
        "1",
        "--certify-trials",
        "12",
        "--also-on",
        "paper-obstacles",
        "--out",
    ];
    let args: Vec<&str> = quick.iter().copied().chain([out.to_str().unwrap()]).collect();
    let run = flocktune(&args);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("(6 strings on 2 layouts)"), "one layout on each of two scenarios: {err}");
    assert!(err.contains("unseen trials on each of 2 scenarios"), "{err}");
    let valid = flocktune_firmware::deploy::blob::decode(&read(&out.join("gains-20.blob"))).unwrap();
    assert_eq!(valid.version(), flocktune_firmware::deploy::blob::RECORD_VERSION);
    // Certified or not, the certificate binds the gains and records each scenario's own trials.
    let c = valid.verification().certificate().cloned().expect("a certificate binds the gains");
    let names: Vec<&str> = c.scenarios.iter().map(|s| s.scenario.as_str()).collect();
    assert_eq!(names, ["paper-free", "paper-obstacles"]);
    assert!(c.scenarios.iter().all(|s| s.trials == 12), "{c:?}");
    assert_ne!(c.scenarios[0].seed, c.scenarios[1].seed, "each scenario draws its own trials");
    assert_eq!(c.scenarios[0].worst_clearance, None);
    assert!(c.scenarios[1].worst_clearance.is_some());
    let worst = c.scenarios.iter().map(|s| s.risk_bound().unwrap()).max().unwrap();
    assert_eq!(c.risk_bound(), Some(worst), "the bound is the larger scenario's own, not the pooled one");
    // Its trials run again give what it records on each scenario; a count
    // changed on the second is found there.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let scenarios = [Scenario::paper_free(), Scenario::paper_obstacles()];
    assert_eq!(flocktune::verify::replay::replay(valid.record(), &scenarios, &pool), Ok(()));
    let mut forged = valid.record().clone();
    let second = &mut forged.certificate.as_mut().unwrap().scenarios[1];
    second.trials_with_contacts = if second.trials_with_contacts == 0 { 1 } else { 0 };
    match flocktune::verify::replay::replay(&forged, &scenarios, &pool) {
        Err(flocktune::verify::replay::ReplayError::Differs(d)) => {
            assert_eq!(
                (d[0].scenario.as_str(), d[0].field),
                ("paper-obstacles", "trials with contacts"),
                "{d:?}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        flocktune::verify::replay::replay(valid.record(), &scenarios[..1], &pool),
        Err(flocktune::verify::replay::ReplayError::OtherScenario)
    );
    // inspect names both.
    let inspect = flocktune(&["inspect", out.join("gains-20.blob").to_str().unwrap()]);
    let text = String::from_utf8_lossy(&inspect.stdout);
    assert!(text.contains("covers         2 scenarios: `paper-free` and `paper-obstacles`"), "{text}");
    assert!(text.contains("certificate    12 trials of 400 steps on scenario `paper-obstacles`"), "{text}");
    // Its twin packs back into the same bytes.
    let packed = dir.path().join("packed.blob");
    let run =
        flocktune(&["pack", out.join("gains-20.toml").to_str().unwrap(), "-o", packed.to_str().unwrap()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert_eq!(read(&packed), read(&out.join("gains-20.blob")));
    // Run on a covered scenario, no warning; on one it does not cover, a warning naming both.
    let blob = out.join("gains-20.blob");
    let on = |scenario: &str| {
        let run = flocktune(&[
            "simulate",
            "--gains",
            blob.to_str().unwrap(),
            "--scenario",
            scenario,
            "--steps",
            "5",
            "--out",
            dir.path().join(format!("sim-{}", scenario.len())).to_str().unwrap(),
        ]);
        String::from_utf8_lossy(&run.stderr).into_owned()
    };
    assert!(!on("paper-obstacles").contains("certificate covers"), "covered");
    let file = dir.path().join("corridor.toml");
    let corridor = "name = \"corridor\"\ndimension = 2\nagents = 20\nsteps = 400\ndt = 0.02\n[spawn]\nmin = [0, 0]\nmax = [50, 50]\n[target.line]\nstart = [0, 0]\nvelocity = [1, 0]\n";
    std::fs::write(&file, corridor).unwrap();
    let warned = on(file.to_str().unwrap());
    assert!(
        warned.contains("warning: the gains' certificate covers scenarios `paper-free` and `paper-obstacles` only, and this run is on `corridor`"),
        "{warned}"
    );
    // One scenario twice is refused before anything runs.
    let again = dir.path().join("again");
    let run = flocktune(&[
        "optimize",
        "--agents",
        "20",
        "--also-on",
        "paper-free",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("scenario `paper-free` is given twice"));
    assert!(!again.exists());
}

#[test]
fn a_certificate_of_sampled_barriers_is_given_back_by_its_trials() {
    // The trials run again with the blob's own barriers (sampled, kept
    // within sight, under the realistic disturbances), not continuous ones.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sampled");
    let run = flocktune(&[
        "optimize",
        "--agents",
        "10",
        "--population",
        "6",
        "--generations",
        "1",
        "--layouts",
        "1",
        "--certify-trials",
        "8",
        "--robot",
        "small-ground",
        "--disturbance",
        "realistic",
        "--safety-filter",
        "--barriers",
        "sampled",
        "--keep-within-sight",
        "--also-on",
        "paper-obstacles",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let valid = flocktune_firmware::deploy::blob::decode(&read(&out.join("gains-10.blob"))).unwrap();
    assert!(valid.record().world.is_some_and(|w| w.sight.is_some()));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let scenarios = [Scenario::paper_free(), Scenario::paper_obstacles()];
    assert_eq!(flocktune::verify::replay::replay(valid.record(), &scenarios, &pool), Ok(()));
}

#[test]
fn bad_settings_fail_before_touching_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("table.md"), "precious").unwrap();
    let o = out.to_str().unwrap();
    for (args, message) in [
        (vec!["optimize", "--paper", "--keep", "3", "--out", o], "--keep must be even"),
        (vec!["optimize", "--paper", "--keep", "16", "--out", o], "below --population"),
        (vec!["optimize", "--paper", "--layouts", "0", "--out", o], "0 is not in 1..=1000"),
        (
            vec!["optimize", "--paper", "--theta1", "NaN", "--out", o],
            "--theta1 must be a positive finite number",
        ),
        (vec!["optimize", "--paper", "--agents", "20,0", "--out", o], "0 is not in 1..=1000000"),
        (vec!["optimize", "--paper", "--threads", "0", "--out", o], "0 is not in 1..=1024"),
        (vec!["optimize", "--paper", "--agents", "20,20", "--out", o], "flock size 20 twice"),
        (vec!["optimize", "--paper", "--agents", "1", "--out", o], "a flock of 1 robot has no pairs"),
        (
            vec!["optimize", "--paper", "--population", "1000000000", "--out", o],
            "1000000000 is not in 3..=10000",
        ),
        (vec!["optimize", "--paper", "--layouts", "1000000000", "--out", o], "1000000000 is not in 1..=1000"),
        (
            vec!["optimize", "--paper", "--steps", "4294967295", "--out", o],
            "4294967295 is not in 1..=1000000",
        ),
        (vec!["optimize", "--paper", "--agents", "100000000", "--out", o], "100000000 is not in 1..=1000000"),
        (vec!["optimize", "--paper", "--generations", "-5", "--out", o], "-5 is not in 0..=100000"),
        (vec!["optimize", "--paper", "--scenario", "nope", "--out", o], "unknown scenario"),
        (vec!["optimize", "--paper", "--dt", "-1", "--out", o], "dt must be a positive finite number"),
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
        let args = [
            "optimize",
            "--paper",
            "--agents",
            "20",
            "--steps",
            "50",
            "--theta2",
            "0.0001",
            "--max-draws",
            draws,
        ];
        let r = flocktune(&[&args[..], &["--out", o.to_str().unwrap()]].concat());
        assert!(!r.status.success());
        String::from_utf8_lossy(&r.stderr).into_owned()
    };
    let err = give_up("3");
    assert!(err.contains("rejected") && err.contains("not converged"), "{err}");
    assert!(err.contains("its checkpoint is removed"), "{err}");
    // Nothing to resume: the same run with other flags starts afresh (and fails the same way).
    assert!(!dir.path().join(".out.checkpoints/checkpoint-20.ftck").exists(), "no stale checkpoint");
    let err = give_up("4");
    assert!(!err.contains("--resume"), "{err}");
}

/// A small paper job (20 robots, 80 steps, 3 generations) through the library.
fn small_job(generations: u32) -> flocktune::jobs::optimize::Job {
    use flocktune::jobs::optimize::{plan, JobSpec, Preset};
    let mut spec = JobSpec::new(Preset::Paper, Scenario::paper_free());
    spec.agents = vec![20];
    spec.steps = Some(80);
    spec.generations = generations;
    spec.seed = 5;
    spec.thresholds.com_distance = 30.0;
    plan(&spec).unwrap()
}

/// The events a job reports, in words.
#[derive(Default)]
struct Recorded(Vec<String>);

impl flocktune::jobs::optimize::Progress for Recorded {
    fn event(&mut self, event: flocktune::jobs::optimize::Event<'_>) {
        use flocktune::jobs::optimize::Event;
        self.0.push(match event {
            Event::Started { resumed_from, .. } => format!("started {resumed_from:?}"),
            Event::Generation { state, .. } => format!("generation {}", state.generation),
            Event::Tuned { .. } => "tuned".into(),
            Event::Written { .. } => "written".into(),
            _ => "other".into(),
        });
    }
}

#[test]
fn a_checkpoint_is_resumed_only_when_its_contents_pass_the_checks_a_run_passes() {
    use flocktune::jobs::optimize::{checkpoint_dir, checkpoint_path, run, JobError, RunOptions};
    let job = small_job(3);
    let size = &job.sizes()[0];
    let search = Search::new(job.algorithm(), job.config(), &size.problem).unwrap();
    let mut state = search.start(flocktune::optimize::derive_seed(5, 20, 0)).unwrap();
    search.step(&mut state).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let checkpoints = checkpoint_dir(&out).unwrap();
    std::fs::create_dir_all(&checkpoints).unwrap();
    let path = checkpoint_path(&checkpoints, 20);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let options = RunOptions { out: &out, resume: true, gif: false, stop: None };
    // Edited gains, with a valid CRC: a negative gain, one beyond the box,
    // one not a number; and a count of strings simulated that does not add up.
    type Edit = fn(&mut SearchState);
    let edits: [(&str, Edit, &str); 5] = [
        ("a made-up score", |s| s.population[0].eval.score = 1e-3, "do not score what it says"),
        ("a negative gain", |s| s.population[0].string[0] = -1.0, "outside the search box"),
        ("a gain beyond the box", |s| s.population[3].string[2] = 1e6, "outside the search box"),
        ("a NaN gain", |s| s.population[1].string[5] = f32::NAN, "outside the search box"),
        ("a lost count", |s| s.evaluations -= 1, "does not add up"),
    ];
    for (what, edit, says) in edits {
        let mut bad = state.clone();
        edit(&mut bad);
        let cp = Checkpoint { fingerprint: size.fingerprint.clone(), state: bad };
        std::fs::write(&path, cp.encode()).unwrap();
        let Err(err) = run(&job, &options, &pool, &mut ()) else { panic!("{what}: resumed") };
        assert!(matches!(err, JobError::BadCheckpoint { .. }), "{what}: {err}");
        let chain = format!("{:#}", anyhow::Error::new(err));
        assert!(chain.contains("cannot be resumed") && chain.contains(says), "{what}: {chain}");
        assert!(path.exists() && !out.exists(), "{what}: nothing is lost or written");
    }
    // The untouched state resumes, and the job says from which generation.
    let cp = Checkpoint { fingerprint: size.fingerprint.clone(), state: state.clone() };
    std::fs::write(&path, cp.encode()).unwrap();
    let mut seen = Recorded::default();
    let outcomes = run(&job, &options, &pool, &mut seen).unwrap();
    assert_eq!(seen.0[..4], ["started Some(1)", "generation 2", "generation 3", "tuned"]);
    assert_eq!(seen.0.last().map(String::as_str), Some("written"));
    assert_eq!(outcomes[0].state.generation, 3);
    assert!(out.join("history.csv").exists() && !path.exists());
}

#[test]
fn a_bound_beyond_the_gains_a_controller_takes_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let started = Instant::now();
    let o = flocktune(&["optimize", "--bound", "c1a=1e6:1e7", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("largest gain"), "{err}");
    assert!(!err.contains("fitness"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(5), "refused before the run");
    assert!(!out.exists());
}

#[test]
fn progress_and_resume_are_plain_lines_when_stderr_is_no_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let args = ["--agents", "20", "--steps", "80", "--theta2", "30", "--generations", "2", "--seed", "5"];
    let o = flocktune(&[&["optimize", "--paper", "--out", out.to_str().unwrap()][..], &args].concat());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    for line in [
        "20 robots: simulating the initial population (15 strings on 1 layouts)",
        "20 robots: generation 0/2:",
        "20 robots: generation 1/2:",
        "20 robots: generation 2/2:",
        "20 robots: best F",
    ] {
        assert!(err.contains(line), "{line}: {err}");
    }
    // A resume names the generation it continues from.
    let checkpoints = dir.path().join(".o.checkpoints");
    std::fs::create_dir_all(&checkpoints).unwrap();
    let job = small_job(2);
    let size = &job.sizes()[0];
    let search = Search::new(job.algorithm(), job.config(), &size.problem).unwrap();
    let state = search.start(flocktune::optimize::derive_seed(5, 20, 0)).unwrap();
    let cp = Checkpoint { fingerprint: size.fingerprint.clone(), state };
    std::fs::write(checkpoints.join("checkpoint-20.ftck"), cp.encode()).unwrap();
    let o = flocktune(
        &[&["optimize", "--paper", "--resume", "--out", out.to_str().unwrap()][..], &args].concat(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("resumed from") && err.contains("after generation 0 of 2"), "{err}");
    assert!(!err.contains("simulating the initial population"), "{err}");
}

#[test]
fn a_stopped_job_keeps_its_checkpoint_and_resumes_to_the_same_blob() {
    use flocktune::jobs::optimize::{plan, run, Event, JobError, JobSpec, Preset, Progress, RunOptions};
    use std::sync::atomic::{AtomicBool, Ordering};
    let mut spec = JobSpec::new(Preset::Safe, Scenario::paper_free());
    spec.agents = vec![20];
    spec.population = 4;
    spec.generations = 2;
    spec.layouts = Some(1);
    spec.certify_trials = Some(10);
    spec.seed = 3;
    let job = plan(&spec).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    run(&job, &RunOptions { out: &whole, resume: false, gif: false, stop: None }, &pool, &mut ()).unwrap();
    let shipped = std::fs::read(whole.join("gains-20.blob")).unwrap();

    /// Sets the stop flag at the first event `at` picks.
    struct StopAt<'a> {
        stop: &'a AtomicBool,
        at: fn(&Event<'_>) -> bool,
    }
    impl Progress for StopAt<'_> {
        fn event(&mut self, event: Event<'_>) {
            if (self.at)(&event) {
                self.stop.store(true, Ordering::Relaxed);
            }
        }
    }
    let after_first: fn(&Event<'_>) -> bool =
        |e| matches!(e, Event::Generation { state, .. } if state.generation == 1);
    let once_tuned: fn(&Event<'_>) -> bool = |e| matches!(e, Event::Tuned { .. });
    for (what, at, stopped_after) in [("after-generation-1", after_first, 1), ("certifying", once_tuned, 2)] {
        let out = dir.path().join(what);
        let stop = AtomicBool::new(false);
        let options = RunOptions { out: &out, resume: false, gif: false, stop: Some(&stop) };
        let Err(err) = run(&job, &options, &pool, &mut StopAt { stop: &stop, at }) else {
            panic!("{what}: the job ran to its end")
        };
        let JobError::Stopped { agents: 20, generation, checkpoint } = &err else { panic!("{what}: {err}") };
        assert_eq!(*generation, stopped_after, "{what}");
        assert!(checkpoint.exists() && !out.exists(), "{what}: the checkpoint is kept, no folder written");
        assert!(err.to_string().contains("resume from"), "{what}: {err}");
        let resumed = RunOptions { out: &out, resume: true, gif: false, stop: None };
        run(&job, &resumed, &pool, &mut ()).unwrap();
        assert_eq!(std::fs::read(out.join("gains-20.blob")).unwrap(), shipped, "{what}: the same blob");
    }
}
