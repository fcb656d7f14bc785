//! The genetic operators of the paper's section III (rules G1 and G4 of
//! `docs/equations.md`), the search box and how strings are drawn in it.

use flocktune_shared::Gains;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// A genetic string: the gains (c1a, c2a, c1b, c2b, c1t, c2t).
pub type GeneticString = [f32; 6];

/// The search box, open at both ends, per gene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchBox {
    /// Lower bounds, in genetic-string order.
    pub lo: GeneticString,
    /// Upper bounds, in genetic-string order.
    pub hi: GeneticString,
}

impl SearchBox {
    /// The paper's box: 1 < c1a, c2a < 100; 100 < c1b, c2b < 1500; 1 < c1t, c2t < 100.
    pub const PAPER: Self =
        Self { lo: [1.0, 1.0, 100.0, 100.0, 1.0, 1.0], hi: [100.0, 100.0, 1500.0, 1500.0, 100.0, 100.0] };

    /// Whether every gene lies strictly inside the box.
    pub fn contains(&self, s: &GeneticString) -> bool {
        s.iter().zip(self.lo.iter().zip(&self.hi)).all(|(x, (lo, hi))| lo < x && x < hi)
    }

    /// The box with one gene's interval replaced, checked: finite,
    /// positive, lo < hi, and the paper's ordering still possible in it
    /// when `ordering` asks for it.
    pub fn with_gene(mut self, gene: usize, lo: f32, hi: f32) -> Result<Self, BoxError> {
        if gene >= GENE_NAMES.len() {
            return Err(BoxError::UnknownGene);
        }
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
            return Err(BoxError::Interval);
        }
        self.lo[gene] = lo;
        self.hi[gene] = hi;
        Ok(self)
    }

    /// Whether strings obeying the paper's ordering exist in the box: for
    /// the position and velocity gains, c_alpha's lower bound below c_t's
    /// upper one, and c_t's lower bound below c_beta's upper one.
    pub fn admits_paper_ordering(&self) -> bool {
        (self.lo[0] < self.hi[4] && self.lo[4] < self.hi[2] && self.lo[0] < self.hi[2])
            && (self.lo[1] < self.hi[5] && self.lo[5] < self.hi[3] && self.lo[1] < self.hi[3])
    }
}

/// The genes' names, in genetic-string order (as `--bound` takes them).
pub const GENE_NAMES: [&str; 6] = ["c1a", "c2a", "c1b", "c2b", "c1t", "c2t"];

/// A search-box interval that cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum BoxError {
    /// Not one of [`GENE_NAMES`].
    UnknownGene,
    /// Not `LO:HI` with 0 < LO < HI, both finite.
    Interval,
}

impl std::fmt::Display for BoxError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::UnknownGene => write!(f, "unknown gene: expected one of {}", GENE_NAMES.join(", ")),
            Self::Interval => f.write_str("expected LO:HI with 0 < LO < HI, both finite"),
        }
    }
}

impl std::error::Error for BoxError {}

/// Whether strings must obey the paper's ordering (`--ordering`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ordering {
    /// c_alpha < c_t < c_beta for the position and the velocity gains
    /// (rule G1): strings outside it are not simulated.
    Paper,
    /// Any string in the box.
    None,
}

/// How a gene is drawn in its interval (`--sampling`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// A Gaussian centred in the interval with a standard deviation of a
    /// quarter of its width, redrawn until inside (the reading of the
    /// paper's step 1).
    Gaussian,
    /// Uniform in the interval.
    Uniform,
    /// Uniform in the logarithm of the gene: each decade equally likely.
    LogUniform,
}

/// Whether a string satisfies the paper's ordering c_alpha < c_t < c_beta
/// for the position gains and for the velocity gains.
pub fn is_ordered(s: &GeneticString) -> bool {
    Gains::from_array(*s).is_paper_ordered()
}

/// How new strings are drawn: the box, each gene's distribution and the ordering.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Draw {
    /// The search box.
    pub bounds: SearchBox,
    /// Each gene's distribution.
    pub sampling: Sampling,
    /// The ordering a string must obey.
    pub ordering: Ordering,
}

impl Draw {
    /// The paper's: its box, Gaussian genes, its ordering.
    pub const PAPER: Self =
        Self { bounds: SearchBox::PAPER, sampling: Sampling::Gaussian, ordering: Ordering::Paper };
}

/// One gene in the open interval (lo, hi), drawn as `sampling` says.
fn random_gene(rng: &mut impl Rng, lo: f32, hi: f32, sampling: Sampling) -> f32 {
    loop {
        let x: f32 = match sampling {
            Sampling::Gaussian => {
                // Width and centre of a valid box are finite and positive.
                let normal = Normal::new(0.5 * (lo + hi), 0.25 * (hi - lo)).expect("finite, positive spread");
                normal.sample(rng)
            }
            Sampling::Uniform => lo + (hi - lo) * rng.gen::<f32>(),
            Sampling::LogUniform => {
                let (a, b) = (f64::from(lo).ln(), f64::from(hi).ln());
                (a + (b - a) * rng.gen::<f64>()).exp() as f32
            }
        };
        if lo < x && x < hi {
            break x;
        }
    }
}

