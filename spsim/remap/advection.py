"""Directionally split advection of cell quantities and of nodal momentum.

One kernel serves both directions: ``(di, dj)`` is (1, 0) for an x sweep and
(0, 1) for a y sweep.  Face (i, j) of a sweep lies between cell
(i - di, j - dj) and cell (i, j); the dual face (i, j) of the momentum sweep
lies between node (i, j) and node (i + di, j + dj).
"""

import numba
import numpy as np

from spsim.eos import floored
from spsim.mesh import GHOSTS
from spsim.remap.interfaces import PURE
from spsim.tuples import run_time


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
    held = volume > 0.0  # selects, not branches: the loops that call this vectorise
    fraction[m, i, j] = volume / cell_volume if held else 0.0
    mat_density[m, i, j] = mass / volume if held else 0.0
    mat_energy[m, i, j] = energy / mass if held and mass > 0.0 else 0.0


@numba.njit(cache=True, parallel=True, error_model="numpy")
def advect_materials(
    nx, ny, di, dj, order, pre_vol, post_vol, fraction, mat_volume_flux,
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
    # Each row's work is a kernel of its own, compiled for each direction with (di, dj)
    # constant: every index along the row is then provably non-negative, so numba drops
    # its wraparound test (see spsim.mesh).  A bare prange index is passed as np.uint64, the
    # type numba's parallel loop gives it (its first pass, int64): one compile, not two.
    for row in numba.prange(nx + 2 * GHOSTS - di):
        if di == 1:
            _material_fluxes_row(
                1 + row, nx, ny, 1, 0, order, pre_vol, fraction, mat_volume_flux, mat_density,
                mat_energy, mat_mass_flux, mat_energy_flux, mass_flux, particle_face,
                particle_mass_flux, particle_energy_flux,
            )  # fmt: skip
        else:
            _material_fluxes_row(
                np.uint64(row), nx, ny, 0, 1, order, pre_vol, fraction, mat_volume_flux,
                mat_density, mat_energy, mat_mass_flux, mat_energy_flux, mass_flux, particle_face,
                particle_mass_flux, particle_energy_flux,
            )  # fmt: skip
    for row in numba.prange(nx):
        if di == 1:
            _update_materials_row(
                GHOSTS + row, ny, 1, 0, pre_vol, post_vol, fraction, mat_volume_flux,
                mat_density, mat_energy, mat_mass_flux, mat_energy_flux,
            )  # fmt: skip
        else:
            _update_materials_row(
                GHOSTS + row, ny, 0, 1, pre_vol, post_vol, fraction, mat_volume_flux,
                mat_density, mat_energy, mat_mass_flux, mat_energy_flux,
            )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _material_fluxes_row(
    i, nx, ny, di, dj, order, pre_vol, fraction, mat_volume_flux, mat_density, mat_energy,
    mat_mass_flux, mat_energy_flux, mass_flux, particle_face, particle_mass_flux,
    particle_energy_flux,
):  # fmt: skip
    """``advect_materials``' fluxes through the faces of row i, along the constant
    direction (di, dj)."""
    nmat = fraction.shape[0]
    ni = nx + 2 * GHOSTS
    nj = ny + 2 * GHOSTS
    for col in range(nj - dj):
        j = dj + col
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
            # the cells along the sweep two before, before, at and after the face; the
            # flux's sign picks donor (d), upwind (u) and downwind (w) by value
            forward = flux > 0.0
            b_i, b_j = max(i - 2 * di, 0), max(j - 2 * dj, 0)
            p_i, p_j = i - di, j - dj
            a_i, a_j = min(i + di, ni - 1), min(j + dj, nj - 1)
            beta_b, beta_p = fraction[m, b_i, b_j], fraction[m, p_i, p_j]
            beta_i, beta_a = fraction[m, i, j], fraction[m, a_i, a_j]
            rho_b, rho_p = mat_density[m, b_i, b_j], mat_density[m, p_i, p_j]
            rho_i, rho_a = mat_density[m, i, j], mat_density[m, a_i, a_j]
            e_b, e_p = mat_energy[m, b_i, b_j], mat_energy[m, p_i, p_j]
            e_i, e_a = mat_energy[m, i, j], mat_energy[m, a_i, a_j]
            beta_d = beta_p if forward else beta_i
            pure = (
                beta_d >= PURE
                and (beta_b if forward else beta_a) >= PURE
                and (beta_i if forward else beta_p) >= PURE
            )
            face_order = order if pure else 1
            held = beta_d * (pre_vol[p_i, p_j] if forward else pre_vol[i, j])
            sigma = min(abs(flux) / held, 1.0) if held > 0.0 else 0.0
            rho_d = rho_p if forward else rho_i
            rho_face = limited_face_value(
                rho_b if forward else rho_a, rho_d, rho_i if forward else rho_p,
                sigma, face_order,
            )  # fmt: skip
            mass = flux * rho_face
            mat_mass_flux[m, i, j] = mass
            total_mass += mass
            donor_mass = rho_d * held
            sigma_mass = min(abs(mass) / donor_mass, 1.0) if donor_mass > 0.0 else 0.0
            e_face = limited_face_value(
                e_b if forward else e_a, e_p if forward else e_i, e_i if forward else e_p,
                sigma_mass, face_order,
            )  # fmt: skip
            mat_energy_flux[m, i, j] = mass * e_face
        mass_flux[i, j] = total_mass


@numba.njit(cache=True, error_model="numpy")
def _update_materials_row(
    i, ny, di, dj, pre_vol, post_vol, fraction, mat_volume_flux, mat_density, mat_energy,
    mat_mass_flux, mat_energy_flux,
):  # fmt: skip
    """``advect_materials``' conservative update of the interior cells of row i, along the
    constant direction (di, dj)."""
    nmat = fraction.shape[0]
    for m in range(nmat):  # material by material along the row: the loop vectorises
        for col in range(ny):
            j = GHOSTS + col
            pre_volume = fraction[m, i, j] * pre_vol[i, j]
            post_volume = pre_volume + mat_volume_flux[m, i, j] - mat_volume_flux[m, i + di, j + dj]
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
    for row in numba.prange(ni - 2):
        i = 1 + row
        for col in range(nj - 2):
            j = 1 + col
            node_mass_out[i, j] = 0.25 * (
                density[i - 1, j - 1] * volume[i - 1, j - 1]
                + density[i, j - 1] * volume[i, j - 1]
                + density[i, j] * volume[i, j]
                + density[i - 1, j] * volume[i - 1, j]
            )


# A node whose mass after a sweep is under this part of the mass it held and took in has
# been emptied (to round-off): it is set at rest, and the momentum and kinetic energy it
# held go on with the mass that left it.
EMPTIED = 1e-12


@numba.njit(cache=True, parallel=True, error_model="numpy")
def advect_momentum(
    nx, ny, di, dj, order, mass_flux, node_mass_pre, xvel, yvel,
    node_flux, momentum_flux_x, momentum_flux_y, kinetic_flux, kinetic_loss, givers,
):  # fmt: skip
    """Remap both velocity components on the dual grid from the cell mass fluxes.

    The dual-face mass flux is the mean of the four cell-face mass fluxes
    around it, so node masses change exactly as the quarter-sums of the cell
    masses do, and nodal momentum is conserved.  ``kinetic_loss`` receives,
    per unit node mass, the kinetic energy the remap takes out of each node
    (what it holds plus what is carried in minus what leaves, less what it
    keeps); ``deposit_kinetic_loss`` returns it to the cells as heat.  A node the
    sweep empties (``EMPTIED``: its cells' matter all left) is at rest: the momentum
    and kinetic energy it held and took in, less what its faces carried out, go to
    the nodes its mass went to, in proportion (``take_from_emptied``), so both are
    conserved there too.  ``givers``: the first and last node along the sweep that may
    give so, the grid's (and, on an MPI block's side, the neighbour's next).
    """
    # dual faces along the sweep from the second ghost node before the first boundary
    # node to the one after the last: the nodes' updates read the faces from the ghost
    # node before, the balances of emptied nodes beside a block's side one further
    for row in numba.prange(nx + 1 + 3 * di):
        if di == 1:
            _momentum_fluxes_row(
                GHOSTS - 2 + row, ny, 1, 0, order, mass_flux, node_mass_pre, xvel, yvel,
                node_flux, momentum_flux_x, momentum_flux_y, kinetic_flux,
            )  # fmt: skip
        else:
            _momentum_fluxes_row(
                GHOSTS + row, ny, 0, 1, order, mass_flux, node_mass_pre, xvel, yvel,
                node_flux, momentum_flux_x, momentum_flux_y, kinetic_flux,
            )  # fmt: skip
    emptied = np.empty(nx + 1, np.int64)  # np.zeros would be one more parallel loop
    for row in numba.prange(nx + 1):
        if di == 1:
            emptied[row] = _update_momentum_row(
                GHOSTS + row, ny, 1, 0, node_mass_pre, xvel, yvel, node_flux, momentum_flux_x,
                momentum_flux_y, kinetic_flux, kinetic_loss,
            )  # fmt: skip
        else:
            emptied[row] = _update_momentum_row(
                GHOSTS + row, ny, 0, 1, node_mass_pre, xvel, yvel, node_flux, momentum_flux_x,
                momentum_flux_y, kinetic_flux, kinetic_loss,
            )  # fmt: skip
    last = GHOSTS + (nx if di == 1 else ny)
    beyond = 0  # the givers beyond the grid's nodes: a block's neighbours' next
    for first_giver, last_giver in ((givers[0], GHOSTS - 1), (last + 1, givers[1])):
        if first_giver > last_giver:  # a side of the grid: no giver beyond it
            continue
        beyond += emptied_nodes(
            nx, ny, di, dj, node_mass_pre, xvel, yvel, node_flux, momentum_flux_x,
            momentum_flux_y, kinetic_flux, kinetic_loss, first_giver, last_giver, run_time(False),
        )  # fmt: skip
    anywhere = beyond  # and in the grid: a loop, as .sum() would be one more parallel loop
    for row in range(nx + 1):
        anywhere += emptied[row]
    if anywhere == 0:
        return
    for row in numba.prange(nx + 1):
        for col in range(ny + 1):
            take_from_emptied(
                node_mass_pre, node_flux, xvel, yvel, kinetic_loss, GHOSTS + row,
                GHOSTS + col, di, dj, givers,
            )  # fmt: skip
    emptied_nodes(
        nx, ny, di, dj, node_mass_pre, xvel, yvel, node_flux, momentum_flux_x,
        momentum_flux_y, kinetic_flux, kinetic_loss, givers[0], givers[1], run_time(True),
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _momentum_fluxes_row(
    i, ny, di, dj, order, mass_flux, node_mass_pre, xvel, yvel,
    node_flux, momentum_flux_x, momentum_flux_y, kinetic_flux,
):  # fmt: skip
    """``advect_momentum``'s fluxes through the dual faces of row i, along the constant
    direction (di, dj) (along the row: from the second ghost node before its first node
    to the one after its last)."""
    for col in range(ny + 1 + 3 * dj):
        j = GHOSTS - 2 * dj + col
        flux = 0.25 * (
            mass_flux[i, j] + mass_flux[i - dj, j - di]
            + mass_flux[i + di, j + dj] + mass_flux[i + di - dj, j + dj - di]
        )  # fmt: skip
        node_flux[i, j] = flux
        # the nodes along the sweep before, at, after and after next to the dual face;
        # the flux's sign picks donor and neighbours by value, not by address
        backward = flux < 0.0
        u_before, u_at = xvel[i - di, j - dj], xvel[i, j]
        u_after, u_next = xvel[i + di, j + dj], xvel[i + 2 * di, j + 2 * dj]
        v_before, v_at = yvel[i - di, j - dj], yvel[i, j]
        v_after, v_next = yvel[i + di, j + dj], yvel[i + 2 * di, j + 2 * dj]
        donor_mass = node_mass_pre[i + di, j + dj] if backward else node_mass_pre[i, j]
        sigma = min(abs(flux) / donor_mass, 1.0) if donor_mass > 0.0 else 0.0
        u_face = limited_face_value(
            u_next if backward else u_before, u_after if backward else u_at,
            u_at if backward else u_after, sigma, order,
        )  # fmt: skip
        v_face = limited_face_value(
            v_next if backward else v_before, v_after if backward else v_at,
            v_at if backward else v_after, sigma, order,
        )  # fmt: skip
        momentum_flux_x[i, j] = flux * u_face
        momentum_flux_y[i, j] = flux * v_face
        kinetic_flux[i, j] = 0.5 * flux * (u_face * u_face + v_face * v_face)


@numba.njit(cache=True, inline="always")
def mass_after(node_mass_pre, node_flux, i, j, di, dj):
    """Node (i, j)'s mass after the sweep along (di, dj), and whether the sweep emptied
    it (``EMPTIED``)."""
    inflow, outflow = node_flux[i - di, j - dj], node_flux[i, j]
    mass_pre = node_mass_pre[i, j]
    mass_post = mass_pre + inflow - outflow
    taken = mass_pre + max(inflow, 0.0) + max(-outflow, 0.0)
    return mass_post, mass_post <= EMPTIED * taken


@numba.njit(cache=True, inline="always")
def keep_leftovers(
    node_mass_pre, xvel, yvel, momentum_flux_x, momentum_flux_y, kinetic_flux, kinetic_loss,
    i, j, di, dj,
):  # fmt: skip
    """An emptied node (i, j)'s leftovers, the momentum and the kinetic energy it held plus
    what its faces carried in, less what they carried out, in its ``xvel``, ``yvel`` and
    ``kinetic_loss`` (not per unit mass: it has none) for ``take_from_emptied``."""
    mass_pre = node_mass_pre[i, j]
    kinetic_pre = 0.5 * mass_pre * (xvel[i, j] ** 2 + yvel[i, j] ** 2)
    kinetic_loss[i, j] = kinetic_pre + kinetic_flux[i - di, j - dj] - kinetic_flux[i, j]
    xvel[i, j] = xvel[i, j] * mass_pre + momentum_flux_x[i - di, j - dj] - momentum_flux_x[i, j]
    yvel[i, j] = yvel[i, j] * mass_pre + momentum_flux_y[i - di, j - dj] - momentum_flux_y[i, j]


@numba.njit(cache=True, parallel=True, error_model="numpy")
def emptied_nodes(
    nx, ny, di, dj, node_mass_pre, xvel, yvel, node_flux, momentum_flux_x, momentum_flux_y,
    kinetic_flux, kinetic_loss, first, last, clear,
):  # fmt: skip
    """The nodes ``first`` to ``last`` along the sweep (every one across it) that the
    sweep empties: their leftovers kept (``keep_leftovers``), or with ``clear``, once
    the nodes beside them took them, at rest and zero.  Returns how many."""
    rows = max(last - first + 1, 0) if di == 1 else nx + 1
    counts = np.empty(rows, np.int64)  # np.zeros would be one more parallel loop
    for row in numba.prange(rows):
        i = first + row if di == 1 else GHOSTS + row
        low, high = (GHOSTS, GHOSTS + ny) if di == 1 else (first, last)
        counts[row] = 0
        for j in range(low, high + 1):
            if not mass_after(node_mass_pre, node_flux, i, j, di, dj)[1]:
                continue
            counts[row] += 1
            if clear:
                xvel[i, j], yvel[i, j], kinetic_loss[i, j] = 0.0, 0.0, 0.0
            else:
                keep_leftovers(
                    node_mass_pre, xvel, yvel, momentum_flux_x, momentum_flux_y, kinetic_flux,
                    kinetic_loss, i, j, di, dj,
                )  # fmt: skip
    emptied = 0
    for row in range(rows):  # a loop: .sum() would be one more parallel loop too
        emptied += counts[row]
    return emptied


@numba.njit(cache=True, inline="always")
def take_from_emptied(node_mass_pre, node_flux, xvel, yvel, kinetic_loss, i, j, di, dj, givers):
    """Node (i, j), if not emptied itself, takes the leftovers of the emptied nodes beside
    it along the sweep (``keep_leftovers``): of each, the part its mass going to (i, j)
    is of all it gave; its velocity and specific kinetic loss change by as much."""
    mass_post, emptied = mass_after(node_mass_pre, node_flux, i, j, di, dj)
    if emptied:
        return
    along = i if di == 1 else j
    for side in (-1, 1):
        a, b = i + side * di, j + side * dj
        if not givers[0] <= along + side <= givers[1]:
            continue
        if not mass_after(node_mass_pre, node_flux, a, b, di, dj)[1]:
            continue
        to_low, to_high = max(-node_flux[a - di, b - dj], 0.0), max(node_flux[a, b], 0.0)
        if to_low + to_high <= 0.0:
            continue
        part = (to_low if side == 1 else to_high) / (to_low + to_high)
        kinetic_before = 0.5 * mass_post * (xvel[i, j] ** 2 + yvel[i, j] ** 2)
        xvel[i, j] += part * xvel[a, b] / mass_post
        yvel[i, j] += part * yvel[a, b] / mass_post
        kinetic_after = 0.5 * mass_post * (xvel[i, j] ** 2 + yvel[i, j] ** 2)
        kinetic_loss[i, j] += (part * kinetic_loss[a, b] + kinetic_before - kinetic_after) / (
            mass_post
        )


@numba.njit(cache=True, error_model="numpy")
def _update_momentum_row(
    i, ny, di, dj, node_mass_pre, xvel, yvel, node_flux, momentum_flux_x, momentum_flux_y,
    kinetic_flux, kinetic_loss,
):  # fmt: skip
    """``advect_momentum``'s update of the nodes of row i, along the constant direction
    (di, dj); an emptied node keeps its leftovers (``keep_leftovers``).  Returns how
    many it emptied."""
    emptied_here = 0
    for col in range(ny + 1):
        j = GHOSTS + col
        mass_pre = node_mass_pre[i, j]
        mass_post, emptied = mass_after(node_mass_pre, node_flux, i, j, di, dj)
        if emptied:  # no matter around the node (vacuum)
            emptied_here += 1
            keep_leftovers(
                node_mass_pre, xvel, yvel, momentum_flux_x, momentum_flux_y, kinetic_flux,
                kinetic_loss, i, j, di, dj,
            )  # fmt: skip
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
    return emptied_here


@numba.njit(cache=True, inline="always")
def cell_kinetic_gain(kinetic_loss, i, j):
    """The specific energy cell (i, j) gains from the remap's kinetic-energy loss: a
    quarter of the specific loss of each of its four nodes."""
    return 0.25 * (
        kinetic_loss[i, j] + kinetic_loss[i + 1, j]
        + kinetic_loss[i, j + 1] + kinetic_loss[i + 1, j + 1]
    )  # fmt: skip


@numba.njit(cache=True, parallel=True, error_model="numpy")
def deposit_kinetic_loss(
    nx, ny, kinetic_loss, volume, fraction, mat_density, mat_energy, floor, carried, holds
):  # fmt: skip
    """Add the remap's kinetic-energy loss to the cells' internal energy.

    Each node's loss is shared by its cells in proportion to the quarter-cell
    masses that make up its dual cell, so a cell gains a quarter of the
    specific loss of each of its four nodes (``cell_kinetic_gain``), every material
    with mass alike (the particles of the cell gain it too: ``gain_energy``), and
    total energy is conserved.  Where the loss is negative (the second-order momentum
    remap made kinetic energy) and would take a material below its cold curve, it
    stops there (``floored``: a cold gas in fast flow, Noh's inflow, went to negative
    pressure).  Returns the energy that floor added, over the materials not held as
    particles (``carried`` and ``holds``: their particles' own floor counts for them),
    in cells of ``volume``: total energy less it is conserved.
    """
    nmat = fraction.shape[0]
    row_added = np.empty(nx)  # per row, then in order: thread-independent
    for row in numba.prange(nx):
        i = GHOSTS + row
        added = 0.0
        # material by material along the row, selects and not branches (512^2, one
        # thread, one material, a call: 0.58 ms; 0.19 before the floor, whose sum does
        # not vectorise, and 0.47 with branches)
        for m in range(nmat):
            for col in range(ny):
                j = GHOSTS + col
                gain = cell_kinetic_gain(kinetic_loss, i, j)
                rho, energy = mat_density[m, i, j], mat_energy[m, i, j]
                held = fraction[m, i, j] > 0.0 and rho > 0.0
                raised = floored(floor, m, rho, energy, gain)
                counted = held and not (carried[m] and holds[m, i, j])
                mass = fraction[m, i, j] * rho * volume[i, j]
                added += mass * (raised - (energy + gain)) if counted else 0.0
                mat_energy[m, i, j] = raised if held else energy
        row_added[row] = added
    total = 0.0
    for row in range(nx):
        total += row_added[row]
    return total
