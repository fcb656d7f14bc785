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

import textwrap as _textwrap

from . import _flocktune
from ._flocktune import (
    Error,
    InputError,
    OptionsError,
    Run,
    RunError,
    __version__,
    simulate_options,
)


def simulate(*, progress=None, **options):
    return _flocktune.simulate(progress=progress, **options)


def _options_doc():
    lines = []
    for name, text in simulate_options():
        said = " ".join(text.split())
        lines.append(_textwrap.fill(f"{name}: {said}", 76, initial_indent="    ", subsequent_indent="        ",
                                    break_on_hyphens=False))
    return "\n".join(lines)


simulate.__doc__ = (
    _flocktune.simulate.__doc__
    + "\n\nOptions (the command line's, by the same names; see `flocktune simulate --help`):\n\n"
    + "    progress: called as progress(step, steps) about ten times a second, and at the end\n"
    + "    gains: also a dict of the six gains, c1a, c2a, c1b, c2b, c1t, c2t\n"
    + _options_doc()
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
