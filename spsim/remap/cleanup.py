"""Removal of tiny material fragments (DESIGN.md, "Remap").

A fragment of material m is a cell's fraction 0 < beta < cutoff.  Its mass and
internal energy join material m in the face neighbour holding most of it (more than
``cutoff``), so every material's mass is conserved; its volume goes to the other
materials of its cell, whose densities drop to keep their masses.  The cleanup is in
gather form, three kernels that each write only their own cells:

1. ``renormalise_fractions``: the fractions of every cell sum to one;
2. ``choose_receivers``: every fragment picks its receiver from these fractions, the
   cleanup's starting state (read only), and records its mass and the energy it brings;
3. ``take_fragments``: every cell lets its own fragments go, then takes in the ones its
   neighbours chose it for, in a fixed order.

No cell's choice depends on another's move, so the result does not depend on the
order the cells are visited in: the same for any thread count, and for blocks of the
grid whose ghosts hold their neighbours' fractions before step 2 and their records
before step 3 (``clean_fragments``'s ``share``).
"""

import numba
import numpy as np

from spsim.mesh import GHOSTS
from spsim.totals import cell_speed_squared
from spsim.tuples import run_time


@numba.njit(cache=True)
def _neighbour(i, j, d):
    """Face neighbour ``d`` of cell (i, j): 0 at -x, 1 at +x, 2 at -y, 3 at +y (the
    neighbour ``d ^ 1`` of that cell is (i, j))."""
    return i + (d == 1) - (d == 0), j + (d == 3) - (d == 2)


@numba.njit(cache=True)
def _rest_after(rest, beta_held):
    """The part of a cell left once a fragment holding ``beta_held`` of it goes, of the
    ``rest`` the earlier ones left (the fragment's fraction is ``beta_held / rest``)."""
    return rest * (1.0 - beta_held / rest)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def renormalise_fractions(nx, ny, fraction, mat_density):
    """Scale every cell's fractions to sum to one, densities the other way (masses
    kept); returns the largest |sum(beta) - 1| scaled away."""
    nmat = fraction.shape[0]
    row_error = np.empty(nx)  # per row, then over the rows: thread-independent
    for row in numba.prange(nx):
        i = GHOSTS + row
        largest = 0.0
        for col in range(ny):
            j = GHOSTS + col
            total = 0.0
            for m in range(nmat):
                total += fraction[m, i, j]
            if total > 0.0 and total != 1.0:
                largest = max(largest, abs(total - 1.0))
                for m in range(nmat):
                    fraction[m, i, j] /= total
                    mat_density[m, i, j] *= total
        row_error[row] = largest
    # the rows in a loop: numba would make .max() a parallel loop, one more to compile
    largest = -np.inf
    for row in range(nx):
        largest = max(largest, row_error[row])
    return largest


