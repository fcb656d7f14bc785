//! How long a run folder's figures take to draw: the CoM error, snapshot
//! and distance figures (PNG and SVG each), and the GIF, for the default
//! scenario's runs (400 steps) of 45 and 115 robots, Table I gains, and the
//! obstacle scenario. The run is simulated and written once; each sample
//! reads the folder back and draws. Figures: `docs/benchmarks.md`.

use divan::Bencher;
use flocktune::output::figures;
use flocktune::output::rundata::{RunData, RunWriter};
use flocktune::run::run_observed;
use flocktune::sim::{NoRemote, RunSpec};
use flocktune_shared::scenario::Scenario;
use flocktune_shared::Gains;

fn folder(scenario: Scenario, agents: usize) -> tempfile::TempDir {
    let params = scenario.params.validate().unwrap();
    let gains = Gains::paper(agents as u32).unwrap().validate().unwrap();
    let spec = RunSpec::new(scenario, params, gains, agents);
    let dir = tempfile::tempdir().unwrap();
    let mut writer = RunWriter::create(dir.path(), 2, true, 1).unwrap();
    let summary = run_observed(&spec, &mut NoRemote, &mut writer).unwrap();
    writer.finish(&summary, &spec.as_simulated()).unwrap();
    dir
}

/// Reading the folder back and drawing the three figures (six files).
#[divan::bench(args = [45, 115], sample_count = 10)]
fn still_figures(bencher: Bencher, agents: usize) {
    let dir = folder(Scenario::paper_free(), agents);
    bencher
        .bench_local(|| figures::draw_run(&RunData::load(dir.path()).unwrap(), dir.path(), false).unwrap());
}

/// The same with obstacles (two-panel distance figure, obstacle outlines).
#[divan::bench(args = [45, 115], sample_count = 10)]
fn still_figures_obstacles(bencher: Bencher, agents: usize) {
    let dir = folder(Scenario::paper_obstacles(), agents);
    bencher
        .bench_local(|| figures::draw_run(&RunData::load(dir.path()).unwrap(), dir.path(), false).unwrap());
}

/// The animated GIF alone (120 frames of the 400 steps).
#[divan::bench(args = [45], sample_count = 3)]
fn gif(bencher: Bencher, agents: usize) {
    let dir = folder(Scenario::paper_free(), agents);
    let data = RunData::load(dir.path()).unwrap();
    bencher.bench_local(|| figures::animation::write_gif(&data, &dir.path().join("run.gif")).unwrap());
}

mod common;

fn main() {
    common::main();
}
