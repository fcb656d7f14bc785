"""flocktune in Python: flocking control for mobile sensor robots.

The command line's workflows as functions whose keyword arguments are its
options (``agents=45`` is ``--agents 45``; ``braking_check=True`` is
``--braking-check``), returning numpy arrays. A call and the command given
the same options run the same run, bit for bit: both are the same library
function.

>>> import flocktune
>>> run = flocktune.simulate(agents=45, steps=200, seed=3)
>>> run.positions.shape
(201, 45, 2)
"""

from ._flocktune import (
    Error,
    InputError,
    OptionsError,
    Run,
    RunError,
    __version__,
    simulate,
    simulate_options,
)

__all__ = [
    "Error",
    "InputError",
    "OptionsError",
    "Run",
    "RunError",
    "__version__",
    "simulate",
    "simulate_options",
]
