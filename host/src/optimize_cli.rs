//! `flocktune optimize`: the GA for one or several flock sizes, with
//! progress, checkpoints, resume, and the deployable outputs.

use crate::{blobs, input, output, DynamicsArgs};
use anyhow::{bail, Context, Result};
use flocktune::folders;
use flocktune::optimize::fitness::{Evaluation, Problem, Thresholds};
use flocktune::optimize::{derive_seed, Ga, GaConfig, GaState};
use flocktune::report;
use flocktune::sim::{random_layout, RunSpec};
use flocktune_shared::{GainRecord, Gains};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub(crate) struct OptimizeArgs {
    /// Built-in scenario or TOML scenario file to tune on.
    #[arg(long, default_value = "paper-free")]
    scenario: String,
    /// Flock sizes, comma-separated; each is tuned in turn.
    #[arg(long, value_delimiter = ',', default_value = "45")]
    agents: Vec<usize>,
    /// M: strings per generation.
    #[arg(long, default_value_t = 15)]
    population: usize,
    /// K: parents kept and mated each generation (even; M - K new strings join).
    #[arg(long, default_value_t = 10)]
    keep: usize,
    /// G: generations after the initial population.
    #[arg(long, default_value_t = 15)]
    generations: u32,
    /// Iterations Kd per simulation [default: the scenario's].
    #[arg(long)]
    steps: Option<u32>,
    /// Controller period dt [default: the scenario's].
    #[arg(long, allow_negative_numbers = true)]
    dt: Option<f64>,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// S: seeded random start layouts each string is scored on (mean and worst F).
    #[arg(long, default_value_t = 1)]
    layouts: usize,
    /// Theta1: acceptance bound on the iteration difference e(k).
    #[arg(long, default_value_t = Thresholds::default().iteration_difference)]
    theta1: f64,
    /// Theta2: acceptance bound on the CoM distance to the target.
    #[arg(long, default_value_t = Thresholds::default().com_distance)]
    theta2: f64,
    /// Theta3: acceptance bound on the formation variance Tcf.
    #[arg(long, default_value_t = Thresholds::default().formation_variance)]
    theta3: f64,
    /// Also reject strings whose runs have a collision or touch an obstacle.
    #[arg(long)]
    require_safe: bool,
    /// Most strings drawn for one slot before giving up.
    #[arg(long, default_value_t = 100)]
    max_draws: usize,
    #[command(flatten)]
    dynamics: DynamicsArgs,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Worker threads for the simulations [default: all cores]; the result does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Continue an interrupted run from the checkpoints in the output folder.
    #[arg(long)]
    resume: bool,
    /// Also draw each flock size's run as an animated GIF (runs/N/run.gif; slower).
    #[arg(long)]
    gif: bool,
}

/// Everything that determines a run's result; a checkpoint is resumed only
/// by a run with the same fingerprint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Fingerprint {
    scenario: flocktune_shared::scenario::Scenario,
    agents: usize,
    steps: u32,
    dt: f64,
    integrator: String,
    substeps: u32,
    target_term: String,
    robot_radius: f64,
    seed: u64,
    layouts: usize,
    thresholds: Thresholds,
    require_safe: bool,
    config: GaConfig,
}

#[derive(Serialize, Deserialize)]
struct Checkpoint {
    fingerprint: Fingerprint,
    state: GaState,
}

/// The outcome for one flock size.
struct SizeResult {
    agents: usize,
    state: GaState,
    paper: Option<(Gains, Evaluation)>,
    problem: Problem,
}

fn checkpoint_path(out: &Path, agents: usize) -> PathBuf {
    out.join(format!("checkpoint-{agents}.json"))
}

