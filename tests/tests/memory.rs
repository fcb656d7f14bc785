//! The controller's memory is fixed by its type: check it for a few capacities.

use flocktune_firmware::control::neighbour::KEEPS_SENT_ACCELERATIONS;
use flocktune_firmware::{BetaAgent, Controller, Neighbour};
use std::mem::{align_of, size_of};

/// What a controller with capacities N and K must weigh: the empty
/// controller plus exactly N neighbours and K beta-agents, each with its
/// 4-byte rank word, and, where the build keeps them (the host's, not an
/// image's), N sent accelerations of D f32 with a flag byte each (rule
/// S15), rounded up to the alignment. Nothing is allocated elsewhere (the
/// crate has no `alloc`).
fn predicted<const D: usize, const N: usize, const K: usize>() -> usize {
    let word = size_of::<u32>();
    let sent = if KEEPS_SENT_ACCELERATIONS { 4 * D + 1 } else { 0 };
    let bytes = size_of::<Controller<D, 0, 0>>()
        + N * (size_of::<Neighbour<D>>() + word + sent)
        + K * (size_of::<BetaAgent<D>>() + word);
    bytes.next_multiple_of(align_of::<Controller<D, N, K>>())
}

#[test]
fn items_are_their_state_and_a_distance() {
    // q and p (D f32 each) and the squared distance used for ranking (a
    // sent acceleration is kept beside the buffer, not in its items).
    assert_eq!(size_of::<Neighbour<2>>(), 20);
    assert_eq!(size_of::<Neighbour<3>>(), 28);
    assert_eq!(size_of::<BetaAgent<2>>(), 20);
    assert_eq!(size_of::<BetaAgent<3>>(), 28);
}

/// The controller weighs its buffers and no more: [`predicted`], less at
/// most the padding the compiler finds a use for (one alignment).
fn weighs_its_buffers<const D: usize, const N: usize, const K: usize>() {
    let (got, most) = (size_of::<Controller<D, N, K>>(), predicted::<D, N, K>());
    let align = align_of::<Controller<D, N, K>>();
    assert!(got <= most && most - got <= align, "Controller<{D}, {N}, {K}>: {got} bytes, {most} predicted");
}

#[test]
fn controller_size_is_the_empty_controller_plus_its_buffers() {
    weighs_its_buffers::<2, 8, 2>();
    weighs_its_buffers::<2, 9, 2>();
    weighs_its_buffers::<2, 32, 8>();
    weighs_its_buffers::<2, 64, 16>();
    weighs_its_buffers::<3, 32, 8>();
    weighs_its_buffers::<3, 64, 16>();
}

/// Literal sizes on a 64-bit host (the length words are 8 bytes there; on
/// a 32-bit MCU they are 4). Recorded in `docs/memory.md`.
#[cfg(target_pointer_width = "64")]
#[test]
fn controller_sizes_on_a_64_bit_host() {
    assert_eq!(size_of::<Controller<2, 0, 0>>(), 192);
    assert_eq!(size_of::<Controller<2, 8, 2>>(), 504);
    assert_eq!(size_of::<Controller<2, 32, 8>>(), 1440);
    assert_eq!(size_of::<Controller<2, 64, 16>>(), 2688);
    assert_eq!(size_of::<Controller<3, 32, 8>>(), 1896);
    assert_eq!(size_of::<flocktune::sim::RobotController<2>>(), 2496);
}
