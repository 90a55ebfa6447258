"""Particle -> cell remap (paper section 9, eq. 19), the PIC volume closure, and the
particles' share of the remap's returned kinetic energy."""

import numba

from spsim.remap.advection import set_material_state


@numba.njit(cache=True)
def particles_to_cells(
    g, nx, ny, pic, carried, near_interface, volume, sum_volume, sum_mass, sum_energy,
    fraction, mat_density, mat_energy,
):  # fmt: skip
    """Set the carried materials' cell state from their particles (eq. 19); a
    near-interface material (section 7) only where it has particles, its grid state
    elsewhere is its own.

    ``sum_*`` hold, per material and cell, the particles' volume, mass and
    mass * energy.  Split particles already fill each cell's volume exactly
    (eq. 16), so the fractions are the particles' volumes over the cell's.
    Whole-particle (PIC) transport does not: there the grid materials fill what
    the particles leave (`fill_cell`).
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
            if pic:
                fill_cell(i, j, carried, fraction, mat_density)


@numba.njit(cache=True)
def fill_cell(i, j, carried, fraction, mat_density):
    """PIC's closure of cell (i, j): whole particles leave its fractions summing to more
    or less than one.  The particles keep their volumes and densities: their matter is
    compressed only by the flow (eqs. 5-7), as a material point's is.  The grid materials
    fit in what the particles leave, squeezed or expanded (masses kept: a fraction
    scaled by s has its density scaled by 1 / s).  Where the particles alone overfill
    the cell, or leave room and there is no grid material, the fractions keep their sum:
    the cell holds its particles' mass, and its pressure is the sum of their
    materials' beta P (``mix_state``).  For a gas (P linear in rho) that is the
    classical PIC pressure of the particles' mass over the cell's volume; scaling the
    matter to fill the cell instead gave test 4's stiff shell, two particles in one
    cell, 30 times that (P_c at twice rho0, n = 5) and drove its collapse."""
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


@numba.njit(cache=True)
def raise_to_cold_curve(cold_energy, density, volume, energy):
    """PIC's energy floor: a particle whose specific energy is below its material's cold
    curve at its density (``cold_energy``) is raised onto it.  A particle's density
    follows its cell's material (eqs. 5-7), so a particle denser than the cell's mean
    loses more cold energy than the mean as the cell expands, and can fall below the
    curve, into tension and a negative squared sound speed.  Returns the energy added
    (``history.csv``'s ``floor_energy``)."""
    added = 0.0
    for p in range(energy.size):
        gap = cold_energy[p] - energy[p]
        if gap > 0.0:
            energy[p] = cold_energy[p]
            added += density[p] * volume[p] * gap
    return added
