"""MPI domain decomposition: ``mpiexec -n N spsim run deck.toml`` runs one block of the
grid per rank (``spsim.mpi.block``; the particles of ``sp`` and ``pic``:
``spsim.mpi.particles``).

This module reads only the launcher's environment, so that a serial run never imports
mpi4py (nor anything else of this package): ``launched_ranks`` is 1 without mpiexec.
"""

import os

# The number of ranks and this process's rank, as MPICH / Intel MPI (PMI), Open MPI and
# MVAPICH launchers put them in the environment.
_SIZE = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MV2_COMM_WORLD_SIZE")
_RANK = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "MV2_COMM_WORLD_RANK")


def _first(names) -> int | None:
    for name in names:
        value = os.environ.get(name, "")
        if value.isdigit():
            return int(value)
    return None


def launched_ranks() -> int:
    """How many ranks the MPI launcher started (1 when not started by one)."""
    return _first(_SIZE) or 1


def launched_rank() -> int:
    """This process's rank among them (0 when not started by a launcher)."""
    return _first(_RANK) or 0 if launched_ranks() > 1 else 0


def communicator():
    """mpi4py's COMM_WORLD of a run with more than one rank, else None (mpi4py not
    imported).  Raises ``DeckError`` when launched on several ranks without mpi4py."""
    ranks = launched_ranks()
    if ranks <= 1:
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        from spsim.deck import DeckError

        raise DeckError(
            [f"started on {ranks} MPI ranks, but mpi4py is not installed: "
             'pip install -e ".[mpi]" (or pip install mpi4py mpich)']
        ) from None  # fmt: skip
    comm = MPI.COMM_WORLD
    return comm if comm.size > 1 else None


def wheel_mpiexec() -> str | None:
    """The ``mpiexec`` of the mpich wheel that the ``mpi`` extra installs (the MPI that
    mpi4py then uses), wherever pip put its scripts; None without the wheel."""
    from importlib import metadata
    from pathlib import Path

    try:
        files = metadata.files("mpich") or []
    except metadata.PackageNotFoundError:
        return None
    for file in files:
        if file.name == "mpiexec":
            path = Path(str(file.locate())).resolve()
            if path.is_file() and os.access(path, os.X_OK):
                return str(path)
    return None


def mpiexec() -> str | None:
    """The launcher to start spsim on several ranks with: the mpich wheel's
    (``wheel_mpiexec``), else one beside ``python``, else the first on the PATH (another
    MPI's, for an mpi4py built for it); None if there is none.  The PATH's comes last: on
    a machine with a system MPI it need not be the one the environment's mpi4py uses."""
    import shutil
    import sys
    from pathlib import Path

    found = wheel_mpiexec()
    if found is not None:
        return found
    beside = Path(sys.executable).with_name("mpiexec")
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("mpiexec")
