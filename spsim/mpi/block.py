"""One MPI rank's block of the grid: the decomposition, the halo exchange, the reductions.

The interior cells split into ``px x py`` blocks (``spsim.mpi.layout``), rank
``r`` holding block ``(r % px, r // px)`` with the ``GHOSTS`` ghost layers the kernels
read, in the serial code's index space (``spsim.mesh``; its mesh arrays are the whole
grid's there, ``build_mesh(block=...)``).  The serial code fills ghosts at one place,
``GridHydro._fill`` (and ``Boundaries.fill_flux`` for the sweep's mass fluxes, and
``GridHydro._share``, a no-op, for the fragment cleanup's neighbours' cells);
``BlockHydro`` fills the same fields there: the physical boundaries on the block's sides
that are the grid's, then the neighbours' cells on the others (as CloverLeaf's
``update_halo``: the x sides, then the y sides over the whole width, so the corners
come from the diagonal neighbours through the x neighbours' ghosts, and the corners
beside a physical side are the boundary's image, both as in the serial fill).  Every
kernel then reads what it reads in serial, so every field is bit-identical to the
serial run's, as long as each block is at least ``GHOSTS`` cells each way.

Reductions: the time step is the smallest of the blocks' with the serial tie-break
(the first cell in the whole grid's row order); the smallest volume ratio and the
largest fraction-sum error are exact (min and max).  The fragment cleanup reads its
neighbours' cells only through the ghosts, which hold the neighbouring blocks' fractions
and then their fragments' choices (``clean_fragments``' ``share``), so it is exact too.
History totals are the blocks' sums added in rank order: the same on every rank, but
not the serial sums' round-off (``sum_in_rank_order``).
"""

from __future__ import annotations

import numba
import numpy as np

from spsim import stop as stops
from spsim.hydro.boundary import (
    NODE_FIELDS,
    XMAX,
    XMIN,
    YMAX,
    YMIN,
    fill_flux_ghosts,
)
from spsim.io.layouts import layout_file
from spsim.mesh import GHOSTS, build_mesh
from spsim.methods import GridHydro
from spsim.mpi.layout import choose_layout, layout_problem, split
from spsim.setup import UncoveredCells, check_regions_paint, painted_state
from spsim.state import State


@numba.njit(cache=True)
def in_block(cell_i, cell_j, g, nx, ny):
    """Whether each particle's cell is one of the block's nx x ny (from index g)."""
    keep = np.empty(cell_i.size, dtype=np.bool_)
    for p in range(cell_i.size):
        keep[p] = g <= cell_i[p] < g + nx and g <= cell_j[p] < g + ny
    return keep


def grid_attributes(holder, shape) -> dict[tuple[str, int], np.ndarray]:
    """``holder``'s arrays of the grid (their last two axes ``shape``, the block's index
    space), by (name, k): k the place in a list of such arrays, 0 for one alone."""
    arrays = {}
    for name, value in vars(holder).items():
        for k, array in enumerate(value if isinstance(value, list) else [value]):
            if isinstance(array, np.ndarray) and array.shape[-2:] == shape:
                arrays[(name, k)] = array
    return arrays


def run_problems(deck, ranks: int) -> list[str]:
    """What keeps ``deck`` from running on ``ranks`` MPI ranks (every rank finds the same)."""
    problems = []
    if deck.run.ranks is not None:
        problem = layout_problem(ranks, deck.mesh.cells, deck.run.ranks)
        if problem:
            problems.append(problem)
    elif choose_layout(ranks, deck.mesh.cells) is None:
        nx, ny = deck.mesh.cells
        problems.append(
            f"mesh.cells = [{nx}, {ny}]: cannot split into {ranks} blocks of at least "
            f"{GHOSTS} x {GHOSTS} cells"
        )
    return problems


