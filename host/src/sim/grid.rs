//! Neighbour search in O(n): a cell list with cells as wide as the sensing range.
//!
//! Every robot is binned into the cell `floor((q - origin) / cell_size)`
//! and the robots are sorted by bucket with a counting sort (O(n) per
//! rebuild). Buckets are the cells of the flock's bounding box in
//! row-major order, so the 3 cells of a row around a robot are one
//! contiguous run of slots and a query scans 3 (2-D) or 9 (3-D) runs;
//! robots near each other sit near each other in slot order.
//!
//! When the box would need more than 4n + 1024 buckets (a flock spread
//! thin, or a robot gone far off), the box is **folded**: every axis is
//! capped at the same number of buckets and cell coordinates are taken
//! modulo the cap, so far-apart cells share a bucket. Rows stay
//! contiguous (a row's run wraps at most once), and a query then skips the
//! entries of other cells in its runs.
//!
//! Either way each candidate is reported once and memory stays O(n).

use super::target::WorldVector;
use rayon::prelude::*;

/// Cell coordinates of a robot.
type Cell<const D: usize> = [i64; D];

/// The most rows of cells around a cell: 3^(D - 1) for D <= 3.
const MAX_RUNS: usize = 9;

/// Runs of consecutive slots: the rows of cells around a robot.
pub type Runs = heapless::Vec<core::ops::Range<usize>, MAX_RUNS>;

/// The cell list, rebuilt from the positions once per step.
#[derive(Clone, Debug)]
pub struct Grid<const D: usize> {
    cell_size: f64,
    /// Buckets per axis: the box's cells, or fewer where it is folded.
    folds: [i64; D],
    /// Whether no cell is folded onto another: every bucket is one cell.
    exact: bool,
    /// `starts[b]..starts[b + 1]` is bucket b's range of slots.
    starts: Vec<u32>,
    fill: Vec<u32>,
    /// Robot indices, sorted by bucket.
    order: Vec<u32>,
    /// Cell of every robot, by robot index.
    cells: Vec<Cell<D>>,
    /// Bucket of every robot, by robot index.
    buckets: Vec<u32>,
    /// Cell of the robot in each slot.
    sorted_cells: Vec<Cell<D>>,
    /// Position of the robot in each slot: a cell's robots side by side.
    sorted_q: Vec<WorldVector<D>>,
    /// Slot of every robot, by robot index (the inverse of `order`).
    slots: Vec<u32>,
}

/// Buckets per axis for a box of `dims` cells with at most `limit`
/// buckets: the box itself if it fits, else each axis capped at the same
/// number of buckets, as many as the limit allows (at least 3, since
/// `limit` >= 27, so the 3 cells around a robot along an axis are distinct
/// buckets), the rest of the limit going to the longest axes. A robot far
/// off stretches the box along one axis or two; capping every axis alike
/// folds those and keeps a compact flock's own cells in buckets of their
/// own.
fn fold_sizes<const D: usize>(dims: [i64; D], limit: i64) -> [i64; D] {
    let product = |f: &[i64; D], skip: usize| {
        f.iter().enumerate().filter(|&(k, _)| k != skip).fold(1i64, |acc, (_, &d)| acc.saturating_mul(d))
    };
    if product(&dims, D) <= limit {
        return dims;
    }
    let capped = |cap: i64| -> [i64; D] { core::array::from_fn(|k| dims[k].min(cap)) };
    // The largest cap within the limit (the product grows with the cap).
    let (mut fits, mut over) = (1i64, dims.iter().copied().max().unwrap_or(1));
    while over - fits > 1 {
        let mid = fits + (over - fits) / 2;
        if product(&capped(mid), D) <= limit {
            fits = mid;
        } else {
            over = mid;
        }
    }
    let mut folds = capped(fits);
    let mut axes: [usize; D] = core::array::from_fn(|k| k);
    axes.sort_unstable_by_key(|&k| (core::cmp::Reverse(dims[k]), core::cmp::Reverse(k)));
    for k in axes {
        folds[k] = dims[k].min(folds[k].max(limit / product(&folds, k)));
    }
    folds
}

