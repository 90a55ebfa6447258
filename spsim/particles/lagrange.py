"""The Lagrangian step of the particles (paper section 3).

Particles move with the grid: a particle keeps its place relative to the
nodes of its (logical) cell, so its velocity is the bilinear interpolation of
the nodes' time-centred velocities (section 3.3, step 1, eq. 3).  The
velocities are then scaled, per cell and component, so the particles carry
the cell's momentum (eqs. 1, 2, 4).  Densities, energies and volumes change
as their material's do in the cell (eqs. 5-7), which keeps eq. 8.  A
particle's box (its widths ``extent_x``, ``extent_y``) moves with the grid
too: each side with the interpolated velocity at its middle, the sides taken
within the cell and the box no wider than the cell.
"""

import numba


@numba.njit(cache=True, inline="always")
def _bilinear(field, i, j, xi, eta):
    """Bilinear interpolation of a node field in cell (i, j) at local coordinates (xi, eta)."""
    return (
        (1.0 - xi) * (1.0 - eta) * field[i, j]
        + xi * (1.0 - eta) * field[i + 1, j]
        + (1.0 - xi) * eta * field[i, j + 1]
        + xi * eta * field[i + 1, j + 1]
    )


@numba.njit(cache=True, inline="always")
def _time_centred(field0, field1, i, j, xi, eta):
    """The time-centred node field, 0.5 (field0 + field1), interpolated in cell (i, j)."""
    return 0.5 * (_bilinear(field0, i, j, xi, eta) + _bilinear(field1, i, j, xi, eta))


@numba.njit(cache=True, inline="always")
def _within(xi):
    """A local coordinate clamped into its cell, [0, 1]."""
    return min(max(xi, 0.0), 1.0)


@numba.njit(cache=True, inline="always")
def _momentum_scale(cell_momentum, particle_momentum, particle_speed_sum):
    """lambda = P_cell / P_particles (eq. 4) where that ratio is meaningful.

    Our choice where the paper is silent: when the particles' momentum is a
    small part (under 10 %) of the sum of |m u| (they nearly cancel) or has the
    opposite sign, the ratio would amplify noise, and lambda = 1 is used.
    """
    if particle_momentum == 0.0 or cell_momentum * particle_momentum <= 0.0:
        return 1.0
    if abs(particle_momentum) < 0.1 * particle_speed_sum:
        return 1.0
    return cell_momentum / particle_momentum


@numba.njit(cache=True, parallel=True, error_model="numpy")
def move_particles(
    dt, x_all, y_all, dx, dy, offsets, nj, xvel0, yvel0, xvel1, yvel1,
    fraction, mat_density0, mat_density1, mat_energy0, mat_energy1, mat_pressure,
    x, y, u, v, extent_x, extent_y, material, density, energy, volume, peak_pressure,
):  # fmt: skip
    """Advance every particle through the Lagrangian step (paper eqs. 1-7).

    Particles are sorted by cell; ``offsets`` (CSR, flat cell index i*nj + j)
    gives each cell's range; ``dx``, ``dy`` the grid's spacing (``Mesh.spacing``).
    """
    # nested loops over i and j: a division per cell to find them costs 20 % of the step
    ni = (offsets.size - 1) // nj
    for i in numba.prange(ni):
        for j in range(nj):
            cell = i * nj + j
            start, stop = offsets[cell], offsets[cell + 1]
            if start == stop:
                continue
            # Time-centred node velocities of the cell and their mean (eq. 1).
            mean_u = 0.0
            mean_v = 0.0
            for a in range(i, i + 2):
                for b in range(j, j + 2):
                    mean_u += 0.125 * (xvel0[a, b] + xvel1[a, b])
                    mean_v += 0.125 * (yvel0[a, b] + yvel1[a, b])
            mass = 0.0
            px = 0.0
            py = 0.0
            sx = 0.0
            sy = 0.0
            for p in range(start, stop):
                xi = (x[p] - x_all[i]) / dx
                eta = (y[p] - y_all[j]) / dy
                u[p] = _time_centred(xvel0, xvel1, i, j, xi, eta)
                v[p] = _time_centred(yvel0, yvel1, i, j, xi, eta)
                # The box's sides, within the cell (a box is a part of its cell).
                half_x, half_y = 0.5 * extent_x[p] / dx, 0.5 * extent_y[p] / dy
                left, right = _within(xi - half_x), _within(xi + half_x)
                low, high = _within(eta - half_y), _within(eta + half_y)
                stretch_x = _time_centred(xvel0, xvel1, i, j, right, eta) - _time_centred(
                    xvel0, xvel1, i, j, left, eta
                )
                stretch_y = _time_centred(yvel0, yvel1, i, j, xi, high) - _time_centred(
                    yvel0, yvel1, i, j, xi, low
                )
                extent_x[p] = min(max(extent_x[p] + dt * stretch_x, 0.0), dx)
                extent_y[p] = min(max(extent_y[p] + dt * stretch_y, 0.0), dy)
                m = density[p] * volume[p]
                mass += m
                px += m * u[p]
                py += m * v[p]
                sx += m * abs(u[p])
                sy += m * abs(v[p])
            scale_x = _momentum_scale(mean_u * mass, px, sx)
            scale_y = _momentum_scale(mean_v * mass, py, sy)
            for p in range(start, stop):
                u[p] *= scale_x
                v[p] *= scale_y
                x[p] += u[p] * dt
                y[p] += v[p] * dt
                k = material[p]
                rho_old = mat_density0[k, i, j]
                rho_new = mat_density1[k, i, j]
                if rho_old > 0.0 and rho_new > 0.0:
                    density[p] *= rho_new / rho_old  # eq. 5
                    volume[p] *= rho_old / rho_new  # eq. 7: V_xi changes as 1/rho_xi
                energy[p] += mat_energy1[k, i, j] - mat_energy0[k, i, j]  # eq. 6
                peak_pressure[p] = max(peak_pressure[p], mat_pressure[k, i, j])


@numba.njit(cache=True, parallel=True)
def keep_in_cells(x_all, y_all, cell_i, cell_j, x, y):
    """PIC: a particle whose centre left its cell through a face that did not take it
    (a wall, the axis, or a face whose flux goes the other way: the momentum scaling,
    eq. 4, can move a particle against its cell's flow) is put back on that face.  Left
    out there, it read its velocity by extrapolating the bilinear interpolation beyond
    its cell, and could run away through a wall without limit."""
    for p in numba.prange(x.size):
        i, j = cell_i[p], cell_j[p]
        x[p] = min(max(x[p], x_all[i]), x_all[i + 1])
        y[p] = min(max(y[p], y_all[j]), y_all[j + 1])
