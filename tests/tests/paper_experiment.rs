//! The paper's free-space experiment with every Table I row, both integrators.
//!
//! The paper claims the CoM error is "near zero after 180 iterations". This
//! test asserts it has fallen below 2 % of its initial value by iteration
//! 180, and prints F and the collision figures that `docs/results.md` reports.

use flocktune::run::run;
use flocktune_shared::scenario::Scenario;
use flocktune_shared::TABLE_I;
use flocktune_tests::{paper_spec, INTEGRATORS};

#[test]
fn com_error_at_iteration_180_is_a_small_fraction_of_the_initial_error() {
    for integrator in INTEGRATORS {
        for (agents, _) in TABLE_I {
            let spec = paper_spec(Scenario::paper_free(), agents as usize, integrator);
            let s = run(&spec).unwrap().summary;
            let ratio = s.com_error[180] / s.com_error[0];
            println!(
                "{agents:>3} robots, {:<10} F = {:.4}  CoM error 0: {:.2}  180: {:.3} ({:.2} %)  end: {:.3}  \
                 min pair {:.4}  collisions {}  components {}",
                integrator.name(),
                s.cost_f,
                s.com_error[0],
                s.com_error[180],
                100.0 * ratio,
                s.com_error[400],
                s.min_pair_distance.unwrap_or(f64::NAN),
                s.collisions,
                s.final_components,
            );
            assert!(s.diverged_at_step.is_none());
            assert!(s.cost_f.is_finite() && s.cost_f > 0.0 && s.cost_f < 1.0);
            assert!(ratio < 0.02, "{agents} robots, {}: {ratio}", integrator.name());
        }
    }
}
