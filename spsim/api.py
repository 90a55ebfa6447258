"""spsim from Python: load a deck, run it, open what it wrote.

```python
import spsim

deck = spsim.load_deck("configs/sod.toml", set={"mesh.cells": [100, 4]})
result = spsim.run(deck, out="out/sod-100")
density = result.fields().cell["density"]        # [i, j], shape (nx, ny)
```

``spsim.run`` does what ``spsim run`` does (the command line is a thin layer over it):
the same output folder, the same files, the same checks, and the same errors, raised
instead of turned into exit codes: ``DeckError`` and ``FolderError`` for bad input
(exit 2, nothing written), ``SimulationError`` and ``OutputError`` for a run that
failed (exit 1, its output kept), ``KeyboardInterrupt`` (``spsim.stop.Terminated`` for
SIGTERM) for a stopped one.
"""

from __future__ import annotations

import json
import math
import os
import sys
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from spsim.deck import Deck, DeckError
from spsim.deck import load_deck as _load_deck
from spsim.io.errors import OutputError
from spsim.io.folder import FolderError, FolderLock, check_contents, check_folder, empty_folder
from spsim.results import Result

PathLike = str | os.PathLike
Overrides = Mapping[str, Any] | Sequence[str] | None

# The deck path recorded for a Deck given as an object (run.json's "deck"; the default
# output folder is then out/deck/<method>).
UNNAMED_DECK = Path("deck")


def load_deck(path: PathLike, set: Overrides = None) -> Deck:
    """The validated deck at ``path`` after the overrides ``set``: a mapping of dotted keys
    to values (``{"mesh.cells": [200, 4], "material[0].eos.gamma": 1.4}``) or the command
    line's ``KEY=VALUE`` strings.  Raises ``DeckError``, whose ``problems`` are the lines
    ``spsim validate`` prints."""
    return _load_deck(Path(path), overrides(set))


def overrides(values: Overrides) -> list[str]:
    """``--set`` strings of a mapping of dotted keys to Python values (or of strings)."""
    if values is None:
        return []
    if isinstance(values, str):
        return [values]
    if isinstance(values, Mapping):
        return [f"{key}={toml_value(value)}" for key, value in values.items()]
    return [str(value) for value in values]


def toml_value(value: Any) -> str:
    """A Python value (bool, number, string, list, tuple, dict) written as TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):  # JSON's escapes are TOML's (astral characters unescaped)
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    if hasattr(value, "tolist"):  # a numpy scalar or array
        return toml_value(value.tolist())
    raise DeckError([f"--set value {value!r}: cannot be written as TOML"])


def default_out_dir(deck: Deck, deck_path: Path) -> Path:
    """``<output.dir, else out/<deck file stem>>/<method>``: each method its own folder,
    as in ``spsim compare``'s layout."""
    return Path(deck.output.dir or Path("out") / deck_path.stem) / deck.run.method


def run(
    deck: Deck | PathLike,
    out: PathLike | None = None,
    *,
    set: Overrides = None,
    overwrite: bool = False,
    restart: bool = False,
    threads: int | None = None,
    progress: bool = False,
) -> Result:
    """Run a deck (a ``Deck``, or the path of a TOML file read with ``set``) into the
    folder ``out`` (default: ``<output.dir, else out/<deck file stem>>/<method>``) and
    return its ``Result``.

    ``overwrite`` replaces a previous spsim output folder; ``restart`` continues the
    run in ``out`` from its newest checkpoint (``spsim run --restart``); ``threads``
    sets numba's thread count; ``progress`` shows the progress bar (or log lines) on
    stderr.  Errors: see the module's documentation.
    """
    if isinstance(deck, Deck):
        if set:
            raise DeckError(["set: give overrides with a deck path, not with a Deck object"])
        loaded, deck_path = deck, UNNAMED_DECK
    else:
        deck_path = Path(deck)
        loaded = load_deck(deck_path, set)
    if threads is not None:
        run_table = loaded.run.model_copy(update={"threads": threads})
        loaded = loaded.model_copy(update={"run": run_table})
    return run_deck(loaded, deck_path, out, progress=progress, overwrite=overwrite,
                    restart=restart)  # fmt: skip


def run_deck(
    deck: Deck,
    deck_path: Path,
    out: PathLike | None = None,
    *,
    progress: bool = False,
    overwrite: bool = False,
    restart: bool = False,
) -> Result:
    """``run`` of a validated deck read from ``deck_path`` (named in messages, run.json
    and the default output folder)."""
    if deck.run.threads is not None:
        _set_threads(deck.run.threads)
    out_dir = Path(out) if out is not None else default_out_dir(deck, deck_path)
    if restart and overwrite:
        raise FolderError(f"restart {out_dir}: continues its output; it cannot also overwrite it")
    if not restart:
        check_folder(out_dir, overwrite)
    simulate(deck, deck_path, out_dir, progress, overwrite, restart)
    return Result(out_dir)


def threads_problem(threads: int) -> str | None:
    """What keeps ``run.threads`` from running on this machine, None if nothing."""
    import numba

    most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
    if 1 <= threads <= most:
        return None
    return (f"run.threads = {threads}: must be between 1 and {most} here (NUMBA_NUM_THREADS, "
            "by default the machine's cores)")  # fmt: skip


def _set_threads(threads: int) -> None:
    """numba's thread count for the kernels (``run.threads``)."""
    import numba

    problem = threads_problem(threads)
    if problem:
        raise DeckError([problem])
    numba.set_num_threads(threads)


def simulate(
    deck: Deck, deck_path: Path, out_dir: Path, progress: bool, overwrite: bool, restart: bool
) -> None:
    """Lock the output folder, prepare, make the folder ready (empty it, or restore its
    checkpoint), execute.  Bad input found before the run starts leaves the folder as
    it was.  A bug (an exception that is none of the documented ones) leaves its
    traceback in ``out_dir/crash.txt``, named by the exception's ``crash_report``.
    Started by mpiexec on several ranks, each runs a block of the grid (``spsim.mpi``)."""
    from spsim.mpi import communicator, launched_ranks

    if launched_ranks() > 1 and (comm := communicator()) is not None:
        from spsim.mpi.launch import simulate as simulate_blocks

        return simulate_blocks(comm, deck, deck_path, out_dir, progress, overwrite, restart)
    lock = FolderLock.acquired(out_dir)  # first: a second run fails at once
    started = False
    try:
        from spsim.checkpoint import AlreadyFinished, resume_checkpoint  # loaded to run
        from spsim.run import SimulationError, execute, prepare

        simulation = prepare(deck, deck_path)
        if restart:
            try:
                checkpoint = resume_checkpoint(out_dir, simulation)
            except AlreadyFinished as finished:
                if progress:
                    print(f"spsim: {finished}", file=sys.stderr)
                return
        else:
            check_contents(out_dir, overwrite)
            empty_folder(out_dir)
            checkpoint = None
        started = True
        execute(simulation, out_dir, "auto" if progress else "quiet", checkpoint)
    except (DeckError, FolderError, KeyboardInterrupt):
        if not started:
            lock.abandon()
        raise
    except (SimulationError, OutputError):
        raise
    except Exception as error:  # a bug, not bad input: keep the trace for a report
        _keep_trace(error, out_dir)
        raise
    finally:
        lock.release()


def _keep_trace(error: Exception, out_dir: Path) -> None:
    trace = out_dir / "crash.txt"
    trace.write_text(traceback.format_exc())
    error.crash_report = trace  # type: ignore[attr-defined]
