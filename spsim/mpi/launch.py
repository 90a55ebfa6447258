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


def _share_the_cores(comm) -> None:
    """The ranks on one machine share its cores: each runs NUMBA_NUM_THREADS // (ranks on
    the machine) threads, at least one (``run.threads`` unset; threads that outnumber the
    cores only wait for each other)."""
    import numba
    from mpi4py import MPI

    machine = comm.Split_type(MPI.COMM_TYPE_SHARED)
    numba.set_num_threads(max(1, numba.config.NUMBA_NUM_THREADS // machine.size))
    machine.Free()


def simulate(
    comm, deck: Deck, deck_path: Path, out_dir: Path, progress: bool, overwrite: bool,
    restart: bool,
) -> None:  # fmt: skip
    """``spsim.api.simulate`` on ``comm``'s ranks."""
    from spsim.mpi.block import Block, run_problems

    problems = run_problems(deck, comm.size)
    if problems:
        raise DeckError(problems)
    if deck.run.threads is None:
        _share_the_cores(comm)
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
        if restart:
            checkpoint = _resumed(comm, out_dir, simulation)
            if checkpoint is _FINISHED:
                if progress and comm.rank == 0:
                    print(f"spsim: {out_dir}: the run already reached t_end; nothing to do",
                          file=sys.stderr)  # fmt: skip
                return
        else:
            problem, checkpoint = None, None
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
            execute(simulation, out_dir, mode, checkpoint)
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


_FINISHED = object()


def _resumed(comm, out_dir: Path, simulation):
    """``--restart``: rank 0 picks the newest good checkpoint and checks it against the
    deck as in serial (``resume_checkpoint``, restoring its own block), or empties the
    folder for a start from t = 0; every other rank then reads the same file and
    restores its block.  Returns the checkpoint, None (from t = 0) or ``_FINISHED``;
    what rank 0 found wrong is raised on every rank."""
    from spsim.checkpoint import AlreadyFinished, read_checkpoint, restore, resume_checkpoint

    outcome, checkpoint = None, None
    if comm.rank == 0:
        try:
            checkpoint = resume_checkpoint(out_dir, simulation)
            outcome = ("resume", str(checkpoint.path) if checkpoint is not None else None)
        except AlreadyFinished:
            outcome = ("finished", None)
        except DeckError as error:
            outcome = ("deck", error.problems)
        except FolderError as error:
            outcome = ("folder", str(error))
        except Exception as error:  # the other ranks wait for the outcome: stop them
            _abort(comm, f"--restart {out_dir}: internal error ({type(error).__name__}: {error})")
    kind, value = comm.bcast(outcome, root=0)
    if kind == "finished":
        return _FINISHED
    if kind == "deck":
        raise DeckError(value)
    if kind == "folder":
        raise FolderError(value)
    if comm.rank != 0 and value is not None:
        try:
            checkpoint = read_checkpoint(Path(value))
            restore(simulation, checkpoint)
        except (OSError, ValueError) as error:  # rank 0 read it whole: a fault here
            _abort(comm, f"--restart {out_dir}: cannot read {value} ({error})")
    return checkpoint


def _abort(comm, message: str) -> None:
    """Tell this rank's failure and stop every rank with exit code 1."""
    import traceback

    print(f"error: rank {comm.rank}: {message}", file=sys.stderr)
    if "internal error" in message:
        traceback.print_exc()
    sys.stderr.flush()
    comm.Abort(EXIT_FAILED)