/// Bucket of cell `c` in a grid of `folds` buckets per axis, row-major
/// (axis 0 fastest); `exact`: the coordinates are within the folds already.
#[inline]
fn bucket_of<const D: usize>(folds: &[i64; D], exact: bool, c: &Cell<D>) -> usize {
    let mut index = 0i64;
    for k in (0..D).rev() {
        let x = if exact { c[k] } else { c[k].rem_euclid(folds[k]) };
        index = index * folds[k] + x;
    }
    index as usize
}

impl<const D: usize> Grid<D> {
    /// An empty grid with cells `cell_size` wide (the sensing range).
    pub fn new(cell_size: f64) -> Self {
        Self {
            cell_size,
            folds: [1; D],
            exact: true,
            starts: Vec::new(),
            fill: Vec::new(),
            order: Vec::new(),
            cells: Vec::new(),
            buckets: Vec::new(),
            sorted_cells: Vec::new(),
            sorted_q: Vec::new(),
            slots: Vec::new(),
        }
    }

    /// Bucket of cell `c` (see [`bucket_of`]).
    #[inline]
    fn bucket(&self, c: &Cell<D>) -> usize {
        bucket_of(&self.folds, self.exact, c)
    }

    /// Bins the robots at positions `q`.
    pub fn rebuild(&mut self, q: &[WorldVector<D>]) {
        let n = q.len();
        // Maps over robots run on the installed pool in flocks of at least
        // LIGHT_PARALLEL_MIN_ROBOTS (each result is the same for any thread
        // count: min and max are exact); the counting sort's two passes run
        // on this thread.
        let grain = super::light_grain(n);
        let lo = q
            .par_iter()
            .with_min_len(grain)
            .fold(|| [f64::INFINITY; D], |lo, x| core::array::from_fn(|k| lo[k].min(x[k])))
            .reduce(|| [f64::INFINITY; D], |a, b| core::array::from_fn(|k| a[k].min(b[k])));
        let origin: [f64; D] = core::array::from_fn(|k| if lo[k].is_finite() { lo[k] } else { 0.0 });
        let cell_size = self.cell_size;
        // `as` saturates: a NaN or far-off robot lands in an edge cell.
        q.par_iter()
            .with_min_len(grain)
            .map(|x| core::array::from_fn(|k| ((x[k] - origin[k]) / cell_size).floor() as i64))
            .collect_into_vec(&mut self.cells);
        let (dims, non_negative) = self
            .cells
            .par_iter()
            .with_min_len(grain)
            .map(|c: &Cell<D>| (core::array::from_fn(|k| c[k].saturating_add(1)), c.iter().all(|&x| x >= 0)))
            .reduce(
                || ([1i64; D], true),
                |(a, p), (b, r)| (core::array::from_fn(|k| a[k].max(b[k])), p && r),
            );
        let limit = 4 * n as i64 + 1024;
        self.folds = fold_sizes(dims, limit);
        self.exact = non_negative && self.folds == dims;
        let (folds, exact) = (self.folds, self.exact);
        self.cells
            .par_iter()
            .with_min_len(grain)
            .map(|c| bucket_of(&folds, exact, c) as u32)
            .collect_into_vec(&mut self.buckets);
        let buckets = self.folds.iter().product::<i64>() as usize;
        self.starts.clear();
        self.starts.resize(buckets + 1, 0);
        for &b in &self.buckets {
            self.starts[b as usize + 1] += 1;
        }
        for b in 0..buckets {
            self.starts[b + 1] += self.starts[b];
        }
        self.order.clear();
        self.order.resize(n, 0);
        self.slots.clear();
        self.slots.resize(n, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.starts[..buckets]);
        for (i, &b) in self.buckets.iter().enumerate() {
            let slot = self.fill[b as usize] as usize;
            self.fill[b as usize] += 1;
            self.order[slot] = i as u32;
            self.slots[i] = slot as u32;
        }
        let (order, cells) = (&self.order, &self.cells);
        order
            .par_iter()
            .with_min_len(grain)
            .map(|&i| cells[i as usize])
            .collect_into_vec(&mut self.sorted_cells);
        order.par_iter().with_min_len(grain).map(|&i| q[i as usize]).collect_into_vec(&mut self.sorted_q);
    }

