"""Cell (mixture) quantities from the materials of a cell (DESIGN.md, "Mixed cells").

Density is sum(beta_m rho_m), specific energy the mass-weighted mean, and
pressure sum(beta_m P_m), the paper's closure; the signal speed is the
largest sound speed of the materials present, a bound for the time step.
A material holding under ``NEGLIGIBLE`` of a cell is not present.
"""

import numba

# A material under this part of its cell is a sweep's round-off, not matter: its density
# and energy are the cancellation of near-equal masses, and its pressure, however tiny
# its fraction, would push the nodes that carry nothing else.
NEGLIGIBLE = 1e-13


@numba.njit(cache=True, parallel=True, error_model="numpy")
def fraction_weighted_sum(fraction, mat_field, cell_field):
    """sum_m beta_m q_m in every cell (materials under ``NEGLIGIBLE`` of it left out): the
    cell density from the materials' densities, or the cell pressure from their pressures."""
    nmat, ni, nj = fraction.shape
    for i in numba.prange(ni):
        for j in range(nj):
            total = 0.0
            for m in range(nmat):
                if fraction[m, i, j] > NEGLIGIBLE:
                    total += fraction[m, i, j] * mat_field[m, i, j]
            cell_field[i, j] = total


@numba.njit(cache=True, parallel=True, error_model="numpy")
def mix_state(
    fraction, mat_density, mat_energy, mat_pressure, mat_soundspeed,
    density, energy, pressure, soundspeed,
):  # fmt: skip
    """All cell quantities of the mixture, every cell; materials under ``NEGLIGIBLE``
    of the cell take no part."""
    nmat, ni, nj = fraction.shape
    for i in numba.prange(ni):
        for j in range(nj):
            mass = 0.0
            internal = 0.0
            p = 0.0
            c = 0.0
            for m in range(nmat):
                beta = fraction[m, i, j]
                if beta <= NEGLIGIBLE:
                    continue
                mass += beta * mat_density[m, i, j]
                internal += beta * mat_density[m, i, j] * mat_energy[m, i, j]
                p += beta * mat_pressure[m, i, j]
                c = max(c, mat_soundspeed[m, i, j])
            density[i, j] = mass
            energy[i, j] = internal / mass if mass > 0.0 else 0.0
            pressure[i, j] = p
            soundspeed[i, j] = c
