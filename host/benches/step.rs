//! Agent-steps per second of the simulator (sensing, control, integration),
//! on one thread, for n = 115, 1,000 and 10,000 robots.
//!
//! The flock starts at the paper's density (115 robots per 100 x 100) in a
//! square box scaled with n, with the paper's 115-robot gains; each sample
//! runs 10 controller periods from that start. Figures: `docs/benchmarks.md`.

use divan::counter::ItemsCount;
use divan::Bencher;
use flocktune::sim::{Integrator, RunSpec, Simulation};
use flocktune_shared::scenario::{Point, Scenario};
use flocktune_shared::Gains;

const STEPS: usize = 10;

fn spec(agents: usize, integrator: Integrator) -> RunSpec {
    let mut scenario = Scenario::paper_free();
    let side = 100.0 * (agents as f32 / 115.0).sqrt();
    scenario.spawn.max = Point::from_slice(&[side, side]).unwrap();
    let params = scenario.params.validate().unwrap();
    let gains = Gains::paper(115).unwrap().validate().unwrap();
    RunSpec { integrator, ..RunSpec::new(scenario, params, gains, agents) }
}

fn bench_steps(bencher: Bencher, agents: usize, integrator: Integrator) {
    let spec = spec(agents, integrator);
    let sim = Simulation::<2>::new(&spec, Simulation::<2>::start_positions(&spec).unwrap());
    bencher.counter(ItemsCount::new(agents * STEPS)).with_inputs(|| sim.clone()).bench_local_refs(|sim| {
        for _ in 0..STEPS {
            sim.step();
        }
    });
}

/// The paper's integrator.
#[divan::bench(args = [115, 1_000, 10_000], sample_count = 30)]
fn paper(bencher: Bencher, agents: usize) {
    bench_steps(bencher, agents, Integrator::Paper);
}

/// The symplectic integrator with 10 sub-steps.
#[divan::bench(args = [115, 1_000, 10_000], sample_count = 30)]
fn symplectic(bencher: Bencher, agents: usize) {
    bench_steps(bencher, agents, Integrator::Symplectic { substeps: 10 });
}

fn main() {
    divan::main();
}
