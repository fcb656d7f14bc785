//! A fixed-capacity buffer that keeps the nearest items it is offered.

use core::cmp::Ordering;
use heapless::Vec;

/// Items that a [`NearestBuffer`] can rank: nearest first, ties broken by a
/// total order on the item's contents, so the kept set and its order do not
/// depend on the order in which items were offered.
pub trait Nearest: Copy {
    /// Compares two items; `Less` means `self` is nearer.
    fn cmp_nearest(&self, other: &Self) -> Ordering;

    /// A coarse rank that agrees with [`Nearest::cmp_nearest`]: if
    /// `a.rank_key() < b.rank_key()` then `a` is nearer than `b`. Items with
    /// equal keys are told apart by `cmp_nearest`, so a constant key (the
    /// default) is correct but makes sorting compare everything in full.
    fn rank_key(&self) -> u32 {
        0
    }
}

/// [`Nearest::cmp_nearest`], decided by the rank keys where they differ
/// (one integer comparison instead of the full one).
#[inline]
fn cmp_ranked<T: Nearest>(a: &T, b: &T) -> Ordering {
    match a.rank_key().cmp(&b.rank_key()) {
        Ordering::Equal => a.cmp_nearest(b),
        unequal => unequal,
    }
}

/// Restores the max-heap property below `i` (farthest at the root).
fn sift_down<T: Nearest>(items: &mut [T], mut i: usize) {
    loop {
        let left = 2 * i + 1;
        let Some(l) = items.get(left) else { return };
        let child = match items.get(left + 1) {
            Some(r) if cmp_ranked(r, l).is_gt() => left + 1,
            _ => left,
        };
        if cmp_ranked(&items[child], &items[i]).is_gt() {
            items.swap(i, child);
            i = child;
        } else {
            return;
        }
    }
}

/// An `f32`'s IEEE total order as a `u32`: `total_order_key(a) <
/// total_order_key(b)` exactly when `a.total_cmp(&b)` is `Less`.
///
/// ```
/// use flocktune_firmware::buffer::total_order_key;
/// assert!(total_order_key(-1.0) < total_order_key(-0.0));
/// assert!(total_order_key(-0.0) < total_order_key(0.0));
/// assert!(total_order_key(0.0) < total_order_key(f32::MIN_POSITIVE));
/// assert!(total_order_key(2.0) < total_order_key(f32::INFINITY));
/// ```
pub const fn total_order_key(x: f32) -> u32 {
    let bits = x.to_bits();
    // Negative: flip all bits (larger magnitude sorts first); positive: set the sign bit.
    if bits >> 31 == 1 {
        !bits
    } else {
        bits | 0x8000_0000
    }
}

/// Holds at most `N` items: the nearest of those offered.
///
/// When full, offering an item drops the farthest of the `N + 1` and hands
/// it back, like heapless's `Vec::push` hands back what did not fit. Items
/// are kept in arrival order until the first eviction, which arranges them
/// as a max-heap (farthest first) so that each eviction costs O(log N)
/// comparisons; [`NearestBuffer::sorted`] puts them nearest first. Because
/// the order is total, the sorted contents do not depend on the order of
/// the offers.
///
/// ```
/// use core::cmp::Ordering;
/// use flocktune_firmware::buffer::{Nearest, NearestBuffer};
/// #[derive(Clone, Copy, Debug, PartialEq)]
/// struct D(f32);
/// impl Nearest for D {
///     fn cmp_nearest(&self, o: &Self) -> Ordering { self.0.total_cmp(&o.0) }
/// }
/// let mut b: NearestBuffer<D, 2> = NearestBuffer::new();
/// assert_eq!(b.offer(D(3.0)), Ok(()));
/// assert_eq!(b.offer(D(1.0)), Ok(()));
/// assert_eq!(b.offer(D(2.0)), Err(D(3.0))); // the farthest is dropped
/// assert_eq!(b.offer(D(5.0)), Err(D(5.0)));
/// assert_eq!(b.sorted(), &[D(1.0), D(2.0)]);
/// ```
#[derive(Clone, Debug)]
pub struct NearestBuffer<T, const N: usize> {
    items: Vec<T, N>,
    /// `items` is a max-heap under `cmp_ranked`: set by the first eviction,
    /// cleared by [`NearestBuffer::sorted`] and [`NearestBuffer::clear`].
    heap: bool,
}

