//! `flocktune simulate`: one run, its summary, and optionally its folder.

use super::args::{OutArgs, RunArgs};
use anyhow::{Context, Result};
use flocktune::files::{FolderKind, StagedDir};
use flocktune::metrics::StepMetrics;
use flocktune::metrics::Summary;
use flocktune::output::folders::finish_run;
use flocktune::output::rundata::RunWriter;
use flocktune::run::{run_observed, Observer};
use flocktune::sim::{NoRemote, RunSpec, Simulation};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct SimulateArgs {
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    out: OutArgs,
}

pub(crate) fn simulate(args: SimulateArgs) -> Result<()> {
    let spec = super::run_spec(&args.run)?;
    if let Some(dir) = &args.out.out {
        let inputs = args.run.input_files();
        flocktune::files::check_folder_inputs(dir, &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>())?;
    }
    let pool = super::args::pool(args.run.threads)?;
    let summary = pool.install(|| match &args.out.out {
        Some(dir) => run_into_folder(&spec, dir, &args.out),
        None => {
            let mut progress = Progress::new(&spec, ());
            let summary = run_observed(&spec, &mut NoRemote, &mut progress)?;
            progress.bar.finish_and_clear();
            Ok(summary)
        }
    })?;
    if args.out.json {
        // The summary holds the warnings; a person watching stderr sees them too.
        for w in &summary.warnings {
            eprintln!("warning: {w}");
        }
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{}", summary_text(&summary));
        if let Some(dir) = &args.out.out {
            println!("wrote {}", dir.display());
        }
    }
    Ok(())
}

/// Runs `spec` into a staging folder beside `dir`, draws it, moves it into place.
fn run_into_folder(spec: &RunSpec, dir: &std::path::Path, out: &OutArgs) -> Result<Summary> {
    let staged = StagedDir::begin(dir, FolderKind::Run)?;
    let context =
        || format!("cannot write the run folder {} (it is built beside it, then moved)", dir.display());
    let writer = RunWriter::create(
        staged.path(),
        usize::from(spec.scenario.dimension),
        true,
        out.record_every.unwrap_or(1),
    )
    .with_context(context)?;
    let mut observer = Progress::new(spec, writer);
    let summary = run_observed(spec, &mut NoRemote, &mut observer).with_context(context)?;
    observer.bar.finish_and_clear();
    observer.inner.finish(&summary, &spec.as_simulated()).with_context(context)?;
    let started = std::time::Instant::now();
    finish_run(staged.path(), out.gif, "").with_context(context)?;
    eprintln!("figures and report: {:.2} s", started.elapsed().as_secs_f64());
    staged.commit()?;
    Ok(summary)
}

/// An observer that also shows the run's progress on a terminal (hidden
/// when stderr is not one).
struct Progress<O> {
    inner: O,
    bar: ProgressBar,
}

impl<O> Progress<O> {
    fn new(spec: &RunSpec, inner: O) -> Self {
        let bar = ProgressBar::new(u64::from(spec.steps));
        if let Ok(style) = ProgressStyle::with_template("{prefix} [{bar:30}] step {pos}/{len} ETA {eta}") {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(format!("{} robots", spec.agents));
        Self { inner, bar }
    }
}

impl<O: Observer> Observer for Progress<O> {
    type Error = O::Error;
    fn observe<const D: usize>(&mut self, m: &StepMetrics, sim: &Simulation<D>) -> Result<(), O::Error> {
        self.bar.set_position(u64::from(m.step));
        self.inner.observe(m, sim)
    }
}

/// The summary as `simulate` prints it, warnings first.
pub(crate) fn summary_text(s: &Summary) -> String {
    let mut t = String::new();
    for w in &s.warnings {
        t += &format!("warning: {w}\n");
    }
    t += &format!(
        "{} robots, {}-D, {} steps of dt = {}, integrator {}, target term {}\n",
        s.agents,
        s.dimension,
        s.steps,
        s.dt,
        s.integrator.name(),
        s.target_term.name()
    );
    t += &format!("cost F (eq. 7)            {}\n", s.cost_shown());
    let at = |k: usize| s.com_error.get(k).map_or("-".to_owned(), |e| format!("{e:.4}"));
    let last = s.com_error.len().saturating_sub(1);
    t += &if last > 180 {
        format!("CoM error k=0 / 180 / end {} / {} / {}\n", at(0), at(180), at(last))
    } else {
        format!("CoM error k=0 / end       {} / {}\n", at(0), at(last))
    };
    t += &format!(
        "min pair distance         {}\n",
        s.min_pair_distance.map_or("no pair within r".into(), |d| format!("{d:.4}"))
    );
    t += &format!(
        "collisions (< 2 x {})     {} pairs ({} in contact at the start)\n",
        s.robot_radius, s.collisions, s.collisions_at_start
    );
    if let Some(f) = &s.faults {
        t += &format!(
            "faults                    {} robots died ({}), {} ran no filter; contacts a live robot was in: {}, \
             of a robot without filter: {}\n",
            f.robots_dead,
            if f.silent { "silent" } else { "broadcasting" },
            f.robots_unfiltered,
            f.contacts_with_live_robot,
            f.contacts_with_unfiltered_robot
        );
    }
    if let Some(c) = s.min_obstacle_clearance {
        t += &format!(
            "min obstacle clearance    {c:.4} ({} robots touched an obstacle)\n",
            s.robots_hit_obstacles
        );
    }
    t += &format!("components final / max    {} / {}\n", s.final_components, s.max_components);
    t += &format!("robots at rest at the end {}\n", s.robots_at_rest);
    t
}
