"""Type stubs of the flocktune package (the options are the command line's: see `flocktune simulate --help`)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class Error(Exception):
    """A flocktune error: what the library refused, and why."""

class OptionsError(Error):
    """The options ask for no run: an unknown or malformed value, values that contradict each other, or a FLOCKTUNE_SIMD naming no registers or others than the process's steps were fixed to."""

class InputError(Error):
    """A scenario, gains or start-positions file could not be used."""

class RunError(Error):
    """The run could not be carried out."""

class OutputError(Error):
    """An output was refused (an input, a secret key, a file of another kind) or could not be written."""

class Run:
    """A finished run: its kept steps' states and measurements as arrays, and its summary."""

    step: npt.NDArray[np.int64]
    """The steps kept, shape (rows,): every `record_every`-th and the last."""
    t: npt.NDArray[np.float64]
    """Time t = k dt of each step kept, shape (rows,)."""
    positions: npt.NDArray[np.float64]
    """Every robot's position, shape (rows, n, d)."""
    velocities: npt.NDArray[np.float64]
    """Every robot's velocity, shape (rows, n, d)."""
    target: npt.NDArray[np.float64]
    """The target's position, shape (rows, d)."""
    com: npt.NDArray[np.float64]
    """The centre of mass, shape (rows, d)."""
    metrics: Dict[str, npt.NDArray[np.float64]]
    """Per-step measurements (the columns of metrics.csv), each of shape (rows,); NaN where a step has none."""
    summary: Dict[str, Any]
    """The summary, as `flocktune simulate --json` prints it."""


class Verification:
    """A verification: every trial's measurements as arrays, and the summary."""

    trials: Dict[str, Any]
    """Per trial, in trial order, each measurement of `verify --json`'s `trials`, shape (trials,):
    int64 counts, float64 measures (NaN where a trial has none), bool flags; `faults` a list."""
    summary: Dict[str, Any]
    """The summary, as `flocktune verify --json` gives it for the gains."""
    gains: Dict[str, float]
    """The six gains verified."""
    seed: int
    """The seed the trials' seeds were drawn from."""

class Optimization:
    """An optimisation job's outcome: the gains each flock size ships, their blobs, and the history."""

    sizes: List[int]
    """The flock sizes tuned, in order."""
    best: Dict[int, Dict[str, float]]
    """Per flock size, the six gains shipped (the verified string, else the best)."""
    blobs: Dict[int, "Blob"]
    """Per flock size, the blob written (gains-N.blob)."""
    history: Dict[str, npt.NDArray[Any]]
    """One row per flock size and generation: the columns of history.csv as arrays."""
    out: PathLike
    """The optimisation folder written."""
    @property
    def gains(self) -> Dict[str, float]:
        """The six gains shipped, for a job of one flock size (ValueError for several)."""
    @property
    def blob(self) -> "Blob":
        """The blob written, for a job of one flock size (ValueError for several)."""

class Blob:
    """A gain blob (plain or signed), validated by the firmware's own decoder."""

    @staticmethod
    def read(path: Union[str, PathLike]) -> "Blob":
        """Reads a gain blob file (plain or signed; a signature is not checked)."""
    @staticmethod
    def from_bytes(data: bytes) -> "Blob":
        """A blob from its bytes."""
    @staticmethod
    def pack(twin: Union[str, PathLike]) -> "Blob":
        """Packs a TOML twin file into a blob, as `flocktune pack` does."""
    @staticmethod
    def from_toml(text: str) -> "Blob":
        """Packs a TOML twin given as text."""
    def write(self, path: Union[str, PathLike], *, force: bool = False) -> None:
        """Writes the blob beside `path` and renames it into place; never over a secret key
        (OutputError for a refused or failed write)."""
    def inspect(self, *, min_trials: Optional[int] = None) -> Dict[str, Any]:
        """Every field, as `flocktune inspect --json` prints them."""
    def to_toml(self) -> str:
        """The blob's TOML twin."""
    def __bytes__(self) -> bytes: ...
    gains: Dict[str, float]
    """The six gains."""
    version: int
    """The blob's format version."""
    agents: int
    """The flock size it was tuned for."""
    scenario: str
    """The scenario it was tuned on."""
    robot: Dict[str, Any]
    """The robot it was made for."""
    certificate: Optional[Dict[str, Any]]
    """Its certificate, or None."""
    conditions: Optional[Dict[str, Any]]
    """The conditions its certificate's trials ran under, or None."""
    safety: Optional[Dict[str, Any]]
    """The safety filter's settings it carries, or None."""
    verification: str
    """Its verdict under the default certificate policy (certified, unverified, unsafe, ...)."""
    risk_bound: Optional[float]
    """The 95 % upper bound on a run's risk its certificate gives, or None."""
    signed: Optional[Dict[str, Any]]
    """A signed blob's key, fleet and sequence, or None."""

