"""Material volume fluxes through the faces of a sweep from Youngs' PLIC
reconstruction (DESIGN.md, "Remap"; the paper's EGAK column).

Each material of a mixed cell gets its own interface line: the normal from
the gradient of its volume fraction (Youngs' 3x3 stencil), the line placed so
the cut matches the fraction.  The volume a face sweeps out of its donor is
then split among the donor's materials in proportion to the volume each has
in the swept strip next to the face.  With two materials the two lines
coincide and the split is exact; with more, the strip fractions are
normalised to sum to one and no material gives more volume than it has.
"""

import numba
import numpy as np

from spsim.remap.plic import line_constant, strip_fraction, youngs_normal

PURE = 1.0 - 1e-12  # a fraction at least this is a pure cell


@numba.njit(cache=True)
def _cell_box(x_all, y_all, i, j, rz, y_min, y_max):
    """Corners of cell (i, j), and whether they were mirrored.

    In rz a ghost row is the mirror image of the interior row it copies (its
    fractions mirror them, and volumes are weighted by the radius): it is
    reconstructed as that interior cell, with the normal's y part flipped.
    ``y_min``, ``y_max``: the grid's y sides (``Mesh.y_sides``; a block's ghost rows
    beyond a side it shares with another block are that block's cells, not mirrors).
    """
    x0, x1, y0, y1 = x_all[i], x_all[i + 1], y_all[j], y_all[j + 1]
    if not rz:
        return x0, x1, y0, y1, False
    if y1 <= y_min:
        return x0, x1, 2.0 * y_min - y1, 2.0 * y_min - y0, True
    if y0 >= y_max:
        return x0, x1, 2.0 * y_max - y1, 2.0 * y_max - y0, True
    return x0, x1, y0, y1, False


@numba.njit(cache=True, parallel=True, error_model="numpy")
def reconstruct_interfaces(
    x_all, y_all, dx, dy, rz, y_min, y_max, fraction, pure_material, normal_x, normal_y, line_d
):  # fmt: skip
    """Per cell: the material filling it (or -1 if mixed) and, in mixed cells,
    every material's interface normal and line constant.  ``dx``, ``dy``: the spacing
    of the normals' stencil (``Mesh.spacing``, the same in every block of the grid)."""
    nmat, ni, nj = fraction.shape
    for row in numba.prange(ni - 1):
        # the type the parallel loop gives its index (its first typing: int64), so that
        # the callees compile once
        i = np.uint64(row)
        for j in range(nj - 1):
            pure_material[i, j] = -1
            for m in range(nmat):
                if fraction[m, i, j] >= PURE:
                    pure_material[i, j] = m
            if pure_material[i, j] >= 0:
                continue
            x0, x1, y0, y1, mirrored = _cell_box(x_all, y_all, i, j, rz, y_min, y_max)
            for m in range(nmat):
                beta = fraction[m, i, j]
                if beta <= 0.0:
                    continue
                if 0 < i < ni - 2 and 0 < j < nj - 2:
                    nx_, ny_ = youngs_normal(fraction[m], i, j, dx, dy)
                else:
                    nx_, ny_ = 0.0, 0.0  # no stencil at the array's edge: spread evenly
                if mirrored:
                    ny_ = -ny_
                normal_x[m, i, j] = nx_
                normal_y[m, i, j] = ny_
                line_d[m, i, j] = line_constant(nx_, ny_, beta, x0, x1, y0, y1, rz)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def material_volume_fluxes(
    di, dj, rz, y_min, y_max, x_all, y_all, volume, pre_vol, volume_flux, fraction,
    pure_material, normal_x, normal_y, line_d, mat_volume_flux,
):  # fmt: skip
    """Split every face's volume flux among its donor's materials."""
    nmat, ni, nj = fraction.shape
    ni -= 1
    nj -= 1
    axis = 0 if di == 1 else 1
    for i in numba.prange(di, ni):
        for j in range(dj, nj):
            flux = volume_flux[i, j]
            if flux > 0.0:
                donor_i, donor_j, side = i - di, j - dj, 1
            else:
                donor_i, donor_j, side = i, j, 0
            pure = pure_material[donor_i, donor_j]
            if pure >= 0 or flux == 0.0:
                for m in range(nmat):
                    mat_volume_flux[m, i, j] = flux if m == pure else 0.0
                continue
            x0, x1, y0, y1, mirrored = _cell_box(x_all, y_all, donor_i, donor_j, rz, y_min, y_max)
            if mirrored and axis == 1:
                side = 1 - side
            strip = min(abs(flux) * volume[donor_i, donor_j] / pre_vol[donor_i, donor_j],
                        volume[donor_i, donor_j])  # fmt: skip
            total = 0.0
            for m in range(nmat):
                share = 0.0
                beta = fraction[m, donor_i, donor_j]
                no_normal = (
                    normal_x[m, donor_i, donor_j] == 0.0 and normal_y[m, donor_i, donor_j] == 0.0
                )
                if beta > 0.0 and no_normal:
                    share = beta  # no interface direction: spread evenly through the cell
                elif beta > 0.0:
                    share = strip_fraction(
                        normal_x[m, donor_i, donor_j], normal_y[m, donor_i, donor_j],
                        line_d[m, donor_i, donor_j], x0, x1, y0, y1, axis, side, strip, rz,
                    )  # fmt: skip
                mat_volume_flux[m, i, j] = share
                total += share
            _distribute(flux, total, fraction, pre_vol, donor_i, donor_j, i, j, mat_volume_flux)


@numba.njit(cache=True)
def _distribute(flux, total, fraction, pre_vol, donor_i, donor_j, i, j, mat_volume_flux):
    """Turn the strip shares of face (i, j) into volume fluxes that sum to ``flux``,
    no material giving more than it holds (the excess goes to those that have room)."""
    nmat = fraction.shape[0]
    size = abs(flux)
    if total <= 0.0:  # no reconstruction: in proportion to the fractions
        for m in range(nmat):
            mat_volume_flux[m, i, j] = fraction[m, donor_i, donor_j]
        total = 1.0
    excess = 0.0
    room = 0.0
    for m in range(nmat):
        held = fraction[m, donor_i, donor_j] * pre_vol[donor_i, donor_j]
        give = size * mat_volume_flux[m, i, j] / total
        if give > held:
            excess += give - held
            give = held
        mat_volume_flux[m, i, j] = give
        room += held - give
    if excess > 0.0 and room > 0.0:
        for m in range(nmat):
            held = fraction[m, donor_i, donor_j] * pre_vol[donor_i, donor_j]
            mat_volume_flux[m, i, j] += excess * (held - mat_volume_flux[m, i, j]) / room
    sign = 1.0 if flux > 0.0 else -1.0
    for m in range(nmat):
        mat_volume_flux[m, i, j] *= sign
