"""Conserved totals of the grid state (the columns of history.csv)."""

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def cell_speed_squared(xvel, yvel, i, j):
    """The sum of |u|^2 over the four nodes of cell (i, j): its mass m carries kinetic
    energy m / 8 times that (``conserved_totals``)."""
    speed2 = 0.0
    for a in range(i, i + 2):
        for b in range(j, j + 2):
            speed2 += xvel[a, b] ** 2 + yvel[a, b] ** 2
    return speed2


@numba.njit(cache=True)
def conserved_totals(g, nx, ny, volume, fraction, mat_density, mat_energy, xvel, yvel):
    """Momentum and kinetic energy of the interior cells, and per material its
    mass and internal energy (``(nmat, 2)``).

    A cell's velocity is the mean of its four nodes (for momentum) and its
    kinetic energy the mean of their 0.5 |u|^2, so the totals are sums over
    nodes weighted by the quarter-cell masses the nodal update uses.
    """
    nmat = fraction.shape[0]
    per_material = np.zeros((nmat, 2))
    momentum_x = 0.0
    momentum_y = 0.0
    kinetic = 0.0
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            m_cell = 0.0
            for m in range(nmat):
                mass = fraction[m, i, j] * mat_density[m, i, j] * volume[i, j]
                per_material[m, 0] += mass
                per_material[m, 1] += mass * mat_energy[m, i, j]
                m_cell += mass
            u_sum = xvel[i, j] + xvel[i + 1, j] + xvel[i, j + 1] + xvel[i + 1, j + 1]
            v_sum = yvel[i, j] + yvel[i + 1, j] + yvel[i, j + 1] + yvel[i + 1, j + 1]
            speed2 = cell_speed_squared(xvel, yvel, i, j)
            momentum_x += 0.25 * m_cell * u_sum
            momentum_y += 0.25 * m_cell * v_sum
            kinetic += 0.125 * m_cell * speed2
    return momentum_x, momentum_y, kinetic, per_material


@numba.njit(cache=True)
def material_volumes(g, nx, ny, volume, fraction):
    """Volume of each material over the interior cells."""
    nmat = fraction.shape[0]
    totals = np.zeros(nmat)
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            for m in range(nmat):
                totals[m] += fraction[m, i, j] * volume[i, j]
    return totals
