//! What this build of the firmware runs, by its cargo features: the one
//! rule an image's boot, its updates over the link and `flocktune flash`
//! (from an image's markers) apply to a blob.

use crate::control::safety::sampled::World;
use crate::deploy::blob::ValidBlob;

/// Whether this build serves flocks of `dimension` (2 with the `planar`
/// feature, 3 with `spatial`).
pub const fn serves(dimension: u8) -> bool {
    (dimension == 2 && cfg!(feature = "planar")) || (dimension == 3 && cfg!(feature = "spatial"))
}

/// Why a robot on an image cannot run the barriers of a blob's sampled
/// `world`, if it cannot: in a world that loses messages rule S13 keeps
/// each neighbour's last message by its identity, which sense frames do
/// not carry; a braking check that takes the accelerations neighbours
/// send (rule S15) needs an image that `takes_accelerations` (built with
/// the `sent-accelerations` feature). What the image, `flocktune flash`
/// and `flocktune hil` refuse.
pub fn unrunnable_barriers(world: Option<&World>, takes_accelerations: bool) -> Option<&'static str> {
    let w = world?;
    if w.loses_messages() {
        return Some(
            "the gains' sampled barriers remember lost messages (rule S13), which robots on images cannot: sense frames carry no neighbour identities",
        );
    }
    (w.cooperation.sends_accelerations() && !takes_accelerations).then_some(
        "the gains' braking check takes the accelerations neighbours send (rule S15), which this image is built without (its sent-accelerations feature)",
    )
}

/// Why this build cannot run a valid `blob`, if it cannot: a dimension it
/// does not serve, a safety filter it is built without, or barriers a
/// robot on an image cannot keep ([`unrunnable_barriers`]). A booting
/// image refuses such gains, and a robot refuses them as an update.
pub fn unrunnable(blob: &ValidBlob) -> Option<&'static str> {
    let record = blob.record();
    if !serves(record.dimension) {
        return Some(if cfg!(feature = "planar") {
            "the gains are for a 3-D flock; this image serves 2-D flocks only"
        } else {
            "the gains are for a 2-D flock; this image serves 3-D flocks only"
        });
    }
    if record.safety.is_some() && !cfg!(feature = "safety-filter") {
        return Some("the gains ask for the safety filter, which this image is built without");
    }
    unrunnable_barriers(record.world.as_ref(), crate::control::neighbour::KEEPS_SENT_ACCELERATIONS)
}
