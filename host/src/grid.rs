//! Neighbour search in O(n): a spatial hash of cells as wide as the sensing range.
//!
//! Every robot is binned into the cell `floor(q / cell_size)`; cells are
//! hashed into a table of at least 2n buckets and the robots sorted by
//! bucket (a counting sort, O(n) per rebuild). A query visits the 3^D cells
//! around a robot; entries of other cells that share a bucket are skipped
//! by comparing cells, so each candidate is reported once. The table never
//! grows with the extent of the flock, so a robot far away costs nothing.

use crate::target::WorldVector;

/// Cell coordinates of a robot.
type Cell<const D: usize> = [i32; D];

/// The spatial hash, rebuilt from the positions once per step.
#[derive(Clone, Debug)]
pub struct Grid<const D: usize> {
    cell_size: f64,
    mask: usize,
    /// `starts[b]..starts[b + 1]` is bucket b's range in `order`.
    starts: Vec<u32>,
    /// Robot indices, sorted by bucket.
    order: Vec<u32>,
    /// Cell of every robot, by robot index.
    cells: Vec<Cell<D>>,
    /// Cell of `order[k]`, for a cache-friendly scan.
    sorted_cells: Vec<Cell<D>>,
}

fn hash<const D: usize>(c: &Cell<D>) -> usize {
    const PRIMES: [u32; 3] = [73_856_093, 19_349_663, 83_492_791];
    let mut h = 0u32;
    for (k, &x) in c.iter().enumerate() {
        h ^= (x as u32).wrapping_mul(PRIMES[k % 3]);
    }
    // Spread the high bits into the low ones before masking.
    (h ^ (h >> 16)) as usize
}

impl<const D: usize> Grid<D> {
    /// An empty grid with cells `cell_size` wide (the sensing range).
    pub fn new(cell_size: f64) -> Self {
        Self {
            cell_size,
            mask: 0,
            starts: Vec::new(),
            order: Vec::new(),
            cells: Vec::new(),
            sorted_cells: Vec::new(),
        }
    }

    /// Bins the robots at positions `q`.
    pub fn rebuild(&mut self, q: &[WorldVector<D>]) {
        let n = q.len();
        let buckets = (2 * n).next_power_of_two().max(16);
        self.mask = buckets - 1;
        self.cells.clear();
        // `as` saturates: a robot gone far off (or NaN) lands in an edge cell.
        self.cells.extend(q.iter().map(|x| core::array::from_fn(|k| (x[k] / self.cell_size).floor() as i32)));
        self.starts.clear();
        self.starts.resize(buckets + 1, 0);
        for c in &self.cells {
            self.starts[(hash(c) & self.mask) + 1] += 1;
        }
        for b in 0..buckets {
            self.starts[b + 1] += self.starts[b];
        }
        self.order.clear();
        self.order.resize(n, 0);
        self.sorted_cells.clear();
        self.sorted_cells.resize(n, [0; D]);
        let mut fill = self.starts.clone();
        for (i, c) in self.cells.iter().enumerate() {
            let b = hash(c) & self.mask;
            let slot = fill[b] as usize;
            fill[b] += 1;
            self.order[slot] = i as u32;
            self.sorted_cells[slot] = *c;
        }
    }

    /// Calls `f(j)` for every robot j != i in the 3^D cells around robot i's
    /// cell: a superset of the robots within `cell_size` of robot i.
    #[inline]
    pub fn for_each_candidate(&self, i: usize, mut f: impl FnMut(usize)) {
        let home = self.cells[i];
        let offsets = 3usize.pow(D as u32);
        for o in 0..offsets {
            let mut cell = home;
            let mut rest = o;
            for c in cell.iter_mut() {
                *c = c.wrapping_add((rest % 3) as i32 - 1);
                rest /= 3;
            }
            let b = hash(&cell) & self.mask;
            let (lo, hi) = (self.starts[b] as usize, self.starts[b + 1] as usize);
            for k in lo..hi {
                if self.sorted_cells[k] == cell {
                    let j = self.order[k] as usize;
                    if j != i {
                        f(j);
                    }
                }
            }
        }
    }

    /// Calls `f(i, j, distance)` once for every pair i < j closer than `range`
    /// (`range` must not exceed the cell size).
    pub fn for_each_pair_within(
        &self,
        q: &[WorldVector<D>],
        range: f64,
        mut f: impl FnMut(usize, usize, f64),
    ) {
        let range2 = range * range;
        for i in 0..q.len() {
            self.for_each_candidate(i, |j| {
                if j > i {
                    let d2 = (q[j] - q[i]).norm_squared();
                    if d2 < range2 {
                        f(i, j, d2.sqrt());
                    }
                }
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn brute_pairs<const D: usize>(q: &[WorldVector<D>], r: f64) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for i in 0..q.len() {
            for j in i + 1..q.len() {
                if (q[j] - q[i]).norm() < r {
                    out.push((i, j));
                }
            }
        }
        out
    }

    fn check<const D: usize>(seed: u64, n: usize, extent: f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut q: Vec<WorldVector<D>> =
            (0..n).map(|_| WorldVector::<D>::from_fn(|_, _| rng.gen_range(-extent..extent))).collect();
        q.push(WorldVector::<D>::from_element(1e12)); // far away, and saturating
        let mut grid = Grid::new(7.8);
        grid.rebuild(&q);
        let mut found = Vec::new();
        grid.for_each_pair_within(&q, 7.8, |i, j, _| found.push((i, j)));
        found.sort_unstable();
        assert_eq!(found, brute_pairs(&q, 7.8));
        // Each candidate once.
        for i in 0..q.len() {
            let mut c = Vec::new();
            grid.for_each_candidate(i, |j| c.push(j));
            let len = c.len();
            c.sort_unstable();
            c.dedup();
            assert_eq!(c.len(), len);
        }
    }

    #[test]
    fn pairs_match_brute_force_in_2d_and_3d() {
        check::<2>(1, 500, 60.0);
        check::<2>(2, 300, 2000.0);
        check::<3>(3, 500, 30.0);
    }
}
