//! What both optimisers share: their counts and draws ([`SearchConfig`]),
//! their errors, the state a run continues from ([`SearchState`], saved in
//! checkpoints), the ranking by constraint domination (rule O3 of
//! `docs/equations.md`), the generation history and the seed streams.

use super::distribution::Distribution;
use super::fitness::{Constraints, Evaluation, EvaluationError, Problem, Rejections};
use super::operators::{Draw, GeneticString, Ordering};
use crate::limits::{MAX_DRAWS, MAX_GENERATIONS, MAX_LAYOUTS, MAX_POPULATION};
use crate::sim::SpecError;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The smallest population: CMA-ES recombines the best half of at least
/// two samples, the GA mates at least one pair and draws one new string.
pub const MIN_POPULATION: usize = 3;

/// The counts and draws a search runs with, the GA's or CMA-ES's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchConfig {
    /// M: strings per generation (CMA-ES's lambda samples).
    pub population: usize,
    /// G: generations after the initial one.
    pub generations: u32,
    /// Most draws for one slot before the run gives up (with [`Constraints::Reject`]).
    pub max_draws: usize,
    /// How new strings are drawn: the search box and the genes' distribution.
    pub draw: Draw,
    /// How strings that break a constraint are treated.
    pub constraints: Constraints,
}

impl SearchConfig {
    /// Checks the counts: M, G and the draws within their bounds.
    pub fn check(&self) -> Result<(), SearchError> {
        let m = self.population;
        if m > MAX_POPULATION {
            return Err(SearchError::PopulationTooLarge(m));
        }
        if m < MIN_POPULATION {
            return Err(SearchError::PopulationTooSmall(m));
        }
        if self.generations > MAX_GENERATIONS {
            return Err(SearchError::TooManyGenerations(self.generations));
        }
        if !(1..=MAX_DRAWS).contains(&self.max_draws) {
            return Err(SearchError::Draws(self.max_draws));
        }
        Ok(())
    }

    /// Checks that `problem` can be searched with these counts and draws:
    /// its layouts, its flock, its runs, no start layout in contact where
    /// contacts count, and strings of its ordering in the box.
    pub fn check_problem(&self, problem: &Problem) -> Result<(), SearchError> {
        self.check()?;
        match problem.layout_seeds.len() {
            0 => return Err(SearchError::NoLayouts),
            s if s > MAX_LAYOUTS => return Err(SearchError::TooManyLayouts(s)),
            _ => {}
        }
        if problem.ordering == Ordering::Paper && !self.draw.bounds.admits_paper_ordering() {
            return Err(SearchError::NoOrderedString);
        }
        if problem.template.agents < 2 {
            return Err(SearchError::FlockTooSmall);
        }
        for t in problem.templates() {
            t.check().map_err(SearchError::Spec)?;
        }
        if problem.require_safe || self.constraints == Constraints::Rank {
            for t in problem.templates() {
                self.check_starts(problem, t)?;
            }
        }
        Ok(())
    }

    /// No start layout of `problem` on `t`'s scenario in contact.
    fn check_starts(&self, problem: &Problem, t: &crate::sim::RunSpec) -> Result<(), SearchError> {
        let contact = 2.0 * t.robot_radius();
        for (layout, &seed) in problem.layout_seeds.iter().enumerate() {
            let Some(rows) = crate::sim::layout::start_layout(&t.scenario, t.agents, seed, contact / 2.0)
            else {
                // The run's own check names the crowding.
                continue;
            };
            let pairs = crate::sim::layout::pairs_closer_than(&rows, contact);
            if pairs > 0 {
                return Err(SearchError::LayoutInContact {
                    scenario: t.scenario.name.to_string(),
                    layout,
                    pairs,
                });
            }
        }
        Ok(())
    }
}

