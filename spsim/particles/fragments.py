"""Particles follow the grid's fragment cleanup (``spsim.remap.cleanup``)."""

import numba
import numpy as np


@numba.njit(cache=True)
def absorb_fragments(
    material, cell_i, cell_j, density, energy, volume, received_mass, received_energy,
    gone, volume_scale, removed,
):  # fmt: skip
    """Apply a cleanup of carried materials' fragments to their particles.

    The particles of an emptied (material, cell) are removed (``cell_i =
    removed``); in a cell that took a fragment in, its largest particle of
    that material takes the fragment's mass and energy at its own volume (the
    grid's density rises the same way); and the particles of the materials
    that grew into an emptied fragment's volume grow with them (volume divided
    by ``volume_scale``, masses kept).  Eqs. 8 and 16 hold after as before.
    """
    receiver = np.full(received_mass.shape, -1, dtype=np.int64)
    for p in range(cell_i.size):
        m, i, j = material[p], cell_i[p], cell_j[p]
        if received_mass[m, i, j] > 0.0:
            q = receiver[m, i, j]
            if q < 0 or volume[p] > volume[q]:
                receiver[m, i, j] = p
    for p in range(cell_i.size):
        m, i, j = material[p], cell_i[p], cell_j[p]
        if gone[m, i, j]:
            cell_i[p] = removed
            continue
        if receiver[m, i, j] == p:
            mass = density[p] * volume[p]
            total = mass + received_mass[m, i, j]
            energy[p] = (mass * energy[p] + received_energy[m, i, j]) / total
            density[p] = total / volume[p]
        scale = volume_scale[i, j]
        if scale != 1.0:
            volume[p] /= scale
            density[p] *= scale