@numba.njit(cache=True, parallel=True, error_model="numpy")
def choose_receivers(
    nx, ny, inside, cutoff, volume, fraction, mat_density, mat_energy, xvel, yvel, clean,
    direction, fragment_mass, fragment_energy,
):  # fmt: skip
    """Each fragment's receiver, mass and energy, from the fractions as they are.

    Within a cell, in material order: material m is a fragment if ``clean[m]`` and
    its fraction, once the cell's earlier fragments are gone (divided by ``rest``, the
    part of the cell they leave), is in (0, cutoff).
    Its receiver is the face neighbour with the largest fraction of m above
    ``cutoff`` (the first in ``_neighbour``'s order on a tie) among the cells
    ``inside`` = (i_lo, i_hi, j_lo, j_hi) of the grid: ``direction[m, i, j]`` is its
    ``_neighbour`` index, -1 for none (the fragment stays).  The mass then moves with
    the receiver's nodes, so the kinetic energy the cells' masses give the nodes
    changes (``cell_speed_squared``): ``fragment_energy`` is its internal energy less
    that gain, and the total energy is conserved.
    """
    nmat = fraction.shape[0]
    i_lo, i_hi, j_lo, j_hi = inside
    for row in numba.prange(nx):
        i = GHOSTS + row
        maybe = np.zeros(ny, dtype=np.bool_)  # a fraction in (0, cutoff), as a fragment has
        for m in range(nmat):
            for col in range(ny):
                j = GHOSTS + col
                direction[m, i, j] = -1
                maybe[col] |= clean[m] & (fraction[m, i, j] > 0.0) & (fraction[m, i, j] < cutoff)
        for col in range(ny):
            if not maybe[col]:
                continue
            j = GHOSTS + col
            rest = 1.0
            for m in range(nmat):
                # beta = fraction / rest, once the earlier fragments are gone
                if not clean[m] or not 0.0 < fraction[m, i, j] < cutoff * rest:
                    continue
                best, chosen = cutoff, run_time(-1)  # not a constant: one _neighbour
                for d in range(4):
                    a, b = _neighbour(i, j, d)
                    if i_lo <= a < i_hi and j_lo <= b < j_hi and fraction[m, a, b] > best:
                        best, chosen = fraction[m, a, b], d
                if chosen < 0:
                    continue
                a, b = _neighbour(i, j, chosen)
                mass = fraction[m, i, j] * volume[i, j] * mat_density[m, i, j]
                kinetic_gain = 0.125 * mass * (
                    cell_speed_squared(xvel, yvel, a, b) - cell_speed_squared(xvel, yvel, i, j)
                )  # fmt: skip
                direction[m, i, j] = chosen
                fragment_mass[m, i, j] = mass
                fragment_energy[m, i, j] = mass * mat_energy[m, i, j] - kinetic_gain
                rest = _rest_after(rest, fraction[m, i, j])


@numba.njit(cache=True, parallel=True, error_model="numpy")
def take_fragments(
    nx, ny, inside, volume, fraction, mat_density, mat_energy, direction, fragment_mass,
    fragment_energy, received_mass, received_energy, gone, volume_scale,
):  # fmt: skip
    """Apply ``choose_receivers``' records, each cell writing only its own state.

    The cell's fragments go (``gone``), its other materials filling their volume: their
    fractions divided by ``rest``, the part of the cell the fragments leave, their
    densities multiplied by it (``volume_scale``).  Then, material by material, it takes
    in the fragments its neighbours inside the grid (``inside``) chose it for, in
    ``_neighbour``'s order, into the volume the material holds: mass and energy join
    (``received_mass``, ``received_energy``), the density rises.  Cells outside the
    nx x ny interior get no change (``gone`` false, ``received_*`` 0, scale 1).
    """
    nmat, ni, nj = fraction.shape
    i_lo, i_hi, j_lo, j_hi = inside
    for i in numba.prange(ni):  # no change first, which the cells outside the interior keep
        _no_change(np.uint64(i), 0, nj, received_mass, received_energy, gone, volume_scale)
    for row in numba.prange(nx):
        i = GHOSTS + row
        # the row's fragments go, material by material (each cell's in material order)
        left = np.zeros(ny, dtype=np.bool_)
        for m in range(nmat):
            for col in range(ny):
                j = GHOSTS + col
                if direction[m, i, j] >= 0:
                    gone[m, i, j] = True
                    volume_scale[i, j] = _rest_after(volume_scale[i, j], fraction[m, i, j])
                    left[col] = True
                    fraction[m, i, j] = mat_density[m, i, j] = mat_energy[m, i, j] = 0.0
        for col in range(ny):
            j = GHOSTS + col
            if left[col]:
                rest = volume_scale[i, j]
                for m in range(nmat):
                    if fraction[m, i, j] > 0.0:
                        fraction[m, i, j] /= rest
                        mat_density[m, i, j] *= rest
        # then the fragments its neighbours chose it for come in
        west, east = i - 1 >= i_lo, i + 1 < i_hi
        for m in range(nmat):
            for col in range(ny):
                j = GHOSTS + col
                south, north = j - 1 >= j_lo, j + 1 < j_hi
                taken = west & (direction[m, i - 1, j] == 1)
                taken |= east & (direction[m, i + 1, j] == 0)
                taken |= south & (direction[m, i, j - 1] == 3)
                taken |= north & (direction[m, i, j + 1] == 2)
                if taken:
                    _take_in(i, j, m, inside, volume, fraction, mat_density, mat_energy,
                             direction, fragment_mass, fragment_energy, received_mass,
                             received_energy)  # fmt: skip