    /// Slot of robot i: `order()[slots()[i]] == i`.
    pub fn slots(&self) -> &[u32] {
        &self.slots
    }

    /// Positions at the last rebuild in slot order: `sorted_positions()[k]`
    /// is robot `order()[k]`'s.
    pub fn sorted_positions(&self) -> &[WorldVector<D>] {
        &self.sorted_q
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

    /// The slots of the 3^D cells around the robot in slot `slot` as runs
    /// of consecutive slots, in [`Grid::for_each_candidate_of_slot`]'s
    /// order, `slot` itself among them (for the caller to skip): what a
    /// scan on lanes reads. Only when every bucket is one cell; a folded
    /// cell list has none (`None`). Inlined always, so that a caller's
    /// build for wider registers scans with them.
    #[inline(always)]
    pub fn candidate_runs_of_slot(&self, slot: usize) -> Option<Runs> {
        self.exact.then(|| self.runs_exact(slot, 0))
    }

    /// Reports the slots k >= `from`, k != `slot`, in the 3^D cells around
    /// the robot in slot `slot`.
    #[inline]
    fn scan_around(&self, slot: usize, from: usize, mut f: impl FnMut(usize)) {
        if self.exact {
            self.scan_exact(slot, from, f);
        } else {
            self.scan_folded(slot, from, &mut f);
        }
    }

    /// [`Grid::scan_around`] when every bucket is one cell.
    #[inline]
    fn scan_exact(&self, slot: usize, from: usize, mut f: impl FnMut(usize)) {
        for run in self.runs_exact(slot, from) {
            for k in run {
                if k != slot {
                    f(k);
                }
            }
        }
    }

    /// The runs of slots k >= `from` of [`Grid::scan_exact`], `slot` among
    /// them: a list rather than a callback, so that the caller's loop over
    /// them is its own code (and takes its registers).
    #[inline(always)]
    fn runs_exact(&self, slot: usize, from: usize) -> Runs {
        const {
            assert!(
                D >= 1 && 3usize.pow(D as u32 - 1) <= MAX_RUNS,
                "a cell has at most MAX_RUNS rows around it"
            )
        };
        let mut runs = Runs::new();
        let (home, dims) = (self.sorted_cells[slot], self.folds);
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
            // At most 3^(D - 1) <= MAX_RUNS rows (asserted above): the push
            // always succeeds.
            if !run.is_empty() {
                let _ = runs.push(run);
            }
        }
        runs
    }

    /// [`Grid::scan_around`] when cells are folded: the same rows, each
    /// one or two runs of buckets, skipping robots of other cells.
    #[inline]
    fn scan_folded(&self, slot: usize, from: usize, f: &mut impl FnMut(usize)) {
        let (home, folds) = (self.sorted_cells[slot], self.folds);
        let folded: [i64; D] = core::array::from_fn(|k| home[k].rem_euclid(folds[k]));
        // Along axis 0, cells x - 1 ..= x + 1 as runs of the row's buckets.
        let (x, width) = (folded[0], folds[0]);
        let (lo, hi) = ((x + width - 1) % width, (x + 1) % width);
        let runs = if width <= 3 {
            [(0, width - 1), (1, 0)]
        } else if lo <= hi {
            [(lo, hi), (1, 0)]
        } else {
            [(lo, width - 1), (0, hi)]
        };
        let rows = 3usize.pow(D as u32 - 1);
        for o in 0..rows {
            let mut cell = home;
            let mut row = 0i64;
            let mut rest = o;
            for k in (1..D).rev() {
                let step = (rest % 3) as i64 - 1;
                rest /= 3;
                cell[k] = home[k].wrapping_add(step);
                row = row * folds[k] + (folded[k] + step).rem_euclid(folds[k]);
            }
            let row = (row * width) as usize;
            for &(first, last) in &runs {
                if first > last {
                    continue;
                }
                let run = (self.starts[row + first as usize] as usize).max(from)
                    ..self.starts[row + last as usize + 1] as usize;
                for k in run {
                    let c = &self.sorted_cells[k];
                    let same_row = (1..D).all(|a| c[a] == cell[a]);
                    // |c[0] - x| <= 1, without overflow at the edges of i64.
                    let beside = c[0].wrapping_sub(home[0]).wrapping_add(1) as u64 <= 2;
                    if same_row && beside && k != slot {
                        f(k);
                    }
                }
            }
        }
    }

