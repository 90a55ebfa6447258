"""Load balance of an MPI run with particles (sp, pic): the blocks' sides move to where
they split the work evenly.

A particle in a cell where the flow moves costs several times one at rest (the
transport splits it, the combination joins its pieces), so the blocks holding the flow
take longer than the rest, which wait for them at every halo exchange.  Every
``run.balance_every`` cycles each block counts its work, column by column and row by
row of its cells (``block_work``); the sums over the blocks give the whole grid's, and
every rank finds from them the same columns and rows of blocks that share the work
evenly (``balanced_ranges``).  Where the busiest column (or row) of blocks would carry
``GAIN`` less, the blocks move there (``regrid``): each rank sends every other the
part of its grid arrays that falls in the other's new block, ghost layers included,
and the particles of the other's new cells.  Every kernel then reads what it read
before, so the fields and particles stay the serial run's bit for bit; the history's
totals, the blocks' sums in rank order, change in their last digits.

The work is counted, not timed, so a run and its restart move the blocks alike:
``CELL_WORK`` a cell, ``PARTICLE_WORK`` a particle and ``MOVING_WORK`` more for one in a
cell whose nodes move (the units are about 0.1 us of one core: on CloverLeaf's problem
at 512^2, sp, a cycle costs about 0.2 us a cell and as much a particle at rest, and
1 us more a particle in the flow).  Grid-only runs (egak) cost about the same in every cell
and keep their blocks.
"""

from __future__ import annotations

import numba
import numpy as np

from spsim.mesh import GHOSTS, build_mesh
from spsim.mpi.block import grid_attributes
from spsim.state import RemapWork

CELL_WORK = 2
PARTICLE_WORK = 2
MOVING_WORK = 10
GAIN = 0.05  # the busiest column or row of blocks carries this much more than balanced


@numba.njit(cache=True)
def block_work(offsets, nj, g, nx, ny, xvel, yvel, column, row):
    """Add each interior cell's work to its column's ``column[i - g]`` and its row's
    ``row[j - g]``: ``CELL_WORK``, and for each of its particles (CSR ``offsets`` over
    the flat cell index i * nj + j) ``PARTICLE_WORK``, ``MOVING_WORK`` more where one of
    the cell's nodes moves."""
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            cell = i * nj + j
            particles = offsets[cell + 1] - offsets[cell]
            moving = False
            for a in range(i, i + 2):
                for b in range(j, j + 2):
                    moving = moving or xvel[a, b] != 0.0 or yvel[a, b] != 0.0
            each = PARTICLE_WORK + (MOVING_WORK if moving else 0)
            work = CELL_WORK + particles * each
            column[i - g] += work
            row[j - g] += work


def balanced_ranges(work: np.ndarray, parts: int, least: int) -> list[tuple[int, int]]:
    """``parts`` consecutive ranges of the entries of ``work`` as (first, count), each at
    least ``least`` long, their sides where the running sum of the work is nearest an
    equal share (integer sums: every rank finds the same)."""
    total = np.concatenate(([0], np.cumsum(work, dtype=np.int64)))
    n = len(work)
    sides = [0]
    for k in range(1, parts):
        share = int(total[-1]) * k  # the side where total * parts is nearest this
        scaled = total * parts
        side = int(np.searchsorted(scaled, share))
        if side > 0 and share - int(scaled[side - 1]) <= int(scaled[side]) - share:
            side -= 1
        sides.append(min(max(side, sides[-1] + least), n - least * (parts - k)))
    sides.append(n)
    return [(first, last - first) for first, last in zip(sides[:-1], sides[1:], strict=True)]


def heaviest(work: np.ndarray, ranges) -> int:
    """The most work any of ``ranges`` (first, count) holds."""
    return max(int(work[first : first + count].sum()) for first, count in ranges)


class Balance:
    """When and where the blocks of ``block`` move (the module's docstring)."""

    def __init__(self, block, every: int):
        self.block, self.every = block, every
        self.moves = 0  # how many times the blocks moved

    def sides(self, sim) -> tuple[list, list] | None:
        """The blocks' new columns and rows of cells, or None where they stay
        (collective: every rank calls it, and finds the same)."""
        block, solver = self.block, sim.solver
        nx_all, ny_all = block.global_shape
        column, row = np.zeros(nx_all, np.int64), np.zeros(ny_all, np.int64)
        mesh, state = sim.mesh, sim.state
        block_work(
            solver.store.sort_by_cell(*mesh.shape), mesh.shape[1], GHOSTS, block.nx, block.ny,
            state.xvel0, state.yvel0, column[block.i0 :], row[block.j0 :],
        )  # fmt: skip
        work = np.concatenate((column, row))
        block.comm.Allreduce(work.copy(), work)
        column, row = work[:nx_all], work[nx_all:]
        px, py = block.layout
        x_ranges = balanced_ranges(column, px, GHOSTS)
        y_ranges = balanced_ranges(row, py, GHOSTS)

        def gains(work, now, then) -> bool:
            return heaviest(work, now) > (1.0 + GAIN) * heaviest(work, then)

        if gains(column, block.x_ranges, x_ranges) or gains(row, block.y_ranges, y_ranges):
            return x_ranges, y_ranges
        return None

    def moved(self, sim) -> bool:
        """Every ``every`` cycles: move the blocks if that balances them; whether it did."""
        if self.every == 0 or sim.state.cycle % self.every != 0:
            return False
        sides = self.sides(sim)
        if sides is None:
            return False
        regrid(sim, *sides)
        self.moves += 1
        return True