@numba.njit(cache=True)
def _no_change(i, j0, j1, received_mass, received_energy, gone, volume_scale):
    """``take_fragments``' outputs of the cells j0 <= j < j1 of row i: no change."""
    for j in range(j0, j1):
        volume_scale[i, j] = 1.0
    for m in range(gone.shape[0]):
        for j in range(j0, j1):
            gone[m, i, j] = False
            received_mass[m, i, j] = received_energy[m, i, j] = 0.0


@numba.njit(cache=True)
def _take_in(
    i, j, m, inside, volume, fraction, mat_density, mat_energy, direction, fragment_mass,
    fragment_energy, received_mass, received_energy,
):  # fmt: skip
    """Cell (i, j) takes in the fragments of material m its neighbours ``inside`` the grid
    chose it for, in ``_neighbour``'s order, into the volume the material holds."""
    i_lo, i_hi, j_lo, j_hi = inside
    mass, energy = 0.0, 0.0
    for d in range(4):
        a, b = _neighbour(i, j, d)
        if i_lo <= a < i_hi and j_lo <= b < j_hi and direction[m, a, b] == d ^ 1:
            mass += fragment_mass[m, a, b]
            energy += fragment_energy[m, a, b]
    received_mass[m, i, j] = mass
    received_energy[m, i, j] = energy
    held_volume = fraction[m, i, j] * volume[i, j]
    held_mass = held_volume * mat_density[m, i, j]
    if held_mass + mass > 0.0:
        mat_energy[m, i, j] = (held_mass * mat_energy[m, i, j] + energy) / (held_mass + mass)
    mat_density[m, i, j] = (held_mass + mass) / held_volume


def _no_exchange(*pairs) -> None:
    """A grid without blocks: its ghosts are no one's cells."""


def clean_fragments(
    nx, ny, inside, cutoff, volume, fraction, mat_density, mat_energy, xvel, yvel, clean,
    renormalise, records, outputs, share=_no_exchange,
) -> float:  # fmt: skip
    """Move the fragments of the materials ``clean`` into their neighbours (the three
    steps above) in the nx x ny cells of ``volume``; returns the largest |sum(beta) - 1|
    renormalised away (0 without ``renormalise``: pic's particles need not fill their
    cells, ``fill_cell``).

    ``records``: the (direction, mass, energy) scratch of ``choose_receivers``.
    ``outputs``: what the particles of a carried material must follow
    (``absorb_fragments``): ``received_mass`` / ``received_energy`` per (material,
    cell) taken in, ``gone`` per (material, cell) emptied, and ``volume_scale`` per
    cell, the factor the other materials' volumes were divided by.  ``share(*pairs)``
    fills the ghosts ``inside`` the grid with the neighbours' cells of the named
    fields (a block of an MPI run): the fractions before step 2, the records before 3.
    """
    sum_error = renormalise_fractions(nx, ny, fraction, mat_density) if renormalise else 0.0
    share(("fraction", fraction))
    direction, fragment_mass, fragment_energy = records
    choose_receivers(
        nx, ny, inside, cutoff, volume, fraction, mat_density, mat_energy, xvel, yvel, clean,
        direction, fragment_mass, fragment_energy,
    )  # fmt: skip
    share(
        ("fragment_direction", direction), ("fragment_mass", fragment_mass),
        ("fragment_energy", fragment_energy),
    )  # fmt: skip
    take_fragments(
        nx, ny, inside, volume, fraction, mat_density, mat_energy, direction, fragment_mass,
        fragment_energy, *outputs,
    )  # fmt: skip
    return sum_error
