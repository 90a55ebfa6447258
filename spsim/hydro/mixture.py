"""Cell (mixture) quantities from the materials of a cell (DESIGN.md, "Mixed cells").

Density is sum(beta_m rho_m), specific energy the mass-weighted mean, and
pressure sum(beta_m P_m), the paper's closure; the signal speed is the
largest sound speed of the materials present, a bound for the time step.
A material holding under ``NEGLIGIBLE`` of a cell is not present.
"""

import numba
import numpy as np

# A material under this part of its cell is a sweep's round-off, not matter: its density
# and energy are the cancellation of near-equal masses, and its pressure, however tiny
# its fraction, would push the nodes that carry nothing else.
NEGLIGIBLE = 1e-13


@numba.njit(cache=True, parallel=True, error_model="numpy")
def fraction_weighted_sum(fraction, mat_field, cell_field):
    """sum_m beta_m q_m in every cell (materials under ``NEGLIGIBLE`` of it left out): the
    cell density from the materials' densities, or the cell pressure from their pressures."""
    nmat, ni, nj = fraction.shape
    # A row at a time, material by material: inner loops without branches on the data,
    # which vectorise; the sum over materials keeps its order.
    for i in numba.prange(ni):
        for j in range(nj):
            cell_field[i, j] = 0.0
        for m in range(nmat):
            for j in range(nj):
                beta = fraction[m, i, j]
                cell_field[i, j] += beta * mat_field[m, i, j] if beta > NEGLIGIBLE else 0.0


@numba.njit(cache=True, parallel=True, error_model="numpy")
def mix_state(
    fraction, mat_density, mat_energy, mat_pressure, mat_soundspeed,
    density, energy, pressure, soundspeed,
):  # fmt: skip
    """All cell quantities of the mixture, every cell; materials under ``NEGLIGIBLE``
    of the cell take no part."""
    nmat, ni, nj = fraction.shape
    for i in numba.prange(ni):  # by rows, as fraction_weighted_sum
        internal = np.zeros(nj)
        for j in range(nj):
            density[i, j] = 0.0
            pressure[i, j] = 0.0
            soundspeed[i, j] = 0.0
        for m in range(nmat):
            for j in range(nj):
                beta = fraction[m, i, j]
                present = beta > NEGLIGIBLE
                rho = mat_density[m, i, j]
                density[i, j] += beta * rho if present else 0.0
                internal[j] += beta * rho * mat_energy[m, i, j] if present else 0.0
                pressure[i, j] += beta * mat_pressure[m, i, j] if present else 0.0
                c = mat_soundspeed[m, i, j]
                soundspeed[i, j] = max(soundspeed[i, j], c) if present else soundspeed[i, j]
        for j in range(nj):
            energy[i, j] = internal[j] / density[i, j] if density[i, j] > 0.0 else 0.0
