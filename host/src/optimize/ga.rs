//! The paper's genetic algorithm (section III; rules G1-G6 of
//! `docs/equations.md`), reproducible and parallel.
//!
//! Reading of the paper's counts (M = 15 strings, K = 10 kept, B = 5 new),
//! after Zohdi (2003): rank the M strings; the top K mate in neighbouring
//! pairs (1-2, 3-4, ...), two children per pair, so K children; parents and
//! children are ranked together and the best K kept; B = M - K new random
//! strings join them. Every generation thus has M strings, and the best
//! string so far is never lost, so the best fitness never rises.
//!
//! Every string (initial, child or new) is simulated on every layout and
//! accepted only if it converges by the paper's three thresholds on each
//! (and, with safety required, touches nothing). With the paper's
//! [`Constraints::Reject`], a rejected string is replaced by a new random
//! one, at most `max_draws` times per slot; with [`Constraints::Rank`]
//! every string keeps its slot and constraint-domination ranking (rule O3
//! of `docs/equations.md`) puts it below every feasible one. Feasible
//! strings are ranked by the objective over the layouts (rule O1).
//!
//! All random draws come, in a fixed order, from one ChaCha8 generator
//! seeded from the run's seed and flock size, on the calling thread;
//! simulations run in parallel (rayon) but each is single-threaded and
//! their results are gathered in order, so the result is bit-identical for
//! any thread count.

use super::fitness::{Constraints, Evaluation, Problem, Rejections};
use super::operators::{crossover, random_string, Draw, GeneticString, Ordering};
use crate::limits::{MAX_DRAWS, MAX_GENERATIONS, MAX_LAYOUTS, MAX_POPULATION};
use crate::sim::SpecError;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The GA's constants.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaConfig {
    /// M: strings per generation.
    pub population: usize,
    /// K: parents kept (and mated) each generation; even. B = M - K.
    pub keep: usize,
    /// G: generations after the initial one.
    pub generations: u32,
    /// Most draws for one slot before the run gives up (with [`Constraints::Reject`]).
    pub max_draws: usize,
    /// How new strings are drawn: the search box, the genes' distribution, the ordering.
    pub draw: Draw,
    /// How strings that break a constraint are treated.
    pub constraints: Constraints,
}

impl GaConfig {
    /// Checks the counts: K even, at least 2 and below M; M, G and the draws within their bounds.
    pub fn check(&self) -> Result<(), GaError> {
        let (m, k) = (self.population, self.keep);
        if m > MAX_POPULATION {
            return Err(GaError::PopulationTooLarge(m));
        }
        if k < 2 || k % 2 != 0 || k >= m {
            return Err(GaError::Counts { population: m, keep: k });
        }
        if self.generations > MAX_GENERATIONS {
            return Err(GaError::TooManyGenerations(self.generations));
        }
        if !(1..=MAX_DRAWS).contains(&self.max_draws) {
            return Err(GaError::Draws(self.max_draws));
        }
        if self.draw.ordering == Ordering::Paper && !self.draw.bounds.admits_paper_ordering() {
            return Err(GaError::NoOrderedString);
        }
        Ok(())
    }
}

impl Default for GaConfig {
    /// The paper's M = 15, K = 10 (so B = 5), G = 15, in the paper's box.
    fn default() -> Self {
        Self {
            population: 15,
            keep: 10,
            generations: 15,
            max_draws: 100,
            draw: Draw::PAPER,
            constraints: Constraints::Reject,
        }
    }
}

/// A GA configuration or run that cannot go on.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum GaError {
    /// K must be even, at least 2, and below M.
    Counts {
        /// M.
        population: usize,
        /// K.
        keep: usize,
    },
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

