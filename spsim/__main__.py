"""`python -m spsim` and the `spsim` command.

Loading spsim takes a moment; a Ctrl-C or SIGTERM in it (before a command installs
its own handlers) ends the process quietly with the usual exit code, not with a
traceback.  The handlers for that are installed by ``spsim/__init__.py``'s first
lines when the process is the command (the package is imported before this module),
and again here.
"""

import os
import sys

from spsim import _catch_early_stops

EXIT_BAD_INPUT = 2  # spsim.cli's, which cannot be loaded before the check below


def numba_threads_problem() -> str | None:
    """What is wrong with NUMBA_NUM_THREADS, which numba reads as it loads (and fails
    on with a traceback), None if nothing."""
    text = os.environ.get("NUMBA_NUM_THREADS")
    try:
        if text is None or int(text) >= 1:
            return None
    except ValueError:
        pass
    return (f"NUMBA_NUM_THREADS = {text!r}: must be a whole number of at least 1 (the "
            "threads the kernels may use; unset, all cores)")  # fmt: skip


def main() -> None:
    _catch_early_stops()
    if problem := numba_threads_problem():  # before spsim.cli, which loads numba
        from spsim.mpi import launched_rank

        if launched_rank() == 0:  # of an MPI run's ranks, which all fail alike, rank 0 tells
            print(f"error: {problem}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)
    from spsim.cli import app

    app(prog_name="spsim")


if __name__ == "__main__":
    main()
