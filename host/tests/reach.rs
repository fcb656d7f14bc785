//! Rule O6 of `docs/equations.md` against simulated runs: no flock of
//! robots with limits is ever nearer the target than the allowance says
//! any flock can be.

use flocktune::metrics::reach::{Allowance, Reach};
use flocktune::sim::RunSpec;

/// Checks at every step that the CoM is no nearer the target than the
/// allowance says any flock can be.
struct Beaten(Allowance, u32);

impl flocktune::run::Observer for Beaten {
    type Error = String;
    fn observe<const D: usize>(
        &mut self,
        m: &flocktune::metrics::StepMetrics,
        _: &flocktune::sim::Simulation<D>,
    ) -> Result<(), String> {
        let (bound, counts) = self.0.observe(m.t, &m.com, &m.target);
        self.1 += u32::from(counts && bound > 0.0);
        if m.com_error < bound {
            return Err(format!("step {}: CoM {} from the target, allowance {bound}", m.step, m.com_error));
        }
        Ok(())
    }
}

#[test]
fn no_flock_is_nearer_the_target_than_the_allowance() {
    use flocktune::sim::preset::{REALISTIC_SENSING, SMALL_GROUND_ROBOT};
    use flocktune::sim::{Barriers, Integrator};
    use flocktune_shared::RobotModel;
    use flocktune_shared::{scenario::Scenario, Gains, SafetySettings};
    let realistic = SMALL_GROUND_ROBOT;
    // Slower than the target without any filter: the world's limit binds.
    let slow = RobotModel { max_speed: Some(30.0), ..SMALL_GROUND_ROBOT };
    let mut bounded = 0;
    for (scenario, sight, robot) in [
        (Scenario::paper_free(), None, slow),
        (Scenario::paper_free(), Some(7.8), realistic),
        (Scenario::paper_obstacles(), Some(4.68), realistic),
    ] {
        let params = scenario.params.validate().unwrap();
        let gains = Gains::paper(20).unwrap().validate().unwrap();
        let updates = [Integrator::Exact, Integrator::Symplectic { substeps: 10 }, Integrator::Paper];
        for (seed, integrator) in (0..6).zip(updates.iter().cycle()) {
            let spec = RunSpec {
                seed,
                integrator: *integrator,
                robot: robot.validate().unwrap(),
                disturbance: REALISTIC_SENSING,
                safety: sight.map(|_| SafetySettings::DEFAULT),
                barriers: if sight.is_some() { Barriers::Sampled } else { Barriers::default() },
                sight,
                ..RunSpec::new(scenario.clone(), params, gains, 20)
            };
            let reach = Reach::of(&spec);
            assert!(reach.speed() < 49.5, "{reach:?}");
            let mut check = Beaten(Allowance::new(reach), 0);
            match flocktune::run::run_observed(&spec, &mut flocktune::sim::NoRemote, &mut check) {
                Ok(summary) => assert_eq!(summary.diverged_at_step, None),
                Err(flocktune::run::RunError::Observer(e)) => {
                    panic!("{} seed {seed}, {integrator:?}, sight {sight:?}: {e}", scenario.name)
                }
                Err(e) => panic!("{} seed {seed}, {integrator:?}: {e}", scenario.name),
            }
            bounded += check.1;
        }
    }
    // The bound binds on counted steps: the test is not vacuous.
    assert!(bounded > 100, "{bounded}");
}

/// Rule M5: robots that cannot keep up with the moving target are at rest
/// at the end; a flock that tracks it has none, and dead robots are not
/// counted.
#[test]
fn robots_at_rest_are_the_live_ones_left_behind() {
    use flocktune::sim::faults::Faults;
    use flocktune::sim::preset::SMALL_GROUND_ROBOT;
    use flocktune_shared::{scenario::Scenario, Gains, RobotModel};
    let scenario = Scenario::paper_free();
    let params = scenario.params.validate().unwrap();
    let gains = Gains::paper(20).unwrap().validate().unwrap();
    let base = RunSpec::new(scenario, params, gains, 20);
    let rest = |spec: &RunSpec| flocktune::run::run(spec).unwrap().summary.robots_at_rest;
    assert_eq!(rest(&base), 0, "the paper's flock tracks the target");
    // Robots of top speed 1 against a target at 35 and more: all at rest.
    let slow = RobotModel { max_speed: Some(1.0), ..SMALL_GROUND_ROBOT }.validate().unwrap();
    let crawling = RunSpec { robot: slow, ..base.clone() };
    assert_eq!(rest(&crawling), 20);
    // Every robot dead by the end: none counted.
    let dead = RunSpec { faults: Faults { dying: 1.0, ..Faults::NONE }, ..crawling };
    assert_eq!(rest(&dead), 0);
}

/// Rule M5 counts robots held still, not robots of a moving lattice that
/// slow for a moment: with these gains (a main-job blob's) the slowest
/// robot's speed at the last step is below 5 % of the target's, yet every
/// robot travelled with the flock.
#[test]
fn a_robot_slowing_for_a_moment_is_not_at_rest() {
    use flocktune_shared::{scenario::Scenario, Gains};
    let mut scenario = Scenario::paper_free();
    scenario.spawn.apart = true;
    let params = scenario.params.validate().unwrap();
    let gains = Gains::from_array([646.90155, 10.563431, 9.848522, 219.05444, 45.81292, 16.727293])
        .validate()
        .unwrap();
    let spec = RunSpec { seed: 3071021892681612073, ..RunSpec::new(scenario, params, gains, 45) };
    let mut last = Slowest(f64::NAN, f64::NAN);
    let summary = flocktune::run::run_observed(&spec, &mut flocktune::sim::NoRemote, &mut last).unwrap();
    // At the last step one robot is slower than 5 % of the target ...
    assert!(last.0 < flocktune::metrics::recorder::AT_REST_SHARE * last.1, "{} of {}", last.0, last.1);
    // ... but it is not at rest.
    assert_eq!((summary.collisions, summary.robots_at_rest), (0, 0));
}

/// The slowest robot's speed and the target's at the last step seen.
struct Slowest(f64, f64);

impl flocktune::run::Observer for Slowest {
    type Error = std::convert::Infallible;
    fn observe<const D: usize>(
        &mut self,
        _: &flocktune::metrics::StepMetrics,
        sim: &flocktune::sim::Simulation<D>,
    ) -> Result<(), Self::Error> {
        self.0 = sim.velocities().iter().map(|p| p.norm()).fold(f64::INFINITY, f64::min);
        self.1 = sim.target_state().1.norm();
        Ok(())
    }
}