impl Default for SearchConfig {
    /// The paper's M = 15, G = 15, in the paper's box, rejecting.
    fn default() -> Self {
        Self {
            population: 15,
            generations: 15,
            max_draws: 100,
            draw: Draw::PAPER,
            constraints: Constraints::Reject,
        }
    }
}

/// A search's configuration or run that cannot go on.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SearchError {
    /// The GA's K must be even, at least 2, and below M.
    Keep {
        /// M.
        population: usize,
        /// K.
        keep: usize,
    },
    /// M is below [`MIN_POPULATION`].
    PopulationTooSmall(usize),
    /// M exceeds [`MAX_POPULATION`].
    PopulationTooLarge(usize),
    /// G exceeds [`MAX_GENERATIONS`].
    TooManyGenerations(u32),
    /// `max_draws` is 0 or exceeds [`MAX_DRAWS`].
    Draws(usize),
    /// The paper's ordering is asked for but no string in the box obeys it.
    NoOrderedString,
    /// CMA-ES ranks every sample: it cannot replace rejected ones.
    CmaesRejects,
    /// No layouts to evaluate on.
    NoLayouts,
    /// More layouts than [`MAX_LAYOUTS`].
    TooManyLayouts(usize),
    /// A flock of one robot has no pairs, so the formation condition
    /// (Tcf <= Theta3) can never hold and no string can be accepted.
    FlockTooSmall,
    /// With safety required, robots of a start layout are already in
    /// contact, so no string can be accepted on it.
    LayoutInContact {
        /// The scenario whose start it is.
        scenario: String,
        /// The layout (0-based).
        layout: usize,
        /// Pairs closer than twice the robot radius.
        pairs: usize,
    },
    /// A run could not start.
    Spec(SpecError),
    /// Another process of an MPI job failed, or the exchange with it did.
    Cluster(crate::cluster::ClusterError),
    /// A saved state (a checkpoint) does not fit this configuration.
    InconsistentState(&'static str),
    /// A slot drew `draws` strings and none was accepted.
    TooManyRejections {
        /// Draws made for the slot.
        draws: usize,
        /// Rejections so far, by reason.
        rejections: Rejections,
    },
}

impl From<EvaluationError> for SearchError {
    fn from(e: EvaluationError) -> Self {
        match e {
            EvaluationError::Spec(e) => Self::Spec(e),
            EvaluationError::Cluster(e) => Self::Cluster(e),
        }
    }
}

impl fmt::Display for SearchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Keep { population, keep } => write!(
                f,
                "--keep must be even, at least 2 and below --population (got population {population}, keep {keep})"
            ),
            Self::PopulationTooSmall(m) => write!(f, "--population {m}: at least {MIN_POPULATION}"),
            Self::PopulationTooLarge(m) => write!(f, "--population {m}: at most {MAX_POPULATION}"),
            Self::TooManyGenerations(g) => write!(f, "--generations {g}: at most {MAX_GENERATIONS}"),
            Self::Draws(d) => write!(f, "--max-draws {d}: between 1 and {MAX_DRAWS}"),
            Self::CmaesRejects => f.write_str(
                "CMA-ES ranks every sample and cannot redraw rejected ones: use --constraints rank with it",
            ),
            Self::NoOrderedString => f.write_str(
                "no string in the search box obeys the paper's ordering c_alpha < c_t < c_beta: \
                 widen the box with --bound, or pass --ordering none",
            ),
            Self::NoLayouts => f.write_str("--layouts must be at least 1"),
            Self::TooManyLayouts(s) => write!(f, "--layouts {s}: at most {MAX_LAYOUTS}"),
            Self::FlockTooSmall => f.write_str(
                "a flock of 1 robot has no pairs, so the formation condition Tcf <= Theta3 can never hold \
                 and no string can be accepted; tune flocks of at least 2 robots",
            ),
            Self::LayoutInContact { scenario, layout, pairs } => write!(
                f,
                "start layout {layout} on `{scenario}` has {pairs} {} of robots already in contact (closer than twice the \
                 robot radius), so no string can be safe on it; use another --seed, a smaller --robot-radius, \
                 or drop --require-safe",
                if *pairs == 1 { "pair" } else { "pairs" }
            ),
            Self::Spec(e) => e.fmt(f),
            Self::Cluster(e) => e.fmt(f),
            Self::InconsistentState(why) => write!(f, "the saved state does not fit these settings: {why}"),
            Self::TooManyRejections { draws, rejections } => write!(
                f,
                "{draws} strings in a row were rejected (so far: {} not converged, {} diverged, {} collided, \
                 {} touched an obstacle, {} invalid); {}",
                rejections.not_converged,
                rejections.diverged,
                rejections.collision,
                rejections.obstacle,
                rejections.invalid_gains,
                advice(rejections)
            ),
        }
    }
}