impl<T: Nearest, const N: usize> NearestBuffer<T, N> {
    /// An empty buffer; `const` so a buffer can live in a `static`.
    pub const fn new() -> Self {
        Self { items: Vec::new(), heap: false }
    }

    /// Offers an item: `Ok(())` if it was kept without loss, otherwise
    /// `Err(dropped)` with the item that no longer fits (the offered one or a
    /// farther one it displaced).
    pub fn offer(&mut self, item: T) -> Result<(), T> {
        let Err(item) = self.items.push(item) else {
            return Ok(());
        };
        // Full: the farthest of the N kept items and the offered one goes.
        let items = self.items.as_mut_slice();
        if !self.heap {
            for i in (0..items.len() / 2).rev() {
                sift_down(items, i);
            }
            self.heap = true;
        }
        match items.first_mut() {
            Some(far) if cmp_ranked(&item, far).is_lt() => {
                let dropped = core::mem::replace(far, item);
                sift_down(items, 0);
                Err(dropped)
            }
            _ => Err(item),
        }
    }

    /// Empties the buffer.
    pub fn clear(&mut self) {
        self.items.clear();
        self.heap = false;
    }

    /// Puts the kept items nearest first and returns them.
    ///
    /// Sorts 32-bit words that hold an item's [`Nearest::rank_key`] in the
    /// high bits and its index in the low bits (enough for `N - 1`; on the
    /// stack, 4 bytes per item), orders runs of equal truncated keys by
    /// [`Nearest::cmp_nearest`], then moves each item once into place by
    /// following the permutation's cycles. On a Cortex-M4F this takes
    /// less than half the instructions of sorting the items directly
    /// (`docs/memory.md`).
    pub fn sorted(&mut self) -> &[T] {
        let () = Self::INDEX_FITS;
        self.heap = false;
        let bits = Self::INDEX_BITS;
        let index_mask = ((1u64 << bits) - 1) as u32;
        let items = self.items.as_mut_slice();
        let mut order = [0u32; N];
        let order = &mut order[..items.len()];
        for (k, (o, item)) in order.iter_mut().zip(items.iter()).enumerate() {
            *o = (item.rank_key() & !index_mask) | k as u32; // k < N <= 2^INDEX_BITS
        }
        order.sort_unstable();
        let index = |o: u32| (o & index_mask) as usize;
        for run in order.chunk_by_mut(|a, b| a & !index_mask == b & !index_mask).filter(|run| run.len() > 1) {
            run.sort_unstable_by(|&a, &b| items[index(a)].cmp_nearest(&items[index(b)]));
        }
        // order[j] names the item that belongs at j; a placed one is marked
        // by pointing at itself.
        for start in 0..order.len() {
            if index(order[start]) == start {
                continue;
            }
            let held = items[start];
            let mut j = start;
            loop {
                let from = index(order[j]);
                order[j] = j as u32;
                if from == start {
                    items[j] = held;
                    break;
                }
                items[j] = items[from];
                j = from;
            }
        }
        items
    }

    /// Bits of a sort word that hold the item's index: enough for `N - 1`.
    const INDEX_BITS: u32 = usize::BITS - N.saturating_sub(1).leading_zeros();

    /// A sort word holds any index below `N`.
    const INDEX_FITS: () = assert!(Self::INDEX_BITS <= 32, "NearestBuffer capacity must fit in 32 bits");

    /// The kept items, in no particular order.
    pub fn as_slice(&self) -> &[T] {
        &self.items
    }

