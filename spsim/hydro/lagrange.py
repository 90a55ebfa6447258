"""Lagrangian step kernels: PdV work and nodal acceleration (CloverLeaf's
predictor-corrector, DESIGN.md "Numerics we choose"; paper section 3.1).

Both use the same face volume change, 0.5 (u_a + u_b) . A over a face's two
nodes, so the work done by the nodal forces equals the PdV work done on the
cells: the step conserves total energy to round-off.
"""

import numba
import numpy as np

from spsim.mesh import GHOSTS


@numba.njit(cache=True, parallel=True, error_model="numpy")
def pdv(
    nx, ny, dt, xarea, yarea, volume, density0, viscosity, xvel0, yvel0, xvel_end, yvel_end,
    fraction, mat_density0, mat_energy0, mat_pressure, mat_density1, mat_energy1,
):  # fmt: skip
    """Material densities and energies after a Lagrangian step of length dt.

    Face velocities are the mean of ``xvel0`` and ``xvel_end`` (the predictor
    passes the old velocities and dt/2, the corrector the new ones and dt).
    Closure of the paper (section 3.3): every material changes volume by the
    cell's ratio, so fractions do not change; material m does its own work
    P_m beta_m dV, and the viscous work q dV is shared in proportion to mass.
    Returns the smallest ratio of new to old cell volume (<= 0: a tangled cell).
    """
    nmat = fraction.shape[0]
    row_min_ratio = np.full(nx, 1.0e300)  # per row, then in order: thread-independent
    for row in numba.prange(nx):
        i = GHOSTS + row
        # the row's volume change first, then each material's update: loops without
        # branches on the data, which the compiler turns into vector instructions
        change = np.empty(ny)
        ratio = np.empty(ny)
        viscous = np.empty(ny)
        for col in range(ny):
            j = GHOSTS + col
            left = xarea[i, j] * (
                xvel0[i, j] + xvel0[i, j + 1] + xvel_end[i, j] + xvel_end[i, j + 1]
            )
            right = xarea[i + 1, j] * (
                xvel0[i + 1, j] + xvel0[i + 1, j + 1] + xvel_end[i + 1, j] + xvel_end[i + 1, j + 1]
            )
            bottom = yarea[i, j] * (
                yvel0[i, j] + yvel0[i + 1, j] + yvel_end[i, j] + yvel_end[i + 1, j]
            )
            top = yarea[i, j + 1] * (
                yvel0[i, j + 1] + yvel0[i + 1, j + 1] + yvel_end[i, j + 1] + yvel_end[i + 1, j + 1]
            )
            change[col] = 0.25 * dt * (right - left + top - bottom)
            ratio[col] = (volume[i, j] + change[col]) / volume[i, j]
            cell_mass = density0[i, j] * volume[i, j]
            viscous[col] = viscosity[i, j] * change[col] / cell_mass if cell_mass > 0.0 else 0.0
        smallest = 1.0e300
        for col in range(ny):
            smallest = min(smallest, ratio[col])
        row_min_ratio[row] = smallest
        for m in range(nmat):
            for col in range(ny):
                j = GHOSTS + col
                rho = mat_density0[m, i, j]
                mat_density1[m, i, j] = rho / ratio[col]
                work = mat_pressure[m, i, j] * change[col] / (rho * volume[i, j])
                held = fraction[m, i, j] > 0.0 and rho > 0.0
                mat_energy1[m, i, j] = (
                    mat_energy0[m, i, j] - work - viscous[col] if held else mat_energy0[m, i, j]
                )
    # the rows in a loop: numba would make .min() a parallel loop, one more to compile
    smallest = np.inf
    for row in range(nx):
        smallest = min(smallest, row_min_ratio[row])
    return smallest


@numba.njit(cache=True, parallel=True, error_model="numpy")
def accelerate(
    nx, ny, dt, xarea, yarea, volume, density0, pressure, viscosity,
    xvel0, yvel0, xvel1, yvel1,
):  # fmt: skip
    """Node velocities at the end of the step from the forces of (p + q).

    The nodal mass is a quarter of each surrounding cell's mass; each face
    pushes its two nodes with half of A (p_left - p_right).  A massless node keeps
    its velocity.
    """
    for row in numba.prange(nx + 1):
        i = GHOSTS + row
        for col in range(ny + 1):
            j = GHOSTS + col
            nodal_mass = 0.25 * (
                density0[i - 1, j - 1] * volume[i - 1, j - 1]
                + density0[i, j - 1] * volume[i, j - 1]
                + density0[i, j] * volume[i, j]
                + density0[i - 1, j] * volume[i - 1, j]
            )
            step_by_mass = 0.5 * dt / nodal_mass  # massless: chosen away below
            p_ll = pressure[i - 1, j - 1] + viscosity[i - 1, j - 1]
            p_lr = pressure[i, j - 1] + viscosity[i, j - 1]
            p_ur = pressure[i, j] + viscosity[i, j]
            p_ul = pressure[i - 1, j] + viscosity[i - 1, j]
            force_x = xarea[i, j] * (p_ul - p_ur) + xarea[i, j - 1] * (p_ll - p_lr)
            force_y = yarea[i, j] * (p_lr - p_ur) + yarea[i - 1, j] * (p_ll - p_ul)
            # a select, not a branch: the loop vectorises (512^2, one thread: 1.07 -> 0.89 ms)
            massive = nodal_mass > 0.0
            xvel1[i, j] = xvel0[i, j] + step_by_mass * force_x if massive else xvel0[i, j]
            yvel1[i, j] = yvel0[i, j] + step_by_mass * force_y if massive else yvel0[i, j]


@numba.njit(cache=True, inline="always")
def _has_mass(density, i, j):
    """Whether node (i, j) has any mass: one of its four cells holds matter."""
    return (
        density[i - 1, j - 1] > 0.0
        or density[i, j - 1] > 0.0
        or density[i, j] > 0.0
        or density[i - 1, j] > 0.0
    )


@numba.njit(cache=True, parallel=True, error_model="numpy")
def extend_velocity_into_void(nx, ny, density, xvel, yvel):
    """Give every massless node next to matter the mean velocity of its massive neighbours.

    Nodes with no matter around them (vacuum) have no equation of motion; left
    at rest they would pin the free surface of the matter next to them and
    stretch its cells.  One layer of them follows the matter instead (they
    carry no mass, so momentum and energy are untouched).
    """
    for row in numba.prange(nx + 1):
        i = GHOSTS + row
        for col in range(ny + 1):
            j = GHOSTS + col
            if _has_mass(density, i, j):
                continue
            count = 0
            u_sum = 0.0
            v_sum = 0.0
            for a in range(i - 1, i + 2):
                for b in range(j - 1, j + 2):
                    if _has_mass(density, a, b):
                        count += 1
                        u_sum += xvel[a, b]
                        v_sum += yvel[a, b]
            if count > 0:
                xvel[i, j] = u_sum / count
                yvel[i, j] = v_sum / count
