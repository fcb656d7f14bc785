//! Host side of flocktune: simulate flocks of firmware controllers, tune
//! their gains, and deploy them.
//!
//! The modules, from the bottom up (each uses only those above it):
//!
//! - [`files`], [`limits`], [`notes`]: atomic files and folders, bounded
//!   reads; every user-given count's upper bound; the notes and warnings
//!   said beside results;
//! - [`sim`]: the simulated world (spec, layout, target, obstacles, cell
//!   list, integrators, remote robots) stepping firmware controllers, a
//!   step's robots in parallel;
//! - [`metrics`]: what each step and a whole run measure (CoM, F, Tcf,
//!   contacts, clearances, components) and the warnings a run calls for;
//! - [`run`]: a run from start to end, each step shown to an observer;
//! - [`input`]: the user's files (scenarios, gains, start positions);
//! - [`cluster`]: simulations spread over the processes of an MPI job (or
//!   one process), their results gathered in order;
//! - [`verify`]: Monte-Carlo verification of a gain set over random trials;
//! - [`optimize`]: the paper's genetic algorithm, its fitness and checkpoints;
//! - [`image`]: the gain slots and trusted keys of a firmware image;
//! - [`signing`]: key pairs in files, gain blobs signed with them;
//! - [`hil`]: robots on firmware images under QEMU, compared with the native
//!   run; gain updates over their links;
//! - [`output`]: run and optimisation folders: data, figures, reports;
//! - [`jobs`]: the workflows the CLI runs, as library functions (the
//!   optimisation job: presets, checkpoints, resume, certification);
//! - [`options`]: a run's options as the CLI and the Python package give
//!   them, and the validated run or job they ask for (a blob's own
//!   conditions unless an option overrides one);
//! - [`stability`]: linear stability of the integrators at given gains;
//! - [`fit`]: whether a real robot's figures fit a scenario's scale, and
//!   the flags that give that robot and world.
//!
//! Equations are restated, with the function implementing each, in
//! `docs/equations.md`.
#![deny(missing_docs)]
#![warn(clippy::too_many_lines)]

pub mod cluster;
pub mod files;
pub mod fit;
pub mod hil;
pub mod image;
pub mod input;
pub mod jobs;
pub mod limits;
pub mod metrics;
pub mod notes;
pub mod optimize;
pub mod options;
pub mod output;
pub mod run;
pub mod signing;
pub mod sim;
pub mod stability;
pub mod verify;
