//! The controller's memory is fixed by its type: check it for a few capacities.

use flocktune_firmware::{BetaAgent, Controller, Neighbour};
use std::mem::{align_of, size_of};

/// What a controller with capacities N and K must weigh: the empty
/// controller plus exactly N neighbours and K beta-agents, each with its
/// 4-byte rank word, rounded up to the alignment. Nothing is allocated
/// elsewhere (the crate has no `alloc`).
fn predicted<const D: usize, const N: usize, const K: usize>() -> usize {
    let word = size_of::<u32>();
    let bytes = size_of::<Controller<D, 0, 0>>()
        + N * (size_of::<Neighbour<D>>() + word)
        + K * (size_of::<BetaAgent<D>>() + word);
    bytes.next_multiple_of(align_of::<Controller<D, N, K>>())
}

#[test]
fn items_are_their_state_and_a_distance() {
    // q and p (D f32 each) and the squared distance used for ranking.
    assert_eq!(size_of::<Neighbour<2>>(), 20);
    assert_eq!(size_of::<Neighbour<3>>(), 28);
    assert_eq!(size_of::<BetaAgent<2>>(), 20);
    assert_eq!(size_of::<BetaAgent<3>>(), 28);
}

#[test]
fn controller_size_is_the_empty_controller_plus_its_buffers() {
    assert_eq!(size_of::<Controller<2, 8, 2>>(), predicted::<2, 8, 2>());
    assert_eq!(size_of::<Controller<2, 9, 2>>(), predicted::<2, 9, 2>());
    assert_eq!(size_of::<Controller<2, 32, 8>>(), predicted::<2, 32, 8>());
    assert_eq!(size_of::<Controller<2, 64, 16>>(), predicted::<2, 64, 16>());
    assert_eq!(size_of::<Controller<3, 32, 8>>(), predicted::<3, 32, 8>());
    assert_eq!(size_of::<Controller<3, 64, 16>>(), predicted::<3, 64, 16>());
}

/// Literal sizes on a 64-bit host (the length words are 8 bytes there; on
/// a 32-bit MCU they are 4). Recorded in `docs/memory.md`.
#[cfg(target_pointer_width = "64")]
#[test]
fn controller_sizes_on_a_64_bit_host() {
    assert_eq!(size_of::<Controller<2, 0, 0>>(), 192);
    assert_eq!(size_of::<Controller<2, 8, 2>>(), 432);
    assert_eq!(size_of::<Controller<2, 32, 8>>(), 1152);
    assert_eq!(size_of::<Controller<2, 64, 16>>(), 2112);
    assert_eq!(size_of::<Controller<3, 32, 8>>(), 1480);
    assert_eq!(size_of::<flocktune::sim::RobotController<2>>(), 1920);
}
