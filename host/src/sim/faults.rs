//! Robots that fail during a run (`docs/robot-model.md`, rules F1 to F3):
//! a share of the flock dies at random steps, braking to a stop within
//! its acceleration limit and staying there (still broadcasting its state,
//! or silent), and a share runs its controller without the safety filter.
//!
//! Who fails, and when, is drawn from the run's seed alone (a stream apart
//! from the start layout's and the disturbances'), so a trial's faults do
//! not depend on the thread count and `simulate --seed` replays them.

use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt;

/// What fails in a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Faults {
    /// The share of the robots that die, each at a step drawn uniformly
    /// from the run's (rule F1).
    pub dying: f64,
    /// Whether a dead robot stops broadcasting its state (rule F2): its
    /// neighbours no longer sense it.
    pub silent: bool,
    /// The share of the robots that run no safety filter (rule F3).
    pub unfiltered: f64,
}

impl Faults {
    /// Nothing fails.
    pub const NONE: Self = Self { dying: 0.0, silent: false, unfiltered: 0.0 };

    /// Whether anything fails.
    pub fn any(&self) -> bool {
        self.dying > 0.0 || self.unfiltered > 0.0
    }

    /// Checks both shares (each in [0, 1], together at most 1).
    pub fn validate(&self) -> Result<(), FaultsError> {
        let share = |x: f64| x.is_finite() && (0.0..=1.0).contains(&x);
        if !share(self.dying) {
            return Err(FaultsError::Dying);
        }
        if !share(self.unfiltered) {
            return Err(FaultsError::Unfiltered);
        }
        if self.dying + self.unfiltered > 1.0 {
            return Err(FaultsError::MoreThanTheFlock);
        }
        if self.silent && self.dying == 0.0 {
            return Err(FaultsError::SilentWithoutDying);
        }
        Ok(())
    }

    /// Each of `agents` robots' fate over a run of `steps` steps with seed
    /// `seed`: round(dying n) robots die, round(unfiltered n) others run
    /// no filter, chosen without replacement.
    pub fn fates(&self, agents: usize, steps: u32, seed: u64) -> Vec<Fate> {
        let mut fates = vec![Fate::Healthy; agents];
        if !self.any() || agents == 0 {
            return fates;
        }
        // A stream of its own: the seed mixed with a constant of this module.
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4641_554c_5453_2121);
        let count = |share: f64| ((share * agents as f64).round() as usize).min(agents);
        let (dying, unfiltered) = (count(self.dying), count(self.unfiltered));
        let chosen = sample(&mut rng, agents, (dying + unfiltered).min(agents));
        for (k, i) in chosen.iter().enumerate() {
            fates[i] = if k < dying {
                Fate::Dies { step: rng.gen_range(0..steps.max(1)) }
            } else {
                Fate::Unfiltered
            };
        }
        fates
    }
}

impl Default for Faults {
    fn default() -> Self {
        Self::NONE
    }
}

/// What happens to one robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    /// It runs as its firmware does throughout.
    Healthy,
    /// From this step on it brakes to a stop and stays.
    Dies {
        /// The first step it no longer runs its controller.
        step: u32,
    },
    /// It runs its controller without the safety filter.
    Unfiltered,
}

impl Fate {
    /// Whether the robot is dead at step `k`.
    pub const fn dead_at(self, k: u32) -> bool {
        matches!(self, Self::Dies { step } if k >= step)
    }
}

/// How a robot's velocity p and applied acceleration a answer a command
/// u held over one period: z = p + lambda a changes by exactly g u
/// (rule F1). With the exact motion's lag (a' = (u - a) / tau, p' = a),
/// z = p + tau a has z' = u, so lambda = tau and g = dt; under the
/// paper's update (p gains dt a' / 2, a' = (1 - b) a + b u, b the lag's
/// blend) lambda = dt (1 - b) / (2 b), g = dt / 2; under the symplectic
/// one lambda = dt (1 - b) / b, g = dt. Without lag lambda = 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Momentum {
    /// lambda.
    pub lambda: f64,
    /// g.
    pub gain: f64,
}

