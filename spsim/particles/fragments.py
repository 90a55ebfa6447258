"""Particles follow the grid's fragment cleanup (``spsim.remap.cleanup``)."""

import numba
import numpy as np

from spsim.particles.store import STRAY_PARTICLES


@numba.njit(cache=True, parallel=True)
def absorb_fragments(
    offsets, material, cell_i, cell_j, density, energy, volume, received_mass,
    received_energy, gone, removed,
):  # fmt: skip
    """Apply a cleanup of carried materials' fragments to their particles, grouped by
    cell (``offsets``: ``ParticleStore.sort_by_cell``; rows in parallel).

    The particles of an emptied (material, cell) are removed (``cell_i = removed``;
    those already removed are left out), and in a cell that took a fragment in, its
    largest particle of that material (the first of equal ones) takes the fragment's
    mass and energy at its own volume (the grid's density rises the same way).  The
    particles of the materials that grew into an emptied fragment's volume must then
    grow with them (``scale_particle_volumes`` with the cleanup's ``volume_scale``);
    after that eqs. 8 and 16 hold as before.
    """
    nmat, ni, nj = received_mass.shape
    if offsets.size != ni * nj + 1 or offsets[-1] != cell_i.size:
        raise ValueError("cell offsets do not match the grid or the particles")
    strays = 0
    for i in numba.prange(ni):
        receiver = np.full((nmat, nj), -1, dtype=np.int64)
        row = range(offsets[i * nj], offsets[(i + 1) * nj])  # the row's particles
        for p in row:
            m, j = material[p], cell_j[p]
            if cell_i[p] == removed:
                continue
            if not (0 <= m < nmat and cell_i[p] == i and 0 <= j < nj):
                strays += 1
                continue
            if received_mass[m, i, j] > 0.0:
                q = receiver[m, j]
                if q < 0 or volume[p] > volume[q]:
                    receiver[m, j] = p
        for p in row:
            m, j = material[p], cell_j[p]
            if cell_i[p] == removed or not (0 <= m < nmat and cell_i[p] == i and 0 <= j < nj):
                continue
            if gone[m, i, j]:
                cell_i[p] = removed
                continue
            if receiver[m, j] == p:
                mass = density[p] * volume[p]
                total = mass + received_mass[m, i, j]
                energy[p] = (mass * energy[p] + received_energy[m, i, j]) / total
                density[p] = total / volume[p]
    if strays:
        raise ValueError(STRAY_PARTICLES)
