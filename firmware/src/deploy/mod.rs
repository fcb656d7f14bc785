//! What puts gains on a robot and decides whether it runs them: the gain
//! blob, the policy a certificate is held to, signatures and trusted keys,
//! the two gain slots, updates over the link, and the boot line.
//!
//! - [`blob`]: the gain blob flashed onto a robot: encoding, decoding,
//!   validation, and the digest that binds a certificate to its gains;
//! - [`policy`]: what a certificate may claim and when it suffices, on the robot and the host;
//! - [`trust`]: signed gain blobs and the keys an image trusts;
//! - [`slots`]: the two gain slots and two key sectors in NOR flash, booted newest-valid-first;
//! - [`update`]: gain updates over the link: chunks, the checks, the install;
//! - [`board`]: the boards an image is built for, and where each keeps its slots;
//! - [`boot`]: the line the firmware image reports at boot;
//! - [`build`]: what this build of the firmware runs, by its features.

pub mod blob;
pub mod board;
pub mod boot;
pub mod build;
pub mod policy;
pub mod slots;
pub mod trust;
pub mod update;
