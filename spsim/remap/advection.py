"""Directionally split advection of cell quantities and of nodal momentum.

One kernel serves both directions: ``(di, dj)`` is (1, 0) for an x sweep and
(0, 1) for a y sweep.  Face (i, j) of a sweep lies between cell
(i - di, j - dj) and cell (i, j); the dual face (i, j) of the momentum sweep
lies between node (i, j) and node (i + di, j + dj).
"""

import numba

from spsim.remap.interfaces import PURE


@numba.njit(cache=True, inline="always")
def limited_face_value(upwind, donor, downwind, sigma, order):
    """Value carried through a face by a Courant fraction ``sigma`` of the donor.

    Second order: van Leer's monotone limited upwind reconstruction (the form
    CloverLeaf uses), zero slope at extrema; ``order == 1``: donor cell.
    """
    diff_up = donor - upwind
    diff_down = downwind - donor
    if order == 1 or diff_up * diff_down <= 0.0:
        return donor
    a_up = abs(diff_up)
    a_down = abs(diff_down)
    slope = min(a_up, a_down, ((1.0 + sigma) * a_up + (2.0 - sigma) * a_down) / 6.0)
    if diff_down < 0.0:
        slope = -slope
    return donor + (1.0 - sigma) * slope


@numba.njit(cache=True, inline="always")
def set_material_state(
    m, i, j, volume, mass, energy, cell_volume, fraction, mat_density, mat_energy
):  # fmt: skip
    """Material m's fraction, density and specific energy in cell (i, j) from its
    volume, mass and internal energy there (none left: all zero)."""
    if volume <= 0.0:
        fraction[m, i, j] = 0.0
        mat_density[m, i, j] = 0.0
        mat_energy[m, i, j] = 0.0
        return
    fraction[m, i, j] = volume / cell_volume
    mat_density[m, i, j] = mass / volume
    mat_energy[m, i, j] = energy / mass if mass > 0.0 else 0.0


@numba.njit(cache=True, parallel=True, error_model="numpy")
def advect_materials(
    g, nx, ny, di, dj, order, pre_vol, post_vol, fraction, mat_volume_flux,
    mat_density, mat_energy, mat_mass_flux, mat_energy_flux, mass_flux,
    particle_face, particle_mass_flux, particle_energy_flux,
):  # fmt: skip
    """Remap every material's volume, mass and energy through the faces of one sweep.

    A material's density and energy at a face are second order (van Leer) when
    the donor and its two neighbours along the sweep are pure in it, else the
    donor's own values; a material carried by particles takes, on the faces
    where its particles carry it (``particle_face[m]``), their mass and energy.
    Fluxes are computed on every face with cells on both sides (ghost rows
    too: the momentum sweep needs ``mass_flux``, their sum); interior cells are
    updated conservatively, material by material.
    """
    nmat = fraction.shape[0]
    ni = nx + 2 * g
    nj = ny + 2 * g
    for i in numba.prange(di, ni):
        for j in range(dj, nj):
            total_mass = 0.0
            for m in range(nmat):
                flux = mat_volume_flux[m, i, j]
                if particle_face[m, i, j]:
                    mat_mass_flux[m, i, j] = particle_mass_flux[m, i, j]
                    mat_energy_flux[m, i, j] = particle_energy_flux[m, i, j]
                    total_mass += particle_mass_flux[m, i, j]
                    continue
                if flux == 0.0:
                    mat_mass_flux[m, i, j] = 0.0
                    mat_energy_flux[m, i, j] = 0.0
                    continue
                if flux > 0.0:
                    d_i, d_j = i - di, j - dj
                    u_i, u_j = max(i - 2 * di, 0), max(j - 2 * dj, 0)
                    w_i, w_j = i, j
                else:
                    d_i, d_j = i, j
                    u_i, u_j = min(i + di, ni - 1), min(j + dj, nj - 1)
                    w_i, w_j = i - di, j - dj
                pure = (
                    fraction[m, d_i, d_j] >= PURE
                    and fraction[m, u_i, u_j] >= PURE
                    and fraction[m, w_i, w_j] >= PURE
                )
                face_order = order if pure else 1
                held = fraction[m, d_i, d_j] * pre_vol[d_i, d_j]
                sigma = min(abs(flux) / held, 1.0) if held > 0.0 else 0.0
                rho_face = limited_face_value(
                    mat_density[m, u_i, u_j], mat_density[m, d_i, d_j], mat_density[m, w_i, w_j],
                    sigma, face_order,
                )  # fmt: skip
                mass = flux * rho_face
                mat_mass_flux[m, i, j] = mass
                total_mass += mass
                donor_mass = mat_density[m, d_i, d_j] * held
                sigma_mass = min(abs(mass) / donor_mass, 1.0) if donor_mass > 0.0 else 0.0
                e_face = limited_face_value(
                    mat_energy[m, u_i, u_j], mat_energy[m, d_i, d_j], mat_energy[m, w_i, w_j],
                    sigma_mass, face_order,
                )  # fmt: skip
                mat_energy_flux[m, i, j] = mass * e_face
            mass_flux[i, j] = total_mass
    for i in numba.prange(g, g + nx):
        for j in range(g, g + ny):
            for m in range(nmat):
                pre_volume = fraction[m, i, j] * pre_vol[i, j]
                post_volume = (
                    pre_volume + mat_volume_flux[m, i, j] - mat_volume_flux[m, i + di, j + dj]
                )
                pre_mass = mat_density[m, i, j] * pre_volume
                post_mass = pre_mass + mat_mass_flux[m, i, j] - mat_mass_flux[m, i + di, j + dj]
                post_energy = (
                    mat_energy[m, i, j] * pre_mass
                    + mat_energy_flux[m, i, j] - mat_energy_flux[m, i + di, j + dj]
                )  # fmt: skip
                set_material_state(
                    m, i, j, post_volume, post_mass, post_energy, post_vol[i, j],
                    fraction, mat_density, mat_energy,
                )  # fmt: skip