def simulate(
    *,
    progress: Optional[Callable[[int, int], object]] = None,
    scenario: Optional[Union[str, PathLike]] = None,
    agents: Optional[int] = None,
    seed: Optional[int] = None,
    steps: Optional[int] = None,
    dt: Optional[float] = None,
    gains: Optional[Union[str, PathLike, Dict[str, float]]] = None,
    initial_positions: Optional[Union[str, PathLike]] = None,
    integrator: Optional[Literal["paper", "symplectic", "exact"]] = None,
    substeps: Optional[int] = None,
    target_term: Optional[Literal["linear", "bounded"]] = None,
    robot: Optional[Literal["paper", "small-ground"]] = None,
    robot_radius: Optional[float] = None,
    max_speed: Optional[Union[float, Literal["none"]]] = None,
    max_accel: Optional[Union[float, Literal["none"]]] = None,
    actuator_lag: Optional[Union[float, Literal["none"]]] = None,
    noise_position: Optional[float] = None,
    noise_velocity: Optional[float] = None,
    delay: Optional[int] = None,
    loss: Optional[float] = None,
    disturbance: Optional[Literal["none", "realistic"]] = None,
    safety_filter: Optional[bool] = None,
    no_safety_filter: Optional[bool] = None,
    safety_margin: Optional[float] = None,
    safety_gamma: Optional[float] = None,
    barriers: Optional[Literal["continuous", "sampled"]] = None,
    uncooperative_neighbours: Optional[float] = None,
    braking_check: Optional[bool] = None,
    send_accelerations: Optional[bool] = None,
    keep_within_sight: Optional[bool] = None,
    start: Optional[Literal["uniform", "apart"]] = None,
    threads: Optional[int] = None,
    dying: Optional[float] = None,
    silent: Optional[bool] = None,
    unfiltered: Optional[float] = None,
    record_every: Optional[int] = None,
) -> Run:
    """Runs one simulation: the command line's `simulate` with these options.

    Each option is the flag of the same name (underscores for hyphens);
    None leaves it unset, True gives a flag, False leaves it off.
    `progress(step, steps)` is called about ten times a second; Ctrl-C
    stops the run with KeyboardInterrupt. The interpreter's lock is
    released while it runs.

    Args:
        progress: called with the step reached and the steps of the run.
        scenario: Built-in scenario (paper-free, paper-obstacles) or a TOML
            scenario file [default: the gain blob's scenario where it is built
            in, else paper-free]
        agents: Flock size n [default: the scenario's, or the rows of
            --initial-positions]
        seed: Seed of the random start positions and of the sensing disturbances
            (verify: of its trials) [default: 1]
        steps: Iterations Kd [default: the scenario's]
        dt: Controller period dt [default: the scenario's]
        gains: a dict of the six gains (c1a, c2a, c1b, c2b, c1t, c2t), or
            `paper` (the Table I row for the flock size), a gain blob, or a TOML
            gains file [default: paper; hil: the gains in its image]
        initial_positions: CSV of start positions, one `x,y` (or `x,y,z`) line
            per robot
        integrator: Integrator [default: the update rule the gains were
            certified under, else paper for the paper's point robot and exact
            for any other]
        substeps: Physics sub-steps per controller period, for --integrator
            symplectic [default: 10]
        target_term: Target term of the control law [default: the one the gains
            were certified under, else linear]
        robot: Start from a named robot instead of the scenario's `[robot]`
            table (or the gains')
        robot_radius: Robot radius: robots closer than twice this are in contact
            [default: the scenario's or the gains', else 0.5]
        max_speed: Largest speed ||p_i|| of a robot, or `none` [default: the
            scenario's or the gains', else none]
        max_accel: Largest acceleration ||u_i|| (the firmware clamps its command
            to it), or `none` [default: the scenario's or the gains', else none]
        actuator_lag: Time constant of the actuators' first-order lag, or `none`
            [default: the scenario's or the gains', else none]
        noise_position: Standard deviation of the Gaussian noise on every sensed
            position coordinate (neighbours, obstacles, the target) [default:
            the scenario's, 0]
        noise_velocity: Standard deviation of the Gaussian noise on every sensed
            velocity coordinate [default: the scenario's, 0]
        delay: Sensing delay: the controller acts on what was sensed this many
            controller periods ago [default: the scenario's, 0]
        loss: Probability that a neighbour's message is lost at a step [default:
            the scenario's, 0]
        disturbance: Start from named disturbances instead of the scenario's
            `[disturbance]` table
        safety_filter: Run the on-board safety filter on every robot (needs
            --max-accel; docs/robot-model.md, rules S1-S4) [default: as the gain
            blob asks]
        no_safety_filter: Run no safety filter, even where the gain blob asks
            for one
        safety_margin: Distance the safety filter keeps beyond contact [default:
            the gain blob's, else 0.2]
        safety_gamma: The safety filter's barrier gain gamma [default: the gain
            blob's, else 1]
        barriers: Which barriers the safety filter imposes: `continuous` (rules
            S1-S4) or `sampled` (rules S5-S13, derived for the run's period,
            update rule, robot lag and sensing disturbances) [default: the gain
            blob's, else continuous]
        uncooperative_neighbours: With sampled barriers: count on no neighbour
            to run the filter (rule S11): each robot takes the whole of each
            pair's constraint against neighbours that may brake to rest within
            max-accel or pull towards it at up to this acceleration (0:
            neighbours that brake or coast; below max-accel / sqrt(3)) [default:
            the gain blob's, else neighbours share it]
        braking_check: With sampled barriers under the exact motion: take a
            command only if, whatever a neighbour commands over the coming
            period, both robots braking to rest from the next sample on stay
            apart, else brake to rest (rule S14: a fallback safe by design with
            any number of neighbours, all running it) [default: as the gain
            blob's]
        send_accelerations: With --braking-check: every robot sends the
            acceleration its actuators apply with its state, and the check
            bounds a neighbour from the velocity it settles at as sent (rule
            S15) [default: as the gain blob's]
        keep_within_sight: With sampled barriers: keep each robot's speed one it
            can stop from within its sensing range (rule S12: r, or r' with
            obstacles), so that what it cannot yet sense (a robot at rest, an
            obstacle) is never first seen inside its braking distance [default:
            as the gain blob keeps it]
        start: How random starts are drawn: `uniform` in the spawn box (the
            paper's; bodies may start in contact) or `apart` (no two bodies
            closer than twice the robot radius) [default: the scenario's
            `[spawn] apart`, else uniform; optimize: apart, unless --paper]
        threads: Worker threads [default: one per core]; results do not depend
            on it
        dying: The share of the robots (0 to 1) that die, each at a random step:
            they brake to a stop within their limit and stay (rule F1)
        silent: Dead robots stop broadcasting: their neighbours no longer sense
            them (rule F2)
        unfiltered: The share of the robots (0 to 1) that run no safety filter
            (rule F3)
        record_every: Keep every K-th step (and the last) [default: 1]
    """

