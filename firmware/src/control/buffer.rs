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

/// Restores the max-heap property of `words` below `i` (the word that
/// ranks last at the root) under the order `farther(a, b)`: `a` ranks after `b`.
fn sift_down(words: &mut [u32], mut i: usize, farther: &impl Fn(u32, u32) -> bool) {
    loop {
        let left = 2 * i + 1;
        let Some(&l) = words.get(left) else { return };
        let (child, c) = match words.get(left + 1) {
            Some(&r) if farther(r, l) => (left + 1, r),
            _ => (left, l),
        };
        if farther(c, words[i]) {
            words.swap(i, child);
            i = child;
        } else {
            return;
        }
    }
}

/// Arranges `words` as a max-heap under `farther` (O(n)).
fn heapify(words: &mut [u32], farther: &impl Fn(u32, u32) -> bool) {
    for i in (0..words.len() / 2).rev() {
        sift_down(words, i, farther);
    }
}

/// Sorts `words` ascending as integers: Shell's sort with Ciura's gaps
/// (in place, no extra memory, about n^1.3 comparisons for the buffer
/// sizes here whatever the input order, heaps included).
fn shell_sort(words: &mut [u32]) {
    for gap in [57, 23, 10, 4, 1] {
        for i in gap..words.len() {
            let w = words[i];
            let mut j = i;
            while j >= gap && words[j - gap] > w {
                words[j] = words[j - gap];
                j -= gap;
            }
            words[j] = w;
        }
    }
}

/// Sorts `words` ascending as integers, words distinct (each holds its
/// item's index): on the robot by [`shell_sort`]; on a host, buffers of up
/// to 32 words by [`rank_sort`], whose comparisons SIMD lanes take several
/// at a time with no branch to mispredict. Both give the one ascending
/// order of the words (tested against each other).
#[inline]
fn sort_words(words: &mut [u32]) {
    #[cfg(not(target_os = "none"))]
    {
        if words.len() <= 16 {
            return rank_sort::<16>(words);
        }
        if words.len() <= 32 {
            return rank_sort::<32>(words);
        }
    }
    shell_sort(words)
}

/// Sorts at most `M` distinct `words` ascending: each word goes to its
/// rank, the number of words below it (a counting sort by comparisons,
/// M x n of them, over a copy padded to `M` with words above every other).
/// Longer input is left as it is.
#[cfg(not(target_os = "none"))]
#[inline(always)]
fn rank_sort<const M: usize>(words: &mut [u32]) {
    let n = words.len();
    if n > M {
        return;
    }
    let mut padded = [u32::MAX; M];
    padded[..n].copy_from_slice(words);
    debug_assert!(
        padded[..n].iter().enumerate().all(|(i, w)| !padded[..i].contains(w)),
        "rank words are distinct (each holds its item's index)"
    );
    for &w in &padded[..n] {
        // Words above and padding count nothing: u32::MAX is below none.
        let mut rank = 0u32;
        for &v in &padded {
            rank += u32::from(v < w);
        }
        let rank = rank as usize;
        // Distinct words' ranks are 0..n, each once.
        if let Some(slot) = words.get_mut(rank) {
            *slot = w;
        }
    }
}

/// Sorts each run of words with equal truncated keys (`key_mask` keeps the
/// key bits) by `farther`: insertion sort, the runs being short (ties).
#[cfg_attr(not(target_os = "none"), inline(always))]
fn sort_ties(words: &mut [u32], key_mask: u32, farther: &impl Fn(u32, u32) -> bool) {
    for i in 1..words.len() {
        let w = words[i];
        let mut j = i;
        while j > 0 && words[j - 1] & key_mask == w & key_mask && farther(words[j - 1], w) {
            words[j] = words[j - 1];
            j -= 1;
        }
        words[j] = w;
    }
}

/// An `f32`'s IEEE total order as a `u32`: `total_order_key(a) <
/// total_order_key(b)` exactly when `a.total_cmp(&b)` is `Less`.
///
/// ```
/// use flocktune_firmware::control::buffer::total_order_key;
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

