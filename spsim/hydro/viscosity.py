"""Scalar artificial viscosity, quadratic + linear, active in compression only."""

import numba
import numpy as np


@numba.njit(cache=True)
def artificial_viscosity(
    g, nx, ny, dx, dy, c_quadratic, c_linear, xvel, yvel, density, soundspeed, viscosity
):
    """Cell viscous pressure q = rho (c_q (L div)^2 + c_l c L |div|) where div u < 0.

    ``L`` is the cell's length along the compression direction: with
    a = |du/dx|, b = |dv/dy| the direction is n ~ (a, b) and
    L = 1 / sqrt((n_x/dx)^2 + (n_y/dy)^2), so a planar shock along x sees dx.
    """
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            dudx = 0.5 * (xvel[i + 1, j] + xvel[i + 1, j + 1] - xvel[i, j] - xvel[i, j + 1]) / dx
            dvdy = 0.5 * (yvel[i, j + 1] + yvel[i + 1, j + 1] - yvel[i, j] - yvel[i + 1, j]) / dy
            div = dudx + dvdy
            if div >= 0.0:
                viscosity[i, j] = 0.0
                continue
            scale = max(abs(dudx), abs(dvdy))  # > 0 here; keeps the squares from underflowing
            a = abs(dudx) / scale
            b = abs(dvdy) / scale
            length = np.sqrt((a * a + b * b) / ((a / dx) ** 2 + (b / dy) ** 2))
            compression = -div * length
            viscosity[i, j] = (
                density[i, j]
                * compression
                * (c_quadratic * compression + c_linear * soundspeed[i, j])
            )
