"""The particle store: a structure of plain numpy arrays that grows geometrically.

A particle carries what the paper's sections 2, 3, 5.2, 7 and 8 need: position
and velocity, the box of its cell its material occupies (centred on the
position, widths ``extent_x`` and ``extent_y``) and the line that cuts it
(``cut_s``, ``cut_t``, ``cut_d``: ``spsim.particles.pieces``), its material and its
thermodynamic state (density, specific internal energy, volume; the mass is
density * volume), the logical cell
(i, j) in the mesh index space (the split-particle sweeps move a particle to
its acceptor cell independently of its true position), its lineage and user
history fields.  Lineage follows section 5.2: a daughter carries the ``ident``
of the original mother (daughters of daughters too) in ``mother`` and the
``daughter`` flag; an original particle has ``mother = -1``.  ``ident`` is a
unique id, assigned on append and never reused.
"""

from collections import namedtuple

import numba
import numpy as np

# Field name -> dtype.  Every field is a 1-D array of the live particles.
FIELDS = {
    "x": np.float64,
    "y": np.float64,
    "u": np.float64,
    "v": np.float64,
    "material": np.int32,
    "cell_i": np.int32,
    "cell_j": np.int32,
    "density": np.float64,
    "energy": np.float64,
    "volume": np.float64,
    "extent_x": np.float64,
    "extent_y": np.float64,
    "cut_s": np.float64,
    "cut_t": np.float64,
    "cut_d": np.float64,
    "mother": np.int64,
    "daughter": np.bool_,
    "ident": np.int64,
    "x0": np.float64,
    "y0": np.float64,
    "peak_pressure": np.float64,
}

# The fields grouped by dtype: a kernel takes a group's arrays as one tuple.
FIELDS_BY_DTYPE = [
    [name for name, kind in FIELDS.items() if kind == dtype]
    for dtype in dict.fromkeys(FIELDS.values())
]

# Every field's array, as one value a kernel takes whole (numba accepts a named tuple of
# arrays): the backing arrays `ParticleStore.reserve` returns, for kernels that append.
Particles = namedtuple("Particles", list(FIELDS))

# ``cell_i`` of a particle to be removed (``ParticleStore.remove``): it left the grid, was
# combined away or absorbed.
REMOVED = -1

# What the kernels that read the particles by cell (`cell_sums`) raise on particles that
# are not where the cells' offsets say.
STRAY_PARTICLES = (
    "particle material out of range, or a particle outside its cell's row of the offsets"
)

# `ParticleStore.trim`: backing arrays over TRIM times the room a cycle asked for shrink
# to twice it, never below MIN_CAPACITY.
TRIM = 4
MIN_CAPACITY = 1024

# Value of a field that `append` is not given (x0 and y0 default to x and y).
DEFAULTS = {name: 0 for name in FIELDS} | {"cell_i": -1, "cell_j": -1, "mother": -1}


