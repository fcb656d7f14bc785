//! A run's options as the command line and the Python package give them,
//! and the validated run they ask for: the argument groups `simulate`,
//! `verify`, `hil` and `optimize` share ([`args`], [`robot`], their value
//! parsers in [`parse`]), `optimize`'s own ([`optimize`]) and `verify`'s ([`verify`]), and [`spec::build_spec`], which turns them into
//! a [`crate::sim::RunSpec`] with a gain blob's own conditions unless an
//! option overrides one (rule V5), saying what it departs from.

pub mod args;
pub mod optimize;
pub mod parse;
pub mod robot;
pub mod spec;
pub mod verify;

use crate::input::InputError;
use crate::sim::{Integrator, SpecError};
use flocktune_shared::robot::{DisturbanceError, RobotError};
use flocktune_shared::ParamsError;
use std::fmt;

/// Why a run's options ask for no run.
#[derive(Debug)]
#[non_exhaustive]
pub enum OptionsError {
    /// A scenario, gains or start-positions file could not be used.
    Input(InputError),
    /// The scenario's flocking parameters are invalid.
    Params(ParamsError),
    /// The robot the options give is invalid.
    Robot(RobotError),
    /// The sensing disturbances the options give are invalid.
    Disturbance(DisturbanceError),
    /// `--substeps` with an integrator that has none: one `--integrator`
    /// `named`, else the run's default.
    SubstepsWithout {
        /// The integrator.
        integrator: Integrator,
        /// Whether `--integrator` named it.
        named: bool,
    },
    /// A flag of the sampled barriers without them.
    NeedsSampledBarriers(SampledFlag),
    /// A flag of the safety filter's sampled barriers where no filter runs.
    NeedsSafetyFilter {
        /// `--barriers sampled` (else the cooperation or sight flags).
        barriers: bool,
    },
    /// The run is invalid.
    Spec(SpecError),
    /// The run is invalid with the safety filter the gain blob asks for.
    FilterOfBlob(SpecError),
    /// The worker threads could not be started.
    Threads(rayon::ThreadPoolBuildError),
    /// `--no-safety-filter` for a job that runs none unless asked (optimize).
    NoFilterToTurnOff,
}

/// The flags that apply to sampled barriers only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SampledFlag {
    /// `--uncooperative-neighbours` (rule S11).
    UncooperativeNeighbours,
    /// `--keep-within-sight` (rule S12).
    KeepWithinSight,
    /// `--braking-check` (rule S14).
    BrakingCheck,
}

impl fmt::Display for OptionsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::Params(_) => f.write_str("invalid flocking parameters"),
            Self::Robot(_) => f.write_str("invalid robot model"),
            Self::Disturbance(_) => f.write_str("invalid disturbance model"),
            Self::SubstepsWithout { integrator: Integrator::Paper, named: true } => {
                f.write_str("--substeps applies to --integrator symplectic; the paper's update has none")
            }
            Self::SubstepsWithout { integrator: Integrator::Exact, named: true } => {
                f.write_str("--substeps applies to --integrator symplectic; the exact motion has none")
            }
            Self::SubstepsWithout { .. } => {
                f.write_str("--substeps applies to --integrator symplectic, which this run does not use")
            }
            Self::NeedsSampledBarriers(SampledFlag::UncooperativeNeighbours) => f.write_str(
                "--uncooperative-neighbours applies to sampled barriers (rule S11; --barriers sampled); the continuous barriers always share",
            ),
            Self::NeedsSampledBarriers(SampledFlag::KeepWithinSight) => {
                f.write_str("--keep-within-sight applies to sampled barriers (rule S12; --barriers sampled)")
            }
            Self::NeedsSampledBarriers(SampledFlag::BrakingCheck) => {
                f.write_str("--braking-check applies to sampled barriers (rule S14; --barriers sampled)")
            }
            Self::NeedsSafetyFilter { barriers: true } => {
                f.write_str("--barriers sampled: no safety filter runs (--safety-filter turns it on)")
            }
            Self::NeedsSafetyFilter { barriers: false } => f.write_str(
                "--uncooperative-neighbours, --keep-within-sight and --braking-check apply to the safety filter's sampled barriers, and no safety filter runs",
            ),
            Self::Spec(e) => e.fmt(f),
            Self::FilterOfBlob(_) => {
                f.write_str("the gains ask for the safety filter (--no-safety-filter runs without it)")
            }
            Self::Threads(_) => f.write_str("cannot start worker threads"),
            Self::NoFilterToTurnOff => f.write_str(
                "--no-safety-filter: optimize runs no safety filter unless --safety-filter asks for one",
            ),
        }
    }
}

impl std::error::Error for OptionsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Input(e) => e.source(),
            Self::Params(e) => Some(e),
            Self::Robot(e) => Some(e),
            Self::Disturbance(e) => Some(e),
            Self::Spec(e) => e.source(),
            Self::FilterOfBlob(e) => Some(e),
            Self::Threads(e) => Some(e),
            _ => None,
        }
    }
}

impl From<InputError> for OptionsError {
    fn from(e: InputError) -> Self {
        Self::Input(e)
    }
}

pub use crate::notes::{Note, NoteLevel};