impl std::error::Error for SearchError {}

/// What could help, given why strings were rejected.
fn advice(r: &Rejections) -> &'static str {
    let most = [r.not_converged, r.diverged, r.collision + r.obstacle].into_iter().max().unwrap_or(0);
    if most == r.collision + r.obstacle && most > 0 {
        "most runs were unsafe: rank strings by their violation instead (--constraints rank), \
         or run the safety filter (--safety-filter)"
    } else if most == r.diverged && most > 0 {
        "most runs diverged: try a smaller --dt or the symplectic integrator"
    } else {
        "most runs did not converge: loosen --theta1/2/3, or give more --steps"
    }
}

/// A string with its evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// The gains (c1a, c2a, c1b, c2b, c1t, c2t).
    pub string: GeneticString,
    /// Its fitness.
    pub eval: Evaluation,
}

/// One row of the generation history (the paper's Fig. 2(a)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenerationRecord {
    /// Generation (0: the initial population).
    pub generation: u32,
    /// Best objective among the population's feasible strings (NaN: none is feasible).
    pub best: f64,
    /// Mean objective of the population's feasible strings (NaN: none).
    pub mean: f64,
    /// Worst objective among the population's feasible strings (NaN: none).
    pub worst: f64,
    /// The best string's worst F over the layouts.
    pub best_worst_layout: f64,
    /// Feasible strings in the population.
    pub feasible: usize,
    /// The smallest violation in the population (0 once a string is feasible).
    pub least_violation: f64,
    /// Strings simulated so far (each on every layout).
    pub evaluations: u64,
    /// Rejections so far.
    pub rejections: Rejections,
}

/// Everything needed to continue a run: saved in checkpoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchState {
    /// Generations completed (0 after the initial population).
    pub generation: u32,
    /// The population, best first.
    pub population: Vec<Candidate>,
    /// The random generator, exactly where it stopped.
    pub rng: ChaCha8Rng,
    /// One row per generation so far.
    pub history: Vec<GenerationRecord>,
    /// Strings simulated so far.
    pub evaluations: u64,
    /// Rejections so far.
    pub rejections: Rejections,
    /// CMA-ES's search distribution (none for the GA).
    pub distribution: Option<Distribution>,
}

impl SearchState {
    /// The state before the first generation: nothing simulated, the
    /// generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            generation: 0,
            population: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            history: Vec::new(),
            evaluations: 0,
            rejections: Rejections::default(),
            distribution: None,
        }
    }
}

/// Constraint-domination ranking (rule O3): feasible strings first, by
/// objective, then worst F; infeasible ones after them, by violation, then
/// objective; ties broken by the string itself (a total order). Under
/// [`Constraints::Reject`] every ranked string is feasible, so this is the
/// paper's ranking by F.
pub fn rank(candidates: &mut [Candidate]) {
    candidates.sort_by(compare);
}

