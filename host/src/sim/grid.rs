//! Neighbour search in O(n): a cell list with cells as wide as the sensing range.
//!
//! Every robot is binned into the cell `floor((q - origin) / cell_size)`
//! and the robots are sorted by cell with a counting sort (O(n) per
//! rebuild). Two layouts share that scheme:
//!
//! - **dense** (the usual case): the cells of the flock's bounding box in
//!   row-major order. The 3 cells of a row around a robot are then one
//!   contiguous run of slots, so a query scans 3 (2-D) or 9 (3-D) runs.
//! - **hashed**, when the bounding box would need more than 4n + 1024
//!   cells (a flock spread thin, or a robot gone far off): cells are hashed
//!   into at least 2n buckets, a query visits the 3^D buckets of the cells
//!   around a robot and skips entries of other cells that share a bucket.
//!
//! Either way each candidate is reported once and memory stays O(n).

use super::target::WorldVector;
use rayon::prelude::*;

/// Cell coordinates of a robot.
type Cell<const D: usize> = [i64; D];

#[derive(Clone, Debug)]
enum Layout<const D: usize> {
    Dense { dims: [i64; D] },
    Hashed { mask: usize },
}

/// The cell list, rebuilt from the positions once per step.
#[derive(Clone, Debug)]
pub struct Grid<const D: usize> {
    cell_size: f64,
    layout: Layout<D>,
    /// `starts[b]..starts[b + 1]` is cell (or bucket) b's range of slots.
    starts: Vec<u32>,
    fill: Vec<u32>,
    /// Robot indices, sorted by cell (or bucket).
    order: Vec<u32>,
    /// Cell of every robot, by robot index.
    cells: Vec<Cell<D>>,
    /// Cell of the robot in each slot.
    sorted_cells: Vec<Cell<D>>,
    /// Position of the robot in each slot: a cell's robots side by side.
    sorted_q: Vec<WorldVector<D>>,
    /// Slot of every robot, by robot index (the inverse of `order`).
    slots: Vec<u32>,
}

fn hash<const D: usize>(c: &Cell<D>) -> usize {
    const PRIMES: [u64; 3] = [73_856_093, 19_349_663, 83_492_791];
    let mut h = 0u64;
    for (k, &x) in c.iter().enumerate() {
        h ^= (x as u64).wrapping_mul(PRIMES[k % 3]);
    }
    (h ^ (h >> 17) ^ (h >> 31)) as usize
}

impl<const D: usize> Grid<D> {
    /// An empty grid with cells `cell_size` wide (the sensing range).
    pub fn new(cell_size: f64) -> Self {
        Self {
            cell_size,
            layout: Layout::Hashed { mask: 0 },
            starts: Vec::new(),
            fill: Vec::new(),
            order: Vec::new(),
            cells: Vec::new(),
            sorted_cells: Vec::new(),
            sorted_q: Vec::new(),
            slots: Vec::new(),
        }
    }

    fn bucket(&self, c: &Cell<D>) -> usize {
        match &self.layout {
            Layout::Dense { dims } => {
                let mut index = 0i64;
                for k in (0..D).rev() {
                    index = index * dims[k] + c[k];
                }
                index as usize
            }
            Layout::Hashed { mask } => hash(c) & mask,
        }
    }

    /// Bins the robots at positions `q`.
    pub fn rebuild(&mut self, q: &[WorldVector<D>]) {
        let n = q.len();
        let mut lo = [f64::INFINITY; D];
        for x in q {
            for k in 0..D {
                lo[k] = lo[k].min(x[k]);
            }
        }
        let origin: [f64; D] = core::array::from_fn(|k| if lo[k].is_finite() { lo[k] } else { 0.0 });
        // `as` saturates: a NaN or far-off robot lands in an edge cell.
        self.cells.clear();
        self.cells.extend(
            q.iter().map(|x| core::array::from_fn(|k| ((x[k] - origin[k]) / self.cell_size).floor() as i64)),
        );
        let mut dims = [1i64; D];
        for c in &self.cells {
            for k in 0..D {
                dims[k] = dims[k].max(c[k].saturating_add(1));
            }
        }
        let limit = 4 * n as i64 + 1024;
        let dense = self.cells.iter().all(|c| c.iter().all(|&x| x >= 0))
            && dims.iter().try_fold(1i64, |acc, &d| acc.checked_mul(d).filter(|&t| t <= limit)).is_some();
        let buckets = if dense {
            self.layout = Layout::Dense { dims };
            dims.iter().product::<i64>() as usize
        } else {
            let buckets = (2 * n).next_power_of_two().max(16);
            self.layout = Layout::Hashed { mask: buckets - 1 };
            buckets
        };
        self.starts.clear();
        self.starts.resize(buckets + 1, 0);
        for c in &self.cells {
            let b = self.bucket(c);
            self.starts[b + 1] += 1;
        }
        for b in 0..buckets {
            self.starts[b + 1] += self.starts[b];
        }
        self.order.clear();
        self.order.resize(n, 0);
        self.slots.clear();
        self.slots.resize(n, 0);
        self.sorted_cells.clear();
        self.sorted_cells.resize(n, [0; D]);
        self.fill.clear();
        self.fill.extend_from_slice(&self.starts[..buckets]);
        for i in 0..n {
            let c = self.cells[i];
            let b = self.bucket(&c);
            let slot = self.fill[b] as usize;
            self.fill[b] += 1;
            self.order[slot] = i as u32;
            self.slots[i] = slot as u32;
            self.sorted_cells[slot] = c;
        }
        self.sorted_q.clear();
        self.sorted_q.extend(self.order.iter().map(|&i| q[i as usize]));
    }

