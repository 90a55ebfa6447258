"""Particle -> cell remap (paper section 9, eq. 19), the PIC volume closure, and the
particles' share of the remap's returned kinetic energy."""

import numba
import numpy as np

from spsim.eos import floored
from spsim.remap.advection import cell_kinetic_gain, set_material_state


@numba.njit(cache=True, parallel=True, error_model="numpy")
def particles_to_cells(
    g, nx, ny, pic, carried, near_interface, volume, sum_volume, sum_mass, sum_energy,
    keeps_volume, fraction, mat_density, mat_energy, volume_scale,
):  # fmt: skip
    """Set the carried materials' cell state from their particles (eq. 19); a
    near-interface material (section 7) only where it has particles, its grid state
    elsewhere is its own.

    ``sum_*`` hold, per material and cell, the particles' volume, mass and
    mass * energy.  Split particles already fill each cell's volume exactly
    (eq. 16), so the fractions are the particles' volumes over the cell's.
    Whole-particle (PIC) transport does not: there `fill_cell` closes the cell and
    ``volume_scale`` receives, per cell, the factor its gas particles' volumes must be
    divided by.
    """
    nmat = fraction.shape[0]
    for i in numba.prange(g, g + nx):
        for j in range(g, g + ny):
            for m in range(nmat):
                if carried[m] and (not near_interface[m] or sum_volume[m, i, j] > 0.0):
                    set_material_state(
                        m, i, j, sum_volume[m, i, j], sum_mass[m, i, j], sum_energy[m, i, j],
                        volume[i, j], fraction, mat_density, mat_energy,
                    )  # fmt: skip
            if pic:
                volume_scale[i, j] = fill_cell(i, j, carried, keeps_volume, fraction, mat_density)


@numba.njit(cache=True)
def fill_cell(i, j, carried, keeps_volume, fraction, mat_density):
    """PIC's closure of cell (i, j): whole particles leave its fractions summing to more
    or less than one.  Returns the factor the cell's gas particles' volumes are to be
    divided by (``scale_particle_volumes``).

    The grid materials fit in the room the particles leave.  Where there is none (or no
    grid material), the materials that do not keep their volume (gases, whose P is
    linear in rho: scaled, the cell's pressure sum(beta P) is unchanged, and the grid
    materials) are scaled together to fill the room the others (``keeps_volume``: a
    Mie-Grueneisen solid's particles) leave: the classical PIC density, the particles'
    mass over the cell's volume.  A solid's particles keep their volumes and densities,
    which change only with the flow (eqs. 5-7), as a material point's do: scaled to
    fill, test 4's shell with two
    particles in one cell had P_c at twice rho0 (992, thirty times its stagnation
    pressure), and its expansion drove e to -1e120.  Where solids alone overfill the
    cell, or leave room with nothing to fill it, the fractions keep their sum; the cell
    holds its particles' mass and its pressure is their sum(beta P) (``mix_state``).
    Masses are kept: a fraction scaled by s has its density scaled by 1 / s."""
    nmat = fraction.shape[0]
    particles = 0.0
    grid = 0.0
    solid = 0.0
    for m in range(nmat):
        if not carried[m]:
            grid += fraction[m, i, j]
        else:
            particles += fraction[m, i, j]
            if keeps_volume[m]:
                solid += fraction[m, i, j]
    if grid > 0.0 and particles < 1.0:
        scale = (1.0 - particles) / grid
        for m in range(nmat):
            if not carried[m]:
                fraction[m, i, j] *= scale
                mat_density[m, i, j] /= scale
        return 1.0
    soft = particles - solid + grid
    room = 1.0 - solid
    if soft <= 0.0 or room <= 0.0:
        return 1.0
    scale = soft / room
    for m in range(nmat):
        if not keeps_volume[m]:
            fraction[m, i, j] /= scale
            mat_density[m, i, j] *= scale
    return scale


@numba.njit(cache=True, parallel=True, error_model="numpy")
def scale_particle_volumes(cell_i, cell_j, material, scaled, volume_scale, density, volume):
    """Divide the volume of each particle of the ``scaled`` materials by its cell's factor
    and multiply its density by it (masses kept), so the particles fill their material's
    volume (eq. 16)."""
    for p in numba.prange(cell_i.size):
        if scaled[material[p]]:
            s = volume_scale[cell_i[p], cell_j[p]]
            volume[p] /= s
            density[p] *= s


# The particles' sums in a fixed count of runs, then the runs in order: the same sum
# whatever the thread count.
SUMMED_RUNS = 64


@numba.njit(cache=True, parallel=True, error_model="numpy")
def gain_energy(cell_i, cell_j, material, density, volume, kinetic_loss, floor, energy):
    """Each particle gains its cell's specific energy from the kinetic energy the
    momentum remap dissipates (``cell_kinetic_gain``), as every material with mass in
    the cell does, down to its cold curve at the particle's density at most
    (``deposit_kinetic_loss``, ``floored``).  Returns the energy the floor added."""
    n = cell_i.size
    run_added = np.empty(SUMMED_RUNS)
    for run in numba.prange(SUMMED_RUNS):
        added = 0.0
        for p in range(run * n // SUMMED_RUNS, (run + 1) * n // SUMMED_RUNS):
            gain = cell_kinetic_gain(kinetic_loss, cell_i[p], cell_j[p])
            raised = floored(floor, material[p], density[p], energy[p], gain)
            added += density[p] * volume[p] * (raised - (energy[p] + gain))
            energy[p] = raised
        run_added[run] = added
    total = 0.0
    for run in range(SUMMED_RUNS):
        total += run_added[run]
    return total


@numba.njit(cache=True, parallel=True, error_model="numpy")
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
    for p in numba.prange(cell_i.size):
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
