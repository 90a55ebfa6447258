"""MPI domain decomposition: ``mpiexec -n N spsim run deck.toml`` runs one block of the
grid per rank (method ``egak``; ``spsim.mpi.block``).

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
