//! `flocktune verify`'s workload: 100 trials of 45 robots x 400 steps on
//! `paper-free` with Table I's row, in the ideal world and under the
//! realistic preset (`--robot small-ground --disturbance realistic`), on one
//! thread and on all cores. Target: at most 10 s on a 2-core machine.
//! Figures: `docs/benchmarks.md`.

use divan::counter::ItemsCount;
use divan::Bencher;
use flocktune::sim::{preset, RunSpec};
use flocktune::verify::verify;
use flocktune_shared::scenario::Scenario;
use flocktune_shared::Gains;

const TRIALS: u32 = 100;

fn spec(realistic: bool) -> RunSpec {
    let scenario = Scenario::paper_free();
    let params = scenario.params.validate().unwrap();
    let gains = Gains::paper(45).unwrap().validate().unwrap();
    let mut spec = RunSpec::new(scenario, params, gains, 45);
    if realistic {
        spec.robot = preset::SMALL_GROUND_ROBOT.validate().unwrap();
        spec.disturbance = preset::REALISTIC_SENSING;
    }
    spec
}

#[divan::bench(args = [(false, 1), (false, 2), (true, 1), (true, 2)], sample_count = 3)]
fn hundred_trials(bencher: Bencher, (realistic, threads): (bool, usize)) {
    let spec = spec(realistic);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    bencher
        .counter(ItemsCount::new(TRIALS))
        .bench_local(|| verify(&spec, TRIALS, 1, &pool, &|_| {}).unwrap());
}

mod common;

fn main() {
    common::main();
}
