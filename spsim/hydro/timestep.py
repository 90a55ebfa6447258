"""Stable time step of the explicit scheme (DESIGN.md: CFL on sound speed and
viscosity, plus a limit on relative volume change)."""

import numba
import numpy as np

from spsim.mesh import GHOSTS


@numba.njit(cache=True, error_model="numpy", inline="always")
def _cell_dt(
    i, j, width, cfl, volume_change_limit, xarea, yarea, volume,
    density, soundspeed, viscosity, xvel, yvel,
):  # fmt: skip
    """Cell (i, j)'s stable dt (``stable_timestep``), inf where nothing limits it."""
    signal2 = soundspeed[i, j] ** 2
    viscous = 2.0 * viscosity[i, j] / density[i, j] if density[i, j] > 0.0 else 0.0
    signal2 += viscous
    dt_cell = cfl * width / np.sqrt(signal2) if signal2 > 0.0 else np.inf
    left = 0.5 * (xvel[i, j] + xvel[i, j + 1]) * xarea[i, j]
    right = 0.5 * (xvel[i + 1, j] + xvel[i + 1, j + 1]) * xarea[i + 1, j]
    bottom = 0.5 * (yvel[i, j] + yvel[i + 1, j]) * yarea[i, j]
    top = 0.5 * (yvel[i, j + 1] + yvel[i + 1, j + 1]) * yarea[i, j + 1]
    rate = max(abs(left), abs(right), abs(bottom), abs(top))
    dt_cell = min(dt_cell, cfl * volume[i, j] / rate) if rate > 0.0 else dt_cell
    divergence = abs(right - left + top - bottom) / volume[i, j]
    return min(dt_cell, volume_change_limit / divergence) if divergence > 0.0 else dt_cell


@numba.njit(cache=True, parallel=True, error_model="numpy")
def stable_timestep(
    nx, ny, dx, dy, cfl, volume_change_limit, xarea, yarea, volume,
    density, soundspeed, viscosity, xvel, yvel, fraction,
):  # fmt: skip
    """The largest dt every interior cell allows, and the flat index of the cell that limits it.

    Per cell the minimum of: ``cfl * min(dx, dy) / sqrt(c^2 + 2 q / rho)``
    (sound and viscous signals), ``cfl * V / |face volume rate|`` in each
    direction (no face sweeps more than a cfl fraction of the cell), and
    ``volume_change_limit / |div u|``.  A void cell, which holds no material at all
    (whole particles, pic, left it), has nothing to keep stable and takes no part.
    """
    width = min(dx, dy)
    # Each row's smallest dt and its cell, then the rows in order: the first smallest
    # in row-major order, whatever the thread count.
    row_dt = np.full(nx, np.inf)
    row_where = np.full(nx, -1)
    for row in numba.prange(nx):
        i = GHOSTS + row
        # Two passes: every cell's dt, a loop without branches on the data (it vectorises),
        # then the first smallest, kept in locals (512^2, one thread: 2.6 -> 1.1 ms)
        held = np.zeros(ny)
        for m in range(fraction.shape[0]):
            for col in range(ny):
                held[col] += fraction[m, i, GHOSTS + col]
        dt_cells = np.empty(ny)
        for col in range(ny):
            dt_cells[col] = _cell_dt(
                i, GHOSTS + col, width, cfl, volume_change_limit, xarea, yarea, volume,
                density, soundspeed, viscosity, xvel, yvel,
            )  # fmt: skip
        smallest, where_smallest = np.inf, -1
        for col in range(ny):
            if held[col] > 0.0 and dt_cells[col] < smallest:
                smallest = dt_cells[col]
                where_smallest = i * xvel.shape[1] + GHOSTS + col
        row_dt[row] = smallest
        row_where[row] = where_smallest
    dt_min = np.inf
    where = -1
    for row in range(nx):
        if row_dt[row] < dt_min:
            dt_min = row_dt[row]
            where = row_where[row]
    return dt_min, where
