//! `flocktune optimize`: the flags mapped onto the library's optimisation
//! job (`flocktune::jobs::optimize`), and its progress shown: a bar on a
//! terminal, one plain line per generation elsewhere.

use anyhow::{Context as _, Result};
use flocktune::jobs::optimize::{self as job, Event, Progress, RunOptions};
use flocktune::metrics::Reach;
pub(crate) use flocktune::options::optimize::OptimizeArgs;
use flocktune::output::optimization::rejection_summary;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::{IsTerminal as _, Write as _};

pub(crate) fn optimize(args: OptimizeArgs) -> Result<()> {
    let flags = args.job()?;
    super::print_notes(&flags.notes);
    let spec = &flags.spec;
    let planned = job::plan(spec)?;
    let pool = match planned.largest_run() {
        Some(run) => super::pool_for(run, flags.threads)?,
        None => super::args::pool(flags.threads)?,
    };
    if let Some((target, robot)) = planned.largest_run().and_then(|run| Reach::of(run).outrun_by(run)) {
        eprintln!("warning: {}", flocktune::metrics::Warning::TargetOutruns { target, robot });
    }
    let options = RunOptions { out: &flags.out, resume: flags.resume, gif: flags.gif, stop: None };
    let mut shown = Shown { terminal: std::io::stderr().is_terminal(), bar: None };
    job::run(&planned, &options, &pool, &mut shown)?;
    // In an MPI job, the first process writes the outputs. They are
    // written: a reader that stops reading ends a job of one process
    // quietly; in a job of several the line is left unsaid, so that no
    // signal ends the process while its peers still talk to it.
    if flocktune::cluster::is_root() {
        if flocktune::cluster::size() <= 1 {
            super::output_only_from_here();
        }
        let mut stdout = std::io::stdout().lock();
        match writeln!(stdout, "wrote {}", flags.out.display()) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {}
            r => r.context("cannot write to stdout")?,
        }
    }
    Ok(())
}

/// The job's progress on stderr: a bar on a terminal, plain lines elsewhere.
struct Shown {
    terminal: bool,
    bar: Option<ProgressBar>,
}

fn progress_bar(agents: usize, generations: u32) -> ProgressBar {
    let bar = ProgressBar::new(u64::from(generations));
    if let Ok(style) = ProgressStyle::with_template("{prefix} [{bar:30}] gen {pos}/{len} {msg} ETA {eta}") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(format!("{agents} robots"));
    bar.set_message("simulating the initial population");
    bar
}

impl Progress for Shown {
    fn event(&mut self, event: Event<'_>) {
        match event {
            Event::Started { agents, generations, strings: (m, s), resumed_from, checkpoint } => {
                if let Some(g) = resumed_from {
                    eprintln!(
                        "{agents} robots: resumed from {} after generation {g} of {generations}",
                        checkpoint.display()
                    );
                }
                if self.terminal {
                    let bar = progress_bar(agents, generations);
                    bar.set_position(u64::from(resumed_from.unwrap_or(0)));
                    self.bar = Some(bar);
                } else if resumed_from.is_none() {
                    eprintln!(
                        "{agents} robots: simulating the initial population ({m} strings on {s} layouts)"
                    );
                }
            }
            event @ Event::NoCheckpoint { .. } => {
                if let Some(said) = event.said() {
                    eprintln!("{said}");
                }
            }
            Event::Generation { agents, state, generations, rate } => {
                let best = &state.population[0].eval;
                let message = if best.feasible() {
                    format!("best F {:.5}  {rate:.1} eval/s", best.score)
                } else {
                    format!("nothing feasible yet (least violation {:.3})  {rate:.1} eval/s", best.violation)
                };
                match &self.bar {
                    Some(bar) => {
                        bar.set_message(message);
                        bar.set_position(u64::from(state.generation));
                    }
                    None => {
                        eprintln!("{agents} robots: generation {}/{generations}: {message}", state.generation)
                    }
                }
            }
            Event::Tuned { agents, state, constraints, seconds } => {
                if let Some(bar) = self.bar.take() {
                    bar.finish_and_clear();
                }
                let best = &state.population[0];
                eprintln!(
                    "{agents} robots: best F {:.5} (worst layout {:.5}) after {} generations, {} strings simulated, {}, {seconds:.1} s",
                    best.eval.mean,
                    best.eval.worst,
                    state.generation,
                    state.evaluations,
                    rejection_summary(&state.rejections, constraints),
                );
                let event = Event::Tuned { agents, state, constraints, seconds };
                if let Some(said) = event.said() {
                    eprintln!("{said}");
                }
            }
            Event::Certified { agents, trials, certification: c, seconds } => {
                eprintln!("{agents} robots: {}, {seconds:.1} s", job::certified_line(c, trials));
            }
            Event::Written { figures, seconds, .. } => {
                eprintln!("{figures} figures and the reports: {seconds:.2} s");
            }
            _ => {}
        }
    }
}
