//! Either optimiser behind one interface (`--algorithm`): both keep their
//! state in a [`GaState`], so checkpoints, progress and outputs are shared.

use super::cmaes::Cmaes;
use super::fitness::{Evaluation, Problem};
use super::ga::{Ga, GaConfig, GaError, GaState};
use super::operators::GeneticString;
use serde::{Deserialize, Serialize};

/// Which optimiser tunes the gains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// The paper's genetic algorithm.
    Ga,
    /// CMA-ES with the GA's budget.
    Cmaes,
}

/// The chosen optimiser on one problem.
pub enum Search<'a> {
    /// The paper's GA.
    Ga(Ga<'a>),
    /// CMA-ES.
    Cmaes(Cmaes<'a>),
}

impl<'a> Search<'a> {
    /// The optimiser, after its checks.
    pub fn new(algorithm: Algorithm, config: &'a GaConfig, problem: &'a Problem) -> Result<Self, GaError> {
        Ok(match algorithm {
            Algorithm::Ga => Self::Ga(Ga::new(config, problem)?),
            Algorithm::Cmaes => Self::Cmaes(Cmaes::new(config, problem)?),
        })
    }

    /// The first generation.
    pub fn start(&self, seed: u64) -> Result<GaState, GaError> {
        match self {
            Self::Ga(g) => g.start(seed),
            Self::Cmaes(c) => c.start(seed),
        }
    }

    /// One more generation.
    pub fn step(&self, state: &mut GaState) -> Result<(), GaError> {
        match self {
            Self::Ga(g) => g.step(state),
            Self::Cmaes(c) => c.step(state),
        }
    }

    /// Whether every generation is done.
    pub fn finished(&self, state: &GaState) -> bool {
        match self {
            Self::Ga(g) => g.finished(state),
            Self::Cmaes(c) => c.finished(state),
        }
    }

    /// Checks a saved state before it is resumed.
    pub fn check_state(&self, state: &GaState) -> Result<(), GaError> {
        match self {
            Self::Ga(g) => {
                if state.distribution.is_some() {
                    return Err(GaError::InconsistentState("it holds a CMA-ES distribution"));
                }
                g.check_state(state)
            }
            Self::Cmaes(c) => c.check_state(state),
        }
    }

    /// Evaluates strings outside the search (Table I's row).
    pub fn evaluate(&self, strings: &[GeneticString]) -> Result<Vec<Evaluation>, GaError> {
        let problem = match self {
            Self::Ga(g) => g.problem(),
            Self::Cmaes(c) => c.problem(),
        };
        problem.evaluate(strings)
    }
}
