"""Removal of tiny material fragments (DESIGN.md, "Remap")."""

import numba

from spsim.totals import cell_speed_squared


@numba.njit(cache=True)
def clean_fragments(
    g, nx, ny, cutoff, volume, fraction, mat_density, mat_energy, xvel, yvel, clean,
    renormalise, received_mass, received_energy, gone, volume_scale,
):  # fmt: skip
    """Move fragments (0 < beta < cutoff) of the materials ``clean[m]`` into the face
    neighbour holding most of that material.

    The fragment's mass and internal energy join the same material in the
    neighbour with the largest fraction (at least ``cutoff``), so every
    material's mass is conserved; its volume goes to the other materials of its
    cell, whose densities drop to keep their masses.  The mass now moves with the
    neighbour's nodes (``xvel``, ``yvel``), so the kinetic energy its cells' masses
    give the nodes changes (``cell_speed_squared``): the internal energy it brings
    changes by as much the other way, and the total energy is conserved.
    Fragments with no such neighbour stay.  What the particles of a carried
    material must follow is recorded: ``received_mass`` / ``received_energy``
    per (material, cell) taken in, ``gone`` per (material, cell) emptied, and
    ``volume_scale`` per cell, the factor the other materials' volumes were
    divided by (``absorb_fragments``).  With ``renormalise`` (every method but pic,
    whose particles need not fill their cells: ``fill_cell``) fractions are also
    renormalised to sum to one (round-off of the sweep), masses kept; returns the
    largest |sum(beta) - 1| so absorbed, the sweep's departure from the materials
    filling the cell.
    """
    nmat = fraction.shape[0]
    received_mass[...] = 0.0
    received_energy[...] = 0.0
    gone[...] = False
    volume_scale[...] = 1.0
    sum_error = 0.0
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            total = 0.0
            for m in range(nmat):
                total += fraction[m, i, j]
            if renormalise and total > 0.0 and total != 1.0:
                sum_error = max(sum_error, abs(total - 1.0))
                for m in range(nmat):
                    fraction[m, i, j] /= total
                    mat_density[m, i, j] *= total
            for m in range(nmat):
                beta = fraction[m, i, j]
                if not clean[m] or beta <= 0.0 or beta >= cutoff or beta >= 1.0:
                    continue
                best_i, best_j, best = -1, -1, cutoff
                for a, b in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
                    inside = g <= a < g + nx and g <= b < g + ny
                    if inside and fraction[m, a, b] > best:
                        best_i, best_j, best = a, b, fraction[m, a, b]
                if best_i < 0:
                    continue
                mass = beta * volume[i, j] * mat_density[m, i, j]
                kinetic_gain = 0.125 * mass * (
                    cell_speed_squared(xvel, yvel, best_i, best_j)
                    - cell_speed_squared(xvel, yvel, i, j)
                )  # fmt: skip
                energy = mass * mat_energy[m, i, j] - kinetic_gain
                held_volume = best * volume[best_i, best_j]
                held_mass = held_volume * mat_density[m, best_i, best_j]
                if held_mass + mass > 0.0:
                    mat_energy[m, best_i, best_j] = (
                        held_mass * mat_energy[m, best_i, best_j] + energy
                    ) / (held_mass + mass)
                mat_density[m, best_i, best_j] = (held_mass + mass) / held_volume
                received_mass[m, best_i, best_j] += mass
                received_energy[m, best_i, best_j] += energy
                gone[m, i, j] = True
                rest = 1.0 - beta
                volume_scale[i, j] *= rest
                fraction[m, i, j] = 0.0
                mat_density[m, i, j] = 0.0
                mat_energy[m, i, j] = 0.0
                for k in range(nmat):
                    if fraction[k, i, j] > 0.0:
                        fraction[k, i, j] /= rest
                        mat_density[k, i, j] *= rest
    return sum_error