/// Rule F1: the command of a dead robot with velocity `p` and applied
/// acceleration `a`: -z / g (z = p + lambda a, [`Momentum`]), no longer
/// than `max_accel`. z then falls to 0 in finitely many periods, at the
/// limit, and stays there; with z = 0 and no command the velocity decays
/// to 0 with the lag, without overshoot: the robot comes to rest and stays.
pub fn braking_to_rest<const D: usize>(
    p: &nalgebra::SVector<f64, D>,
    a: &nalgebra::SVector<f64, D>,
    momentum: Momentum,
    max_accel: Option<f64>,
) -> nalgebra::SVector<f64, D> {
    let mut u = -(p + a * momentum.lambda) / momentum.gain;
    if let Some(max) = max_accel {
        let n = u.norm();
        if n > max {
            u *= max / n;
        }
    }
    u
}

/// A [`Faults`] defect.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FaultsError {
    /// The dying share is not a number in [0, 1].
    Dying,
    /// The unfiltered share is not a number in [0, 1].
    Unfiltered,
    /// Together the shares exceed the flock.
    MoreThanTheFlock,
    /// Dead robots are to be silent, and none dies.
    SilentWithoutDying,
}

impl fmt::Display for FaultsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Dying => "the share of dying robots (--dying) must be a number from 0 to 1",
            Self::Unfiltered => {
                "the share of robots without the filter (--unfiltered) must be a number from 0 to 1"
            }
            Self::MoreThanTheFlock => "--dying and --unfiltered together exceed the flock",
            Self::SilentWithoutDying => "--silent makes dead robots silent: it needs --dying",
        })
    }
}

impl std::error::Error for FaultsError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shares_fail_as_many_robots_as_they_say_and_the_seed_decides_which() {
        let faults = Faults { dying: 0.1, silent: false, unfiltered: 0.2 };
        let fates = faults.fates(45, 400, 7);
        let dying = fates.iter().filter(|f| matches!(f, Fate::Dies { .. })).count();
        let unfiltered = fates.iter().filter(|f| **f == Fate::Unfiltered).count();
        assert_eq!((dying, unfiltered), (5, 9));
        assert!(fates.iter().all(|f| !matches!(f, Fate::Dies { step } if *step >= 400)));
        assert_eq!(fates, faults.fates(45, 400, 7));
        assert_ne!(fates, faults.fates(45, 400, 8));
        assert!(Faults::NONE.fates(45, 400, 7).iter().all(|f| *f == Fate::Healthy));
        assert!(Fate::Dies { step: 3 }.dead_at(3) && !Fate::Dies { step: 3 }.dead_at(2));
    }

    #[test]
    fn bad_shares_are_refused() {
        for (dying, unfiltered, e) in [
            (f64::NAN, 0.0, FaultsError::Dying),
            (-0.1, 0.0, FaultsError::Dying),
            (0.0, 1.5, FaultsError::Unfiltered),
            (0.6, 0.6, FaultsError::MoreThanTheFlock),
        ] {
            assert_eq!(Faults { dying, silent: false, unfiltered }.validate(), Err(e));
        }
    }

    #[test]
    fn a_dead_robot_stops_within_its_limit() {
        let p = nalgebra::SVector::<f64, 2>::new(3.0, 4.0);
        let a = nalgebra::SVector::<f64, 2>::zeros();
        let held = Momentum { lambda: 0.0, gain: 0.5 };
        assert_eq!(braking_to_rest(&p, &a, held, None), -p * 2.0);
        let u = braking_to_rest(&p, &a, Momentum { lambda: 0.0, gain: 0.02 }, Some(100.0));
        assert!((u.norm() - 100.0).abs() < 1e-9 && u.dot(&p) < 0.0);
    }
}