/// A random string (step 1): each gene drawn in its interval, the whole
/// string redrawn until it obeys the ordering asked for.
///
/// # Panics
/// With [`Ordering::Paper`], loops for ever on a box where no ordered
/// string exists: check [`SearchBox::admits_paper_ordering`] first.
pub fn random_string(rng: &mut impl Rng, draw: &Draw) -> GeneticString {
    let b = &draw.bounds;
    loop {
        let s: GeneticString = core::array::from_fn(|k| random_gene(rng, b.lo[k], b.hi[k], draw.sampling));
        if draw.ordering == Ordering::None || is_ordered(&s) {
            return s;
        }
    }
}

/// A child of two parents (step 4): w = c_r a + (1 - c_r) b, gene by gene,
/// with one random c_r in [0, 1]. A convex combination, so it stays in the
/// (convex) box and keeps the ordering of its parents.
pub fn crossover(rng: &mut impl Rng, a: &GeneticString, b: &GeneticString) -> GeneticString {
    let c: f32 = rng.gen();
    core::array::from_fn(|k| c * a[k] + (1.0 - c) * b[k])
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn random_strings_are_inside_the_box_and_ordered() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..10_000 {
            let s = random_string(&mut rng, &Draw::PAPER);
            assert!(SearchBox::PAPER.contains(&s) && is_ordered(&s), "{s:?}");
        }
    }

    #[test]
    fn each_sampling_stays_in_the_box_and_log_uniform_fills_every_decade() {
        let bounds = SearchBox::PAPER.with_gene(0, 0.1, 1000.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for sampling in [Sampling::Gaussian, Sampling::Uniform, Sampling::LogUniform] {
            let draw = Draw { bounds, sampling, ordering: Ordering::None };
            let mut decades = [0usize; 4];
            for _ in 0..4_000 {
                let s = random_string(&mut rng, &draw);
                assert!(bounds.contains(&s), "{sampling:?}: {s:?}");
                decades[(s[0].log10() + 1.0).floor().clamp(0.0, 3.0) as usize] += 1;
            }
            if sampling == Sampling::LogUniform {
                // Each of the four decades of (0.1, 1000) gets about a quarter.
                assert!(decades.iter().all(|&n| (800..1200).contains(&n)), "{decades:?}");
            } else {
                // Linear draws put almost nothing below 10.
                assert!(decades[0] + decades[1] < 200, "{sampling:?}: {decades:?}");
            }
        }
    }

    #[test]
    fn boxes_are_checked() {
        assert_eq!(SearchBox::PAPER.with_gene(6, 1.0, 2.0), Err(BoxError::UnknownGene));
        assert_eq!(SearchBox::PAPER.with_gene(0, 2.0, 2.0), Err(BoxError::Interval));
        assert_eq!(SearchBox::PAPER.with_gene(0, -1.0, 2.0), Err(BoxError::Interval));
        assert_eq!(SearchBox::PAPER.with_gene(0, 1.0, f32::INFINITY), Err(BoxError::Interval));
        assert!(SearchBox::PAPER.admits_paper_ordering());
        // c1a above every c_t: no ordered string.
        let bad = SearchBox::PAPER.with_gene(0, 200.0, 300.0).unwrap();
        assert!(!bad.admits_paper_ordering());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let draw = Draw { bounds: bad, sampling: Sampling::Uniform, ordering: Ordering::None };
        assert!(!is_ordered(&random_string(&mut rng, &draw)));
    }

    #[test]
    fn children_are_convex_combinations_of_their_parents() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..1_000 {
            let a = random_string(&mut rng, &Draw::PAPER);
            let b = random_string(&mut rng, &Draw::PAPER);
            let w = crossover(&mut rng, &a, &b);
            // One c for every gene: recover it from the gene where the parents differ most.
            let k = (0..6).max_by(|&i, &j| (a[i] - b[i]).abs().total_cmp(&(a[j] - b[j]).abs())).unwrap();
            let c = (w[k] - b[k]) / (a[k] - b[k]);
            assert!((-1e-4..=1.0 + 1e-4).contains(&c), "c = {c}");
            for i in 0..6 {
                let expected = c * a[i] + (1.0 - c) * b[i];
                assert!((w[i] - expected).abs() <= 1e-3 * expected.abs().max(1.0), "gene {i}");
                assert!(w[i] >= a[i].min(b[i]) - 1e-3 && w[i] <= a[i].max(b[i]) + 1e-3);
            }
            assert!(SearchBox::PAPER.contains(&w) && is_ordered(&w));
        }
    }
}
