//! Where robots start: uniformly at random in the scenario's spawn box.

use flocktune_shared::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Start positions, one row of the scenario's dimension per robot.
pub type Layout = Vec<Vec<f64>>;

/// Random start positions: uniform in the scenario's spawn box, from `seed`,
/// one row of `dimension` coordinates per robot.
///
/// ```
/// use flocktune::sim::layout::random_layout;
/// use flocktune_shared::scenario::Scenario;
/// let s = Scenario::paper_free();
/// let a = random_layout(&s, 3, 7);
/// assert_eq!(a, random_layout(&s, 3, 7));
/// assert!(a.iter().flatten().all(|x| (0.0..=100.0).contains(x)));
/// ```
pub fn random_layout(scenario: &Scenario, agents: usize, seed: u64) -> Layout {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (lo, hi) = (&scenario.spawn.min, &scenario.spawn.max);
    (0..agents)
        .map(|_| {
            lo.iter()
                .zip(hi)
                .map(|(&l, &h)| f64::from(l) + (f64::from(h) - f64::from(l)) * rng.gen::<f64>())
                .collect()
        })
        .collect()
}

/// Pairs of start positions closer than `distance` (robots already in
/// contact), in O(n) with a cell list; 0 when `distance` is not positive.
pub fn pairs_closer_than(layout: &Layout, distance: f64) -> usize {
    if distance.is_nan() || distance <= 0.0 {
        return 0;
    }
    match layout.first().map(Vec::len) {
        Some(2) => count_pairs::<2>(layout, distance),
        Some(3) => count_pairs::<3>(layout, distance),
        _ => 0,
    }
}

fn count_pairs<const D: usize>(layout: &Layout, distance: f64) -> usize {
    let q: Vec<super::target::WorldVector<D>> =
        layout.iter().map(|r| super::target::WorldVector::<D>::from_fn(|k, _| r[k])).collect();
    let mut grid = super::grid::Grid::new(distance);
    grid.rebuild(&q);
    let mut pairs = 0;
    grid.for_each_pair_within(&q, distance, |_, _, _| pairs += 1);
    pairs
}
