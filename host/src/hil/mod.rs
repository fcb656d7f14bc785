//! Hardware in the loop: robots of a simulated flock controlled by
//! firmware images under QEMU, compared step by step with the all-native
//! run of the same spec.
//!
//! - [`link`]: one robot's QEMU process and the frame exchange over its UART;
//! - [`flashed`]: the image a run boots: as given, or with the run's gains;
//! - [`remote`]: robots 0..K of a flock on their links, with counters;
//! - [`report`]: the lockstep comparison with the native run and the HIL report;
//! - [`update`]: gain updates over a robot's link, in chunks, checked first.

pub mod flashed;
pub mod link;
pub mod remote;
pub mod report;
pub mod update;

pub use link::{qemu_machine, Exchange, Fault, HilError, QemuLink, QEMU_MACHINE};
pub use remote::{Failure, HilRemote, HilStats};
pub use report::{compare_with_native, Comparison, HilReport};
pub use update::{
    check_update, push_update, update_robot, Checked, Expected, Pushed, UpdateError, UpdateOptions,
    UpdateRobotError, Updated,
};
