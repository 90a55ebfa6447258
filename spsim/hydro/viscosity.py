"""Scalar artificial viscosity, quadratic + linear, active in compression only,
with Christensen's monotonic limiter switching it off where the velocity
field is smooth (Christensen 1990, "Godunov methods on a staggered mesh")."""

import numba
import numpy as np

from spsim.mesh import GHOSTS


@numba.njit(cache=True, inline="always")
def _velocity_jump_x(xvel, i, j):
    """Jump of the face-mean x velocity across cell (i, j)."""
    return 0.5 * (xvel[i + 1, j] + xvel[i + 1, j + 1] - xvel[i, j] - xvel[i, j + 1])


@numba.njit(cache=True, inline="always")
def _velocity_jump_y(yvel, i, j):
    """Jump of the face-mean y velocity across cell (i, j)."""
    return 0.5 * (yvel[i, j + 1] + yvel[i + 1, j + 1] - yvel[i, j] - yvel[i + 1, j])


@numba.njit(cache=True, inline="always")
def _smoothness(jump_before, jump, jump_after):
    """Christensen's limiter psi in [0, 1]: 1 where the jumps of the neighbours
    equal this cell's (a linear velocity field), 0 at an extremum (a shock)."""
    if jump == 0.0:
        return 0.0
    r_before = jump_before / jump
    r_after = jump_after / jump
    return max(0.0, min(0.5 * (r_before + r_after), 2.0 * r_before, 2.0 * r_after, 1.0))


@numba.njit(cache=True, parallel=True, error_model="numpy")
def artificial_viscosity(
    nx, ny, dx, dy, c_quadratic, c_linear, limited, xarea, yarea, volume,
    xvel, yvel, density, soundspeed, viscosity,
):  # fmt: skip
    """Cell viscous pressure q = (1 - psi) rho (c_q (L div)^2 + c_l c L |div|) where div u < 0.

    The divergence is the cell's rate of volume change over its volume (in rz
    this includes the radial term v/r), split into its x and y parts
    a = |du/dx|, b = |dv/dy|; ``L`` is the cell's length along the
    compression direction n ~ (a, b), L = 1 / sqrt((n_x/dx)^2 + (n_y/dy)^2),
    so a planar shock along x sees dx.  With ``limited``, psi is the
    compression-weighted mean of the x and y limiters, so uniform and
    homologous compression (a velocity linear in position) is not dissipated.
    """
    for row in numba.prange(nx):
        i = GHOSTS + row
        for col in range(ny):
            j = GHOSTS + col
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
            psi = 0.0
            if limited:
                psi_x = _smoothness(
                    _velocity_jump_x(xvel, i - 1, j), _velocity_jump_x(xvel, i, j),
                    _velocity_jump_x(xvel, i + 1, j),
                )  # fmt: skip
                psi_y = _smoothness(
                    _velocity_jump_y(yvel, i, j - 1), _velocity_jump_y(yvel, i, j),
                    _velocity_jump_y(yvel, i, j + 1),
                )  # fmt: skip
                psi = (a * psi_x + b * psi_y) / (a + b)
            compression = -div * length
            viscosity[i, j] = (
                (1.0 - psi)
                * density[i, j]
                * compression
                * (c_quadratic * compression + c_linear * soundspeed[i, j])
            )