class ParticleStore:
    """The live particles ``0 .. n-1``: a run of backing arrays from ``start``, with room
    for ``capacity`` from there (and room before it: particles can be added in front,
    `adopt`, and a removal near the front closes up towards the back, `compact`).

    Attribute ``store.<field>`` is a view of the live part of the field's
    backing array (valid until the next append, remove, compact or sort);
    assigning to it writes into the live part.  ``ident`` is read-only.
    """

    def __init__(self, capacity: int = 0) -> None:
        self._data = {name: np.zeros(capacity, dtype=dtype) for name, dtype in FIELDS.items()}
        self._spare: dict[str, np.ndarray] = {}  # the sort's gather targets, made on demand
        self._start = 0
        self._n = 0
        self._next_ident = 0
        self._most = 0  # the most particles room was asked for since the last `trim`

    def __len__(self) -> int:
        return self._n

    @property
    def capacity(self) -> int:
        """Room for particles from the first live one on."""
        return self._data["x"].size - self._start

    @property
    def _span(self) -> slice:
        """Where the live particles are in the backing arrays."""
        return slice(self._start, self._start + self._n)

    def _live(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The live part of ``arrays`` (the backing ones, or the spares), by name."""
        span = self._span
        return {name: array[span] for name, array in arrays.items()}

    @property
    def mass(self) -> np.ndarray:
        """Particle masses, density * volume (a new array)."""
        return self.density * self.volume

    def append(self, **fields) -> slice:
        """Append particles given as 1-D arrays of equal length (scalars broadcast;
        values must cast to the field's dtype within their kind, e.g. no float
        material).

        A field not given takes its default (``DEFAULTS``; ``x0``/``y0`` the
        position).  New particles get fresh idents.  Returns the slice of the
        new particles.
        """
        if "ident" in fields:
            raise ValueError("idents are assigned by the store")
        for name, value in fields.items():
            if name not in FIELDS:
                raise ValueError(f"unknown particle field {name!r}")
            dtype = np.asarray(value).dtype
            if not np.can_cast(dtype, FIELDS[name], casting="same_kind"):
                raise ValueError(f"field {name!r} of type {dtype} is not {FIELDS[name].__name__}")
        lengths = {np.shape(value) for value in fields.values()} - {()}
        if len(lengths) != 1 or len(next(iter(lengths))) != 1:
            raise ValueError(f"append needs 1-D arrays of one length, got shapes {lengths}")
        (count,) = lengths.pop()
        fields.setdefault("x0", fields.get("x", DEFAULTS["x0"]))
        fields.setdefault("y0", fields.get("y", DEFAULTS["y0"]))
        fields["ident"] = np.arange(self._next_ident, self._next_ident + count)
        first = self._n
        self._append({name: fields.get(name, DEFAULTS[name]) for name in FIELDS}, count)
        self._next_ident += count
        return slice(first, first + count)

    def _append(self, fields: dict, count: int) -> None:
        """``count`` particles of every field in ``fields`` after the live ones."""
        stop = self._n + count
        self._make_room(stop)
        start = self._start + self._n
        for name, array in self._data.items():
            array[start : start + count] = fields[name]
        self._n = stop

    @property
    def next_ident(self) -> int:
        return self._next_ident

    def adopt(self, fields: dict[str, np.ndarray], front: bool = False) -> None:
        """Add particles given with every field of ``FIELDS``, their idents kept (an MPI
        neighbour's particles: ``spsim.mpi.particles``), after the live ones or, with
        ``front``, before them."""
        count = len(fields["ident"])
        if not front:
            self._append(fields, count)
            return
        if count > self._start:  # room in front for twice as many
            self._reallocate(self.capacity, front=2 * count)
        self._start -= count
        for name, array in self._data.items():
            array[self._start : self._start + count] = fields[name]
        self._n += count

    def renumber(self, first: int, idents, next_ident: int) -> None:
        """The idents from ``first`` on, and the mothers naming them, become
        ``idents(those)`` (a vectorised map); the next ident becomes ``next_ident``."""
        live = self._live(self._data)
        for name in ("ident", "mother"):
            values = live[name]
            new = _at_least(values, first)
            values[new] = idents(values[new])
        self._next_ident = next_ident

    def fields(self) -> dict[str, np.ndarray]:
        """Every field's live particles (views), by name: what a checkpoint saves."""
        return self._live(self._data)

    def restore(self, fields: dict[str, np.ndarray], next_ident: int, capacity: int) -> None:
        """Replace the particles with checkpointed ``fields`` (every field of ``FIELDS``),
        in backing arrays of ``capacity``, and the next ident."""
        if set(fields) != set(FIELDS):
            raise ValueError(f"particle fields {sorted(fields)} are not the store's")
        (count,) = {len(values) for values in fields.values()}
        capacity = max(capacity, count)
        self._data = {name: np.zeros(capacity, dtype=dtype) for name, dtype in FIELDS.items()}
        for name, values in fields.items():
            self._data[name][:count] = values
        self._spare = {}
        self._start = 0
        self._n = count
        self._next_ident = next_ident
        self._most = 0

    def reserve(self, extra: int) -> Particles:
        """Make room for ``extra`` more particles and return the backing arrays from the
        first live particle on (``capacity`` long) for a kernel that appends; it reports
        the new count and next ident through `set_count`."""
        self._make_room(self._n + extra)
        return Particles(**{name: array[self._start :] for name, array in self._data.items()})

    def set_count(self, n: int, next_ident: int) -> None:
        """The live count and next ident after a kernel appended particles."""
        if not (self._n <= n <= self.capacity and next_ident >= self._next_ident):
            raise ValueError(f"particle count {n} or ident {next_ident} is not an append")
        self._n = n
        self._next_ident = next_ident

    def compact(self, keep: np.ndarray) -> None:
        """Keep the particles where ``keep`` is true, in their order.  Where that moves
        less than half as many, those before the longest run of kept ones close up
        towards it, moving the start, and those after it towards it: removing an MPI
        block's ghost copies, at both ends, moves few."""
        keep = np.asarray(keep, dtype=bool)
        if keep.shape != (self._n,):
            raise ValueError(f"keep mask has shape {keep.shape}, expected ({self._n},)")
        gone = np.flatnonzero(~keep)
        if gone.size == 0:
            return
        # the last removed before the split, and the first after it: the split that moves
        # fewest, if it saves half of what closing up towards the front moves (else the start
        # stays: a start that drifts on takes the live particles through memory not in cache)
        last_before, first_after = np.r_[-1, gone], np.r_[gone, self._n]
        moves = last_before + 1 + self._n - first_after
        k = int(np.argmin(moves))
        if 2 * moves[k] > moves[0]:
            k = 0
        for arrays in _by_dtype(self._live(self._data)):
            _compact_fields(arrays, keep, last_before[k], first_after[k])
        self._start += k
        self._n -= gone.size

    def remove(self, mask: np.ndarray) -> None:
        """Remove the particles where ``mask`` is true (`compact`)."""
        self.compact(~np.asarray(mask, dtype=bool))

    def remove_grouped(self, mask: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """`remove` from particles grouped by cell by ``offsets`` (`sort_by_cell`); returns
        the groups' offsets after it (the particles' order, and so their sums', kept)."""
        mask = np.asarray(mask, dtype=bool)
        regrouped = _regrouped(offsets, mask)
        self.remove(mask)
        return regrouped

    def cell_order(self, ni: int, nj: int) -> tuple[np.ndarray, np.ndarray]:
        """The particles by (flat cell i * nj + j, ident), not moved: the CSR offsets and
        the order, the particles of cell (i, j) being ``order[offsets[c] : offsets[c +
        1]]``, ``c = i * nj + j``."""
        offsets, order = self._sorting(ni, nj)
        return offsets, np.arange(self._n) if order is None else order

    def sort_by_cell(self, ni: int, nj: int) -> np.ndarray:
        """Sort stably by (flat cell i * nj + j, ident) and return the CSR offsets:
        the particles of cell (i, j) are ``offsets[c] .. offsets[c + 1] - 1``,
        ``c = i * nj + j``.  Particles already in that order are not moved."""
        offsets, order = self._sorting(ni, nj)
        if order is not None:
            self._permute(order)
        return offsets

    def _sorting(self, ni: int, nj: int) -> tuple[np.ndarray, np.ndarray | None]:
        """The CSR offsets by flat cell and the permutation that sorts the particles by
        (cell, ident), new position -> old; None if they are in that order."""
        offsets = np.zeros(ni * nj + 1, dtype=np.int64)
        order = np.empty(self._n, dtype=np.int64)
        in_order = _cell_order(self.cell_i, self.cell_j, self.ident, ni, nj, offsets, order)
        return offsets, None if in_order else order

    def _make_room(self, count: int) -> None:
        """Room for ``count`` particles from the start: the live ones slide back to the
        arrays' front if the room before them is enough (compactions that moved the start
        on left it), else the arrays grow, at least doubling."""
        self._most = max(self._most, count)
        if count <= self.capacity:
            return
        size = self._data["x"].size
        if count > size:
            self._reallocate(max(count, 2 * size))
            return
        span = self._span
        for array in self._data.values():
            array[: self._n] = array[span]  # memmove
        self._start = 0

    def trim(self) -> None:
        """Give back memory: backing arrays over ``TRIM`` times the most particles asked
        room for since the last trim (and the live ones) shrink to twice that.  Called
        once a cycle, it follows what a cycle needs: 4 particles a cell seeded and then
        combined into one held arrays of over 5 times the cycles' need.  The gap between
        the two factors keeps a store whose need swings within a cycle from shrinking and
        growing again."""
        most = max(self._most, self._n)
        self._most = 0
        if self._data["x"].size > TRIM * max(most, MIN_CAPACITY):
            self._reallocate(2 * max(most, MIN_CAPACITY))

    def _reallocate(self, capacity: int, front: int = 0) -> None:
        """New backing arrays with room for ``front`` particles before the live ones and
        ``capacity`` from them on."""
        span = self._span
        for name, array in self._data.items():  # each old array freed as its copy is made
            grown = np.zeros(front + capacity, dtype=array.dtype)
            grown[front : front + self._n] = array[span]
            self._data[name] = grown
        self._start = front
        self._spare = {}

    def _permute(self, order: np.ndarray) -> None:
        """Reorder the live particles: new position k holds the one at ``order[k]``.

        When few particles change place (the sort after the combination, which
        reorders only some cells), just those are moved, in place.  Otherwise every
        field is gathered (`_gather_into_spares`).
        """
        moved = np.flatnonzero(order != np.arange(order.size))
        if moved.size < order.size // 4:
            source = order[moved]
            for live in self._live(self._data).values():
                live[moved] = live[source]
            return
        self._gather_into_spares(order)

    def _gather_into_spares(self, order: np.ndarray) -> None:
        """Position k of every field becomes the particle at ``order[k]``: the fields are
        gathered in parallel (`_gather_fields`) into spare arrays of the same capacity,
        which then become the backing arrays (the old ones are the next spares)."""
        for name, array in self._data.items():
            if self._spare.get(name) is None:
                self._spare[name] = np.empty_like(array)
        sources, targets = _by_dtype(self._live(self._data)), _by_dtype(self._live(self._spare))
        for from_fields, to_fields in zip(sources, targets, strict=True):
            _gather_fields(from_fields, order, to_fields)
        self._data, self._spare = self._spare, self._data


def _by_dtype(arrays: dict[str, np.ndarray]) -> list[tuple[np.ndarray, ...]]:
    """The fields' ``arrays`` as one tuple per dtype (``FIELDS_BY_DTYPE``), as the
    kernels over every field take them."""
    return [tuple(arrays[name] for name in names) for names in FIELDS_BY_DTYPE]


def _field_property(name: str) -> property:
    def get(store: ParticleStore) -> np.ndarray:
        return store._data[name][store._span]

    def set_(store: ParticleStore, values) -> None:
        store._data[name][store._span] = values

    return property(get, None if name == "ident" else set_, doc=f"Live part of {name!r}.")


for _name in FIELDS:
    setattr(ParticleStore, _name, _field_property(_name))
del _name


@numba.njit(cache=True, parallel=True)
def _gather_fields(sources, order, targets):
    """``targets[f][k] = sources[f][order[k]]`` for every field f of one dtype, the
    fields in parallel."""
    for f in numba.prange(len(sources)):
        source, target = sources[f], targets[f]
        for k in range(order.size):
            target[k] = source[order[k]]


@numba.njit(cache=True, inline="always")
def _close_up_front(array, keep):
    """Move the entries of ``array[: keep.size]`` where ``keep`` is true to its front, in
    their order.  Branch-free (a removal is an unpredictable branch), and from index 0:
    the same loop from a run-time start is twice as slow."""
    count = 0
    for p in range(keep.size):
        array[count] = array[p]
        count += keep[p]


@numba.njit(cache=True, inline="always")
def _close_up_back(array, keep):
    """Move the entries of ``array[: keep.size]`` where ``keep`` is true to its back, in
    their order (`_close_up_front` mirrored)."""
    last = keep.size - 1
    count = 0
    for q in range(keep.size):
        array[last - count] = array[last - q]
        count += keep[last - q]


@numba.njit(cache=True, parallel=True)
def _compact_fields(arrays, keep, last_before, first_after):
    """Drop the entries of each of ``arrays[f][: keep.size]`` (fields of one dtype, in
    parallel) where ``keep`` is false, the others keeping their order: those up to
    ``last_before`` (a dropped one) close up towards the back, those from
    ``first_after`` (the next dropped one) towards the front, so the kept ones become
    one run from index (dropped up to last_before) on; those between do not move."""
    for f in numba.prange(len(arrays)):
        array = arrays[f]
        _close_up_back(array[: last_before + 1], keep[: last_before + 1])
        _close_up_front(array[first_after:], keep[first_after:])


@numba.njit(cache=True)
def _at_least(values, first):
    """The indices of ``values`` at least ``first``, in order (no mask: numpy's mask and
    its index make three passes over every particle for the few provisional idents)."""
    count = 0
    for value in values:
        count += value >= first
    found = np.empty(count, dtype=np.int64)
    k = 0
    for p in range(values.size):
        if values[p] >= first:
            found[k] = p
            k += 1
    return found


@numba.njit(cache=True)
def _cell_order(cell_i, cell_j, ident, ni, nj, offsets, order):
    """Count the particles per flat cell i * nj + j into the CSR ``offsets`` (zeroed on
    entry) and, unless they are already sorted by (cell, ident), write into ``order``
    the permutation that sorts them (new position -> old): a counting sort by cell,
    then an insertion sort by ident within each cell.  Returns whether they were sorted."""
    in_order = True
    last_cell = -1
    last_ident = 0
    for p in range(cell_i.size):
        i, j = cell_i[p], cell_j[p]
        if not (0 <= i < ni and 0 <= j < nj):
            raise ValueError("particle cell indices outside the mesh's index space")
        cell = i * nj + j
        offsets[cell + 1] += 1
        in_order = in_order and (cell > last_cell or (cell == last_cell and ident[p] > last_ident))
        last_cell, last_ident = cell, ident[p]
    for cell in range(ni * nj):
        offsets[cell + 1] += offsets[cell]
    if in_order:
        return True
    fill = offsets[:-1].copy()
    for p in range(cell_i.size):
        cell = cell_i[p] * nj + cell_j[p]
        order[fill[cell]] = p
        fill[cell] += 1
    for cell in range(ni * nj):
        for k in range(offsets[cell] + 1, offsets[cell + 1]):
            p = order[k]
            slot = k
            while slot > offsets[cell] and ident[order[slot - 1]] > ident[p]:
                order[slot] = order[slot - 1]
                slot -= 1
            order[slot] = p
    return False


@numba.njit(cache=True, parallel=True)
def cell_sums(
    offsets,
    cell_i,
    cell_j,
    material,
    density,
    volume,
    energy,
    nmat,
    ni,
    nj,
    out_volume,
    out_mass,
    out_energy,
):
    """Per (material, i, j): the particles' volume, mass and internal energy
    (mass * specific energy), written into (nmat, ni, nj) arrays, from particles grouped
    by cell (those of cell i * nj + j from ``offsets`` at it to the next:
    ``ParticleStore.sort_by_cell``); rows in parallel, each cell's particles added in
    their order (the sums do not depend on the thread count).  Particles marked
    ``REMOVED`` are left out.  These are the particle sides of the paper's eq. 8 and
    eq. 16."""
    if offsets.size != ni * nj + 1 or offsets[-1] != cell_i.size:
        raise ValueError("cell offsets do not match the grid or the particles")
    strays = 0
    for i in numba.prange(ni):
        for m in range(nmat):
            for j in range(nj):
                out_volume[m, i, j] = 0.0
                out_mass[m, i, j] = 0.0
                out_energy[m, i, j] = 0.0
        for p in range(offsets[i * nj], offsets[(i + 1) * nj]):  # the row's particles
            if cell_i[p] == REMOVED:
                continue
            m, j = material[p], cell_j[p]
            if not (0 <= m < nmat and cell_i[p] == i and 0 <= j < nj):
                strays += 1
                continue
            mass = density[p] * volume[p]
            out_volume[m, i, j] += volume[p]
            out_mass[m, i, j] += mass
            out_energy[m, i, j] += mass * energy[p]
    if strays:
        raise ValueError(STRAY_PARTICLES)


@numba.njit(cache=True)
def _regrouped(offsets, gone):
    """``offsets`` of particles grouped by cell once those where ``gone`` is true are
    taken out, the others keeping their order (`ParticleStore.remove_grouped`)."""
    regrouped = np.empty_like(offsets)
    removed = 0
    for cell in range(offsets.size - 1):
        regrouped[cell] = offsets[cell] - removed
        for p in range(offsets[cell], offsets[cell + 1]):
            removed += gone[p]
    regrouped[-1] = offsets[-1] - removed
    return regrouped
