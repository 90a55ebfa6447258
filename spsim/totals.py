"""Conserved totals of the grid state (the columns of history.csv)."""

import numba


@numba.njit(cache=True)
def conserved_totals(g, nx, ny, volume, density, energy, xvel, yvel):
    """Mass, x and y momentum, internal and kinetic energy of the interior cells.

    A cell's velocity is the mean of its four nodes (for momentum) and its
    kinetic energy the mean of their 0.5 |u|^2, so the totals are sums over
    nodes weighted by the quarter-cell masses the nodal update uses.
    """
    mass = 0.0
    momentum_x = 0.0
    momentum_y = 0.0
    internal = 0.0
    kinetic = 0.0
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            m = density[i, j] * volume[i, j]
            u_sum = xvel[i, j] + xvel[i + 1, j] + xvel[i, j + 1] + xvel[i + 1, j + 1]
            v_sum = yvel[i, j] + yvel[i + 1, j] + yvel[i, j + 1] + yvel[i + 1, j + 1]
            speed2 = 0.0
            for a in range(i, i + 2):
                for b in range(j, j + 2):
                    speed2 += xvel[a, b] ** 2 + yvel[a, b] ** 2
            mass += m
            momentum_x += 0.25 * m * u_sum
            momentum_y += 0.25 * m * v_sum
            internal += m * energy[i, j]
            kinetic += 0.125 * m * speed2
    return mass, momentum_x, momentum_y, internal, kinetic
