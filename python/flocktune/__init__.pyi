"""Type stubs of the flocktune package (the options are the command line's: see `flocktune simulate --help`)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Literal, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class Error(Exception):
    """A flocktune error: what the library refused, and why."""

class OptionsError(Error):
    """The options ask for no run: an unknown or malformed value, or values that contradict each other."""

class InputError(Error):
    """A scenario, gains or start-positions file could not be used."""

class RunError(Error):
    """The run could not be carried out."""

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

def simulate_options() -> List[Tuple[str, str]]:
    """The options of `simulate`: (keyword, help) in the command line's order."""