    /// Number of kept items.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

impl<T: Nearest, const N: usize> Default for NearestBuffer<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy, Debug, PartialEq)]
    struct Item(f32, u8);
    impl Nearest for Item {
        fn cmp_nearest(&self, o: &Self) -> Ordering {
            self.0.total_cmp(&o.0).then(self.1.cmp(&o.1))
        }
        fn rank_key(&self) -> u32 {
            total_order_key(self.0)
        }
    }

    /// The same order with the default (constant) rank key.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct Unkeyed(Item);
    impl Nearest for Unkeyed {
        fn cmp_nearest(&self, o: &Self) -> Ordering {
            self.0.cmp_nearest(&o.0)
        }
    }

    #[test]
    fn total_order_key_agrees_with_total_cmp() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let specials = [0.0, -0.0, 1.0, -1.0, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, -f32::NAN];
        for _ in 0..100_000 {
            let mut pick = || {
                if rng.gen_bool(0.1) {
                    specials[rng.gen_range(0..specials.len())]
                } else {
                    f32::from_bits(rng.gen())
                }
            };
            let (a, b) = (pick(), pick());
            assert_eq!(total_order_key(a).cmp(&total_order_key(b)), a.total_cmp(&b), "{a:e} vs {b:e}");
        }
    }

    #[test]
    fn keeps_nearest_in_order_whatever_the_offer_order() {
        let items = [Item(4.0, 0), Item(1.0, 0), Item(3.0, 1), Item(3.0, 0), Item(0.5, 0), Item(9.0, 0)];
        let mut forward: NearestBuffer<Item, 3> = NearestBuffer::new();
        let mut backward: NearestBuffer<Item, 3> = NearestBuffer::new();
        let mut dropped = 0;
        for it in items {
            dropped += usize::from(forward.offer(it).is_err());
        }
        for it in items.iter().rev() {
            let _ = backward.offer(*it);
        }
        assert_eq!(dropped, 3);
        assert_eq!(forward.sorted(), &[Item(0.5, 0), Item(1.0, 0), Item(3.0, 0)]);
        assert_eq!(forward.sorted(), backward.sorted());
    }

    #[test]
    fn sorted_equals_a_direct_sort_of_the_items() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let mut b: NearestBuffer<Item, 40> = NearestBuffer::new();
            let len = rng.gen_range(0..=40);
            for _ in 0..len {
                // Few distinct distances, so ties and long cycles are common.
                assert_eq!(b.offer(Item(f32::from(rng.gen_range(0u8..6)), rng.gen_range(0..4))), Ok(()));
            }
            let mut expected = [Item(0.0, 0); 40];
            expected[..len].copy_from_slice(b.as_slice());
            expected[..len].sort_unstable_by(Item::cmp_nearest);
            assert_eq!(b.sorted(), &expected[..len]);
            assert_eq!(b.sorted(), &expected[..len], "sorting twice changes nothing");
            let mut unkeyed: NearestBuffer<Unkeyed, 40> = NearestBuffer::new();
            for &it in b.as_slice().iter().rev() {
                assert_eq!(unkeyed.offer(Unkeyed(it)), Ok(()));
            }
            assert!(unkeyed.sorted().iter().map(|u| u.0).eq(expected[..len].iter().copied()));
        }
    }

    #[test]
    fn a_full_buffer_keeps_the_nearest_of_all_offers() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..2000 {
            let mut keyed: NearestBuffer<Item, 8> = NearestBuffer::new();
            let mut unkeyed: NearestBuffer<Unkeyed, 8> = NearestBuffer::new();
            let mut all = [Item(0.0, 0); 40];
            let len = rng.gen_range(0..=40);
            let mut dropped = 0;
            for slot in &mut all[..len] {
                *slot = Item(f32::from(rng.gen_range(0u8..6)), rng.gen_range(0..4));
                dropped += usize::from(keyed.offer(*slot).is_err());
                let _ = unkeyed.offer(Unkeyed(*slot));
            }
            all[..len].sort_unstable_by(Item::cmp_nearest);
            let kept = len.min(8);
            assert_eq!(dropped, len - kept);
            assert_eq!(keyed.sorted(), &all[..kept]);
            assert!(unkeyed.sorted().iter().map(|u| u.0).eq(all[..kept].iter().copied()));
        }
    }

    #[test]
    fn sorting_between_offers_keeps_the_nearest() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        for _ in 0..500 {
            let mut b: NearestBuffer<Item, 5> = NearestBuffer::new();
            let mut all = [Item(0.0, 0); 30];
            for k in 0..all.len() {
                all[k] = Item(f32::from(rng.gen_range(0u8..20)), rng.gen_range(0..3));
                let _ = b.offer(all[k]);
                if rng.gen_bool(0.3) {
                    let mut seen = all;
                    seen[..=k].sort_unstable_by(Item::cmp_nearest);
                    assert_eq!(b.sorted(), &seen[..(k + 1).min(5)], "after {} offers", k + 1);
                }
            }
            all.sort_unstable_by(Item::cmp_nearest);
            assert_eq!(b.sorted(), &all[..5]);
        }
    }

    #[test]
    fn zero_capacity_drops_everything() {
        let mut b: NearestBuffer<Item, 0> = NearestBuffer::new();
        assert_eq!(b.offer(Item(1.0, 0)), Err(Item(1.0, 0)));
        assert!(b.is_empty());
    }
}
