"""Particle -> cell remap (paper section 9, eq. 19), the PIC volume closure, and the
particles' share of the remap's returned kinetic energy."""

import numba

from spsim.remap.advection import set_material_state


@numba.njit(cache=True)
def particles_to_cells(
    g, nx, ny, pic, carried, near_interface, volume, sum_volume, sum_mass, sum_energy,
    fraction, mat_density, mat_energy, volume_scale,
):  # fmt: skip
    """Set the carried materials' cell state from their particles (eq. 19); a
    near-interface material (section 7) only where it has particles, its grid state
    elsewhere is its own.

    ``sum_*`` hold, per material and cell, the particles' volume, mass and
    mass * energy.  Split particles already fill each cell's volume exactly
    (eq. 16), so the fractions are the particles' volumes over the cell's.
    Whole-particle (PIC) transport does not: there the materials' volumes are
    scaled to fill the cell (`fill_cell`) and ``volume_scale`` receives, per
    cell, the factor by which its particles' volumes must be divided.
    """
    nmat = fraction.shape[0]
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            for m in range(nmat):
                if carried[m] and (not near_interface[m] or sum_volume[m, i, j] > 0.0):
                    set_material_state(
                        m, i, j, sum_volume[m, i, j], sum_mass[m, i, j], sum_energy[m, i, j],
                        volume[i, j], fraction, mat_density, mat_energy,
                    )  # fmt: skip
            volume_scale[i, j] = fill_cell(i, j, carried, fraction, mat_density) if pic else 1.0


@numba.njit(cache=True)
def fill_cell(i, j, carried, fraction, mat_density):
    """PIC's closure of cell (i, j): whole particles leave its fractions summing to more
    or less than one.  The particles keep their volumes, and the grid materials fit in
    what they leave, squeezed or expanded (a particle squeezed to make room for the grid
    materials, cycle after cycle, reached 565 times its density in test 4); where the
    particles alone overfill the cell, or there is no grid material, every material is
    scaled to fill it (the classical PIC density: the particles' mass over the cell's
    volume).  Masses are kept: a fraction scaled by s has its density scaled by 1 / s.
    A cell without matter stays void.  Returns the particles' scale."""
    nmat = fraction.shape[0]
    particles = 0.0
    grid = 0.0
    for m in range(nmat):
        if carried[m]:
            particles += fraction[m, i, j]
        else:
            grid += fraction[m, i, j]
    if grid > 0.0 and particles < 1.0:
        scale = (1.0 - particles) / grid
        for m in range(nmat):
            if not carried[m]:
                fraction[m, i, j] *= scale
                mat_density[m, i, j] /= scale
        return 1.0
    total = particles + grid
    if total <= 0.0:
        return 1.0
    for m in range(nmat):
        fraction[m, i, j] /= total
        mat_density[m, i, j] *= total
    return total


@numba.njit(cache=True)
def scale_particle_volumes(cell_i, cell_j, volume_scale, density, volume):
    """PIC: divide each particle's volume by its cell's factor and multiply its
    density by it (masses kept), so the particles fill their material's volume (eq. 16)."""
    for p in range(cell_i.size):
        s = volume_scale[cell_i[p], cell_j[p]]
        volume[p] /= s
        density[p] *= s


@numba.njit(cache=True)
def gain_energy(cell_i, cell_j, gain, energy):
    """Each particle gains its cell's specific energy ``gain``: the kinetic energy the
    momentum remap dissipates, returned to every material with mass in the cell
    (``deposit_kinetic_loss``), is its particles' too."""
    for p in range(cell_i.size):
        energy[p] += gain[cell_i[p], cell_j[p]]


@numba.njit(cache=True)
def share_material_state(cell_i, cell_j, material, mat_density, mat_energy, density, energy):
    """Each particle takes its material's state in its cell: eq. 18's density and
    energy for all the material's particles of the cell together, their pieces kept.

    The cell's state is its particles' (eq. 19), so this conserves mass and energy and
    keeps eq. 8.  It is what makes the split transport monotone: a face carries the
    donor's state and an acceptor's new state is the volume (mass) weighted mean of
    what it held and received, within their bounds, while eqs. 5-7, exact for one
    state, never compress particles of unequal states alike (a shock cell's already
    shocked particles past the post-shock density).
    """
    for p in range(cell_i.size):
        m, i, j = material[p], cell_i[p], cell_j[p]
        density[p] = mat_density[m, i, j]
        energy[p] = mat_energy[m, i, j]
