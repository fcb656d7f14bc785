//! One full default optimisation (`flocktune optimize`: 45 robots on
//! `paper-free`, M = 15, K = 10, G = 15, one layout, seed 1), in simulations
//! per second, with one thread and with all cores. Figures: `docs/benchmarks.md`.

use divan::counter::ItemsCount;
use divan::Bencher;
use flocktune::metrics::Thresholds;
use flocktune::optimize::fitness::Problem;
use flocktune::optimize::operators::Ordering;
use flocktune::optimize::Objective;
use flocktune::optimize::{derive_seed, Ga, SearchConfig, SearchState};
use flocktune::sim::RunSpec;
use flocktune_shared::scenario::Scenario;
use flocktune_shared::Gains;

fn problem() -> Problem {
    let scenario = Scenario::paper_free();
    let params = scenario.params.validate().unwrap();
    let gains = Gains::paper(45).unwrap().validate().unwrap();
    Problem {
        others: Vec::new(),
        layout_seeds: vec![derive_seed(1, 45, 1)],
        template: RunSpec::new(scenario, params, gains, 45),
        thresholds: Thresholds::default(),
        require_safe: false,
        objective: Objective::Mean,
        ordering: Ordering::Paper,
    }
}

fn optimise(config: &SearchConfig, problem: &Problem) -> SearchState {
    let ga = Ga::new(config, 10, problem).unwrap();
    let mut state = ga.start(derive_seed(1, 45, 0)).unwrap();
    while !ga.finished(&state) {
        ga.step(&mut state).unwrap();
    }
    state
}

#[divan::bench(args = [1, 2], sample_count = 3)]
fn default_optimisation(bencher: Bencher, threads: usize) {
    let (config, problem) = (SearchConfig::default(), problem());
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let simulations = pool.install(|| optimise(&config, &problem)).evaluations;
    bencher
        .counter(ItemsCount::new(simulations))
        .bench_local(|| pool.install(|| optimise(&config, &problem)));
}

mod common;

fn main() {
    common::main();
}
