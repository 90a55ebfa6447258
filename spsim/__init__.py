"""spsim: a 2D multi-material Eulerian (Lagrange + remap) hydrocode with the
monotonic split-particle method of Yanilkin, Shmelev and Kolobyanin.

From Python (docs/python.md)::

    import spsim

    deck = spsim.load_deck("configs/sod.toml", set={"mesh.cells": [100, 4]})
    result = spsim.run(deck, out="out/sod-100")      # what `spsim run` does
    result = spsim.open("out/sod-100")               # an output folder read back
    result.times, result.fields(0.2)["density"], result.history["total_energy"]
"""

# The C module under ``signal``, loaded with the interpreter: ``signal`` itself would
# first import enum, a while in which a Ctrl-C would still raise KeyboardInterrupt.
import _signal
import os
import sys


def _stopped_early(signum, frame) -> None:
    """A Ctrl-C or SIGTERM while the command loads: one word and the usual exit code."""
    print("terminated" if signum == _signal.SIGTERM else "interrupted", file=sys.stderr)
    os._exit(128 + signum)  # nothing is written yet: no clean-up to run


def _catch_early_stops() -> None:
    """Until a command installs its own handlers, a stop ends the process quietly."""
    _signal.signal(_signal.SIGINT, _stopped_early)
    _signal.signal(_signal.SIGTERM, _stopped_early)


def _started_as_command() -> bool:
    """Whether this process is the ``spsim`` command (or ``python -m spsim``), not a
    program that imports spsim: only then does importing spsim take over the signals."""
    argv = getattr(sys, "argv", None) or [""]  # none in an embedded interpreter
    command = os.path.basename(argv[0]) in ("spsim", "spsim.exe")
    return command or getattr(sys, "orig_argv", [])[1:3] == ["-m", "spsim"]


if _started_as_command():  # first: a Ctrl-C while the rest of spsim loads is quiet too
    _catch_early_stops()

# The kernels' threads (numba's OpenMP layer) wait at the end of each parallel loop by
# sleeping, not spinning, unless the environment says otherwise: with more busy threads
# than cores (batch runs side by side on a node, or any other load) spinning threads
# starve the one their loop waits for, and a 2 s run takes 20 s (docs/running.md).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from typing import TYPE_CHECKING  # noqa: E402

from spsim import kernel_cache  # noqa: E402, F401  (whether kernels were cached: before any compiles)

if TYPE_CHECKING:  # what the lazy look-up below gives, for type checkers and editors
    from spsim.api import load_deck, overrides
    from spsim.api import run as run
    from spsim.deck import Deck, DeckError
    from spsim.io.errors import OutputError
    from spsim.io.folder import FolderError
    from spsim.results import Fields, Particles, Result, ResultError, open
    from spsim.run import SimulationError
    from spsim.stop import Terminated

    __version__: str

__all__ = [
    "Deck", "DeckError", "Fields", "FolderError", "OutputError", "Particles", "Result",
    "ResultError", "SimulationError", "Terminated", "load_deck", "open", "overrides", "run",
]  # fmt: skip

# Name -> module of the public API, imported when first asked for: importing spsim
# stays instant, so the command line installs its signal handlers at once
# (``spsim.__main__``).
_LAZY = {
    "Deck": "spsim.deck",
    "DeckError": "spsim.deck",
    "Fields": "spsim.results",
    "FolderError": "spsim.io.folder",
    "OutputError": "spsim.io.errors",
    "Particles": "spsim.results",
    "Result": "spsim.results",
    "ResultError": "spsim.results",
    "SimulationError": "spsim.run",
    "Terminated": "spsim.stop",
    "load_deck": "spsim.api",
    "open": "spsim.results",
    "overrides": "spsim.api",
}


def __getattr__(name: str):
    """The public API and ``__version__``, looked up when first asked for.  ``spsim.run``
    is the module spsim/run.py, which is callable: ``spsim.run(deck)`` is
    ``spsim.api.run(deck)``."""
    import importlib

    if name == "run":
        return importlib.import_module("spsim.run")
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    if name != "__version__":
        raise AttributeError(f"module 'spsim' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("spsim")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "0.0.0+unknown"
