//! A HIL run beside the all-native run of the same spec, stepped in
//! lockstep so that neither run's trajectory has to be kept, and the
//! report `hil --json` prints and `hil.json` holds.

use super::remote::{HilRemote, HilStats};
use crate::metrics::Summary;
use crate::run::{Observer, Run, RunError};
use crate::sim::{NoRemote, RunSpec, Simulation};
use serde::Serialize;

/// How a HIL run compares with the native one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// Every position and velocity equal bit for bit, at every step, and
    /// both runs as long.
    pub identical: bool,
    /// The largest position difference at any step.
    pub max_abs_difference: f64,
}

impl Comparison {
    fn add<const D: usize>(&mut self, a: &Simulation<D>, b: &Simulation<D>) {
        let same = |x: &f64, y: &f64| x.to_bits() == y.to_bits();
        for (qa, qb) in a.positions().iter().zip(b.positions()) {
            self.identical &= qa.iter().zip(qb.iter()).all(|(x, y)| same(x, y));
            for (x, y) in qa.iter().zip(qb.iter()) {
                self.max_abs_difference = self.max_abs_difference.max((x - y).abs());
            }
        }
        for (pa, pb) in a.velocities().iter().zip(b.velocities()) {
            self.identical &= pa.iter().zip(pb.iter()).all(|(x, y)| same(x, y));
        }
    }
}

/// The native run's and the HIL run's summaries and their comparison.
pub struct Outcome {
    /// The all-native run.
    pub native: Summary,
    /// The run with robots on `remote`.
    pub hil: Summary,
    /// How they compare.
    pub comparison: Comparison,
}

/// Runs `spec` natively and with `remote`'s robots side by side, showing
/// the HIL run's steps to `observer`.
pub fn compare_with_native<O: Observer>(
    spec: &RunSpec,
    remote: &mut HilRemote,
    observer: &mut O,
) -> Result<Outcome, RunError<O::Error>> {
    // Robots on their own firmware cannot be made to die or drop their filter.
    if spec.faults.any() {
        return Err(RunError::Spec(crate::sim::SpecError::FaultsOfRemoteRobots));
    }
    match spec.scenario.dimension {
        2 => compare_in::<2, O>(spec, remote, observer),
        _ => compare_in::<3, O>(spec, remote, observer),
    }
}

fn compare_in<const D: usize, O: Observer>(
    spec: &RunSpec,
    remote: &mut HilRemote,
    observer: &mut O,
) -> Result<Outcome, RunError<O::Error>> {
    let mut native = Run::<D>::start(spec)?;
    let mut hil = Run::<D>::start(spec)?;
    let mut comparison = Comparison { identical: true, max_abs_difference: 0.0 };
    comparison.add(native.simulation(), hil.simulation());
    if let Some(m) = hil.last() {
        observer.observe(m, hil.simulation()).map_err(RunError::Observer)?;
    }
    loop {
        let native_went = native.advance(&mut NoRemote).is_some();
        let hil_went = hil.advance(remote).is_some();
        if hil_went {
            if let Some(m) = hil.last() {
                observer.observe(m, hil.simulation()).map_err(RunError::Observer)?;
            }
        }
        match (native_went, hil_went) {
            (true, true) => comparison.add(native.simulation(), hil.simulation()),
            (false, false) => break,
            _ => comparison.identical = false,
        }
    }
    Ok(Outcome { native: native.finish(), hil: hil.finish(), comparison })
}

/// What `hil --json` prints and `hil.json` holds.
#[derive(Clone, Debug, Serialize)]
pub struct HilReport<'a> {
    /// Every state equal to the all-native run's, bit for bit.
    pub identical_to_native: bool,
    /// The largest position difference from the native run.
    pub max_abs_difference: f64,
    /// Robots on firmware images (robots 0..K).
    pub mcu_robots: usize,
    /// Flock size.
    pub agents: usize,
    /// Iterations.
    pub steps: u32,
    /// Whether every robot, on QEMU or native, ran the safety filter.
    pub safety_filter: bool,
    /// The gains every robot ran.
    pub gains: flocktune_shared::Gains,
    /// Whether they are the gains in the image the QEMU robots booted
    /// (else the run's own, which a copy of the image was flashed with).
    pub gains_from_image: bool,
    /// The link's counters.
    #[serde(flatten)]
    pub stats: &'a HilStats,
    /// F of the native run.
    pub cost_f_native: f64,
    /// F of the HIL run.
    pub cost_f_hil: f64,
}

impl<'a> HilReport<'a> {
    /// The report of a finished comparison of `spec` (whose gains are the
    /// image's if `gains_from_image`).
    pub fn new(
        outcome: &Outcome,
        remote: &'a HilRemote,
        mcu_robots: usize,
        spec: &crate::sim::RunSpec,
        gains_from_image: bool,
    ) -> Self {
        Self {
            identical_to_native: outcome.comparison.identical,
            max_abs_difference: outcome.comparison.max_abs_difference,
            mcu_robots,
            agents: outcome.hil.agents,
            steps: outcome.hil.steps,
            safety_filter: spec.safety.is_some(),
            gains: *spec.gains.get(),
            gains_from_image,
            stats: &remote.stats,
            cost_f_native: outcome.native.cost_f,
            cost_f_hil: outcome.hil.cost_f,
        }
    }
}
