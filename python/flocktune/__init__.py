"""flocktune in Python: flocking control for mobile sensor robots.

The command line's workflows as functions whose keyword arguments are its
options (``agents=45`` is ``--agents 45``; ``braking_check=True`` is
``--braking-check``), returning numpy arrays. A call and the command given
the same options run the same run, bit for bit: both are the same library
function.

- ``simulate(**options)``: one run, as a ``Run`` of arrays;
- ``verify(**options)``: Monte-Carlo trials of a gain set, as a ``Verification``;
- ``optimize(**options)``: a tuning job, as an ``Optimization`` (best gains,
  blobs, history);
- ``Blob``: gain blobs read, inspected, packed and written.

>>> import flocktune
>>> run = flocktune.simulate(agents=45, steps=200, seed=3)
>>> run.positions.shape
(201, 45, 2)
"""

import textwrap as _textwrap

from . import _flocktune
from ._flocktune import (
    Blob,
    Error,
    InputError,
    Optimization,
    OptionsError,
    OutputError,
    Run,
    RunError,
    Verification,
    __version__,
    options_of,
)


def simulate(*, progress=None, **options):
    return _flocktune.simulate(progress=progress, **options)


def verify(*, progress=None, **options):
    return _flocktune.verify(progress=progress, **options)


def optimize(*, progress=None, **options):
    return _flocktune.optimize(progress=progress, **options)


def simulate_options():
    """The options of `simulate`: (keyword, help) in the command line's order."""
    return options_of("simulate")


def _options_doc(command):
    lines = []
    for name, text in options_of(command):
        said = " ".join(text.split())
        lines.append(_textwrap.fill(f"{name}: {said}", 76, initial_indent="    ", subsequent_indent="        ",
                                    break_on_hyphens=False))
    return "\n".join(lines)


def _document(function, native, command, extra):
    function.__doc__ = (
        native.__doc__
        + f"\n\nOptions (the command line's, by the same names; see `flocktune {command} --help`):\n\n"
        + extra
        + _options_doc(command)
    )


_document(simulate, _flocktune.simulate, "simulate",
          "    progress: called as progress(step, steps) about ten times a second, and at the end\n"
          "    gains: also a dict of the six gains, c1a, c2a, c1b, c2b, c1t, c2t\n")
_document(verify, _flocktune.verify, "verify",
          "    progress: called as progress(trials_done, trials) about ten times a second, and at the end\n"
          "    gains: also a dict of the six gains, c1a, c2a, c1b, c2b, c1t, c2t\n")
_document(optimize, _flocktune.optimize, "optimize",
          "    progress: called as progress(done, total) about ten times a second: generations done\n"
          "        of the job's, G + 1 per flock size (the initial population the first)\n"
          "    out: the optimisation folder to write (required)\n")

__all__ = [
    "Blob",
    "Error",
    "InputError",
    "Optimization",
    "OptionsError",
    "OutputError",
    "Run",
    "RunError",
    "Verification",
    "__version__",
    "optimize",
    "options_of",
    "simulate",
    "simulate_options",
    "verify",
]