impl fmt::Display for GaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Counts { population, keep } => write!(
                f,
                "--keep must be even, at least 2 and below --population (got population {population}, keep {keep})"
            ),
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
            Self::LayoutInContact { layout, pairs } => write!(
                f,
                "start layout {layout} has {pairs} {} of robots already in contact (closer than twice the \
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

impl std::error::Error for GaError {}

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
pub struct GaState {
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
    pub distribution: Option<super::cmaes::Distribution>,
}

impl GaState {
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

/// Step 4: neighbouring pairs in rank order (1-2, 3-4, ...) each give two
/// children, each a convex combination with its own random c_r.
pub fn mate(rng: &mut ChaCha8Rng, parents: &[Candidate]) -> Vec<GeneticString> {
    parents
        .chunks_exact(2)
        .flat_map(|pair| [0, 1].map(|_| crossover(rng, &pair[0].string, &pair[1].string)))
        .collect()
}

/// Step 5: the best `parents.len()` of parents and children survive, the
/// new strings join them; the result is ranked, best first.
pub fn select(parents: &[Candidate], children: &[Candidate], new: &[Candidate]) -> Vec<Candidate> {
    let mut pool: Vec<Candidate> = parents.iter().chain(children).copied().collect();
    rank(&mut pool);
    pool.truncate(parents.len());
    pool.extend_from_slice(new);
    rank(&mut pool);
    pool
}

/// The GA on one problem.
pub struct Ga<'a> {
    config: &'a GaConfig,
    problem: &'a Problem,
}

impl<'a> Ga<'a> {
    /// A GA, after checking its counts.
    pub fn new(config: &'a GaConfig, problem: &'a Problem) -> Result<Self, GaError> {
        config.check()?;
        match problem.layout_seeds.len() {
            0 => return Err(GaError::NoLayouts),
            s if s > MAX_LAYOUTS => return Err(GaError::TooManyLayouts(s)),
            _ => {}
        }
        if problem.template.agents < 2 {
            return Err(GaError::FlockTooSmall);
        }
        problem.template.check().map_err(GaError::Spec)?;
        if problem.require_safe || config.constraints == Constraints::Rank {
            let contact = 2.0 * problem.template.robot_radius();
            let t = &problem.template;
            for (layout, &seed) in problem.layout_seeds.iter().enumerate() {
                let Some(rows) = crate::sim::layout::start_layout(&t.scenario, t.agents, seed, contact / 2.0)
                else {
                    // The run's own check names the crowding.
                    continue;
                };
                let pairs = crate::sim::layout::pairs_closer_than(&rows, contact);
                if pairs > 0 {
                    return Err(GaError::LayoutInContact { layout, pairs });
                }
            }
        }
        Ok(Self { config, problem })
    }

    /// Checks a saved state against this configuration before it is used:
    /// M strings, ranked, accepted (with [`Constraints::Reject`]), finite
    /// or ranked by a violation, at a generation within G, with one history
    /// row per generation.
    pub fn check_state(&self, state: &GaState) -> Result<(), GaError> {
        let bad = GaError::InconsistentState;
        if state.population.len() != self.config.population {
            return Err(bad("its population does not have --population strings"));
        }
        if state.generation > self.config.generations {
            return Err(bad("it is at a generation beyond --generations"));
        }
        if state.history.len() != state.generation as usize + 1 {
            return Err(bad("its history does not have one row per generation"));
        }
        let reject = self.config.constraints == Constraints::Reject;
        if state.population.iter().any(|c| {
            let e = &c.eval;
            (reject && !e.feasible())
                || (e.feasible() && !(e.score.is_finite() && e.violation == 0.0))
                || e.violation.is_nan()
                || e.score.is_nan()
        }) {
            return Err(bad("its population holds a rejected or non-finite string"));
        }
        let mut ranked = state.population.clone();
        rank(&mut ranked);
        if ranked != state.population {
            return Err(bad("its population is not ranked"));
        }
        Ok(())
    }

    /// Simulates every string on every layout, in parallel, results in order.
    pub fn evaluate(&self, strings: &[GeneticString]) -> Result<Vec<Evaluation>, GaError> {
        self.problem.evaluate(strings)
    }

    /// Evaluates `strings`; with [`Constraints::Reject`], replaces each
    /// rejected one by a new random string (drawn in slot order) until
    /// every slot holds an accepted one.
    fn fill(&self, state: &mut GaState, mut strings: Vec<GeneticString>) -> Result<Vec<Candidate>, GaError> {
        let mut done: Vec<Option<Candidate>> = vec![None; strings.len()];
        let mut pending: Vec<usize> = (0..strings.len()).collect();
        let mut draws = vec![1usize; strings.len()];
        while !pending.is_empty() {
            let batch: Vec<GeneticString> = pending.iter().map(|&i| strings[i]).collect();
            let evals = self.evaluate(&batch)?;
            state.evaluations += batch.len() as u64;
            let mut still = Vec::new();
            for (&slot, eval) in pending.iter().zip(evals) {
                if eval.feasible() || self.config.constraints == Constraints::Rank {
                    state.rejections.count(eval.verdict);
                    done[slot] = Some(Candidate { string: strings[slot], eval });
                } else {
                    state.rejections.count(eval.verdict);
                    if draws[slot] >= self.config.max_draws {
                        return Err(GaError::TooManyRejections {
                            draws: draws[slot],
                            rejections: state.rejections,
                        });
                    }
                    draws[slot] += 1;
                    strings[slot] = random_string(&mut state.rng, &self.config.draw);
                    still.push(slot);
                }
            }
            pending = still;
        }
        Ok(done.into_iter().flatten().collect())
    }

    fn record(state: &mut GaState) {
        state.history.push(GenerationRecord::of(state));
    }

    /// Generation 0: M random strings, evaluated and ranked.
    pub fn start(&self, seed: u64) -> Result<GaState, GaError> {
        let mut state = GaState::new(seed);
        let strings =
            (0..self.config.population).map(|_| random_string(&mut state.rng, &self.config.draw)).collect();
        state.population = self.fill(&mut state, strings)?;
        rank(&mut state.population);
        Self::record(&mut state);
        Ok(state)
    }

    /// One generation: mate the top K in pairs, keep the best K of parents
    /// and children, add M - K new random strings.
    pub fn step(&self, state: &mut GaState) -> Result<(), GaError> {
        let k = self.config.keep;
        let parents: Vec<Candidate> = state.population[..k].to_vec();
        let mut strings = mate(&mut state.rng, &parents);
        for _ in k..self.config.population {
            strings.push(random_string(&mut state.rng, &self.config.draw));
        }
        let evaluated = self.fill(state, strings)?;
        let (children, new) = evaluated.split_at(k);
        state.population = select(&parents, children, new);
        state.generation += 1;
        Self::record(state);
        Ok(())
    }

    /// Whether all G generations are done.
    pub fn finished(&self, state: &GaState) -> bool {
        state.generation >= self.config.generations
    }

    /// The problem it tunes.
    pub fn problem(&self) -> &'a Problem {
        self.problem
    }
}

