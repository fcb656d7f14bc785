//! Helpers shared by flocktune's cross-crate tests.
#![deny(missing_docs)]

use flocktune::sim::{Integrator, RunSpec};
use flocktune_shared::scenario::Scenario;
use flocktune_shared::Gains;

/// The paper's experiment on `scenario` with `agents` robots, their Table I
/// gains, the given integrator, seed 1.
///
/// # Panics
/// If the paper has no Table I row for `agents`.
pub fn paper_spec(scenario: Scenario, agents: usize, integrator: Integrator) -> RunSpec {
    let gains = Gains::paper(agents as u32).expect("a Table I row").validate().expect("valid Table I gains");
    let params = scenario.params.validate().expect("valid paper parameters");
    RunSpec { integrator, ..RunSpec::new(scenario, params, gains, agents) }
}

/// The three integrators, as the paper's experiments are run with them.
pub const INTEGRATORS: [Integrator; 3] =
    [Integrator::Paper, Integrator::Symplectic { substeps: 10 }, Integrator::Exact];
