"""Checkpoints of an MPI run: one file of the whole grid, as a serial run writes it.

At a checkpoint every rank sends rank 0 its own part of each grid array (its cells,
and the ghost layers beyond the grid's sides: ``Block.gather_whole``); rank 0 puts
them together into the whole grid's arrays, which hold what the serial run holds
there, and writes them with the serial ``CheckpointWriter`` (its format, its fsync and
rename in a thread, the last ``KEEP`` kept), recording the run's ``ranks`` = [px, py].
A restart reads that file on every rank and takes its block's part, ghost layers
included (``Block.cut``, in ``checkpoint.restore``), so it goes on bit for bit.

The file counts on every rank's block file, which rank 0 fsyncs before its rename:
every rank has written the last snapshot's block before rank 0 got the parts (the
snapshot ends in a barrier).  The other ranks take a checkpoint as written once they
have sent their parts: should rank 0 fail to finish it, rank 0 stops the whole run.

With particles (pic, sp) rank 0 gathers them too, their cells in the whole grid's index
space, and the solver's grid arrays whole; its floor-energy counter is the blocks' sum,
and each block's own part is kept beside it, so a restart goes on with the same sums.

Gathering the whole grid on rank 0 costs rank 0 a copy of the whole state per
checkpoint, which is fine for a few ranks' grids, not for a grid too large for one node.
"""

from __future__ import annotations

import types
from pathlib import Path

from spsim.checkpoint import CheckpointWriter, OutputState, _state_arrays
from spsim.mpi.block import grid_attributes
from spsim.state import State


class BlockCheckpointWriter(CheckpointWriter):
    """``CheckpointWriter`` of one rank of an MPI run (collective ``write``)."""

    def __init__(self, block, out_dir: Path):
        out_dir = Path(out_dir)
        super().__init__(out_dir, [out_dir / "history.csv"])
        self.block = block
        self.count_on_blocks()
        self._sent: dict | None = None  # the checkpoint this rank sent its part of

    def count_on_blocks(self) -> None:
        """Count on the block files of the blocks as they are now too (after a balance
        moved them, ``spsim.mpi.balance``, the earlier ones' files stay counted on)."""
        block, out_dir = self.block, self.folder.parent
        for kind in ("fields", "particles"):
            for rank in range(block.size):
                path = out_dir / block.file(kind, rank)
                if path not in self.durable:
                    self.durable.append(path)

    def write(self, sim, output: OutputState, ranks=None) -> None:
        """Every rank: its part of the whole grid to rank 0, which writes the file (the
        parts of ``sim``'s blocks: a recomputed state's are a copy of the run's)."""
        block, state = sim.block, sim.state
        whole = block.gather_whole(_state_arrays(state))
        solver = _whole_solver(block, sim.solver, sim.mesh.shape)
        if block.rank != 0:
            self.wait()
            path = self.folder / f"cycle_{state.cycle:09d}.ckpt"
            self._sent = {"path": str(path), "time": state.time, "cycle": state.cycle}
            return
        grid = State(**whole, time=state.time, cycle=state.cycle, dt=state.dt)
        stand_in = types.SimpleNamespace(state=grid, solver=solver, deck=sim.deck)
        blocks = None if block.even else (block.x_ranges, block.y_ranges)
        super().write(stand_in, output, ranks=list(block.layout), blocks=blocks)

    def wait(self) -> None:
        if self.block.rank == 0:
            super().wait()
        elif self._sent is not None:
            self.completed, self._sent = self._sent, None


def _whole_solver(block, solver, shape):
    """On rank 0, a stand-in of ``solver`` for the checkpoint: its grid arrays (of the
    block's index space ``shape``) and particles the whole grid's (``Block.gather_whole``,
    ``Block.gather_particles``), its floor energy the blocks' sum; None elsewhere."""
    grid = grid_attributes(solver, shape)
    whole = block.gather_whole({f"{name}/{k}": a for (name, k), a in grid.items()})
    store = getattr(solver, "store", None)
    particles = block.gather_particles(store) if store is not None else None
    floors = block.comm.gather(solver.floor_energy, root=0)
    if block.rank != 0:
        return None
    fields = {}
    for name, value in vars(solver).items():
        if isinstance(value, list) and (name, 0) in grid:
            value = [whole[f"{name}/{k}"] for k in range(len(value))]
        elif (name, 0) in grid:
            value = whole[f"{name}/0"]
        fields[name] = value
    if store is not None:
        fields["store"] = particles
    fields["floor_energy"] = sum(floors[1:], floors[0])
    fields["floor_energy_blocks"] = floors
    return types.SimpleNamespace(**fields)
