"""``spsim run`` on several MPI ranks: the folder, the run, and failures on any rank.

Rank 0 holds the output folder's lock and makes it ready; every rank prepares its
block and runs it.  What every rank finds alike (bad input, a failed step, a stop
agreed on) ends every rank the serial way, exit codes and all, rank 0 alone telling
it; a failure on one rank only (an output fault, a bug) is told by that rank and
aborts the whole run (``MPI_Abort``) with the serial exit code.
"""

from __future__ import annotations

import sys
from pathlib import Path

from spsim.deck import Deck, DeckError
from spsim.io.errors import OutputError
from spsim.io.folder import FolderError, FolderLock, check_contents, empty_folder

EXIT_FAILED = 1


def _agreed(comm, problem: str | None, error=FolderError) -> None:
    """Raise rank 0's ``problem`` on every rank."""
    problem = comm.bcast(problem, root=0)
    if problem is not None:
        raise error(problem)


def simulate(
    comm, deck: Deck, deck_path: Path, out_dir: Path, progress: bool, overwrite: bool,
    restart: bool,
) -> None:  # fmt: skip
    """``spsim.api.simulate`` on ``comm``'s ranks (method egak)."""
    from spsim.mpi.block import Block, run_problems

    problems = run_problems(deck, comm.size, restart)
    if problems:
        raise DeckError(problems)
    lock, problem = None, None
    if comm.rank == 0:
        try:
            lock = FolderLock.acquired(out_dir)
        except FolderError as error:
            problem = str(error)
    _agreed(comm, problem)
    started = False
    try:
        from spsim.run import SimulationError, execute, prepare

        simulation = prepare(deck, deck_path, Block(comm, deck))
        problem = None
        if comm.rank == 0:
            try:
                check_contents(out_dir, overwrite)
                empty_folder(out_dir)
            except FolderError as error:
                problem = str(error)
        _agreed(comm, problem)
        comm.barrier()  # the folder is ready
        started = True
        try:
            mode = "auto" if progress and comm.rank == 0 else "quiet"
            execute(simulation, out_dir, mode, None)
        except (SimulationError, KeyboardInterrupt):
            raise  # every rank alike
        except OutputError as error:
            _abort(comm, str(error))
        except Exception as error:  # a bug on this rank
            _abort(comm, f"internal error ({type(error).__name__}: {error})")
    except (DeckError, FolderError, KeyboardInterrupt):
        if lock is not None and not started:
            lock.abandon()
        raise
    finally:
        if lock is not None:
            lock.release()


def _abort(comm, message: str) -> None:
    """Tell this rank's failure and stop every rank with exit code 1."""
    import traceback

    print(f"error: rank {comm.rank}: {message}", file=sys.stderr)
    if "internal error" in message:
        traceback.print_exc()
    sys.stderr.flush()
    comm.Abort(EXIT_FAILED)
