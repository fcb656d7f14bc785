//! Running an experiment from start to end: the simulation stepped, every
//! step measured, and what each step measured handed to an [`Observer`]
//! (a run folder being written, an acceptance test, a comparison), so that
//! nothing grows with robots x steps unless an observer keeps it.

pub mod observer;

pub use observer::{Observer, Recording, TooManyValues, Trajectory};

use crate::metrics::{Recorder, StepMetrics, Summary};
use crate::sim::{NoRemote, Remote, RunSpec, Simulation, SpecError};
use std::fmt;

/// Why a run stopped with an error; `E` is the observer's error.
#[derive(Debug)]
#[non_exhaustive]
pub enum RunError<E> {
    /// The spec is invalid.
    Spec(SpecError),
    /// The observer could not take a step (a file could not be written).
    Observer(E),
}

impl<E: fmt::Display> fmt::Display for RunError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Spec(e) => e.fmt(f),
            Self::Observer(e) => write!(f, "cannot record the run: {e}"),
        }
    }
}

impl<E: fmt::Display + fmt::Debug> std::error::Error for RunError<E> {}

impl<E> From<SpecError> for RunError<E> {
    fn from(e: SpecError) -> Self {
        Self::Spec(e)
    }
}

/// A run in progress: a simulation and its recorder.
pub struct Run<const D: usize> {
    sim: Simulation<D>,
    recorder: Recorder,
    steps: u32,
    stopped: bool,
}

impl<const D: usize> Run<D> {
    /// Checks `spec` and starts it at step 0 (measured).
    pub fn start(spec: &RunSpec) -> Result<Self, SpecError> {
        let checked = spec.checked(D)?;
        let sim = Simulation::<D>::new(&checked, Simulation::<D>::start_positions(&checked)?);
        let mut recorder = Recorder::new(spec, D);
        recorder.record(&sim, None);
        Ok(Self { sim, recorder, steps: spec.steps, stopped: false })
    }

    /// The measurements of the last step taken (step 0 right after the start).
    pub fn last(&self) -> Option<&StepMetrics> {
        self.recorder.last()
    }

    /// The simulation.
    pub fn simulation(&self) -> &Simulation<D> {
        &self.sim
    }

    /// Advances one controller period with `remote`'s robots; the new
    /// step's measurements, or `None` once all steps are done or the state
    /// became non-finite (which the summary reports).
    pub fn advance<R: Remote>(&mut self, remote: &mut R) -> Option<&StepMetrics> {
        if self.stopped || self.sim.step_index() >= self.steps {
            return None;
        }
        self.sim.compute_controls_with(remote);
        let e = self.sim.integrate();
        if !self.sim.within_world() {
            self.recorder.diverged(self.sim.step_index());
            self.stopped = true;
            return None;
        }
        Some(self.recorder.record(&self.sim, Some(e)))
    }

    /// Ends the run: its summary.
    pub fn finish(self) -> Summary {
        self.recorder.finish(&self.sim)
    }
}

/// Runs a whole experiment, showing every measured step to `observer`.
pub fn run_observed<R: Remote, O: Observer>(
    spec: &RunSpec,
    remote: &mut R,
    observer: &mut O,
) -> Result<Summary, RunError<O::Error>> {
    match spec.scenario.dimension {
        2 => run_in::<2, R, O>(spec, remote, observer),
        _ => run_in::<3, R, O>(spec, remote, observer),
    }
}

fn run_in<const D: usize, R: Remote, O: Observer>(
    spec: &RunSpec,
    remote: &mut R,
    observer: &mut O,
) -> Result<Summary, RunError<O::Error>> {
    let mut run = Run::<D>::start(spec)?;
    if let Some(first) = run.last() {
        observer.observe(first, &run.sim).map_err(RunError::Observer)?;
    }
    while run.advance(remote).is_some() {
        if let Some(m) = run.recorder.last() {
            observer.observe(m, &run.sim).map_err(RunError::Observer)?;
        }
    }
    Ok(run.finish())
}

/// A finished run with every step's measurements kept in memory.
pub struct RunOutput {
    /// The summary.
    pub summary: Summary,
    /// One row per step.
    pub steps: Vec<StepMetrics>,
}

/// Runs a whole experiment natively, keeping each step's measurements
/// (memory grows with the steps, not with the robots).
pub fn run(spec: &RunSpec) -> Result<RunOutput, SpecError> {
    let mut steps = Vec::new();
    let summary = match run_observed(spec, &mut NoRemote, &mut observer::KeepSteps(&mut steps)) {
        Ok(s) => s,
        Err(RunError::Spec(e)) => return Err(e),
        Err(RunError::Observer(never)) => match never {},
    };
    Ok(RunOutput { summary, steps })
}
