"""Scalar artificial viscosity, quadratic + linear, active in compression only."""

import numba
import numpy as np


@numba.njit(cache=True)
def artificial_viscosity(
    g, nx, ny, dx, dy, c_quadratic, c_linear, xarea, yarea, volume,
    xvel, yvel, density, soundspeed, viscosity,
):  # fmt: skip
    """Cell viscous pressure q = rho (c_q (L div)^2 + c_l c L |div|) where div u < 0.

    The divergence is the cell's rate of volume change over its volume (in rz
    this includes the radial term v/r), split into its x and y parts
    a = |du/dx|, b = |dv/dy|; ``L`` is the cell's length along the
    compression direction n ~ (a, b), L = 1 / sqrt((n_x/dx)^2 + (n_y/dy)^2),
    so a planar shock along x sees dx.
    """
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            left = xarea[i, j] * (xvel[i, j] + xvel[i, j + 1])
            right = xarea[i + 1, j] * (xvel[i + 1, j] + xvel[i + 1, j + 1])
            bottom = yarea[i, j] * (yvel[i, j] + yvel[i + 1, j])
            top = yarea[i, j + 1] * (yvel[i, j + 1] + yvel[i + 1, j + 1])
            dudx = 0.5 * (right - left) / volume[i, j]
            dvdy = 0.5 * (top - bottom) / volume[i, j]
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
