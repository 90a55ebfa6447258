"""The particles of an MPI run (methods ``sp`` and ``pic``): each rank moves its block's.

A particle belongs to the block of its logical cell.  Every step but the transport reads
only a particle's own cell and the grid (the Lagrangian move, the combination, the
particle -> cell remap, the band), so each block does it for its own.  The transport of
a sweep along x (y likewise) visits the faces in row order, and a face reads its donor's
particles as the faces before it in that row left them; the faces on a block's sides
are taken by both blocks, from the same data, so each block's faces see what they see
in serial:

* before the sweep each block receives ghost copies of the particles in the low
  neighbour's last ``LOW_LAYERS`` cells of each of its rows and in the high neighbour's
  first ``HIGH_LAYERS``, and takes the faces from ``LOW_LAYERS - 1`` before its first
  to its last side: its first face g reads cell g - 1 as face g - 1 left it; face
  g - 1 (whose new idents a particle crossing face g may carry, so its counts must be
  the serial ones in every row) reads cell g - 2 as face g - 2 left it, and face g - 2
  reads cell g - 3 for whether the particles it moves stay particles there.  Its last
  side's face reads the high neighbour's first cell as it was (serial takes it first);
* afterwards it keeps the particles in its own cells, every field as the face that moved
  them made it (the neighbour made the same), and drops the rest;
* the face fluxes of the ghost faces (the momentum remap reads them) are exchanged, not
  computed: in serial they are the particles' too (``exchange_flux``).

Idents are the serial run's: the transport gives them out face by face in row order,
and a block's faces are a part of that order, so from every block's count of the idents
given out at each of its faces (``first_ident``) the serial numbering follows
(``SerialOrder``: two reductions over the ranks of a count per face column); the
seeding's likewise, by material and cell.
"""

from __future__ import annotations

import numba
import numpy as np

from spsim.mesh import GHOSTS
from spsim.methods import ParticleHydro
from spsim.mpi.block import BlockHydro, in_block

# The cells of the low and the high neighbour whose particles a block's transport reads.
LOW_LAYERS = 3
HIGH_LAYERS = 1


@numba.njit(cache=True)
def giving_faces(first_ident, faces, next_ident):
    """The faces of ``faces`` (first and last-plus-one i, then j) that gave out idents in
    the transport, in its order (row order), as flat indices of those faces, with the
    first ident each gave and how many (``first_ident``: the next ident at each face's
    start; ``next_ident`` after the last): one pass over the faces."""
    size = (faces[1] - faces[0]) * (faces[3] - faces[2])
    giving = np.empty(size, np.int64)
    first, counts = np.empty_like(giving), np.empty_like(giving)
    found, face, previous = 0, -1, 0
    for i in range(faces[0], faces[1]):
        for j in range(faces[2], faces[3]):
            if face >= 0 and first_ident[i, j] != previous:
                giving[found], first[found] = face, previous
                counts[found] = first_ident[i, j] - previous
                found += 1
            face, previous = face + 1, first_ident[i, j]
    if face >= 0 and next_ident != previous:
        giving[found], first[found], counts[found] = face, previous, next_ident - previous
        found += 1
    return giving[:found], first[:found], counts[:found]


class SerialOrder:
    """Where this rank's idents fall in the serial numbering.  The serial code gives
    them out in an order of groups (a face column, a material's cells of a column); in
    a group, the ranks' parts come in rank order.  ``owned[G]``: how many this rank
    gives out in group G.  Two reductions of one count per group: every rank's sum
    (where each group starts) and the sum of the ranks before this one (where its part
    starts in each group), so a rank sends and receives the same whatever the count of
    ranks (a gather of every rank's counts would grow with it)."""

    def __init__(self, comm, owned: np.ndarray):
        self.owned = np.ascontiguousarray(owned, dtype=np.int64)
        totals, before = np.zeros_like(self.owned), np.zeros_like(self.owned)
        comm.Allreduce(self.owned, totals)
        comm.Exscan(self.owned, before)
        if comm.rank == 0:
            before[:] = 0  # MPI leaves rank 0's exclusive scan undefined
        self.start = np.cumsum(totals) - totals + before  # per group, this rank's first
        self.total = int(totals.sum())


