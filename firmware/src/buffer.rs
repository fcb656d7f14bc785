//! A fixed-capacity buffer that keeps the nearest items it is offered.

use core::cmp::Ordering;
use heapless::Vec;

/// Items that a [`NearestBuffer`] can rank: nearest first, ties broken by a
/// total order on the item's contents, so the kept set and its order do not
/// depend on the order in which items were offered.
pub trait Nearest: Copy {
    /// Compares two items; `Less` means `self` is nearer.
    fn cmp_nearest(&self, other: &Self) -> Ordering;
}

/// Holds at most `N` items: the nearest of those offered.
///
/// When full, offering an item drops the farthest of the `N + 1` and hands
/// it back, like heapless's `Vec::push` hands back what did not fit.
/// Items are kept in arrival order and put nearest first by
/// [`NearestBuffer::sorted`]; because the order is total, the sorted
/// contents do not depend on the order of the offers.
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
}

impl<T: Nearest, const N: usize> NearestBuffer<T, N> {
    /// An empty buffer; `const` so a buffer can live in a `static`.
    pub const fn new() -> Self {
        Self { items: Vec::new() }
    }

    /// Offers an item: `Ok(())` if it was kept without loss, otherwise
    /// `Err(dropped)` with the item that no longer fits (the offered one or a
    /// farther one it displaced).
    pub fn offer(&mut self, item: T) -> Result<(), T> {
        let Err(item) = self.items.push(item) else {
            return Ok(());
        };
        // Full: the farthest of the N kept items and the offered one goes.
        let farthest =
            self.items
                .iter_mut()
                .reduce(|far, x| if x.cmp_nearest(far) == Ordering::Greater { x } else { far });
        match farthest {
            Some(far) if item.cmp_nearest(far) == Ordering::Less => Err(core::mem::replace(far, item)),
            _ => Err(item),
        }
    }

    /// Empties the buffer.
    pub fn clear(&mut self) {
        self.items.clear();
    }

    /// Puts the kept items nearest first and returns them.
    pub fn sorted(&mut self) -> &[T] {
        self.items.sort_unstable_by(T::cmp_nearest);
        &self.items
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
    fn zero_capacity_drops_everything() {
        let mut b: NearestBuffer<Item, 0> = NearestBuffer::new();
        assert_eq!(b.offer(Item(1.0, 0)), Err(Item(1.0, 0)));
        assert!(b.is_empty());
    }
}
