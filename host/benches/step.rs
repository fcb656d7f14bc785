//! Agent-steps per second of the simulator (sensing, control, integration),
//! for n = 100 to 100,000 robots, on one thread and on two.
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

fn bench_steps(bencher: Bencher, agents: usize, threads: usize, integrator: Integrator) {
    let spec = spec(agents, integrator);
    let spec = spec.checked(2).unwrap();
    let sim = Simulation::<2>::new(&spec, Simulation::<2>::start_positions(&spec).unwrap());
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    bencher.counter(ItemsCount::new(agents * STEPS)).with_inputs(|| sim.clone()).bench_local_refs(|sim| {
        pool.install(|| {
            for _ in 0..STEPS {
                sim.step();
            }
        })
    });
}

/// The paper's integrator, one thread.
#[divan::bench(args = [100, 1_000, 10_000], sample_count = 30)]
fn paper(bencher: Bencher, agents: usize) {
    bench_steps(bencher, agents, 1, Integrator::Paper);
}

/// The paper's integrator, two threads.
#[divan::bench(args = [100, 1_000, 10_000], sample_count = 30)]
fn paper_2_threads(bencher: Bencher, agents: usize) {
    bench_steps(bencher, agents, 2, Integrator::Paper);
}

/// The paper's integrator at 100,000 robots, on one and two threads.
#[divan::bench(args = [1, 2], sample_count = 5)]
fn paper_100_000(bencher: Bencher, threads: usize) {
    bench_steps(bencher, 100_000, threads, Integrator::Paper);
}

/// The symplectic integrator with 10 sub-steps, one thread.
#[divan::bench(args = [100, 1_000, 10_000], sample_count = 30)]
fn symplectic(bencher: Bencher, agents: usize) {
    bench_steps(bencher, agents, 1, Integrator::Symplectic { substeps: 10 });
}

mod common;

fn main() {
    common::main();
}