/// Where [`NearestBuffer::offer_placed`] put an item.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placed<T> {
    /// Kept at this index without loss.
    Kept(usize),
    /// Kept at this index, where it displaced the item handed back.
    Displaced(usize, T),
    /// Not kept: the buffer is full of nearer items.
    Refused(T),
}

/// Holds at most `N` items: the nearest of those offered.
///
/// When full, offering an item drops the farthest of the `N + 1` and hands
/// it back, like heapless's `Vec::push` hands back what did not fit. Items
/// stay where they arrived; beside them the buffer keeps one 32-bit rank
/// word per item (the item's [`Nearest::rank_key`] in the high bits, its
/// index in the low bits). The first eviction arranges the words as a
/// max-heap (farthest first, equal truncated keys told apart by
/// [`Nearest::cmp_nearest`]), so each eviction moves words, not items, and
/// costs O(log N) comparisons; [`NearestBuffer::ranked`] sorts the words
/// and reads the items through them. Because the order is total, the
/// ranked contents do not depend on the order of the offers.
///
/// ```
/// use core::cmp::Ordering;
/// use flocktune_firmware::control::buffer::{Nearest, NearestBuffer};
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
/// assert!(b.ranked().eq(&[D(1.0), D(2.0)]));
/// ```
#[derive(Clone, Debug)]
pub struct NearestBuffer<T, const N: usize> {
    items: Vec<T, N>,
    /// `words[..items.len()]`: one rank word per item, each index once.
    words: [u32; N],
    /// How `items` and `words` are arranged.
    arrangement: Arrangement,
}

/// How a [`NearestBuffer`]'s items and rank words are arranged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Arrangement {
    /// Items in arrival order, words unordered.
    Arrival,
    /// Words a max-heap (farthest at the root): from the first eviction on.
    Heap,
    /// Words nearest first: after [`NearestBuffer::ranked`], until the
    /// next offer.
    Sorted,
}

impl<T: Nearest, const N: usize> NearestBuffer<T, N> {
    /// An empty buffer; `const` so a buffer can live in a `static`.
    pub const fn new() -> Self {
        let () = Self::INDEX_FITS;
        Self { items: Vec::new(), words: [0; N], arrangement: Arrangement::Arrival }
    }

    /// Bits of a rank word that hold the item's index: enough for `N - 1`.
    const INDEX_BITS: u32 = usize::BITS - N.saturating_sub(1).leading_zeros();

    /// A rank word holds any index below `N`.
    const INDEX_FITS: () = assert!(Self::INDEX_BITS <= 32, "NearestBuffer capacity must fit in 32 bits");

    /// The low bits of a rank word, which hold the index.
    const INDEX_MASK: u32 = ((1u64 << Self::INDEX_BITS) - 1) as u32;

    /// Offers an item: `Ok(())` if it was kept without loss, otherwise
    /// `Err(dropped)` with the item that no longer fits (the offered one or a
    /// farther one it displaced).
    #[inline]
    pub fn offer(&mut self, item: T) -> Result<(), T> {
        match self.offer_placed(item) {
            Placed::Kept(_) => Ok(()),
            Placed::Displaced(_, dropped) | Placed::Refused(dropped) => Err(dropped),
        }
    }

    /// [`NearestBuffer::offer`], saying where the item went: the index it
    /// holds in [`NearestBuffer::as_slice`] until the buffer is cleared or
    /// it is displaced (items never move), so a caller can keep data of its
    /// own beside each item, by index.
    #[inline]
    pub fn offer_placed(&mut self, item: T) -> Placed<T> {
        let k = self.items.len();
        let key = item.rank_key() & !Self::INDEX_MASK;
        let Err(item) = self.items.push(item) else {
            // k < N: the push succeeded, and a full buffer is never pushed
            // to, so the words were not a heap.
            if let Some(w) = self.words.get_mut(k) {
                *w = key | k as u32;
            }
            self.arrangement = Arrangement::Arrival;
            return Placed::Kept(k);
        };
        self.offer_full(item, key)
    }

