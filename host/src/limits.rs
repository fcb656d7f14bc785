//! The upper bound of every count and size a user gives, in one place.
//!
//! Each is checked before anything is allocated, with an error naming the
//! limit. The bounds are far above any realistic use and low enough that
//! no product of them overflows or exhausts memory before the work starts.
//! The scenario's own bounds (robots, steps, coordinates, dt, obstacles,
//! waypoints) live with the scenario in [`flocktune_shared::scenario`],
//! the gains' and parameters' with them.

pub use flocktune_shared::scenario::{
    MAX_AGENTS, MAX_COORDINATE, MAX_DT, MAX_NAME_LEN, MAX_OBSTACLES, MAX_STEPS, MAX_WAYPOINTS,
};

/// Largest coordinate a robot may reach before its run counts as diverged:
/// far beyond any scenario (whose coordinates are at most
/// [`MAX_COORDINATE`]), where robots can no longer sense each other in `f32`.
pub const MAX_WORLD: f64 = 1.0e9;
/// Most distinct pairs in contact a run keeps track of (a flock piled onto
/// one point has n^2 / 2): beyond it the contact counts are lower bounds,
/// and a warning says so.
pub const MAX_TRACKED_CONTACTS: usize = 1_000_000;
/// Most physics sub-steps per controller period (`--substeps`).
pub const MAX_SUBSTEPS: u32 = 10_000;
/// The largest checkpoint file read (far above what the largest allowed
/// population and history need).
pub const MAX_CHECKPOINT_BYTES: usize = 256 << 20;
/// Most start layouts each string is scored on (`optimize --layouts`).
pub const MAX_LAYOUTS: usize = 1_000;
/// Most robot states a sensing delay keeps, (delay + 1) x robots: 480 MB in 3-D.
pub const MAX_DELAYED_STATES: u64 = 10_000_000;
/// Most robots of a run under sampled barriers, each remembering its
/// neighbours' last messages (rule S13: about 2 KiB each in 3-D, 100 MiB
/// for the flock).
pub const MAX_REMEMBERING_ROBOTS: usize = 50_000;
/// Most trials of one verification.
pub const MAX_TRIALS: u32 = 1_000_000;
/// Most worst trials a verification lists.
pub const MAX_WORST: usize = 100;
/// Most strings per generation (`optimize --population`).
pub const MAX_POPULATION: usize = 10_000;
/// Most generations (`optimize --generations`).
pub const MAX_GENERATIONS: u32 = 100_000;
/// Most draws for one slot before the GA gives up (`optimize --max-draws`).
pub const MAX_DRAWS: usize = 1_000_000;
/// Most flock sizes one optimisation tunes (`optimize --agents A,B,...`).
pub const MAX_FLOCK_SIZES: usize = 64;
/// Most worker threads (`--threads`).
pub const MAX_THREADS: usize = 1_024;
/// Most robots on firmware images in one HIL run (`hil --mcu`).
pub const MAX_MCU: usize = 16;
/// Most retries of one HIL exchange (`hil --retries`).
pub const MAX_RETRIES: u32 = 100;
/// Longest deadline of one HIL exchange, milliseconds (`hil --deadline-ms`).
pub const MAX_DEADLINE_MS: u64 = 600_000;
/// Every how many steps trajectories are written, at most (`--record-every`).
pub const MAX_RECORD_EVERY: u32 = MAX_STEPS;
/// Values (positions and velocities, 8 bytes each) a run kept in memory
/// may hold (`run::Trajectory`, the Python package's arrays): 1 GiB.
pub const MAX_KEPT_VALUES: u64 = 1 << 27;
/// Neighbours at full consensus weight in `stability --neighbours`, at most.
pub const MAX_STABILITY_NEIGHBOURS: usize = 10_000;

/// Releases a signed blob's sequence number must leave above it unless
/// `sign --force` is given: a robot updated to sequence n refuses every
/// release numbered n or below.
pub const SEQUENCE_HEADROOM: u32 = 1 << 31;
/// The largest step above a robot's running sequence number `update`
/// sends without `--force`.
pub const MAX_SEQUENCE_STEP: u32 = 1 << 16;

/// Largest scenario file read, bytes.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;
/// Largest gains file (TOML or blob) read, bytes.
pub const MAX_GAINS_BYTES: u64 = 64 << 10;
/// Largest initial-positions CSV read, bytes (a million robots in 3-D fit).
pub const MAX_POSITIONS_BYTES: u64 = 256 << 20;
/// Largest firmware image read, bytes.
pub const MAX_IMAGE_BYTES: u64 = 64 << 20;
/// Largest run-folder file read back (summary, metrics, history), bytes;
/// trajectories are read as a stream and need no bound.
pub const MAX_RUN_FILE_BYTES: u64 = 1 << 30;

/// Most optimisation folders `flocktune compare` draws in one figure.
pub const MAX_COMPARED: usize = 64;
/// Largest figure `flocktune robot` takes of a robot, in its SI unit
/// (metres, seconds, m/s, m/s^2, hertz): a thousand kilometres, far
/// beyond any robot, small enough that every ratio stays finite.
pub const MAX_ROBOT_FIGURE: f64 = 1.0e6;

/// Most frames a run viewer page holds (`flocktune view`; a run of 2,000
/// steps and its start whole): recorded steps beyond it are thinned
/// evenly, the first and last kept, so that the page opens and scrubs
/// quickly (`docs/viewer.md`).
pub const MAX_VIEW_FRAMES: usize = 2_001;
/// Most coordinate values (frames x robots x dimension) a run viewer page
/// holds: about 40 MB of text at single precision, which a browser parses
/// in well under a second; frames are thinned further to stay within it.
pub const MAX_VIEW_VALUES: usize = 4_000_000;
/// Most robots a run viewer page draws: beyond it robots are kept evenly
/// by index (the robots on firmware images always), so that every frame
/// still fits [`MAX_VIEW_VALUES`] at least [`MIN_VIEW_FRAMES`] times.
pub const MAX_VIEW_ROBOTS: usize = 20_000;
/// Fewest frames a run viewer page keeps when the run recorded as many.
pub const MIN_VIEW_FRAMES: usize = 60;