@numba.njit(cache=True, parallel=True, error_model="numpy")
def node_mass(density, volume, node_mass_out):
    """Mass of the dual (node) cells: a quarter of each surrounding cell's mass."""
    ni, nj = density.shape
    for i in numba.prange(1, ni - 1):
        for j in range(1, nj - 1):
            node_mass_out[i, j] = 0.25 * (
                density[i - 1, j - 1] * volume[i - 1, j - 1]
                + density[i, j - 1] * volume[i, j - 1]
                + density[i, j] * volume[i, j]
                + density[i - 1, j] * volume[i - 1, j]
            )


@numba.njit(cache=True, parallel=True, error_model="numpy")
def advect_momentum(
    g, nx, ny, di, dj, order, mass_flux, node_mass_pre, xvel, yvel,
    node_flux, momentum_flux_x, momentum_flux_y, kinetic_flux, kinetic_loss,
):  # fmt: skip
    """Remap both velocity components on the dual grid from the cell mass fluxes.

    The dual-face mass flux is the mean of the four cell-face mass fluxes
    around it, so node masses change exactly as the quarter-sums of the cell
    masses do, and nodal momentum is conserved.  ``kinetic_loss`` receives,
    per unit node mass, the kinetic energy the remap takes out of each node
    (what it holds plus what is carried in minus what leaves, less what it
    keeps); ``deposit_kinetic_loss`` returns it to the cells as heat.
    """
    lo_i, hi_i = (g - 1, g + nx + 1) if di == 1 else (g, g + nx + 1)
    lo_j, hi_j = (g - 1, g + ny + 1) if dj == 1 else (g, g + ny + 1)
    for i in numba.prange(lo_i, hi_i):
        for j in range(lo_j, hi_j):
            flux = 0.25 * (
                mass_flux[i, j] + mass_flux[i - dj, j - di]
                + mass_flux[i + di, j + dj] + mass_flux[i + di - dj, j + dj - di]
            )  # fmt: skip
            node_flux[i, j] = flux
            if flux < 0.0:
                di_donor, dj_donor = i + di, j + dj
                di_up, dj_up = i + 2 * di, j + 2 * dj
                di_down, dj_down = i, j
            else:
                di_donor, dj_donor = i, j
                di_up, dj_up = i - di, j - dj
                di_down, dj_down = i + di, j + dj
            donor_mass = node_mass_pre[di_donor, dj_donor]
            sigma = min(abs(flux) / donor_mass, 1.0) if donor_mass > 0.0 else 0.0
            u_face = limited_face_value(
                xvel[di_up, dj_up], xvel[di_donor, dj_donor], xvel[di_down, dj_down], sigma, order
            )
            v_face = limited_face_value(
                yvel[di_up, dj_up], yvel[di_donor, dj_donor], yvel[di_down, dj_down], sigma, order
            )
            momentum_flux_x[i, j] = flux * u_face
            momentum_flux_y[i, j] = flux * v_face
            kinetic_flux[i, j] = 0.5 * flux * (u_face * u_face + v_face * v_face)
    for i in numba.prange(g, g + nx + 1):
        for j in range(g, g + ny + 1):
            mass_pre = node_mass_pre[i, j]
            mass_post = mass_pre + node_flux[i - di, j - dj] - node_flux[i, j]
            if mass_post <= 0.0:  # no matter around the node (vacuum): at rest
                xvel[i, j] = 0.0
                yvel[i, j] = 0.0
                kinetic_loss[i, j] = 0.0
                continue
            kinetic_pre = 0.5 * mass_pre * (xvel[i, j] ** 2 + yvel[i, j] ** 2)
            kinetic_in = kinetic_flux[i - di, j - dj] - kinetic_flux[i, j]
            xvel[i, j] = (
                xvel[i, j] * mass_pre + momentum_flux_x[i - di, j - dj] - momentum_flux_x[i, j]
            ) / mass_post
            yvel[i, j] = (
                yvel[i, j] * mass_pre + momentum_flux_y[i - di, j - dj] - momentum_flux_y[i, j]
            ) / mass_post
            kinetic_post = 0.5 * mass_post * (xvel[i, j] ** 2 + yvel[i, j] ** 2)
            kinetic_loss[i, j] = (kinetic_pre + kinetic_in - kinetic_post) / mass_post


@numba.njit(cache=True, parallel=True, error_model="numpy")
def deposit_kinetic_loss(g, nx, ny, kinetic_loss, fraction, mat_density, mat_energy, gain):
    """Add the remap's kinetic-energy loss to the cells' internal energy.

    Each node's loss is shared by its cells in proportion to the quarter-cell
    masses that make up its dual cell, so a cell gains a quarter of the
    specific loss of each of its four nodes, every material with mass alike
    (``gain``, per cell: the particles of the cell gain it too), and total
    energy is conserved.
    """
    nmat = fraction.shape[0]
    for i in numba.prange(g, g + nx):
        for j in range(g, g + ny):
            gain[i, j] = 0.25 * (
                kinetic_loss[i, j] + kinetic_loss[i + 1, j]
                + kinetic_loss[i, j + 1] + kinetic_loss[i + 1, j + 1]
            )  # fmt: skip
            for m in range(nmat):
                if fraction[m, i, j] > 0.0 and mat_density[m, i, j] > 0.0:
                    mat_energy[m, i, j] += gain[i, j]