    /// Slot of robot i: `order()[slots()[i]] == i`.
    pub fn slots(&self) -> &[u32] {
        &self.slots
    }

    /// Robot indices in slot order: slot k holds robot `order()[k]`.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Calls `f(j)` for every robot j != i in the 3^D cells around robot i's
    /// cell: a superset of the robots within `cell_size` of robot i.
    #[inline]
    pub fn for_each_candidate(&self, i: usize, mut f: impl FnMut(usize)) {
        self.for_each_candidate_slot(i, |k| f(self.order[k] as usize));
    }

    /// Like [`Grid::for_each_candidate`], but reports slots k (robot
    /// `order()[k]`), so callers can scan data laid out in slot order.
    #[inline]
    pub fn for_each_candidate_slot(&self, i: usize, f: impl FnMut(usize)) {
        self.for_each_candidate_of_slot(self.slots[i] as usize, f);
    }

    /// Like [`Grid::for_each_candidate_slot`] for the robot in slot `slot`.
    #[inline]
    pub fn for_each_candidate_of_slot(&self, slot: usize, f: impl FnMut(usize)) {
        self.scan_around(slot, 0, f);
    }

    /// Reports the slots k >= `from`, k != `slot`, in the 3^D cells around
    /// the robot in slot `slot`.
    #[inline]
    fn scan_around(&self, slot: usize, from: usize, mut f: impl FnMut(usize)) {
        let home = self.sorted_cells[slot];
        match &self.layout {
            Layout::Dense { dims } => {
                // Rows along axis 0 are contiguous: one run per row.
                let (x_lo, x_hi) = ((home[0] - 1).max(0), (home[0] + 1).min(dims[0] - 1));
                let rows = 3usize.pow(D as u32 - 1);
                'rows: for o in 0..rows {
                    let mut cell = home;
                    let mut rest = o;
                    for k in 1..D {
                        cell[k] += (rest % 3) as i64 - 1;
                        rest /= 3;
                        if cell[k] < 0 || cell[k] >= dims[k] {
                            continue 'rows;
                        }
                    }
                    cell[0] = x_lo;
                    let first = self.bucket(&cell);
                    let last = first + (x_hi - x_lo) as usize;
                    let run = (self.starts[first] as usize).max(from)..self.starts[last + 1] as usize;
                    for k in run {
                        if k != slot {
                            f(k);
                        }
                    }
                }
            }
            Layout::Hashed { mask } => {
                for o in 0..3usize.pow(D as u32) {
                    let mut cell = home;
                    let mut rest = o;
                    for c in cell.iter_mut() {
                        *c = c.wrapping_add((rest % 3) as i64 - 1);
                        rest /= 3;
                    }
                    let b = hash(&cell) & mask;
                    for k in (self.starts[b] as usize).max(from)..self.starts[b + 1] as usize {
                        if self.sorted_cells[k] == cell && k != slot {
                            f(k);
                        }
                    }
                }
            }
        }
    }

    /// Calls `f(k, l, distance)` once for every pair of slots k < l whose
    /// robots (`order()[k]`, `order()[l]`) are closer than `range` at the
    /// positions of the last rebuild, by k, then by l (`range` must not
    /// exceed the cell size).
    pub fn for_each_pair_within(&self, range: f64, mut f: impl FnMut(usize, usize, f64)) {
        for slot in 0..self.order.len() {
            self.for_each_pair_of_slot(slot, range * range, &mut f);
        }
    }

    /// Calls `f(slot, l, distance)` for every slot l > `slot` whose robot
    /// is closer than sqrt(`range2`) to the one in `slot`: a cell's robots
    /// are read side by side, and only the later half of the cells around.
    #[inline]
    fn for_each_pair_of_slot(&self, slot: usize, range2: f64, mut f: impl FnMut(usize, usize, f64)) {
        let qi = self.sorted_q[slot];
        self.scan_around(slot, slot + 1, |l| {
            let d2 = (self.sorted_q[l] - qi).norm_squared();
            if d2 < range2 {
                f(slot, l, d2.sqrt());
            }
        });
    }

    /// Lists every pair of slots k < l closer than `range` into `pairs`, in the order
    /// [`Grid::for_each_pair_within`] reports them, scanning robots in
    /// parallel when there are at least
    /// [`PARALLEL_MIN_ROBOTS`](super::PARALLEL_MIN_ROBOTS); `range` must
    /// not exceed the cell size.
    pub fn pairs_within(&self, range: f64, pairs: &mut PairList) {
        let range2 = range * range;
        let n = self.order.len();
        let chunks = n.div_ceil(PairList::CHUNK);
        pairs.chunks.resize_with(chunks.max(pairs.chunks.len()), Vec::new);
        pairs.used = chunks;
        let scan = |(c, out): (usize, &mut Vec<(u32, u32, f64)>)| {
            out.clear();
            for slot in c * PairList::CHUNK..((c + 1) * PairList::CHUNK).min(n) {
                self.for_each_pair_of_slot(slot, range2, |i, j, d| out.push((i as u32, j as u32, d)));
            }
        };
        // As many blocks per work item as the step's robots per work item.
        let grain = super::grain(n).div_ceil(PairList::CHUNK);
        pairs.chunks[..chunks].par_iter_mut().enumerate().with_min_len(grain).for_each(scan);
    }

    /// Whether the last rebuild used the dense layout.
    pub fn is_dense(&self) -> bool {
        matches!(self.layout, Layout::Dense { .. })
    }
}

