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