def verify(
    *,
    progress: Optional[Callable[[int, int], object]] = None,
    scenario: Optional[Union[str, PathLike]] = None,
    agents: Optional[int] = None,
    seed: Optional[int] = None,
    steps: Optional[int] = None,
    dt: Optional[float] = None,
    gains: Optional[Union[str, PathLike, Dict[str, float]]] = None,
    initial_positions: Optional[Union[str, PathLike]] = None,
    integrator: Optional[Literal["paper", "symplectic", "exact"]] = None,
    substeps: Optional[int] = None,
    target_term: Optional[Literal["linear", "bounded"]] = None,
    robot: Optional[Literal["paper", "small-ground"]] = None,
    robot_radius: Optional[float] = None,
    max_speed: Optional[Union[float, Literal["none"]]] = None,
    max_accel: Optional[Union[float, Literal["none"]]] = None,
    actuator_lag: Optional[Union[float, Literal["none"]]] = None,
    noise_position: Optional[float] = None,
    noise_velocity: Optional[float] = None,
    delay: Optional[int] = None,
    loss: Optional[float] = None,
    disturbance: Optional[Literal["none", "realistic"]] = None,
    safety_filter: Optional[bool] = None,
    no_safety_filter: Optional[bool] = None,
    safety_margin: Optional[float] = None,
    safety_gamma: Optional[float] = None,
    barriers: Optional[Literal["continuous", "sampled"]] = None,
    uncooperative_neighbours: Optional[float] = None,
    braking_check: Optional[bool] = None,
    send_accelerations: Optional[bool] = None,
    keep_within_sight: Optional[bool] = None,
    start: Optional[Literal["uniform", "apart"]] = None,
    threads: Optional[int] = None,
    dying: Optional[float] = None,
    silent: Optional[bool] = None,
    unfiltered: Optional[float] = None,
    trials: Optional[int] = None,
    worst: Optional[int] = None,
) -> Verification:
    """Verifies gains over random trials: the command line's `verify` with these options.

    Each option is the flag of the same name (underscores for hyphens);
    None leaves it unset, True gives a flag, False leaves it off; a list
    gives a list option's values or a repeatable option's repeats.

    Args:
        progress: called with the trials done and the trials asked for; Ctrl-C stops the
            verification with KeyboardInterrupt.
        scenario: Built-in scenario (paper-free, paper-obstacles) or a TOML
            scenario file [default: the gain blob's scenario where it is built
            in, else paper-free]
        agents: Flock size n [default: the scenario's, or the rows of
            --initial-positions]
        seed: Seed of the random start positions and of the sensing disturbances
            (verify: of its trials) [default: 1]
        steps: Iterations Kd [default: the scenario's]
        dt: Controller period dt [default: the scenario's]
        gains: `paper` (the Table I row for the flock size), a gain blob, or a
            TOML gains file [default: paper; hil: the gains in its image]
        initial_positions: CSV of start positions, one `x,y` (or `x,y,z`) line
            per robot
        integrator: Integrator [default: the update rule the gains were
            certified under, else paper for the paper's point robot and exact
            for any other]
        substeps: Physics sub-steps per controller period, for --integrator
            symplectic [default: 10]
        target_term: Target term of the control law [default: the one the gains
            were certified under, else linear]
        robot: Start from a named robot instead of the scenario's `[robot]`
            table (or the gains')
        robot_radius: Robot radius: robots closer than twice this are in contact
            [default: the scenario's or the gains', else 0.5]
        max_speed: Largest speed ||p_i|| of a robot, or `none` [default: the
            scenario's or the gains', else none]
        max_accel: Largest acceleration ||u_i|| (the firmware clamps its command
            to it), or `none` [default: the scenario's or the gains', else none]
        actuator_lag: Time constant of the actuators' first-order lag, or `none`
            [default: the scenario's or the gains', else none]
        noise_position: Standard deviation of the Gaussian noise on every sensed
            position coordinate (neighbours, obstacles, the target) [default:
            the scenario's, 0]
        noise_velocity: Standard deviation of the Gaussian noise on every sensed
            velocity coordinate [default: the scenario's, 0]
        delay: Sensing delay: the controller acts on what was sensed this many
            controller periods ago [default: the scenario's, 0]
        loss: Probability that a neighbour's message is lost at a step [default:
            the scenario's, 0]
        disturbance: Start from named disturbances instead of the scenario's
            `[disturbance]` table
        safety_filter: Run the on-board safety filter on every robot (needs
            --max-accel; docs/robot-model.md, rules S1-S4) [default: as the gain
            blob asks]
        no_safety_filter: Run no safety filter, even where the gain blob asks
            for one
        safety_margin: Distance the safety filter keeps beyond contact [default:
            the gain blob's, else 0.2]
        safety_gamma: The safety filter's barrier gain gamma [default: the gain
            blob's, else 1]
        barriers: Which barriers the safety filter imposes: `continuous` (rules
            S1-S4) or `sampled` (rules S5-S13, derived for the run's period,
            update rule, robot lag and sensing disturbances) [default: the gain
            blob's, else continuous]
        uncooperative_neighbours: With sampled barriers: count on no neighbour
            to run the filter (rule S11): each robot takes the whole of each
            pair's constraint against neighbours that may brake to rest within
            max-accel or pull towards it at up to this acceleration (0:
            neighbours that brake or coast; below max-accel / sqrt(3)) [default:
            the gain blob's, else neighbours share it]
        braking_check: With sampled barriers under the exact motion: take a
            command only if, whatever a neighbour commands over the coming
            period, both robots braking to rest from the next sample on stay
            apart, else brake to rest (rule S14: a fallback safe by design with
            any number of neighbours, all running it) [default: as the gain
            blob's]
        send_accelerations: With --braking-check: every robot sends the
            acceleration its actuators apply with its state, and the check
            bounds a neighbour from the velocity it settles at as sent (rule
            S15) [default: as the gain blob's]
        keep_within_sight: With sampled barriers: keep each robot's speed one it
            can stop from within its sensing range (rule S12: r, or r' with
            obstacles), so that what it cannot yet sense (a robot at rest, an
            obstacle) is never first seen inside its braking distance [default:
            as the gain blob keeps it]
        start: How random starts are drawn: `uniform` in the spawn box (the
            paper's; bodies may start in contact) or `apart` (no two bodies
            closer than twice the robot radius) [default: the scenario's
            `[spawn] apart`, else uniform; optimize: apart, unless --paper]
        threads: Worker threads [default: one per core]; results do not depend
            on it
        dying: The share of the robots (0 to 1) that die, each at a random step:
            they brake to a stop within their limit and stay (rule F1)
        silent: Dead robots stop broadcasting: their neighbours no longer sense
            them (rule F2)
        unfiltered: The share of the robots (0 to 1) that run no safety filter
            (rule F3)
        trials: Trials, each a fresh random start and disturbance stream drawn
            from --seed [default: 100]
        worst: How many of the worst trials to list (smallest separation first)
            [default: 3]
    """