    /// [`NearestBuffer::offer_placed`] into a full buffer: the farthest of
    /// the N kept items and the offered one (whose truncated key is `key`)
    /// goes. Out of line on hosted targets, so that the offer's usual path
    /// stays small enough to inline into the caller's scan.
    #[cfg_attr(not(target_os = "none"), inline(never))]
    #[cfg_attr(target_os = "none", inline)]
    fn offer_full(&mut self, item: T, key: u32) -> Placed<T> {
        let (items, words) = (self.items.as_mut_slice(), &mut self.words[..]);
        if self.arrangement != Arrangement::Heap {
            heapify(words, &Self::farther(items));
            self.arrangement = Arrangement::Heap;
        }
        let Some(&root) = words.first() else { return Placed::Refused(item) };
        let far = (root & Self::INDEX_MASK) as usize;
        // Truncated keys decide when they differ; equal ones, the full order.
        let root_key = root & !Self::INDEX_MASK;
        match items.get_mut(far) {
            Some(kept) if key < root_key || (key == root_key && cmp_ranked(&item, kept).is_lt()) => {
                let dropped = core::mem::replace(kept, item);
                words[0] = key | far as u32;
                sift_down(words, 0, &Self::farther(items));
                Placed::Displaced(far, dropped)
            }
            _ => Placed::Refused(item),
        }
    }

    /// The order of rank words over `items`: `farther(a, b)` when `a`'s item
    /// ranks after `b`'s (truncated keys first, then the full order).
    fn farther(items: &[T]) -> impl Fn(u32, u32) -> bool + '_ {
        move |a, b| {
            let (ka, kb) = (a & !Self::INDEX_MASK, b & !Self::INDEX_MASK);
            if ka != kb {
                return ka > kb;
            }
            let item = |w: u32| items.get((w & Self::INDEX_MASK) as usize);
            matches!((item(a), item(b)), (Some(x), Some(y)) if x.cmp_nearest(y).is_gt())
        }
    }

    /// Empties the buffer.
    pub fn clear(&mut self) {
        self.items.clear();
        self.arrangement = Arrangement::Arrival;
    }

    /// The kept items, nearest first.
    ///
    /// Sorts the rank words (4 bytes each, kept beside the items) as
    /// integers and orders runs of equal truncated keys by
    /// [`Nearest::cmp_nearest`]; the items stay where they are and the
    /// iterator reads them through the words. A second call without an
    /// offer in between sorts nothing. On a Cortex-M4F this and the word
    /// heap took the 64/8 control step from 29,498 to 24,936 instructions
    /// and the 32/8 one from 31,012 to 19,805, and link none of core's
    /// sort code (`docs/benchmarks.md`).
    #[cfg_attr(not(target_os = "none"), inline(always))]
    pub fn ranked(&mut self) -> Ranked<'_, T> {
        let items = self.items.as_slice();
        let order = &mut self.words[..items.len()];
        if self.arrangement != Arrangement::Sorted {
            sort_words(order);
            sort_ties(order, !Self::INDEX_MASK, &Self::farther(items));
            self.arrangement = Arrangement::Sorted;
        }
        Ranked { items, words: order.iter(), index_mask: Self::INDEX_MASK }
    }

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

/// The items of a [`NearestBuffer`], nearest first
/// ([`NearestBuffer::ranked`]).
#[derive(Clone, Debug)]
pub struct Ranked<'a, T> {
    items: &'a [T],
    words: core::slice::Iter<'a, u32>,
    index_mask: u32,
}

impl<'a, T> Iterator for Ranked<'a, T> {
    type Item = &'a T;

    fn next(&mut self) -> Option<&'a T> {
        // Every word names a kept item; `get` keeps that from being a panic.
        self.words.next().and_then(|&w| self.items.get((w & self.index_mask) as usize))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        self.words.size_hint()
    }
}

impl<T> ExactSizeIterator for Ranked<'_, T> {}

