//! In free space the pairwise terms cancel, so the centre of mass obeys the
//! paper's equation (8), ubar = -c1t (qbar - q_t) - c2t (pbar - p_t), exactly:
//! the simulated CoM must follow that linear recursion.

use flocktune::run::run;
use flocktune::sim::target::{target_position, target_velocity, WorldVector};
use flocktune::sim::Integrator;
use flocktune_shared::scenario::Scenario;
use flocktune_tests::{paper_spec, INTEGRATORS};

fn check(agents: usize, integrator: Integrator) -> f64 {
    let spec = paper_spec(Scenario::paper_free(), agents, integrator);
    let out = run(&spec).unwrap();
    assert_eq!(out.summary.dropped_neighbours, 0, "a dropped neighbour breaks the pairwise symmetry");
    assert_eq!(out.steps.len(), spec.steps as usize + 1);
    let g = spec.gains.get();
    let (c1, c2, dt) = (f64::from(g.c1t), f64::from(g.c2t), spec.dt);
    let com = |k: usize| WorldVector::<2>::from_iterator(out.steps[k].com.iter().copied());
    let (mut q, mut p) = (com(0), WorldVector::<2>::zeros());
    let mut worst = 0.0f64;
    for k in 0..spec.steps as usize {
        let t = k as f64 * dt;
        let u = -(q - target_position::<2>(&spec.scenario.target, t)) * c1
            - (p - target_velocity::<2>(&spec.scenario.target, t, dt)) * c2;
        match integrator {
            Integrator::Paper => {
                let next = q + p * dt + u * (0.5 * dt * dt);
                p = (next - q) / dt;
                q = next;
            }
            Integrator::Exact => {
                q += p * dt + u * (0.5 * dt * dt);
                p += u * dt;
            }
            Integrator::Symplectic { substeps } => {
                let h = dt / f64::from(substeps);
                for _ in 0..substeps {
                    p += u * h;
                    q += p * h;
                }
            }
        }
        worst = worst.max((com(k + 1) - q).norm());
    }
    worst
}

#[test]
fn com_follows_equation_8_in_free_space() {
    for integrator in INTEGRATORS {
        for agents in [20, 115] {
            let worst = check(agents, integrator);
            println!("{} robots, {}: worst |qbar - recursion| = {worst:.3e}", agents, integrator.name());
            // The CoM travels ~300 units; the only discrepancy is f32 rounding in u (measured: about 2e-6).
            assert!(worst < 1e-4, "{worst}");
        }
    }
}
