//! Types that the flocktune firmware and host agree on.
//!
//! Everything here is `no_std` and allocation-free so that the same
//! definitions serve the controller on a robot and the simulator on a host:
//!
//! - [`FlockParams`]: the flocking parameters of Olfati-Saber's algorithm
//!   (d, r, eps, a, b, both bump widths h, d', r'), validated once into
//!   [`ValidParams`];
//! - [`Gains`]: the six gains of equation (4) of La & Sheng (2009),
//!   validated once into [`ValidGains`]; the paper's Table I is [`TABLE_I`];
//! - [`GainRecord`]: tuned gains with what they were tuned for (the
//!   robot among it) and how they were verified, the payload of a gain
//!   blob ([`record::GainRecordV4`], [`record::GainRecordV3`], [`record::GainRecordV2`] and
//!   [`record::GainRecordV1`] for the older blobs);
//! - [`robot`]: the robot's body and actuator limits ([`RobotModel`]) and
//!   its sensing noise, delay and loss ([`Disturbance`]);
//! - [`barriers`]: the sampled world a safety filter's barriers are
//!   derived for, which a gain blob may name;
//! - [`certificate`]: what a Monte-Carlo verification of a gain set found,
//!   on what, and the digest of what it certifies;
//! - [`risk`]: the bound a certificate puts on the risk of one run;
//! - [`digits`]: integers written as digits without `core::fmt`'s integer formatting;
//! - [`verdict`]: why gains are not certified under a robot's policy;
//! - [`wide`]: the serde form of seeds in formats whose integers are narrower;
//! - [`conditions`]: how a verification's trials were simulated;
//! - [`frame`]: the frames on a robot's link: hardware-in-the-loop sense
//!   and control frames, and gain updates;
//! - [`update`]: gain updates over the link, in chunks;
//! - [`scenario`]: the description of an experiment (target path,
//!   obstacles, spawn box, flock size).
#![no_std]
#![deny(missing_docs)]

pub mod barriers;
pub mod certificate;
pub mod conditions;
pub mod digits;
pub mod frame;
pub mod gains;
pub mod params;
pub mod record;
pub mod risk;
pub mod robot;
pub mod scenario;
pub mod update;
pub mod verdict;
pub mod wide;

pub use certificate::{Certificate, CertificateError};
pub use gains::{GainField, Gains, GainsError, ValidGains, TABLE_I};
pub use params::{FlockParams, ParamField, ParamsError, ValidParams};
pub use record::GainRecord;
pub use robot::{Disturbance, RobotModel, SafetySettings, ValidRobot};