impl<'a, T> Ranked<'a, T> {
    /// The same items, each with its index in the buffer's
    /// [`NearestBuffer::as_slice`] (the index [`NearestBuffer::offer_placed`]
    /// reported).
    pub fn indexed(self) -> Indexed<'a, T> {
        Indexed(self)
    }
}

/// The items of a [`NearestBuffer`], nearest first, with their indices
/// ([`Ranked::indexed`]).
#[derive(Clone, Debug)]
pub struct Indexed<'a, T>(Ranked<'a, T>);

impl<'a, T> Iterator for Indexed<'a, T> {
    type Item = (usize, &'a T);

    fn next(&mut self) -> Option<(usize, &'a T)> {
        let r = &mut self.0;
        r.words.next().and_then(|&w| {
            let i = (w & r.index_mask) as usize;
            Some((i, r.items.get(i)?))
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        self.0.size_hint()
    }
}

impl<T> ExactSizeIterator for Indexed<'_, T> {}

impl<T: Nearest, const N: usize> Default for NearestBuffer<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The host's sort of small buffers gives Shell's sort's order, word
    /// for word, for distinct words of every length it takes (u32::MAX,
    /// its padding, among them).
    #[cfg(not(target_os = "none"))]
    #[test]
    fn rank_sort_gives_shell_sorts_order() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(26);
        for case in 0..20_000 {
            let n = rng.gen_range(0..=33);
            let mut words: Vec<u32, 40> = Vec::new();
            while words.len() < n {
                let w = match rng.gen_range(0..4) {
                    0 => u32::MAX - rng.gen_range(0..3),
                    1 => rng.gen_range(0..8),
                    _ => rng.gen(),
                };
                if !words.contains(&w) {
                    let _ = words.push(w);
                }
            }
            let mut expected = words.clone();
            shell_sort(&mut expected);
            assert!(expected.windows(2).all(|p| p[0] < p[1]), "case {case}");
            let mut got = words.clone();
            sort_words(&mut got);
            assert_eq!(got, expected, "case {case}");
            if n <= 16 {
                let mut got = words.clone();
                rank_sort::<16>(&mut got);
                assert_eq!(got, expected, "case {case}");
            }
        }
    }

    /// The buffer's ranked items, copied out.
    fn ranked<T: Nearest, const N: usize>(b: &mut NearestBuffer<T, N>) -> Vec<T, 64> {
        b.ranked().copied().collect()
    }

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
        assert_eq!(ranked(&mut forward).as_slice(), &[Item(0.5, 0), Item(1.0, 0), Item(3.0, 0)]);
        assert_eq!(ranked(&mut forward).as_slice(), ranked(&mut backward).as_slice());
    }

    #[test]
    fn ranked_equals_a_direct_sort_of_the_items() {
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
            assert_eq!(ranked(&mut b).as_slice(), &expected[..len]);
            assert_eq!(ranked(&mut b).as_slice(), &expected[..len], "ranking twice changes nothing");
            let mut unkeyed: NearestBuffer<Unkeyed, 40> = NearestBuffer::new();
            for &it in b.as_slice().iter().rev() {
                assert_eq!(unkeyed.offer(Unkeyed(it)), Ok(()));
            }
            assert!(unkeyed.ranked().map(|u| u.0).eq(expected[..len].iter().copied()));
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
            assert_eq!(ranked(&mut keyed).as_slice(), &all[..kept]);
            assert!(unkeyed.ranked().map(|u| u.0).eq(all[..kept].iter().copied()));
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
                    assert_eq!(ranked(&mut b).as_slice(), &seen[..(k + 1).min(5)], "after {} offers", k + 1);
                }
            }
            all.sort_unstable_by(Item::cmp_nearest);
            assert_eq!(ranked(&mut b).as_slice(), &all[..5]);
        }
    }

    #[test]
    fn zero_capacity_drops_everything() {
        let mut b: NearestBuffer<Item, 0> = NearestBuffer::new();
        assert_eq!(b.offer(Item(1.0, 0)), Err(Item(1.0, 0)));
        assert!(b.is_empty());
    }
}
