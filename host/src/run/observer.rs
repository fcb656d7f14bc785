//! What watches a run step by step.

use crate::metrics::{Convergence, StepMetrics};
use crate::sim::Simulation;
use std::convert::Infallible;

/// Sees every measured step of a run, with the simulation in that state.
pub trait Observer {
    /// Why the observer could not take a step.
    type Error;
    /// Takes step `metrics.step`.
    fn observe<const D: usize>(
        &mut self,
        metrics: &StepMetrics,
        sim: &Simulation<D>,
    ) -> Result<(), Self::Error>;
}

/// Watches nothing.
impl Observer for () {
    type Error = Infallible;
    fn observe<const D: usize>(&mut self, _: &StepMetrics, _: &Simulation<D>) -> Result<(), Infallible> {
        Ok(())
    }
}

/// Keeps every step's measurements.
pub struct KeepSteps<'a>(pub &'a mut Vec<StepMetrics>);

impl Observer for KeepSteps<'_> {
    type Error = Infallible;
    fn observe<const D: usize>(&mut self, m: &StepMetrics, _: &Simulation<D>) -> Result<(), Infallible> {
        self.0.push(m.clone());
        Ok(())
    }
}

/// Keeps every step's measurements and every robot's state: for small runs
/// and tests (memory grows with robots x steps).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    /// One row per step.
    pub steps: Vec<StepMetrics>,
    /// Per step, per robot: q then p (2 D values).
    pub states: Vec<f64>,
}

impl Observer for Recording {
    type Error = Infallible;
    fn observe<const D: usize>(&mut self, m: &StepMetrics, sim: &Simulation<D>) -> Result<(), Infallible> {
        self.steps.push(m.clone());
        for (q, p) in sim.positions().iter().zip(sim.velocities()) {
            self.states.extend(q.iter().chain(p.iter()));
        }
        Ok(())
    }
}

/// Two observers, in order.
impl<A: Observer, B: Observer<Error = A::Error>> Observer for (A, B) {
    type Error = A::Error;
    fn observe<const D: usize>(&mut self, m: &StepMetrics, sim: &Simulation<D>) -> Result<(), A::Error> {
        self.0.observe(m, sim)?;
        self.1.observe(m, sim)
    }
}

/// The paper's acceptance test, watched step by step.
impl Observer for Convergence {
    type Error = Infallible;
    fn observe<const D: usize>(&mut self, m: &StepMetrics, _: &Simulation<D>) -> Result<(), Infallible> {
        Convergence::observe(self, m);
        Ok(())
    }
}

/// Keeps every `every`-th step's measurements and every robot's position
/// and velocity, and the last step's, as `simulate --out --record-every`
/// writes them: in memory, for the Python package's arrays.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    every: u32,
    /// The steps kept, in order.
    pub steps: Vec<StepMetrics>,
    /// Per step kept, per robot, its position (D values each).
    pub positions: Vec<f64>,
    /// Per step kept, per robot, its velocity (D values each).
    pub velocities: Vec<f64>,
    /// The last step seen, if not kept yet: its measurements, then its
    /// positions and velocities in buffers reused from step to step.
    pending: Option<StepMetrics>,
    pending_q: Vec<f64>,
    pending_p: Vec<f64>,
}

/// A run whose kept steps would exceed [`crate::limits::MAX_KEPT_VALUES`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TooManyValues {
    /// The values it would keep.
    pub values: u64,
}

impl std::fmt::Display for TooManyValues {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the run would keep {} positions and velocities in memory, more than {} (1 GiB): keep fewer steps (record_every)",
            self.values,
            crate::limits::MAX_KEPT_VALUES
        )
    }
}

impl std::error::Error for TooManyValues {}

impl Trajectory {
    /// Steps kept of a run of `steps` steps: step 0, every `every`-th,
    /// and the last.
    pub fn kept_steps(steps: u32, every: u32) -> u64 {
        let every = every.max(1);
        u64::from(steps / every) + 1 + u64::from(steps % every != 0)
    }

    /// Room for the run `spec`, keeping every `every`-th step (at least 1)
    /// and the last; refused where that exceeds
    /// [`crate::limits::MAX_KEPT_VALUES`], before anything is allocated.
    pub fn for_run(spec: &crate::sim::RunSpec, every: u32) -> Result<Self, TooManyValues> {
        let rows = Self::kept_steps(spec.steps, every);
        let per_row = 2 * spec.agents as u64 * u64::from(spec.scenario.dimension);
        let values = rows.saturating_mul(per_row);
        if values > crate::limits::MAX_KEPT_VALUES {
            return Err(TooManyValues { values });
        }
        let half = (values / 2) as usize;
        Ok(Self {
            every: every.max(1),
            steps: Vec::with_capacity(rows as usize),
            positions: Vec::with_capacity(half),
            velocities: Vec::with_capacity(half),
            pending: None,
            pending_q: Vec::new(),
            pending_p: Vec::new(),
        })
    }

    /// Keeps the last step seen, if it was not kept.
    pub fn finish(&mut self) {
        if let Some(m) = self.pending.take() {
            self.steps.push(m);
            self.positions.extend_from_slice(&self.pending_q);
            self.velocities.extend_from_slice(&self.pending_p);
        }
    }
}

impl Observer for Trajectory {
    type Error = Infallible;
    fn observe<const D: usize>(&mut self, m: &StepMetrics, sim: &Simulation<D>) -> Result<(), Infallible> {
        let (q, p) = if m.step % self.every == 0 {
            self.pending = None;
            self.steps.push(m.clone());
            (&mut self.positions, &mut self.velocities)
        } else {
            self.pending = Some(m.clone());
            self.pending_q.clear();
            self.pending_p.clear();
            (&mut self.pending_q, &mut self.pending_p)
        };
        for (qi, pi) in sim.positions().iter().zip(sim.velocities()) {
            q.extend_from_slice(qi.as_slice());
            p.extend_from_slice(pi.as_slice());
        }
        Ok(())
    }
}
