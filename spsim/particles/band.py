"""The near-interface band of a material (paper section 7).

A material with ``band = "interface"`` has particles only in the mixed cells
and one layer of pure cells on each side of its interfaces; elsewhere it is
ordinary grid matter.  Eq. 16 holds in every cell: the particles of a cell
carry all of the material there, or there are none.
"""

import numba

from spsim.hydro.mixture import NEGLIGIBLE
from spsim.remap.interfaces import PURE


@numba.njit(cache=True)
def interface_band(g, nx, ny, fraction, m, in_band):
    """``in_band[i, j]``: cell (i, j) holds material m (more than ``NEGLIGIBLE`` of it)
    and m is not pure in it or in one of its eight neighbours (a mixed cell, or a pure
    cell beside another material)."""
    in_band[:, :] = False
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            if fraction[m, i, j] <= NEGLIGIBLE:  # none of m, or a sweep's round-off
                continue
            for a in range(i - 1, i + 2):
                for b in range(j - 1, j + 2):
                    if fraction[m, a, b] < PURE:
                        in_band[i, j] = True


@numba.njit(cache=True, parallel=True)
def mark_holding(cell_i, cell_j, material, everywhere, fraction, holds):
    """``holds[m, i, j]``: cell (i, j) may take material m as particles: everywhere for
    the materials with particles in every cell (``everywhere[m]``), else where m has
    one, or where the cell holds none of m (no grid matter of m for them to meet: the
    interface moving into a cell brings its particles, and the cell joins the band).
    None is up to ``NEGLIGIBLE`` of the cell: what a sweep leaves where all of a cell's
    particles crossed its face, which would otherwise turn the particles that come next
    into grid matter.  (Threads marking one cell write the same True.)"""
    for i in numba.prange(holds.shape[1]):
        for m in range(holds.shape[0]):
            for j in range(holds.shape[2]):
                holds[m, i, j] = everywhere[m] or fraction[m, i, j] <= NEGLIGIBLE
    for p in numba.prange(cell_i.size):
        holds[material[p], cell_i[p], cell_j[p]] = True


@numba.njit(cache=True)
def leave_band(material, cell_i, cell_j, near_interface, in_band, removed):
    """Mark (``cell_i = removed``) the particles of near-interface materials whose cell
    has left the material's band; their cell's grid state already equals them (eq. 8)."""
    for p in range(cell_i.size):
        m = material[p]
        if near_interface[m] and not in_band[m, cell_i[p], cell_j[p]]:
            cell_i[p] = removed