def optimize(
    *,
    progress: Optional[Callable[[int, int], object]] = None,
    scenario: Optional[Union[str, PathLike]] = None,
    also_on: Optional[Union[str, PathLike]] = None,
    agents: Optional[Union[int, Sequence[int]]] = None,
    population: Optional[int] = None,
    keep: Optional[int] = None,
    generations: Optional[int] = None,
    steps: Optional[int] = None,
    dt: Optional[float] = None,
    seed: Optional[int] = None,
    paper: Optional[bool] = None,
    layouts: Optional[int] = None,
    theta1: Optional[float] = None,
    theta2: Optional[float] = None,
    theta3: Optional[float] = None,
    require_safe: Optional[bool] = None,
    constraints: Optional[Literal["reject", "rank"]] = None,
    algorithm: Optional[Literal["ga", "cmaes"]] = None,
    objective: Optional[str] = None,
    sampling: Optional[Literal["gaussian", "uniform", "log-uniform"]] = None,
    ordering: Optional[Literal["paper", "none"]] = None,
    bound: Optional[Sequence[str]] = None,
    certify_trials: Optional[int] = None,
    max_draws: Optional[int] = None,
    integrator: Optional[Literal["paper", "symplectic", "exact"]] = None,
    substeps: Optional[int] = None,
    target_term: Optional[Literal["linear", "bounded"]] = None,
    robot: Optional[Literal["paper", "small-ground"]] = None,
    robot_radius: Optional[float] = None,
    max_speed: Optional[Union[float, Literal["none"]]] = None,
    max_accel: Optional[Union[float, Literal["none"]]] = None,
    actuator_lag: Optional[Union[float, Literal["none"]]] = None,
    noise_position: Optional[float] = None,
    noise_velocity: Optional[float] = None,
    delay: Optional[int] = None,
    loss: Optional[float] = None,
    disturbance: Optional[Literal["none", "realistic"]] = None,
    safety_filter: Optional[bool] = None,
    no_safety_filter: Optional[bool] = None,
    safety_margin: Optional[float] = None,
    safety_gamma: Optional[float] = None,
    barriers: Optional[Literal["continuous", "sampled"]] = None,
    uncooperative_neighbours: Optional[float] = None,
    braking_check: Optional[bool] = None,
    send_accelerations: Optional[bool] = None,
    keep_within_sight: Optional[bool] = None,
    start: Optional[Literal["uniform", "apart"]] = None,
    out: Union[str, PathLike],
    threads: Optional[int] = None,
    resume: Optional[bool] = None,
    gif: Optional[bool] = None,
) -> Optimization:
    """Tunes the gains: the command line's `optimize` with these options.

    Each option is the flag of the same name (underscores for hyphens);
    None leaves it unset, True gives a flag, False leaves it off; a list
    gives a list option's values or a repeatable option's repeats.

    Args:
        progress: called with the generations done and the job's generations (G + 1 per
            flock size: the initial population is the first); Ctrl-C stops the job after
            the running generation, or within a step of its certification's trials, its
            checkpoint kept (resume=True continues it).
        scenario: Built-in scenario or TOML scenario file to tune on
        also_on: Another built-in scenario or scenario file to tune and certify
            the gains for beside --scenario (rule O7): every string is scored on
            the layouts of both, the certificate covers both, each with its own
            trials (for example `--scenario paper-free --also-on
            paper-obstacles`)
        agents: Flock sizes, comma-separated; each is tuned in turn [default:
            45, the paper's GA experiment, on a built-in scenario; a scenario
            file's `agents`]
        population: M: strings per generation
        keep: K: parents kept and mated each generation (even; M - K new strings
            join) [default: 10; the GA's only: CMA-ES takes the best M/2]
        generations: G: generations after the initial population
        steps: Iterations Kd per simulation [default: the scenario's]
        dt: Controller period dt [default: the scenario's]
        seed: Seed of every random draw (0 to 2^64 - 1)
        paper: The paper's GA exactly, as Table I was made: `--constraints
            reject --algorithm ga --sampling gaussian --ordering paper`, the
            paper's box, one layout, uniform starts, no safety constraint and no
            certification (each can still be set). Without it the run tunes
            gains that are safe to flash (see the defaults of those flags)
        layouts: S: seeded random start layouts each string is scored on
            [default: 5; with --paper: 1]
        theta1: Theta1: acceptance bound on the iteration difference e(k)
        theta2: Theta2: acceptance bound on the CoM distance to the target (for
            robots with limits, widened by the lead they cannot close: rule O6)
        theta3: Theta3: acceptance bound on the formation variance Tcf
        require_safe: Also count contacts and obstacle entries as broken
            constraints [always so without --paper]
        constraints: Strings that break a constraint: `reject` redraws them (the
            paper's); `rank` keeps them, below every feasible string, ranked by
            their violation [default: rank; with --paper: reject]
        algorithm: Optimiser: the paper's GA, or CMA-ES with the same budget (M
            strings per generation) [default: cmaes; with --paper: ga]
        objective: What a string's layouts' F are combined into: mean, worst, or
            cvar:ALPHA (the mean of the worst ALPHA fraction)
        sampling: How new strings' genes are drawn in the search box [default:
            log-uniform; with --paper: gaussian]
        ordering: Whether strings must obey the paper's c_alpha < c_t < c_beta
            [default: none; with --paper: paper]
        bound: One gene's search interval, GENE=LO:HI (repeatable; GENE one of
            c1a, c2a, c1b, c2b, c1t, c2t), replacing that gene's in the box
            [default: c_alpha and c_t in (0.1, 1000), c_beta in (1, 5000); with
            --paper the paper's box, c_alpha and c_t in (1, 100), c_beta in
            (100, 1500)]
        certify_trials: Verify the tuned gains over this many trials on seeds
            the tuning never saw and write them certified (0: write them
            unverified); if the best fails, the next feasible strings are tried,
            up to five [default: 600, which clean bound the risk of a contact
            per run at 0.5 % (95 % confidence); with --paper: 0]
        max_draws: Most strings drawn for one slot before giving up
        integrator: Integrator [default: the update rule the gains were
            certified under, else paper for the paper's point robot and exact
            for any other]
        substeps: Physics sub-steps per controller period, for --integrator
            symplectic [default: 10]
        target_term: Target term of the control law [default: the one the gains
            were certified under, else linear]
        robot: Start from a named robot instead of the scenario's `[robot]`
            table (or the gains')
        robot_radius: Robot radius: robots closer than twice this are in contact
            [default: the scenario's or the gains', else 0.5]
        max_speed: Largest speed ||p_i|| of a robot, or `none` [default: the
            scenario's or the gains', else none]
        max_accel: Largest acceleration ||u_i|| (the firmware clamps its command
            to it), or `none` [default: the scenario's or the gains', else none]
        actuator_lag: Time constant of the actuators' first-order lag, or `none`
            [default: the scenario's or the gains', else none]
        noise_position: Standard deviation of the Gaussian noise on every sensed
            position coordinate (neighbours, obstacles, the target) [default:
            the scenario's, 0]
        noise_velocity: Standard deviation of the Gaussian noise on every sensed
            velocity coordinate [default: the scenario's, 0]
        delay: Sensing delay: the controller acts on what was sensed this many
            controller periods ago [default: the scenario's, 0]
        loss: Probability that a neighbour's message is lost at a step [default:
            the scenario's, 0]
        disturbance: Start from named disturbances instead of the scenario's
            `[disturbance]` table
        safety_filter: Run the on-board safety filter on every robot (needs
            --max-accel; docs/robot-model.md, rules S1-S4) [default: as the gain
            blob asks]
        no_safety_filter: Run no safety filter, even where the gain blob asks
            for one
        safety_margin: Distance the safety filter keeps beyond contact [default:
            the gain blob's, else 0.2]
        safety_gamma: The safety filter's barrier gain gamma [default: the gain
            blob's, else 1]
        barriers: Which barriers the safety filter imposes: `continuous` (rules
            S1-S4) or `sampled` (rules S5-S13, derived for the run's period,
            update rule, robot lag and sensing disturbances) [default: the gain
            blob's, else continuous]
        uncooperative_neighbours: With sampled barriers: count on no neighbour
            to run the filter (rule S11): each robot takes the whole of each
            pair's constraint against neighbours that may brake to rest within
            max-accel or pull towards it at up to this acceleration (0:
            neighbours that brake or coast; below max-accel / sqrt(3)) [default:
            the gain blob's, else neighbours share it]
        braking_check: With sampled barriers under the exact motion: take a
            command only if, whatever a neighbour commands over the coming
            period, both robots braking to rest from the next sample on stay
            apart, else brake to rest (rule S14: a fallback safe by design with
            any number of neighbours, all running it) [default: as the gain
            blob's]
        send_accelerations: With --braking-check: every robot sends the
            acceleration its actuators apply with its state, and the check
            bounds a neighbour from the velocity it settles at as sent (rule
            S15) [default: as the gain blob's]
        keep_within_sight: With sampled barriers: keep each robot's speed one it
            can stop from within its sensing range (rule S12: r, or r' with
            obstacles), so that what it cannot yet sense (a robot at rest, an
            obstacle) is never first seen inside its braking distance [default:
            as the gain blob keeps it]
        start: How random starts are drawn: `uniform` in the spawn box (the
            paper's; bodies may start in contact) or `apart` (no two bodies
            closer than twice the robot radius) [default: the scenario's
            `[spawn] apart`, else uniform; optimize: apart, unless --paper]
        out: Output folder (built beside it and moved into place when complete)
        threads: Worker threads for the simulations [default: all cores]; the
            result does not depend on it
        resume: Continue an interrupted run from its checkpoints
        gif: Also draw each flock size's run as an animated GIF (runs/N/run.gif;
            slower)
    """


def options_of(command: Literal["simulate", "verify", "optimize"]) -> List[Tuple[str, str]]:
    """The options of a command: (keyword, help) in the command line's order."""

def simulate_options() -> List[Tuple[str, str]]:
    """The options of `simulate`: (keyword, help) in the command line's order."""