/// The pairs [`Grid::pairs_within`] found, kept between steps so that
/// listing them allocates only when a step has more than any before.
#[derive(Clone, Debug, Default)]
pub struct PairList {
    /// Per block of [`PairList::CHUNK`] slots, its pairs (k, l, distance).
    chunks: Vec<Vec<(u32, u32, f64)>>,
    /// Blocks in use by the last listing.
    used: usize,
}

impl PairList {
    /// Robots per block: the unit of parallel work.
    const CHUNK: usize = 256;

    /// Every pair of slots (k, l, distance) of the last listing, k < l, in order.
    pub fn iter(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        self.chunks[..self.used].iter().flatten().map(|&(i, j, d)| (i as usize, j as usize, d))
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

    fn check<const D: usize>(seed: u64, n: usize, extent: f64, outlier: bool, dense: bool) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut q: Vec<WorldVector<D>> =
            (0..n).map(|_| WorldVector::<D>::from_fn(|_, _| rng.gen_range(-extent..extent))).collect();
        if outlier {
            q.push(WorldVector::<D>::from_element(1e12)); // far away, saturating
        }
        let mut grid = Grid::new(7.8);
        grid.rebuild(&q);
        assert_eq!(grid.is_dense(), dense);
        let mut found = Vec::new();
        grid.for_each_pair_within(7.8, |k, l, _| found.push((k, l)));
        let mut listed = PairList::default();
        grid.pairs_within(7.8, &mut listed);
        let listed: Vec<_> = listed.iter().map(|(k, l, _)| (k, l)).collect();
        assert_eq!(listed, found, "listed in the order of for_each_pair_within");
        let order = grid.order();
        let mut found: Vec<_> = found
            .iter()
            .map(|&(k, l)| {
                assert!(k < l);
                let (i, j) = (order[k] as usize, order[l] as usize);
                (i.min(j), i.max(j))
            })
            .collect();
        found.sort_unstable();
        assert_eq!(found, brute_pairs(&q, 7.8));
        for i in 0..q.len() {
            let mut c = Vec::new();
            grid.for_each_candidate(i, |j| c.push(j));
            let len = c.len();
            c.sort_unstable();
            c.dedup();
            assert_eq!(c.len(), len, "a candidate reported twice");
        }
    }

    #[test]
    fn pairs_match_brute_force_in_both_layouts() {
        check::<2>(1, 500, 60.0, false, true);
        check::<2>(6, 3000, 150.0, false, true);
        check::<2>(2, 500, 60.0, true, false);
        check::<2>(3, 300, 2000.0, false, false);
        check::<3>(4, 500, 30.0, false, true);
        check::<3>(5, 500, 30.0, true, false);
    }

    #[test]
    fn non_finite_positions_land_in_edge_cells_and_form_no_pairs() {
        // NaN saturates to cell 0 and infinity to the last cell (`as` casts),
        // so robot 0 shares robot 2's cell, robot 1 is alone far off, the
        // box is too large for the dense layout, and no distance test passes.
        let q = vec![
            WorldVector::<2>::new(f64::NAN, 0.0),
            WorldVector::<2>::new(1.0, f64::INFINITY),
            WorldVector::<2>::new(2.0, 0.0),
        ];
        let mut grid = Grid::new(7.8);
        grid.rebuild(&q);
        assert!(!grid.is_dense());
        let candidates = |i| {
            let mut c = Vec::new();
            grid.for_each_candidate(i, |j| c.push(j));
            c
        };
        assert_eq!((candidates(0), candidates(1), candidates(2)), (vec![2], vec![], vec![0]));
        let mut pairs = 0;
        grid.for_each_pair_within(7.8, |_, _, _| pairs += 1);
        assert_eq!(pairs, 0);
    }
}