/// The order [`rank`] sorts by: whether `a` ranks before `b`.
pub fn compare(a: &Candidate, b: &Candidate) -> core::cmp::Ordering {
    let (x, y) = (&a.eval, &b.eval);
    (!x.feasible())
        .cmp(&!y.feasible())
        .then(x.violation.total_cmp(&y.violation))
        .then(x.score.total_cmp(&y.score))
        .then(x.worst.total_cmp(&y.worst))
        .then_with(|| {
            a.string
                .iter()
                .zip(&b.string)
                .map(|(x, y)| x.total_cmp(y))
                .find(|o| o.is_ne())
                .unwrap_or(core::cmp::Ordering::Equal)
        })
}

impl SearchState {
    /// The checks of a saved state that hold for either optimiser: at a
    /// generation within G with one history row per generation, strings
    /// simulated counted consistently, every string a finite gain set in
    /// the search box (as `--bound` would admit it), every evaluation a
    /// number or a ranked violation, the population ranked.
    pub fn check_common(&self, config: &SearchConfig) -> Result<(), SearchError> {
        let bad = SearchError::InconsistentState;
        if self.generation > config.generations {
            return Err(bad("it is at a generation beyond --generations"));
        }
        if self.history.len() != self.generation as usize + 1 {
            return Err(bad("its history does not have one row per generation"));
        }
        if self.history.iter().enumerate().any(|(g, h)| h.generation as usize != g) {
            return Err(bad("its history's generations are not 0, 1, 2, ..."));
        }
        let counts: Vec<u64> = self.history.iter().map(|h| h.evaluations).collect();
        if counts.windows(2).any(|w| w[0] > w[1])
            || counts.last() != Some(&self.evaluations)
            || self.evaluations < self.population.len() as u64
        {
            return Err(bad("its count of strings simulated does not add up"));
        }
        let b = &config.draw.bounds;
        let in_box = |s: &GeneticString| {
            s.iter().zip(b.lo.iter().zip(&b.hi)).all(|(x, (lo, hi))| x.is_finite() && lo <= x && x <= hi)
        };
        if self.population.iter().any(|c| !in_box(&c.string)) {
            return Err(bad("its population holds a string outside the search box"));
        }
        let reject = config.constraints == Constraints::Reject;
        if self.population.iter().any(|c| {
            let e = &c.eval;
            (reject && !e.feasible())
                || (e.feasible() && !(e.score.is_finite() && e.score >= 0.0 && e.violation == 0.0))
                || e.violation.is_nan()
                || e.violation < 0.0
                || e.score.is_nan()
        }) {
            return Err(bad("its population holds a rejected, negative or non-finite string"));
        }
        let mut ranked = self.population.clone();
        rank(&mut ranked);
        if ranked != self.population {
            return Err(bad("its population is not ranked"));
        }
        Ok(())
    }
}

impl GenerationRecord {
    /// The row for a ranked population (best first).
    pub fn of(state: &SearchState) -> Self {
        let p = &state.population;
        let scores: Vec<f64> = p.iter().filter(|c| c.eval.feasible()).map(|c| c.eval.score).collect();
        let (best, mean, worst) = match (scores.first(), scores.last()) {
            (Some(&b), Some(&w)) => (b, scores.iter().sum::<f64>() / scores.len() as f64, w),
            _ => (f64::NAN, f64::NAN, f64::NAN),
        };
        Self {
            generation: state.generation,
            best,
            mean,
            worst,
            best_worst_layout: p.first().map_or(f64::NAN, |c| c.eval.worst),
            feasible: scores.len(),
            least_violation: p.first().map_or(f64::NAN, |c| c.eval.violation),
            evaluations: state.evaluations,
            rejections: state.rejections,
        }
    }
}

/// A seed for flock size `agents` and stream `stream`, derived from the run's seed (SplitMix64).
pub fn derive_seed(seed: u64, agents: usize, stream: u64) -> u64 {
    let mut z = seed
        ^ (agents as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ stream.wrapping_mul(0xd1b5_4a32_d192_ed03);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