def grid_arrays(sim) -> dict[tuple, np.ndarray]:
    """The block's arrays of the grid, the state's and the solver's, by (owner, name, k)
    with owner 0 the state, 1 the solver (``grid_attributes``)."""
    return {
        (owner, name, k): array
        for owner, holder in enumerate((sim.state, sim.solver))
        for (name, k), array in grid_attributes(holder, sim.mesh.shape).items()
    }


def _install(sim, arrays: dict[tuple, np.ndarray], particles: dict | None) -> None:
    """Put the arrays of the block's new cells into ``sim`` (``grid_arrays``' keys), with
    its new mesh and remap scratch, and its ``particles`` (every field, cells in the
    block's index space) in the cells' order."""
    block, solver, deck = sim.block, sim.solver, sim.deck
    for (owner, name, k), array in arrays.items():
        holder = (sim.state, solver)[owner]
        if isinstance(getattr(holder, name), list):
            getattr(holder, name)[k] = array
        else:
            setattr(holder, name, array)
    sim.mesh = solver.mesh = build_mesh(
        deck.mesh.geometry, deck.mesh.x, deck.mesh.y, deck.mesh.cells, block=block.cells
    )
    solver.work = RemapWork(len(solver.eos_list), sim.mesh.shape, solver.carries_particles)
    if particles is not None:
        store = solver.store
        store.restore(particles, store.next_ident, store.capacity)
        store.sort_by_cell(*sim.mesh.shape)


def resize(sim, x_ranges, y_ranges) -> None:
    """Move the blocks' sides to ``x_ranges``, ``y_ranges`` with this rank's arrays made
    anew for its new block, zero, and no particles: for a restart, which then fills them
    from the whole grid's checkpoint (local: no rank waits for another)."""
    block = sim.block
    block.recut(x_ranges, y_ranges)
    pad = 2 * GHOSTS + 1
    shape = (block.nx + pad, block.ny + pad)
    arrays = {k: np.zeros((*a.shape[:-2], *shape), a.dtype) for k, a in grid_arrays(sim).items()}
    store = getattr(sim.solver, "store", None)
    empty = None if store is None else {n: v[:0] for n, v in store.fields().items()}
    _install(sim, arrays, empty)


def regrid(sim, x_ranges, y_ranges) -> None:
    """Move the blocks' sides to ``x_ranges``, ``y_ranges`` (collective): every rank
    sends each its part of the arrays in the other's new block (its own cells and the
    ghost layers beyond the grid's sides: parts that tile the whole grid once, as for a
    checkpoint, ``Block.owned``) and the particles in the other's new cells."""
    block, comm = sim.block, sim.block.comm
    arrays = grid_arrays(sim)
    owned_x, owned_y = block.owned(block.rank)
    i0, j0 = block.i0, block.j0
    store = getattr(sim.solver, "store", None)
    if store is not None:
        fields = store.fields()
        whole_i, whole_j = fields["cell_i"] + i0, fields["cell_j"] + j0
    block.recut(x_ranges, y_ranges)
    pad = 2 * GHOSTS + 1
    x_starts = np.array([first for first, _ in block.x_ranges])
    y_starts = np.array([first for first, _ in block.y_ranges])
    if store is not None:  # each particle's new block, from its cell
        column = np.searchsorted(x_starts, whole_i - GHOSTS, "right") - 1
        row = np.searchsorted(y_starts, whole_j - GHOSTS, "right") - 1
        owner = column + row * block.layout[0]
    sent = []
    for rank in range(block.size):
        ni0, nj0, nx, ny = block.block_of(rank)
        # this rank's part, in the whole grid's index space, within the other's new block
        x0, x1 = max(i0 + owned_x.start, ni0), min(i0 + owned_x.stop, ni0 + nx + pad)
        y0, y1 = max(j0 + owned_y.start, nj0), min(j0 + owned_y.stop, nj0 + ny + pad)
        part = None
        if x0 < x1 and y0 < y1:
            here = (Ellipsis, slice(x0 - i0, x1 - i0), slice(y0 - j0, y1 - j0))
            part = ((x0 - ni0, y0 - nj0), {key: a[here] for key, a in arrays.items()})
        chosen = None
        if store is not None:
            mine = np.flatnonzero(owner == rank)
            chosen = {name: values[mine] for name, values in fields.items()}
            chosen["cell_i"] = whole_i[mine] - ni0
            chosen["cell_j"] = whole_j[mine] - nj0
        sent.append((part, chosen))
    kept = sent[block.rank]  # this rank's own part stays, not pickled
    sent[block.rank] = None
    received = comm.alltoall(sent)
    received[block.rank] = kept
    shape = (block.nx + pad, block.ny + pad)
    regridded = {key: np.empty((*a.shape[:-2], *shape), a.dtype) for key, a in arrays.items()}
    for part, _ in received:
        if part is not None:
            (x0, y0), pieces = part
            for key, piece in pieces.items():
                at = (Ellipsis, slice(x0, x0 + piece.shape[-2]), slice(y0, y0 + piece.shape[-1]))
                regridded[key][at] = piece
    particles = None
    if store is not None:
        particles = {
            name: np.concatenate([chosen[name] for _, chosen in received]) for name in fields
        }
    _install(sim, regridded, particles)