impl GenerationRecord {
    /// The row for a ranked population (best first).
    pub fn of(state: &GaState) -> Self {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimize::fitness::Verdict;
    use crate::optimize::operators::is_ordered;

    fn candidate(mean: f64, tag: f32) -> Candidate {
        Candidate {
            string: [tag, 2.0, 500.0, 500.0, tag + 1.0, 3.0],
            eval: Evaluation { score: mean, mean, worst: mean, violation: 0.0, verdict: Verdict::Accepted },
        }
    }

    #[test]
    fn the_best_k_of_parents_and_children_survive_and_new_strings_join() {
        let parents: Vec<_> =
            [0.2, 0.3, 0.5, 0.9].iter().enumerate().map(|(i, &f)| candidate(f, i as f32)).collect();
        let children: Vec<_> =
            [0.25, 0.95, 0.1, 0.6].iter().enumerate().map(|(i, &f)| candidate(f, 10.0 + i as f32)).collect();
        let new = [candidate(0.99, 20.0), candidate(0.05, 21.0)];
        let next = select(&parents, &children, &new);
        let means: Vec<f64> = next.iter().map(|c| c.eval.mean).collect();
        // Best four of {0.2, 0.3, 0.5, 0.9, 0.25, 0.95, 0.1, 0.6} are 0.1, 0.2, 0.25, 0.3; then the new ones.
        assert_eq!(means, [0.05, 0.1, 0.2, 0.25, 0.3, 0.99]);
    }

    fn scored(score: f64, violation: f64, verdict: Verdict, tag: f32) -> Candidate {
        let mut c = candidate(score, tag);
        c.eval.violation = violation;
        c.eval.verdict = verdict;
        c
    }

    #[test]
    fn constraint_domination_ranks_feasible_first_then_by_violation() {
        let mut pool = vec![
            scored(0.05, 0.3, Verdict::Collision, 1.0),
            scored(0.90, 0.0, Verdict::Accepted, 2.0),
            scored(0.01, 2.0, Verdict::NotConverged, 3.0),
            scored(0.20, 0.0, Verdict::Accepted, 4.0),
            scored(f64::INFINITY, f64::INFINITY, Verdict::Diverged, 5.0),
            scored(0.50, 0.3, Verdict::Obstacle, 6.0),
            scored(f64::INFINITY, 1.0, Verdict::InvalidGains, 7.0),
        ];
        rank(&mut pool);
        let order: Vec<f32> = pool.iter().map(|c| c.string[0]).collect();
        // Feasible by F (0.20, 0.90), even against an infeasible string with a
        // far lower F; then infeasible ones by violation (0.3 twice, tie broken
        // by F; 1.0; 2.0; the diverged one last).
        assert_eq!(order, [4.0, 2.0, 1.0, 6.0, 7.0, 3.0, 5.0]);
    }

    #[test]
    fn a_string_with_zero_violation_that_was_rejected_is_still_infeasible() {
        // A run can miss a threshold by less than rounding shows in its violation.
        let mut pool =
            vec![scored(0.1, 0.0, Verdict::NotConverged, 1.0), scored(0.9, 0.0, Verdict::Accepted, 2.0)];
        rank(&mut pool);
        assert_eq!(pool[0].string[0], 2.0);
    }

    #[test]
    fn neighbouring_pairs_mate_two_children_each() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let parents: Vec<_> = (0..4)
            .map(|i| {
                let mut c = candidate(0.1 * f64::from(i), 0.0);
                c.string = random_string(&mut rng, &Draw::PAPER);
                c
            })
            .collect();
        let children = mate(&mut rng, &parents);
        assert_eq!(children.len(), 4);
        for (k, child) in children.iter().enumerate() {
            let (a, b) = (&parents[2 * (k / 2)].string, &parents[2 * (k / 2) + 1].string);
            for i in 0..6 {
                assert!(child[i] >= a[i].min(b[i]) - 1e-3 && child[i] <= a[i].max(b[i]) + 1e-3);
            }
            assert!(is_ordered(child));
        }
        assert_ne!(children[0], children[1], "each child has its own c_r");
    }
}