class Block:
    """This rank's block: where it lies, its neighbours, its halo exchange."""

    def __init__(self, comm, deck):
        self.comm = comm
        self.rank, self.size = comm.rank, comm.size
        cells = tuple(deck.mesh.cells)
        self.layout = tuple(deck.run.ranks or choose_layout(self.size, cells))
        px, py = self.layout
        self.global_shape = cells
        self.global_cells = cells[0] * cells[1]
        self.cx, self.cy = self.rank % px, self.rank // px
        self.recut(*self.even_sides())
        self.left = self.rank - 1 if self.cx > 0 else None
        self.right = self.rank + 1 if self.cx < px - 1 else None
        self.bottom = self.rank - px if self.cy > 0 else None
        self.top = self.rank + px if self.cy < py - 1 else None
        # by side XMIN, XMAX, YMIN, YMAX: whether it is the grid's (a physical boundary)
        self.physical = [n is None for n in (self.left, self.right, self.bottom, self.top)]
        self.physical_sides = np.array(self.physical, dtype=np.bool_)  # as kernels take it
        # the blocks of the run that began the output ((1, 1): a serial run), which a
        # restart may change (``checkpoint.restore``)
        self.first_layout = self.layout
        self.exchanges = 0  # halo exchanges (messages to up to four neighbours each)
        self.sent_messages = 0  # halo messages sent, and their bytes
        self.sent_bytes = 0
        self.particle_messages = 0  # ghost particles' messages sent, and their arrays' bytes
        self.particle_bytes = 0
        self.exchange_log: list | None = None  # spsim.mpi.halo: the exchanges asked for

    def recut(self, x_ranges, y_ranges) -> None:
        """Put the blocks' sides where ``x_ranges`` and ``y_ranges`` say: the columns and
        rows of cells of each column and row of blocks, as (first, count) (``split`` at
        the start; ``spsim.mpi.balance`` moves them).  Only this object changes: the
        arrays of the block are the caller's to move (``balance.regrid``)."""
        self.x_ranges, self.y_ranges = [tuple(r) for r in x_ranges], [tuple(r) for r in y_ranges]
        self.i0, self.nx = self.x_ranges[self.cx]
        self.j0, self.ny = self.y_ranges[self.cy]
        self.cells = (self.i0, self.j0, self.nx, self.ny)

    def even_sides(self) -> tuple[list, list]:
        """The blocks' columns and rows of cells of the even split (``split``), where a
        run begins them."""
        (nx, ny), (px, py) = self.global_shape, self.layout
        return split(nx, px), split(ny, py)

    @property
    def even(self) -> bool:
        """Whether the blocks' sides are those of the even split."""
        return (self.x_ranges, self.y_ranges) == self.even_sides()

    def file(self, kind: str, rank: int) -> str:
        """Rank ``rank``'s snapshot file of ``kind`` (fields, particles) in this layout
        and these sides: ``fields.rRRRR.h5`` if they began the output, else
        ``fields.PXxPY[.bHASH].rRRRR.h5`` (``spsim.io.layouts``)."""
        cuts = None if self.even else (self.x_ranges, self.y_ranges)
        return layout_file(kind, rank, self.layout, self.first_layout, cuts)

    def block_of(self, rank: int) -> tuple[int, int, int, int]:
        """(i0, j0, nx, ny) of ``rank``'s block."""
        px = self.layout[0]
        (i0, nx), (j0, ny) = self.x_ranges[rank % px], self.y_ranges[rank // px]
        return i0, j0, nx, ny

    # -- setup -------------------------------------------------------------------------

    def initial_state(self, deck, mesh, names, eos_list) -> State:
        """The block's part of the serial initial state: painted on the block grown by a
        cell on each side that is another block's (the node velocities on the block's
        sides weigh the cells on both), then cut to the block.  Uncovered cells are
        reported as in serial, the first in the whole grid's order, on every rank, and so
        are the regions that paint no block (``check_regions_paint``)."""
        g, (nx_all, ny_all) = GHOSTS, self.global_shape
        i0, j0, nx, ny = self.cells
        gi0, gj0 = max(i0 - 1, 0), max(j0 - 1, 0)
        gi1, gj1 = min(i0 + nx + 1, nx_all), min(j0 + ny + 1, ny_all)
        grown = build_mesh(
            deck.mesh.geometry, deck.mesh.x, deck.mesh.y, deck.mesh.cells,
            block=(gi0, gj0, gi1 - gi0, gj1 - gj0),
        )  # fmt: skip
        paints = np.zeros(len(deck.region), dtype=np.int64)
        try:
            painted, paints = painted_state(grown, deck.region, names, eos_list, (gi0, gj0))
            found = None
        except UncoveredCells as error:
            found = (error.cell, str(error))
        told = self.comm.allgather((found, paints))
        uncovered = [f for f, _ in told if f is not None]
        if uncovered:
            raise UncoveredCells(min(uncovered)[1])
        check_regions_paint(mesh, deck.region, np.max([p for _, p in told], axis=0))
        state = State.zeros(len(names), mesh.shape)
        a, b = i0 - gi0 + g, j0 - gj0 + g
        cells = (slice(None), slice(a, a + nx), slice(b, b + ny))
        nodes = (slice(a, a + nx + 1), slice(b, b + ny + 1))
        for name in ("fraction", "mat_density0", "mat_energy0"):
            getattr(state, name)[(slice(None), *mesh.interior)] = getattr(painted, name)[cells]
        state.xvel0[mesh.nodes] = painted.xvel0[nodes]
        state.yvel0[mesh.nodes] = painted.yvel0[nodes]
        return state

    def solver(self, mesh, state, eos_list, boundaries, hydro, run) -> BlockHydro:
        return BlockHydro(self, mesh, state, eos_list, boundaries, hydro, run)

    def particle_solver(self, *args, **kwargs):
        """``ParticleHydro(*args, **kwargs)`` on this block (``spsim.mpi.particles``)."""
        from spsim.mpi.particles import BlockParticleHydro

        return BlockParticleHydro(self, *args, **kwargs)

    def snapshots(self, sim, out_dir, resume=None):
        from spsim.mpi.output import BlockSnapshots

        return BlockSnapshots(self, sim, out_dir, resume)

    def balance(self, every: int):
        """What moves the blocks' sides every ``every`` cycles (``spsim.mpi.balance``)."""
        from spsim.mpi.balance import Balance

        return Balance(self, every)

    def checkpoint_writer(self, out_dir):
        from spsim.mpi.checkpoint import BlockCheckpointWriter

        return BlockCheckpointWriter(self, out_dir)

    # -- the whole grid's arrays (checkpoints) -----------------------------------------

    def whole_shape(self, array: np.ndarray) -> tuple[int, ...]:
        """The shape of the whole grid's array of which ``array`` is this block's part
        (a grid array's last two axes are the mesh's index space)."""
        nx_all, ny_all = self.global_shape
        pad = 2 * GHOSTS + 1
        return (*array.shape[:-2], nx_all + pad, ny_all + pad)

    def owned(self, rank: int) -> tuple[slice, slice]:
        """The part of ``rank``'s index space that is its own in the whole grid's: its
        interior cells and nodes up to the next block's first, and the ghost layers (and
        the padding) beyond the sides that are the grid's.  The blocks' parts tile the
        whole grid's index space once."""
        i0, j0, nx, ny = self.block_of(rank)
        px, py = self.layout
        cx, cy = rank % px, rank // px
        g, pad = GHOSTS, 2 * GHOSTS + 1
        x = slice(0 if cx == 0 else g, nx + pad if cx == px - 1 else g + nx)
        y = slice(0 if cy == 0 else g, ny + pad if cy == py - 1 else g + ny)
        return x, y

    def gather_whole(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
        """The whole grid's arrays on rank 0 (None elsewhere), each block's own part
        (``owned``) gathered into them: what the serial run holds there, as the
        blocks' cells and their ghosts are the serial grid's."""
        x, y = self.owned(self.rank)
        parts = self.comm.gather({n: a[..., x, y] for n, a in arrays.items()}, root=0)
        if self.rank != 0:
            return None
        whole = {n: np.zeros(self.whole_shape(a), a.dtype) for n, a in arrays.items()}
        for rank, part in enumerate(parts):
            i0, j0, _nx, _ny = self.block_of(rank)
            x, y = self.owned(rank)
            at = (slice(i0 + x.start, i0 + x.stop), slice(j0 + y.start, j0 + y.stop))
            for name, values in part.items():
                whole[name][(Ellipsis, *at)] = values
        return whole

    def gather_particles(self, store):
        """The blocks' particles on rank 0 (None elsewhere), in rank order, as one
        ``ParticleStore`` with their cells in the whole grid's index space."""
        from spsim.particles.store import ParticleStore

        fields = store.fields()
        mine = fields | {"cell_i": fields["cell_i"] + self.i0, "cell_j": fields["cell_j"] + self.j0}
        parts = self.comm.gather((mine, store.capacity), root=0)
        if self.rank != 0:
            return None
        whole = ParticleStore()
        joined = {name: np.concatenate([part[name] for part, _ in parts]) for name in fields}
        whole.restore(joined, store.next_ident, sum(capacity for _, capacity in parts))
        return whole

    def own_particles(self, fields: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The particles of ``fields`` (cells in the whole grid's index space) in this
        block's cells, their cells in its index space."""
        g, (i0, j0, nx, ny) = GHOSTS, self.cells
        i, j = fields["cell_i"] - i0, fields["cell_j"] - j0
        mine = in_block(i, j, g, nx, ny)
        return {name: values[mine] for name, values in fields.items()} | {
            "cell_i": i[mine],
            "cell_j": j[mine],
        }

    def cut(self, whole: np.ndarray) -> np.ndarray:
        """This block's part of a whole grid's array, ghost layers included: the
        neighbours' cells there, as the halo exchange would fill them."""
        i0, j0, nx, ny = self.cells
        pad = 2 * GHOSTS + 1
        return whole[..., i0 : i0 + nx + pad, j0 : j0 + ny + pad].copy()

    # -- ghosts ------------------------------------------------------------------------

    def fill(self, boundaries, pairs, physical: bool = True) -> None:
        """The ghosts of the named fields, as ``Boundaries.fill`` fills them in serial:
        physical sides from the boundary conditions, the others from the neighbours
        (``physical=False``: the neighbours' only)."""
        fields = []
        for name, field in pairs:
            stack = field.reshape(-1, *field.shape[-2:])  # material fields: one per material
            fields.append((stack, name in NODE_FIELDS, name))
        for sides, axis in (((XMIN, XMAX), 1), ((YMIN, YMAX), 2)):
            if physical:
                for stack, _, name in fields:
                    boundaries.fill(name, stack, self.nx, self.ny, self.physical_sides, sides)
            self._exchange(fields, axis)

    def fill_flux(self, boundaries, flux, di: int) -> None:
        """``fill_flux_ghosts`` on the physical sides; on the others the ghost faces'
        fluxes are the block's own, computed from the neighbours' cells as in serial."""
        fill_flux_ghosts(
            flux, self.nx, self.ny, di, boundaries.modes["density"], self.physical_sides
        )

    def exchange_flux(self, boundaries, flux, di: int) -> None:
        """A sweep's face fluxes beyond the block as the serial grid has them: images of
        the interior's on the physical sides (``fill_flux_ghosts``), the neighbours' own
        faces' on the others (with particles, the faces' fluxes are the transport's, which
        the grid formula on the ghost cells does not give).  Along the sweep first, then
        beside it over the whole width, as in serial."""
        modes = boundaries.modes["density"]
        axes = [((XMIN, XMAX), 1), ((YMIN, YMAX), 2)]
        for sides, axis in axes if di == 1 else axes[::-1]:
            physical = np.zeros(4, dtype=np.bool_)
            for side in sides:
                physical[side] = self.physical[side]
            fill_flux_ghosts(flux, self.nx, self.ny, di, modes, physical)
            # faces along the sweep lie on nodes along it, between cells beside it
            self._exchange([(flux[np.newaxis], (axis == 1) == (di == 1), "mass_flux")], axis)

    def shift_objects(self, up, down, low, high):
        """Send ``up`` to the ``high`` neighbour and ``down`` to the ``low`` one (ranks, or
        None where there is none); returns what came from the low one and from the high
        one (None where there is none)."""
        if low is None and high is None:
            return None, None
        from mpi4py import MPI

        for sent, neighbour in ((up, high), (down, low)):
            if neighbour is not None:
                self.particle_messages += 1
                self.particle_bytes += sum(array.nbytes for array in (sent or {}).values())
        low = MPI.PROC_NULL if low is None else low
        high = MPI.PROC_NULL if high is None else high
        from_low = self.comm.sendrecv(up, dest=high, source=low)
        from_high = self.comm.sendrecv(down, dest=low, source=high)
        return from_low, from_high

    def _exchange(self, fields, axis: int) -> None:
        """Swap the ``GHOSTS`` layers next to the block's sides along ``axis`` (1: x,
        2: y, over the whole other axis) with the neighbours there, every field in one
        message each way (``_messages``).  Counts what it sends (``sent_messages``,
        ``sent_bytes``); with an ``exchange_log``, records every exchange asked for,
        neighbours or not (``spsim.mpi.halo``)."""
        if self.exchange_log is not None:
            self.exchange_log.append((axis, [(name, node, len(s)) for s, node, name in fields]))
        messages = self._messages(fields, axis)
        if not messages:
            return
        from mpi4py import MPI

        self.exchanges += 1
        requests, received = [], []
        for neighbour, tag_send, tag_recv, send, recv in messages:
            buffer = np.concatenate([view.ravel() for view in send], dtype=np.float64)
            into = np.empty_like(buffer)
            requests.append(self.comm.Isend(buffer, dest=neighbour, tag=tag_send))
            requests.append(self.comm.Irecv(into, source=neighbour, tag=tag_recv))
            received.append((recv, into, buffer))
            self.sent_messages += 1
            self.sent_bytes += buffer.nbytes
        MPI.Request.Waitall(requests)
        for recv, into, _ in received:
            offset = 0
            for target in recv:
                target[...] = into[offset : offset + target.size].reshape(target.shape)
                offset += target.size

    def _messages(self, fields, axis: int):
        """The messages of one exchange along ``axis``, one per neighbour there:
        (neighbour, send tag, receive tag, the views sent in order, the views received
        into).  Node fields skip the node on the side, which both blocks hold and compute
        alike."""
        low, high = (self.left, self.right) if axis == 1 else (self.bottom, self.top)
        g, n = GHOSTS, self.nx if axis == 1 else self.ny

        def layers(node: bool):  # what goes down, comes from below, goes up, comes from above
            shift = 1 if node else 0
            return (
                slice(g + shift, 2 * g + shift), slice(0, g),
                slice(n, n + g), slice(g + n + shift, 2 * g + n + shift),
            )  # fmt: skip

        def part(stack, where):
            return stack[:, where, :] if axis == 1 else stack[:, :, where]

        tag = 2 * axis
        messages = []
        for neighbour, send, recv, down in ((low, 0, 1, True), (high, 2, 3, False)):
            if neighbour is None:
                continue
            messages.append((
                neighbour, tag + down, tag + (not down),
                [part(stack, layers(node)[send]) for stack, node, _ in fields],
                [part(stack, layers(node)[recv]) for stack, node, _ in fields],
            ))  # fmt: skip
        return messages

    def planned(self, log) -> tuple[int, int]:
        """The messages and bytes this block would send for the exchanges of ``log``
        (``exchange_log`` entries), from ``_messages`` on stand-in arrays of its shape:
        no MPI, no memory."""
        shape = (self.nx + 2 * GHOSTS + 1, self.ny + 2 * GHOSTS + 1)
        count = size = 0
        for axis, fields in log:
            stand_ins = [(np.broadcast_to(np.zeros(()), (k, *shape)), node, name)
                         for name, node, k in fields]  # fmt: skip
            for *_, send, _recv in self._messages(stand_ins, axis):
                count += 1
                size += sum(view.size for view in send) * np.dtype(np.float64).itemsize
        return count, size

    def sent(self) -> tuple[int, int, int, int]:
        """The counts so far: halo messages and bytes, ghost particles' messages and
        bytes (their arrays', as pickled with them)."""
        return self.sent_messages, self.sent_bytes, self.particle_messages, self.particle_bytes

    def halo_report(self, since: tuple[int, int, int, int], cycles: int) -> dict:
        """Every rank's halo messages and bytes per cycle since the counts ``since``
        (``sent``), and with particles their ghost copies' (collective: every rank calls
        it)."""
        mine = [now - then for now, then in zip(self.sent(), since, strict=True)]
        counts = self.comm.allgather(mine)
        cycles = max(cycles, 1)
        names = ["messages_per_cycle", "bytes_per_cycle"]
        if any(count[2] for count in counts):
            names += ["particle_messages_per_cycle", "particle_bytes_per_cycle"]
        return {name: [count[k] / cycles for count in counts] for k, name in enumerate(names)}

    # -- reductions --------------------------------------------------------------------

    def sum_in_rank_order(self, *values):
        """Each value summed over the blocks, rank 0's first: the same on every rank."""
        parts = self.comm.allgather(values)
        totals = list(parts[0])
        for part in parts[1:]:
            totals = [total + value for total, value in zip(totals, part, strict=True)]
        return tuple(totals)

    def raise_if_stop_requested(self) -> None:
        """``stop.raise_if_requested`` of the whole run: a stop recorded on any rank
        stops every rank before the same cycle, as the same kind (SIGTERM before SIGHUP
        before Ctrl-C)."""
        kinds = (None, KeyboardInterrupt, stops.HungUp, stops.Terminated)
        agreed = kinds[max(self.comm.allgather(kinds.index(stops.pending())))]
        if agreed is not None:
            raise agreed()


class BlockHydro(GridHydro):
    """``GridHydro`` on one block: the serial pipeline with its ghosts, time step and
    cleanup made whole-grid (``Block``)."""

    def __init__(self, block: Block, *args, **kwargs):
        self.block = block
        self._limit_position = (0.0, 0.0)
        super().__init__(*args, **kwargs)

    def _fill(self, *pairs) -> None:
        self.block.fill(self.boundaries, pairs)

    def _emptied_givers(self, di: int) -> tuple[int, int]:
        """The block's nodes along the sweep, and beyond a side shared with another
        block the neighbour's next (its energy, were it emptied, goes to this block's
        side node too, as in serial)."""
        low, high = (XMIN, XMAX) if di == 1 else (YMIN, YMAX)
        first, last = super()._emptied_givers(di)
        return first - (not self.block.physical[low]), last + (not self.block.physical[high])

    def _fill_flux(self, flux, di: int) -> None:
        self.block.fill_flux(self.boundaries, flux, di)

    def _extend_into_void(self, xvel, yvel) -> None:
        # In serial the nodes beyond a block side are interior ones, just accelerated.
        self.block.fill(self.boundaries, (("xvel", xvel), ("yvel", yvel)), physical=False)
        super()._extend_into_void(xvel, yvel)

    def _stable_dt(self) -> float:
        g, block = GHOSTS, self.block
        dt = super()._stable_dt()
        mine = None
        if dt < np.inf:  # some cell limits it: where in the whole grid
            i, j = self.limiting_cell
            x, y = super()._limiting_position()
            mine = (dt, i - g + block.i0, j - g + block.j0, x, y)
        limits = [entry for entry in block.comm.allgather(mine) if entry is not None]
        if not limits:
            return dt
        dt, i, j, x, y = min(limits, key=lambda entry: entry[:3])  # serial: first in row order
        self.limiting_cell = (i + g, j + g)  # in the whole grid's index space
        self._limit_position = (x, y)
        return dt

    def _limiting_position(self) -> tuple[float, float]:
        return self._limit_position

    def _pdv(self, dt, xvel_end, yvel_end) -> float:
        ratio = super()._pdv(dt, xvel_end, yvel_end)
        return float(np.min(np.array(self.block.comm.allgather(ratio))))

    def _clean_fragments_of(self, volume, clean) -> float:
        error = super()._clean_fragments_of(volume, clean)
        return max(self.block.comm.allgather(error))

    def _grid_cells(self) -> tuple[int, int, int, int]:
        # the block's cells and, beyond a side shared with another block, its ghosts
        g, block = GHOSTS, self.block
        left, right, bottom, top = (not physical for physical in block.physical)
        return g - left, g + block.nx + right, g - bottom, g + block.ny + top

    def _share(self, *pairs) -> None:
        self.block.fill(self.boundaries, pairs, physical=False)