pub(crate) fn optimize(args: OptimizeArgs) -> Result<()> {
    let scenario = input::load_scenario(&args.scenario)?;
    if args.agents.is_empty() || args.agents.contains(&0) {
        bail!("--agents needs one or more flock sizes of at least 1 robot");
    }
    let thresholds = Thresholds {
        iteration_difference: args.theta1,
        com_distance: args.theta2,
        formation_variance: args.theta3,
    };
    for (name, t) in [("--theta1", args.theta1), ("--theta2", args.theta2), ("--theta3", args.theta3)] {
        if !(t.is_finite() && t > 0.0) {
            bail!("{name} must be a positive finite number");
        }
    }
    if args.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    if args.max_draws == 0 {
        bail!("--max-draws must be at least 1");
    }
    let config = GaConfig {
        population: args.population,
        keep: args.keep,
        generations: args.generations,
        max_draws: args.max_draws,
        ..GaConfig::default()
    };
    let params = scenario.params.validate().context("invalid flocking parameters")?;
    let integrator = args.dynamics.integrator.with_substeps(args.dynamics.substeps);
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = args.threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("cannot start worker threads")?;

    // Check every size's set-up, and what is in the output folder, before any work.
    let mut plans = Vec::new();
    for &agents in &args.agents {
        // Placeholder gains: every evaluation replaces them.
        let gains = Gains::paper(20).and_then(|g| g.validate().ok()).context("Table I row")?;
        let template = RunSpec {
            steps: args.steps.unwrap_or(scenario.steps),
            dt: args.dt.unwrap_or(scenario.dt),
            integrator,
            target_term: args.dynamics.target_term.term(),
            robot_radius: args.dynamics.robot_radius,
            ..RunSpec::new(scenario.clone(), params, gains, agents)
        };
        template.check()?;
        let layouts: Vec<_> = (0..args.layouts as u64)
            .map(|s| random_layout(&scenario, agents, derive_seed(args.seed, agents, 1 + s)))
            .collect();
        let problem = Problem { template, layouts, thresholds, require_safe: args.require_safe };
        Ga::new(&config, &problem)?;
        let fingerprint = Fingerprint {
            scenario: scenario.clone(),
            agents,
            steps: problem.template.steps,
            dt: problem.template.dt,
            integrator: integrator.name().to_owned(),
            substeps: args.dynamics.substeps,
            target_term: format!("{:?}", args.dynamics.target_term).to_lowercase(),
            robot_radius: args.dynamics.robot_radius,
            seed: args.seed,
            layouts: args.layouts,
            thresholds,
            require_safe: args.require_safe,
            config: config.clone(),
        };
        let path = checkpoint_path(&args.out, agents);
        let resumed = if path.exists() {
            if !args.resume {
                bail!(
                    "{} holds an interrupted run: pass --resume to continue it, or delete it to start over",
                    path.display()
                );
            }
            let text =
                std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
            let cp: Checkpoint = serde_json::from_str(&text)
                .with_context(|| format!("corrupt checkpoint {}", path.display()))?;
            if cp.fingerprint != fingerprint {
                bail!("{} is from a run with other settings; resume it with the same flags", path.display());
            }
            Some(cp.state)
        } else {
            None
        };
        plans.push((agents, problem, fingerprint, resumed));
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;

    let mut results = Vec::new();
    for (agents, problem, fingerprint, resumed) in plans {
        let ga = Ga::new(&config, &problem)?;
        let bar = ProgressBar::new(u64::from(config.generations));
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:30}] gen {pos}/{len} {msg} ETA {eta}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        bar.set_prefix(format!("{agents} robots"));
        bar.set_message("simulating the initial population");
        let started = Instant::now();
        let evals_before = resumed.as_ref().map_or(0, |s| s.evaluations);
        // A run that fails (too many rejected draws) fails the same way when
        // resumed with the same flags: its checkpoint is of no use, so it goes.
        let give_up = |e: flocktune::optimize::GaError| {
            let _ = std::fs::remove_file(checkpoint_path(&args.out, agents));
            anyhow::Error::new(e)
                .context(format!("{agents} robots: the GA stopped (its checkpoint is removed)"))
        };
        let mut state = match resumed {
            Some(state) => state,
            None => {
                let state = pool.install(|| ga.start(derive_seed(args.seed, agents, 0))).map_err(give_up)?;
                save_checkpoint(&args.out, &fingerprint, &state)?;
                state
            }
        };
        bar.set_position(u64::from(state.generation));
        while !ga.finished(&state) {
            pool.install(|| ga.step(&mut state)).map_err(give_up)?;
            save_checkpoint(&args.out, &fingerprint, &state)?;
            let rate = (state.evaluations - evals_before) as f64 / started.elapsed().as_secs_f64();
            bar.set_message(format!("best F {:.5}  {rate:.1} eval/s", state.population[0].eval.mean));
            bar.set_position(u64::from(state.generation));
        }
        bar.finish_and_clear();
        let paper = Gains::paper(agents as u32).map(|g| {
            let eval = pool.install(|| ga.evaluate(&[g.to_array()]))[0];
            (g, eval)
        });
        let best = &state.population[0];
        eprintln!(
            "{agents} robots: best F {:.5} (worst layout {:.5}) after {} generations, {} strings simulated, {}, {:.1} s",
            best.eval.mean,
            best.eval.worst,
            state.generation,
            state.evaluations,
            rejection_summary(&state.rejections),
            started.elapsed().as_secs_f64()
        );
        results.push(SizeResult { agents, state, paper, problem });
    }
    let table = write_outputs(&args, &scenario, &results)?;
    write_runs_and_report(&args, &scenario, &results, &table)?;
    for r in &results {
        let _ = std::fs::remove_file(checkpoint_path(&args.out, r.agents));
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

fn rejection_summary(r: &flocktune::optimize::fitness::Rejections) -> String {
    format!(
        "{} rejected ({} not converged, {} diverged, {} collided, {} touched an obstacle, {} invalid)",
        r.total(),
        r.not_converged,
        r.diverged,
        r.collision,
        r.obstacle,
        r.invalid_gains
    )
}

fn save_checkpoint(out: &Path, fingerprint: &Fingerprint, state: &GaState) -> Result<()> {
    let cp = Checkpoint { fingerprint: fingerprint.clone(), state: state.clone() };
    output::write_atomic(&checkpoint_path(out, fingerprint.agents), serde_json::to_string(&cp)?.as_bytes())
}

/// Writes history.csv, table.md, table.csv and the gain blobs; returns the
/// table of table.md.
fn write_outputs(
    args: &OptimizeArgs,
    scenario: &flocktune_shared::scenario::Scenario,
    results: &[SizeResult],
) -> Result<String> {
    let mut history = String::from(
        "agents,generation,best,mean,worst,best_worst_layout,evaluations,\
         rejected_not_converged,rejected_diverged,rejected_collision,rejected_obstacle,rejected_invalid\n",
    );
    let header =
        "| robots | gains | c1a | c2a | c1t | c2t | c1b | c2b | F (mean) | F (worst layout) | accepted |";
    let mut md = format!(
        "# Tuned gains\n\nScenario `{}`, {} layout(s), seed {}, M = {}, K = {}, G = {}, Theta = ({}, {}, {}){}.\n\
         Each row is simulated by the same simulator on the same layouts; Table I columns in the paper's order.\n\n\
         {header}\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        scenario.name,
        args.layouts,
        args.seed,
        args.population,
        args.keep,
        args.generations,
        args.theta1,
        args.theta2,
        args.theta3,
        if args.require_safe { ", safety required" } else { "" }
    );
    let mut csv = String::from("agents,gains,c1a,c2a,c1t,c2t,c1b,c2b,f_mean,f_worst,verdict\n");
    for r in results {
        for h in &r.state.history {
            let x = &h.rejections;
            let _ = writeln!(
                history,
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                r.agents,
                h.generation,
                h.best,
                h.mean,
                h.worst,
                h.best_worst_layout,
                h.evaluations,
                x.not_converged,
                x.diverged,
                x.collision,
                x.obstacle,
                x.invalid_gains
            );
        }
        let best = r.state.population[0];
        let rows = std::iter::once(("GA", Gains::from_array(best.string), best.eval))
            .chain(r.paper.map(|(g, e)| ("Table I", g, e)));
        for (label, g, e) in rows {
            let verdict = serde_json::to_value(e.verdict)?.as_str().unwrap_or("").to_owned();
            let _ = writeln!(
                md,
                "| {} | {label} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {verdict} |",
                r.agents, g.c1a, g.c2a, g.c1t, g.c2t, g.c1b, g.c2b, e.mean, e.worst
            );
            let _ = writeln!(
                csv,
                "{},{label},{},{},{},{},{},{},{},{},{verdict}",
                r.agents, g.c1a, g.c2a, g.c1t, g.c2t, g.c1b, g.c2b, e.mean, e.worst
            );
        }
        let record = GainRecord {
            dimension: scenario.dimension,
            agents: r.agents as u32,
            params: scenario.params,
            gains: Gains::from_array(best.string),
            scenario: scenario.name.clone(),
            fitness: best.eval.mean as f32,
            seed: args.seed,
        };
        let blob_name = format!("gains-{}.blob", r.agents);
        output::write_atomic(&args.out.join(&blob_name), &blobs::encode(&record)?)?;
        output::write_atomic(
            &args.out.join(format!("gains-{}.toml", r.agents)),
            blobs::twin_toml(&record, &blob_name)?.as_bytes(),
        )?;
    }
    md.push('\n');
    for r in results {
        let _ = writeln!(
            md,
            "- {} robots: {} strings simulated, {}.",
            r.agents,
            r.state.evaluations,
            rejection_summary(&r.state.rejections)
        );
    }
    output::write_atomic(&args.out.join("history.csv"), history.as_bytes())?;
    output::write_atomic(&args.out.join("table.md"), md.as_bytes())?;
    output::write_atomic(&args.out.join("table.csv"), csv.as_bytes())?;
    Ok(md)
}

/// Replays the tuned gains and Table I's (where the paper has a row) on the
/// first start layout of each flock size into `runs/`, draws every figure,
/// and writes report.md.
fn write_runs_and_report(
    args: &OptimizeArgs,
    scenario: &flocktune_shared::scenario::Scenario,
    results: &[SizeResult],
    table: &str,
) -> Result<()> {
    let started = Instant::now();
    for r in results {
        let tuned = Gains::from_array(r.state.population[0].string).validate()?;
        let runs = std::iter::once((tuned, false))
            .chain(r.paper.and_then(|(g, _)| g.validate().ok()).map(|g| (g, true)));
        for (gains, table_i) in runs {
            let out = r.problem.replay(gains, 0)?;
            output::write_run(&folders::size_run_dir(&args.out, r.agents, table_i), &out, scenario)?;
        }
    }
    let figures = folders::finish_optimization(&args.out, args.gif, true)
        .with_context(|| format!("cannot draw the figures of {}", args.out.display()))?;
    let mut md = format!(
        "# Optimisation report: `{}`, {} robots\n\n",
        scenario.name,
        results.iter().map(|r| r.agents.to_string()).collect::<Vec<_>>().join(", ")
    );
    md.push_str(table.trim_start_matches("# Tuned gains\n\n"));
    md.push_str("\n## Fitness per generation (Fig. 2(a))\n\n![Fitness per generation](fitness.png)\n\n");
    for r in results {
        let h = &r.state.history;
        let (Some(first), Some(last)) = (h.first(), h.last()) else { continue };
        let change = |a: f64, b: f64| 100.0 * (b - a) / a;
        let _ = writeln!(
            md,
            "- {} robots: best F {:.6} in generation 0, {:.6} in generation {} ({:+.2} %); population mean {:.4} -> {:.4} ({:+.1} %).",
            r.agents,
            first.best,
            last.best,
            last.generation,
            change(first.best, last.best),
            first.mean,
            last.mean,
            change(first.mean, last.mean)
        );
    }
    md.push_str(
        "\nThe paper's Fig. 2(a) shows the fitness falling over the generations. Where the best F above \
         changes by less than 0.1 %, the best string was already in the initial population and the run \
         does not reproduce that fall for the best; the population mean is what falls.\n",
    );
    md.push_str(
        "\n## CoM tracking error per flock size (Fig. 2(b))\n\n![CoM tracking error](com_error.png)\n\n",
    );
    md.push_str(
        "Solid: the tuned gains; dashed: Table I's, on the same start layout (the first of --layouts).\n",
    );
    for r in results {
        let _ = writeln!(md, "\n## {} robots\n", r.agents);
        if let Some((_, paper)) = r.paper {
            let best = r.state.population[0].eval.mean;
            let _ = writeln!(
                md,
                "Tuned F {best:.5} against Table I's {:.5} in this simulator: {:.1} % {}.\n",
                paper.mean,
                100.0 * (best - paper.mean).abs() / paper.mean,
                if best <= paper.mean { "lower" } else { "higher" }
            );
        }
        let run = &figures
            .runs
            .iter()
            .find(|f| f.size.agents == r.agents && !f.size.table_i)
            .context("the tuned run folder was just written")?
            .data;
        let rel = |name: &str| format!("runs/{}/{name}", r.agents);
        let _ = writeln!(
            md,
            "The tuned gains' run: [report]({}), layout 0.\n\n![Robots, {} robots]({})\n\n![Distances, {} robots]({})\n",
            rel("report.md"),
            r.agents,
            rel("snapshots.png"),
            r.agents,
            rel("distances.png")
        );
        if r.paper.is_some() {
            let _ = writeln!(md, "Table I's run: [report](runs/{}-table-i/report.md).\n", r.agents);
        }
        md.push_str(&report::claims_markdown(run));
    }
    output::write_atomic(&args.out.join("report.md"), md.as_bytes())?;
    eprintln!(
        "{} figures and the reports: {:.2} s",
        figures.files().count(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