def _runs(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each entry, the indices of the first and the last entry of its run of equal
    ``key``."""
    starts = np.ones(key.size, dtype=bool)
    starts[1:] = key[1:] != key[:-1]
    run = np.cumsum(starts) - 1
    first = np.flatnonzero(starts)
    last = np.r_[first[1:], key.size] - 1
    return first[run], last[run]


class BlockParticleHydro(BlockHydro, ParticleHydro):
    """``ParticleHydro`` on one block: ``BlockHydro``'s grid, its particles moved as in
    serial (the module's docstring)."""

    def transport_range(self, di: int):
        block, g = self.block, GHOSTS
        nx_all, ny_all = block.global_shape
        cells = (g - block.i0, g - block.i0 + nx_all, g - block.j0, g - block.j0 + ny_all)
        low = block.left if di == 1 else block.bottom
        start = g - (LOW_LAYERS - 1) if low is not None else g
        if di == 1:
            return (start, g + block.nx + 1, g, g + block.ny), cells
        return (g, g + block.nx, start, g + block.ny + 1), cells

    def before_transport(self, di: int) -> None:
        """Ghost copies of the neighbours' particles the sweep reads."""
        block, store, g = self.block, self.store, GHOSTS
        along = store.cell_i if di == 1 else store.cell_j
        n = block.nx if di == 1 else block.ny
        low, high = (block.left, block.right) if di == 1 else (block.bottom, block.top)
        axis = "cell_i" if di == 1 else "cell_j"

        def part(mask, shift):
            chosen = np.flatnonzero(mask)  # a few layers of cells: index, not mask, each field
            fields = {name: values[chosen] for name, values in store.fields().items()}
            fields[axis] = fields[axis] + shift
            return fields

        # the high neighbour's cell g is this block's g + n; the low one's g + n_low is g
        up = part(along >= g + n - LOW_LAYERS, -n) if high is not None else None
        n_low = block.block_of(low)[2 if di == 1 else 3] if low is not None else 0
        down = part(along < g + HIGH_LAYERS, n_low) if low is not None else None
        from_low, from_high = block.shift_objects(up, down, low, high)
        # Along x the low neighbour's cells come first in the cells' order (i * nj + j), and
        # its high one's last: its copies go in front, so sorted particles stay sorted.
        if from_low is not None:
            store.adopt(from_low, front=di == 1)
        if from_high is not None:
            store.adopt(from_high)

    def after_transport(self, di: int, first_ident: int) -> None:
        """Keep the block's own particles; give the new ones their serial idents."""
        block, store, g = self.block, self.store, GHOSTS
        store.compact(in_block(store.cell_i, store.cell_j, g, block.nx, block.ny))
        faces, _ = self.transport_range(di)
        # The faces that gave out idents, in the transport's order (row order): those
        # that gave none take no part in any count below, nor own any ident.
        giving, first, counts = giving_faces(self.work.first_ident, faces, store.next_ident)
        fi, fj = np.divmod(giving, faces[3] - faces[2])
        fi, fj = fi + faces[0], fj + faces[2]
        column = fi - g + block.i0  # the group: the face column, or the cells' column
        if di == 1:
            owner_column = np.searchsorted([r[0] for r in block.x_ranges], column, "right") - 1
            owner = owner_column + block.cy * block.layout[0]
        else:
            row = fj - g + block.j0
            owner_row = np.searchsorted([r[0] for r in block.y_ranges], row, "right") - 1
            owner = block.cx + owner_row * block.layout[0]
        mine = owner == block.rank
        groups = block.global_shape[0] + 1
        order = SerialOrder(block.comm, np.bincount(column[mine], counts[mine], groups))
        # A face's place in its group: this rank's part starts at order.start.  The
        # faces of a run of one owner are the owner's in the group: this rank's, those
        # of the rank just before it there (the low neighbour; its last, so they end
        # where this rank's part starts) or just after it (the high neighbour's first
        # face, after this rank's part).
        given = np.cumsum(counts)
        run_first, run_last = _runs(column * block.size + owner)
        before = given - counts - (given - counts)[run_first]
        after = given[run_last] - given
        before = np.where(owner > block.rank, order.owned[column] + before, before)
        before = np.where(owner < block.rank, -counts - after, before)
        face_start = first_ident + order.start[column] + before

        def serial(idents):
            face = np.searchsorted(first, idents, "right") - 1
            return face_start[face] + (idents - first[face])

        store.renumber(first_ident, serial, first_ident + order.total)

    def _seed(self, materials, fraction, mat_density, mat_energy, xvel, yvel, pieces=None):
        """The serial seeding, its idents the serial ones: material by material, box by
        box (``seed_particles``), each in the whole grid's cell order."""
        block, store, g = self.block, self.store, GHOSTS
        first = store.next_ident
        chunks = []
        for k in sorted(materials):
            if pieces is not None and self.per_cell[k] == 1:  # one particle per box
                boxes, shares, cuts = pieces
                for b in range(2):
                    alone = shares.copy()
                    alone[k, 1 - b] = 0.0
                    chunks.append(([k], (boxes, alone, cuts)))
            else:
                chunks.append(([k], pieces))
        groups = []
        nx_all = block.global_shape[0]
        for c, (only, chunk_pieces) in enumerate(chunks):
            seeded = super()._seed(only, fraction, mat_density, mat_energy, xvel, yvel,
                                   chunk_pieces)  # fmt: skip
            groups.append(c * nx_all + store.cell_i[seeded] - g + block.i0)
        group = np.concatenate(groups) if groups else np.zeros(0, np.int64)
        order = SerialOrder(block.comm, np.bincount(group, minlength=len(chunks) * nx_all))
        within = np.arange(group.size) - _runs(group)[0]

        def serial(idents):
            k = idents - first
            return first + order.start[group[k]] + within[k]

        store.renumber(first, serial, first + order.total)

    def _fill_flux(self, flux, di: int) -> None:
        self.block.exchange_flux(self.boundaries, flux, di)
