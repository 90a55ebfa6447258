"""What an MPI run's halo exchange sends, counted without MPI (``scripts/halo_table.py``).

Every rank asks for the same exchanges in a cycle: ``BlockHydro`` fills its ghosts at
the serial code's fill points, every rank alike.  ``exchange_log`` runs the real block
pipeline (``BlockHydro``, ``spsim.run.time_steps`` and the history row) on one block that
is the whole grid, with a stand-in communicator of one rank, and keeps the exchanges it
asks for in a cycle (``Block.exchange_log``: the axis and the fields, with their
material counts) and the collective calls it makes.  ``planned`` then asks a ``Block``
of any rank of any layout what it would send for them (``Block.planned``: the messages
and views of ``Block._messages``, the code the exchange sends from), so the counts are
the code's, not a formula beside it; the real runs' counters (``run.json``'s ``halo``)
are the check (``tests/test_mpi.py``).
"""

from __future__ import annotations

import types
from pathlib import Path

from spsim.mpi.block import Block


class OneRank:
    """A communicator of one rank, counting its collective calls (no MPI)."""

    rank, size = 0, 1

    def __init__(self):
        self.collectives = 0

    def _one(self, value):
        self.collectives += 1
        return value

    def allgather(self, value):
        return [self._one(value)]

    def gather(self, value, root=0):
        return [self._one(value)]

    def scatter(self, values, root=0):
        return self._one(values)[0]

    def bcast(self, value, root=0):
        return self._one(value)

    def barrier(self):
        self._one(None)


class _Rank:
    """The rank and size a ``Block`` reads of its communicator (no MPI)."""

    def __init__(self, rank: int, size: int):
        self.rank, self.size = rank, size


def exchange_log(deck, cycles: int = 2) -> tuple[list, int | None]:
    """The exchanges one cycle of ``deck`` asks for (``Block.exchange_log`` entries) and
    its collective calls (None if they differ between cycles), from ``cycles`` cycles of
    the block pipeline on one rank (the cycles must ask for the same exchanges: checked)."""
    from spsim.run import OutputSchedule, history_row, prepare, time_steps

    deck = deck.model_copy(update={"run": deck.run.model_copy(update={"ranks": None})})
    comm = OneRank()
    block = Block(comm, deck)
    sim = prepare(deck, Path("halo"), block)
    logs, calls = [], []
    steps = time_steps(sim, OutputSchedule(deck.output, deck.run.t_end))
    for _ in range(cycles):
        block.exchange_log, before = [], comm.collectives
        next(steps)
        history_row(sim)
        logs.append(block.exchange_log)
        calls.append(comm.collectives - before)
    block.exchange_log = None
    if any(log != logs[0] for log in logs):
        raise RuntimeError("the cycles ask for different exchanges: no per-cycle count")
    return logs[0], calls[0] if len(set(calls)) == 1 else None


def planned(log, cells, ranks: int, layout=None) -> list[tuple[int, int]]:
    """(messages, bytes) each rank of ``ranks`` on the grid ``cells`` (split as ``layout``,
    else as a run would split it) sends for the exchanges of ``log``."""
    deck = types.SimpleNamespace(
        mesh=types.SimpleNamespace(cells=list(cells)),
        run=types.SimpleNamespace(ranks=list(layout) if layout is not None else None),
    )
    return [Block(_Rank(rank, ranks), deck).planned(log) for rank in range(ranks)]
