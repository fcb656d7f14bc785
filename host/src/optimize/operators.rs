//! The genetic operators of the paper's section III (rules G1 and G4 of `docs/equations.md`).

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
}

/// Whether a string satisfies the paper's ordering c_alpha < c_t < c_beta
/// for the position gains and for the velocity gains.
pub fn is_ordered(s: &GeneticString) -> bool {
    Gains::from_array(*s).is_paper_ordered()
}

/// A random string (step 1): each gene from a Gaussian centred in its
/// interval with a standard deviation of a quarter of its width, redrawn
/// until inside the box; the whole string redrawn until ordered.
pub fn random_string(rng: &mut impl Rng, bounds: &SearchBox) -> GeneticString {
    loop {
        let s: GeneticString = core::array::from_fn(|k| {
            let (lo, hi) = (bounds.lo[k], bounds.hi[k]);
            // Width and centre of a valid box are finite and positive.
            let normal = Normal::new(0.5 * (lo + hi), 0.25 * (hi - lo)).expect("finite, positive spread");
            loop {
                let x: f32 = normal.sample(rng);
                if lo < x && x < hi {
                    break x;
                }
            }
        });
        if is_ordered(&s) {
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
            let s = random_string(&mut rng, &SearchBox::PAPER);
            assert!(SearchBox::PAPER.contains(&s) && is_ordered(&s), "{s:?}");
        }
    }

    #[test]
    fn children_are_convex_combinations_of_their_parents() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..1_000 {
            let a = random_string(&mut rng, &SearchBox::PAPER);
            let b = random_string(&mut rng, &SearchBox::PAPER);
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
