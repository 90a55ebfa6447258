"""Removal of tiny material fragments (DESIGN.md, "Remap")."""

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _is_fragment(fraction, clean, cutoff, m, i, j):
    """Whether cell (i, j) holds a fragment of material m to clean: 0 < beta < cutoff."""
    beta = fraction[m, i, j]
    return clean[m] and 0.0 < beta < cutoff and beta < 1.0


@numba.njit(cache=True, inline="always")
def _receiver(g, nx, ny, cutoff, fraction, m, i, j):
    """The interior face neighbour of cell (i, j) holding most of material m, more than
    ``cutoff`` (the first in the order -x, +x, -y, +y on a tie), or (-1, -1)."""
    best_i, best_j, best = -1, -1, cutoff
    for a, b in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
        inside = g <= a < g + nx and g <= b < g + ny
        if inside and fraction[m, a, b] > best:
            best_i, best_j, best = a, b, fraction[m, a, b]
    return best_i, best_j


@numba.njit(cache=True, parallel=True, error_model="numpy")
def clean_fragments(
    g, nx, ny, cutoff, volume, fraction, mat_density, mat_energy, clean, renormalise,
    received_mass, received_energy, gone, volume_scale,
):  # fmt: skip
    """Move fragments (0 < beta < cutoff) of the materials ``clean[m]`` into the face
    neighbour holding most of that material.

    The fragment's mass and internal energy join the same material in the
    neighbour with the largest fraction (at least ``cutoff``), so every
    material's mass and the total energy are conserved; its volume goes to the
    other materials of its cell, whose densities drop to keep their masses.
    Fragments with no such neighbour stay.  What the particles of a carried
    material must follow is recorded: ``received_mass`` / ``received_energy``
    per (material, cell) taken in, ``gone`` per (material, cell) emptied, and
    ``volume_scale`` per cell, the factor the other materials' volumes were
    divided by (``absorb_fragments``).  With ``renormalise`` (every method but pic,
    whose particles need not fill their cells: ``fill_cell``) fractions are also
    renormalised to sum to one (round-off of the sweep), masses kept; returns the
    largest |sum(beta) - 1| so absorbed, the sweep's departure from the materials
    filling the cell.

    Three passes over the cells, each a gather: renormalise; every cell takes in the
    fragments its neighbours send it (they decide on the renormalised fractions, so
    the result does not depend on the order cells are visited, or the thread count);
    every fragment leaves its cell.
    """
    nmat = fraction.shape[0]
    received_mass[...] = 0.0
    received_energy[...] = 0.0
    gone[...] = False
    volume_scale[...] = 1.0
    row_error = np.zeros(nx)
    for row in numba.prange(nx):
        i = g + row
        for col in range(ny):
            j = g + col
            total = 0.0
            for m in range(nmat):
                total += fraction[m, i, j]
            if renormalise and total > 0.0 and total != 1.0:
                row_error[row] = max(row_error[row], abs(total - 1.0))
                for m in range(nmat):
                    fraction[m, i, j] /= total
                    mat_density[m, i, j] *= total
    for row in numba.prange(nx):
        i = g + row
        for col in range(ny):
            j = g + col
            for m in range(nmat):
                held = fraction[m, i, j]
                if not clean[m] or held <= cutoff:
                    continue
                held_volume = held * volume[i, j]
                # senders in the order of the cells (row-major)
                for a, b in ((i - 1, j), (i, j - 1), (i, j + 1), (i + 1, j)):
                    inside = g <= a < g + nx and g <= b < g + ny
                    if not inside or not _is_fragment(fraction, clean, cutoff, m, a, b):
                        continue
                    if _receiver(g, nx, ny, cutoff, fraction, m, a, b) != (i, j):
                        continue
                    mass = fraction[m, a, b] * volume[a, b] * mat_density[m, a, b]
                    energy = mass * mat_energy[m, a, b]
                    held_mass = held_volume * mat_density[m, i, j]
                    if held_mass + mass > 0.0:
                        mat_energy[m, i, j] = (held_mass * mat_energy[m, i, j] + energy) / (
                            held_mass + mass
                        )
                    mat_density[m, i, j] = (held_mass + mass) / held_volume
                    received_mass[m, i, j] += mass
                    received_energy[m, i, j] += energy
    for row in numba.prange(nx):
        i = g + row
        for col in range(ny):
            j = g + col
            for m in range(nmat):  # decided before any leaves: leaving rescales the rest
                gone[m, i, j] = _is_fragment(fraction, clean, cutoff, m, i, j) and (
                    _receiver(g, nx, ny, cutoff, fraction, m, i, j)[0] >= 0
                )
            for m in range(nmat):
                if not gone[m, i, j]:
                    continue
                rest = 1.0 - fraction[m, i, j]
                volume_scale[i, j] *= rest
                fraction[m, i, j] = 0.0
                mat_density[m, i, j] = 0.0
                mat_energy[m, i, j] = 0.0
                for k in range(nmat):
                    if fraction[k, i, j] > 0.0:
                        fraction[k, i, j] /= rest
                        mat_density[k, i, j] *= rest
    return row_error.max() if nx > 0 else 0.0