    /// Calls `f(k, l, distance)` once for every pair of slots k < l whose
    /// robots (`order()[k]`, `order()[l]`) are closer than `range` at the
    /// positions of the last rebuild, by k, and for each k in the order its
    /// cells are scanned (`range` must not exceed the cell size).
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
        if self.exact {
            // Eight candidates' distances at a time, those within range
            // then listed without a branch per candidate (in slot order).
            const GROUP: usize = 8;
            for run in self.runs_exact(slot, slot + 1) {
                for start in run.clone().step_by(GROUP) {
                    let len = GROUP.min(run.end - start);
                    let mut d2 = [0.0; GROUP];
                    for (k, d) in d2.iter_mut().enumerate().take(len) {
                        *d = (self.sorted_q[start + k] - qi).norm_squared();
                    }
                    let (mut near, mut count) = ([0usize; GROUP], 0);
                    for (k, d) in d2.iter().enumerate().take(len) {
                        near[count] = k;
                        count += usize::from(*d < range2);
                    }
                    for &k in &near[..count] {
                        f(slot, start + k, d2[k].sqrt());
                    }
                }
            }
            return;
        }
        self.scan_around(slot, slot + 1, |l| {
            let d2 = (self.sorted_q[l] - qi).norm_squared();
            if d2 < range2 {
                f(slot, l, d2.sqrt());
            }
        });
    }

    /// Folds every pair of slots k < l closer than `range` (k, l, distance)
    /// into one accumulator per block of [`Grid::PAIR_BLOCK`] slots:
    /// `blocks[b]` is `start`ed, then visited with the pairs whose k is in
    /// block b, in the order of [`Grid::for_each_pair_within`]. Blocks are
    /// folded in parallel when there are at least
    /// [`PARALLEL_MIN_ROBOTS`](super::PARALLEL_MIN_ROBOTS) robots, so each
    /// block's result is the same for any thread count; returns how many
    /// blocks are in use. `blocks` keeps its accumulators between calls
    /// (it grows only when a flock is larger than any before); `range` must
    /// not exceed the cell size.
    pub fn fold_pairs_within<A: Default + Send>(
        &self,
        range: f64,
        blocks: &mut Vec<A>,
        start: impl Fn(&mut A) + Sync,
        visit: impl Fn(&mut A, usize, usize, f64) + Sync,
    ) -> usize {
        let range2 = range * range;
        let n = self.order.len();
        let used = n.div_ceil(Self::PAIR_BLOCK);
        if blocks.len() < used {
            blocks.resize_with(used, A::default);
        }
        let fold = |(b, acc): (usize, &mut A)| {
            start(acc);
            for slot in b * Self::PAIR_BLOCK..((b + 1) * Self::PAIR_BLOCK).min(n) {
                self.for_each_pair_of_slot(slot, range2, |k, l, d| visit(acc, k, l, d));
            }
        };
        // As many blocks per work item as the step's robots per work item.
        let grain = super::grain(n).div_ceil(Self::PAIR_BLOCK);
        blocks[..used].par_iter_mut().enumerate().with_min_len(grain).for_each(fold);
        used
    }

    /// Slots per block of [`Grid::fold_pairs_within`]: the unit of parallel work.
    pub const PAIR_BLOCK: usize = 256;

    /// Whether the last rebuild folded no cells onto each other (every
    /// bucket is one cell of the flock's bounding box).
    pub fn is_dense(&self) -> bool {
        self.exact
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
        check_positions(&q, dense);
    }

    /// Robots in `clusters` squares `extent` wide around the given centres.
    fn clustered<const D: usize>(
        seed: u64,
        n: usize,
        extent: f64,
        centres: &[[f64; D]],
    ) -> Vec<WorldVector<D>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|i| {
                let c = centres[i % centres.len()];
                WorldVector::<D>::from_fn(|k, _| c[k] + rng.gen_range(0.0..extent))
            })
            .collect()
    }

    fn check_positions<const D: usize>(q: &[WorldVector<D>], dense: bool) {
        let mut grid = Grid::new(7.8);
        grid.rebuild(q);
        assert_eq!(grid.is_dense(), dense);
        let mut found = Vec::new();
        grid.for_each_pair_within(7.8, |k, l, _| found.push((k, l)));
        let mut blocks: Vec<Vec<(usize, usize)>> = Vec::new();
        let used = grid.fold_pairs_within(7.8, &mut blocks, Vec::clear, |b, k, l, _| b.push((k, l)));
        let listed: Vec<_> = blocks[..used].concat();
        assert_eq!(listed, found, "folded in the order of for_each_pair_within");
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
        assert_eq!(found, brute_pairs(q, 7.8));
        for i in 0..q.len() {
            let mut c = Vec::new();
            grid.for_each_candidate(i, |j| c.push(j));
            let len = c.len();
            c.sort_unstable();
            c.dedup();
            assert_eq!(c.len(), len, "a candidate reported twice");
            let home = grid.sorted_cells[grid.slots()[i] as usize];
            for j in c {
                let cell = grid.sorted_cells[grid.slots()[j] as usize];
                let near = (0..D).all(|k| cell[k].wrapping_sub(home[k]).wrapping_add(1) as u64 <= 2);
                assert!(near, "candidate {j} of {i} is in cell {cell:?}, not around {home:?}");
            }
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
    fn folded_boxes_find_every_pair_once() {
        // Far apart along one axis: the other axis (or both outer ones) folded.
        check_positions::<2>(&clustered(7, 600, 40.0, &[[0.0, 0.0], [1e6, 0.0], [3e5, 17.0]]), false);
        check_positions::<2>(&clustered(8, 600, 40.0, &[[0.0, 0.0], [0.0, 1e6], [23.0, 4e5]]), false);
        // One cell wide across (axis 0 fewer than 3 buckets), folded along.
        check_positions::<2>(&clustered(9, 400, 10.0, &[[0.0, 0.0], [0.0, 1e7], [5.0, 3.3e6]]), false);
        // A single row, folded along it (4 * 400 + 1024 buckets), with
        // clusters whose cells share buckets.
        let fold = 7.8 * 2624.0;
        check_positions::<2>(&clustered(10, 400, 5.0, &[[0.0, 0.0], [1e8, 0.0], [2e7, 0.0]]), false);
        check_positions::<2>(
            &clustered(10, 400, 20.0, &[[0.0, 0.0], [1e3 * fold, 0.0], [3e3 * fold + 8.0, 0.0]]),
            false,
        );
        check_positions::<3>(
            &clustered(11, 600, 30.0, &[[0.0, 0.0, 0.0], [0.0, 0.0, 1e6], [0.0, 1e6, 0.0]]),
            false,
        );
        check_positions::<3>(
            &clustered(12, 600, 30.0, &[[0.0, 0.0, 0.0], [1e6, 1e6, 1e6], [2e5, 0.0, 7e5]]),
            false,
        );
        // Folding that lands clusters on each other's buckets: spacing a
        // multiple of every fold size near the bound.
        let q =
            clustered(13, 2000, 60.0, &[[0.0, 0.0], [7.8 * 8192.0 * 3.0, 0.0], [0.0, 7.8 * 8192.0 * 5.0]]);
        check_positions::<2>(&q, false);
        // A box just within 4n + 1024 cells stays exact.
        check_positions::<2>(&clustered(14, 100, 7.0, &[[0.0, 0.0], [7.8 * 35.0, 7.8 * 35.0]]), true);
    }

    /// Whether no two cells of the first `n` robots share a bucket.
    fn cells_apart<const D: usize>(grid: &Grid<D>, n: usize) -> bool {
        let mut seen = std::collections::HashMap::new();
        (0..n).all(|i| *seen.entry(grid.buckets[i]).or_insert(grid.cells[i]) == grid.cells[i])
    }

    /// Whether a flock of 3000 in a cube `extent` wide, with one robot at
    /// `far`, folds its cell list and keeps the flock's cells apart.
    fn one_far_off_keeps_the_flock_apart<const D: usize>(seed: u64, extent: f64, far: [f64; D]) -> bool {
        let mut q = clustered(seed, 3000, extent, &[[0.0; D]]);
        q.push(WorldVector::<D>::from_fn(|k, _| far[k]));
        let mut grid = Grid::new(7.8);
        grid.rebuild(&q);
        !grid.is_dense() && cells_apart(&grid, 3000)
    }

    #[test]
    fn a_robot_far_off_does_not_fold_the_flock_onto_itself() {
        for far in [[1e6, 0.0], [0.0, 1e6], [-1e6, 0.0], [7e5, -8e5]] {
            assert!(one_far_off_keeps_the_flock_apart::<2>(15, 400.0, far), "far off at {far:?}");
        }
        for far in [[1e6, 0.0, 0.0], [0.0, 1e6, 0.0], [0.0, 0.0, -1e6]] {
            assert!(one_far_off_keeps_the_flock_apart::<3>(16, 80.0, far), "far off at {far:?}");
        }
    }

    #[test]
    fn fold_sizes_stay_within_the_limit() {
        assert_eq!(fold_sizes([10, 10], 1000), [10, 10]);
        assert_eq!(fold_sizes([1000, 1000], 10_000), [100, 100]);
        assert_eq!(fold_sizes([i64::MAX, 2], 10_000), [5000, 2]);
        assert_eq!(fold_sizes([i64::MAX, i64::MAX], 10_000), [100, 100]);
        assert_eq!(fold_sizes([2, i64::MAX], 10_000), [2, 5000]);
        assert_eq!(fold_sizes([50, 50, 50], 10_000), [21, 21, 22]);
        assert_eq!(fold_sizes([i64::MAX, i64::MAX, i64::MAX], 10_000), [21, 21, 22]);
        // A robot far off along x: x is folded, the flock's 300 rows are not.
        assert_eq!(fold_sizes([125_000, 300], 401_024), [1336, 300]);
        assert_eq!(fold_sizes([300, 125_000], 401_024), [300, 1336]);
        assert_eq!(fold_sizes([125_000, 46, 46], 401_024), [189, 46, 46]);
        assert_eq!(fold_sizes([46, 125_000, 46], 401_024), [46, 189, 46]);
        // Far off along x and y: both capped alike.
        assert_eq!(fold_sizes([90_000, 100_000], 13_024), [114, 114]);
        for dims in [[7i64, 1_000_003, 11], [1, 1, i64::MAX], [1 << 40, 3, 1 << 40]] {
            let f = fold_sizes(dims, 1 << 14);
            assert!(f.iter().product::<i64>() <= 1 << 14, "{dims:?} -> {f:?}");
            assert!(f.iter().zip(&dims).all(|(f, d)| *f >= (*d).min(3) && f <= d), "{dims:?} -> {f:?}");
        }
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
        let mut below = q.clone();
        below[1].y = f64::NEG_INFINITY; // below every other cell
        let mut grid = Grid::new(7.8);
        grid.rebuild(&q);
        assert!(!grid.is_dense());
        let candidates = |grid: &Grid<2>| -> Vec<Vec<usize>> {
            (0..3)
                .map(|i| {
                    let mut c = Vec::new();
                    grid.for_each_candidate(i, |j| c.push(j));
                    c
                })
                .collect()
        };
        assert_eq!(candidates(&grid), [vec![2], vec![], vec![0]]);
        let mut pairs = 0;
        grid.for_each_pair_within(7.8, |_, _, _| pairs += 1);
        assert_eq!(pairs, 0);
        grid.rebuild(&below);
        assert!(!grid.is_dense());
        assert_eq!(candidates(&grid), [vec![2], vec![], vec![0]]);
    }
}
