//! Where robots start: uniformly at random in the scenario's spawn box,
//! with their bodies apart when the scenario asks for it (rule U3 of
//! `docs/equations.md`).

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

/// The largest share of the spawn box (area in 2-D) the bodies may cover
/// when they start apart: a fifth, far below the jamming coverage of
/// random sequential placement (about 0.547 in 2-D), so each draw succeeds
/// with probability at least 1 - 4/5 (the excluded disk of a placed body is
/// four bodies wide).
pub const MAX_APART_COVERAGE: f64 = 0.2;

/// [`MAX_APART_COVERAGE`] in 2-D; in 3-D a tenth (an excluded ball is eight bodies).
pub fn max_apart_coverage(dimension: u8) -> f64 {
    if dimension == 3 {
        0.1
    } else {
        MAX_APART_COVERAGE
    }
}

/// Draws per robot before a start apart is given up: at the coverage bound
/// a robot fails them all with probability below 0.8^10000.
pub const MAX_APART_DRAWS: u32 = 10_000;

/// The share of the spawn box that `agents` bodies of radius `radius`
/// cover (infinite for a flat box with bodies in it).
pub fn body_coverage(scenario: &Scenario, agents: usize, radius: f64) -> f64 {
    let (lo, hi) = (&scenario.spawn.min, &scenario.spawn.max);
    let size: f64 = lo.iter().zip(hi).map(|(&l, &h)| f64::from(h) - f64::from(l)).product();
    let body = if scenario.dimension == 3 {
        4.0 / 3.0 * std::f64::consts::PI * radius.powi(3)
    } else {
        std::f64::consts::PI * radius * radius
    };
    let covered = agents as f64 * body;
    if covered == 0.0 {
        0.0
    } else {
        covered / size
    }
}

/// The start a run draws from its seed: [`random_layout`], or, when the
/// scenario asks for bodies apart, [`layout_apart`] with the contact
/// distance 2 x `radius`.
pub fn start_layout(scenario: &Scenario, agents: usize, seed: u64, radius: f64) -> Option<Layout> {
    if scenario.spawn.apart {
        layout_apart(scenario, agents, seed, 2.0 * radius)
    } else {
        Some(random_layout(scenario, agents, seed))
    }
}

/// Random start positions with no two closer than `distance` (random
/// sequential placement): robot by robot, uniform in the spawn box, drawn
/// again while within `distance` of one already placed. None when a robot
/// needs more than [`MAX_APART_DRAWS`] draws (a box far too crowded; a run
/// checks [`body_coverage`] first).
///
/// ```
/// use flocktune::sim::layout::{layout_apart, pairs_closer_than};
/// use flocktune_shared::scenario::Scenario;
/// let s = Scenario::paper_free();
/// let a = layout_apart(&s, 115, 1, 1.0).unwrap();
/// assert_eq!(pairs_closer_than(&a, 1.0), 0);
/// assert_eq!(Some(a), layout_apart(&s, 115, 1, 1.0));
/// ```
pub fn layout_apart(scenario: &Scenario, agents: usize, seed: u64, distance: f64) -> Option<Layout> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (lo, hi) = (&scenario.spawn.min, &scenario.spawn.max);
    let cell = distance.max(f64::MIN_POSITIVE);
    let key = |p: &[f64]| -> Vec<i64> { p.iter().map(|x| (x / cell).floor() as i64).collect() };
    let mut cells: std::collections::HashMap<Vec<i64>, Vec<usize>> = std::collections::HashMap::new();
    let mut placed: Layout = Vec::with_capacity(agents);
    for _ in 0..agents {
        let mut draws = 0;
        let p = loop {
            draws += 1;
            if draws > MAX_APART_DRAWS {
                return None;
            }
            let p: Vec<f64> = lo
                .iter()
                .zip(hi)
                .map(|(&l, &h)| f64::from(l) + (f64::from(h) - f64::from(l)) * rng.gen::<f64>())
                .collect();
            if distance <= 0.0 || !near_any(&cells, &placed, &key(&p), &p, distance) {
                break p;
            }
        };
        cells.entry(key(&p)).or_default().push(placed.len());
        placed.push(p);
    }
    Some(placed)
}

/// Whether a placed robot in the cells around `home` lies within `distance` of `p`.
fn near_any(
    cells: &std::collections::HashMap<Vec<i64>, Vec<usize>>,
    placed: &Layout,
    home: &[i64],
    p: &[f64],
    distance: f64,
) -> bool {
    let m = home.len();
    // Every offset in {-1, 0, 1}^m.
    (0..3usize.pow(m as u32)).any(|code| {
        let neighbour: Vec<i64> =
            (0..m).map(|k| home[k] + (code / 3usize.pow(k as u32) % 3) as i64 - 1).collect();
        cells.get(&neighbour).is_some_and(|members| {
            members.iter().any(|&j| {
                placed[j].iter().zip(p).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() < distance * distance
            })
        })
    })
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
    grid.for_each_pair_within(distance, |_, _, _| pairs += 1);
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bodies_start_apart_in_2d_and_3d_and_the_draw_is_seeded() {
        let flat = Scenario::paper_free();
        // 45 robots of radius 0.5 in the paper's box: uniform draws put a
        // pair in contact for some seeds; apart never does.
        let uniform_contacts: usize =
            (1..=20).map(|s| pairs_closer_than(&random_layout(&flat, 45, s), 1.0)).sum();
        assert!(uniform_contacts > 0);
        for seed in 1..=20 {
            let a = layout_apart(&flat, 45, seed, 1.0).unwrap();
            assert_eq!(a.len(), 45);
            assert_eq!(pairs_closer_than(&a, 1.0), 0, "seed {seed}");
            assert!(a.iter().flatten().all(|x| (0.0..=100.0).contains(x)));
        }
        let mut solid = Scenario::paper_free();
        solid.dimension = 3;
        solid.spawn.min = heapless::Vec::from_slice(&[0.0; 3]).unwrap();
        solid.spawn.max = heapless::Vec::from_slice(&[20.0; 3]).unwrap();
        let a = layout_apart(&solid, 200, 4, 1.0).unwrap();
        assert_eq!(pairs_closer_than(&a, 1.0), 0);
        assert_eq!(a, layout_apart(&solid, 200, 4, 1.0).unwrap());
        assert_ne!(a, layout_apart(&solid, 200, 5, 1.0).unwrap());
    }

    #[test]
    fn a_box_too_small_for_the_bodies_gives_up_instead_of_looping() {
        let mut tiny = Scenario::paper_free();
        tiny.spawn.max = heapless::Vec::from_slice(&[3.0, 3.0]).unwrap();
        // Nine cells of one body each at most: the 30th robot finds no room.
        assert_eq!(layout_apart(&tiny, 30, 1, 1.0), None);
        assert!(body_coverage(&tiny, 30, 0.5) > MAX_APART_COVERAGE);
        assert!(body_coverage(&Scenario::paper_free(), 115, 0.5) < 0.01);
    }

    #[test]
    fn uniform_starts_are_the_papers_draws() {
        let s = Scenario::paper_free();
        assert_eq!(start_layout(&s, 45, 9, 0.5), Some(random_layout(&s, 45, 9)));
        let mut apart = s.clone();
        apart.spawn.apart = true;
        assert_eq!(start_layout(&apart, 45, 9, 0.5), layout_apart(&s, 45, 9, 1.0));
    }
}
