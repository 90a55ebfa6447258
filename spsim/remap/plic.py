"""Geometric kernels of Youngs' PLIC interface reconstruction.

A cell is the rectangle [x0, x1] x [y0, y1].  In planar geometry "volume" is
area; in axisymmetric geometry (``rz``: x is the axis z, y the radius r >= 0)
it is the first moment of area, the integral of r dA (volume per radian).

The interface in a cell is the line ``normal_x * x + normal_y * y = d``; the
material lies on the side ``normal . (x, y) <= d``, so the normal points out of
the material.  The normal need not be a unit vector.
"""

import numba
import numpy as np

# Largest number of vertices of a rectangle clipped by one half-plane.
MAX_CLIPPED_VERTICES = 5
# Root-find tolerance on the volume fraction and its iteration cap.
FRACTION_TOLERANCE = 1e-14
MAX_ITERATIONS = 100
# Below this gradient norm the Youngs normal is taken as undefined (zero).
TINY_GRADIENT = 1e-300


@numba.njit(cache=True)
def rectangle_volume(x0, x1, y0, y1, rz):
    """Volume of [x0, x1] x [y0, y1]: the area, or (x1 - x0)(y1^2 - y0^2)/2 in rz."""
    if rz:
        # Factored form of (y1^2 - y0^2) / 2: no cancellation for thin cells far from the axis.
        return (x1 - x0) * (y1 - y0) * 0.5 * (y0 + y1)
    return (x1 - x0) * (y1 - y0)


@numba.njit(cache=True)
def _local_cut_volume(normal_x, normal_y, d_local, width, height, y0, rz):
    """Volume of {(u, v) in [0, width] x [0, height] : normal . (u, v) <= d_local}.

    (u, v) are coordinates relative to the cell's corner (x0, y0), which keeps
    the round-off at the scale of the cell.  Sutherland-Hodgman clips the four
    edges against the half-plane; the clipped polygon's area (shoelace) and,
    in rz, its first moment r = y0 + v give the volume.
    """
    corner_u = (0.0, width, width, 0.0)
    corner_v = (0.0, 0.0, height, height)
    poly_u = np.empty(MAX_CLIPPED_VERTICES)
    poly_v = np.empty(MAX_CLIPPED_VERTICES)
    count = 0
    for k in range(4):
        m = (k + 1) % 4
        # Signed level of the edge's end points: <= 0 is inside the material.
        level_a = normal_x * corner_u[k] + normal_y * corner_v[k] - d_local
        level_b = normal_x * corner_u[m] + normal_y * corner_v[m] - d_local
        if level_a <= 0.0:
            poly_u[count] = corner_u[k]
            poly_v[count] = corner_v[k]
            count += 1
        if (level_a < 0.0 < level_b) or (level_b < 0.0 < level_a):
            t = level_a / (level_a - level_b)
            poly_u[count] = corner_u[k] + t * (corner_u[m] - corner_u[k])
            poly_v[count] = corner_v[k] + t * (corner_v[m] - corner_v[k])
            count += 1
    twice_area = 0.0
    six_moment = 0.0  # 6 * integral of v dA
    for k in range(count):
        m = (k + 1) % count
        cross = poly_u[k] * poly_v[m] - poly_u[m] * poly_v[k]
        twice_area += cross
        six_moment += cross * (poly_v[k] + poly_v[m])
    if rz:
        # integral of r dA = y0 * area + integral of v dA
        return y0 * 0.5 * twice_area + six_moment / 6.0
    return 0.5 * twice_area


@numba.njit(cache=True)
def cut_volume(normal_x, normal_y, d, x0, x1, y0, y1, rz):
    """Volume of the part of [x0, x1] x [y0, y1] where normal . (x, y) <= d.

    Exact (polygon clipping).  A zero normal gives the whole rectangle when
    d >= 0 and nothing otherwise.
    """
    d_local = d - normal_x * x0 - normal_y * y0
    return _local_cut_volume(normal_x, normal_y, d_local, x1 - x0, y1 - y0, y0, rz)


@numba.njit(cache=True)
def line_constant(normal_x, normal_y, fraction, x0, x1, y0, y1, rz):
    """The d for which the material side of the line holds ``fraction`` of the cell's volume.

    Illinois (modified regula falsi) on the bracket [min, max] of normal . corner,
    with a bisection fallback, to |fraction error| <= 1e-14 or 100 iterations.
    The solve runs in the cell's local coordinates; fraction <= 0 returns the
    minimum corner value, fraction >= 1 the maximum.  Requires a cell of
    positive volume; with a zero normal there is no interface and 0 is returned.
    """
    width = x1 - x0
    height = y1 - y0
    origin = normal_x * x0 + normal_y * y0
    lo = min(0.0, normal_x * width) + min(0.0, normal_y * height)
    hi = max(0.0, normal_x * width) + max(0.0, normal_y * height)
    if fraction <= 0.0:
        return origin + lo
    if fraction >= 1.0:
        return origin + hi
    volume = rectangle_volume(x0, x1, y0, y1, rz)
    error_lo = -fraction
    error_hi = 1.0 - fraction
    last_moved = 0  # -1: lo moved last, +1: hi moved last
    for _ in range(MAX_ITERATIONS):
        d_local = (lo * error_hi - hi * error_lo) / (error_hi - error_lo)
        if not lo < d_local < hi:
            d_local = 0.5 * (lo + hi)
            if not lo < d_local < hi:
                break  # the bracket is two adjacent floats
        error = (
            _local_cut_volume(normal_x, normal_y, d_local, width, height, y0, rz) / volume
            - fraction
        )
        if abs(error) <= FRACTION_TOLERANCE:
            break
        if error < 0.0:
            lo, error_lo = d_local, error
            if last_moved == -1:
                error_hi *= 0.5
            last_moved = -1
        else:
            hi, error_hi = d_local, error
            if last_moved == 1:
                error_lo *= 0.5
            last_moved = 1
    return origin + d_local


@numba.njit(cache=True)
def youngs_normal(beta, i, j, dx, dy):
    """Unit normal out of the material, -grad(beta), from Youngs' 3x3 stencil at cell (i, j).

    ``beta`` is the material's volume fraction indexed [i, j] with i along x, on
    uniform spacings dx, dy.  Returns (0.0, 0.0) where the gradient vanishes.
    """
    # Differences across the cell first: a constant field gives an exact zero gradient.
    grad_x = (
        (beta[i + 1, j + 1] - beta[i - 1, j + 1])
        + 2.0 * (beta[i + 1, j] - beta[i - 1, j])
        + (beta[i + 1, j - 1] - beta[i - 1, j - 1])
    ) / (8.0 * dx)
    grad_y = (
        (beta[i + 1, j + 1] - beta[i + 1, j - 1])
        + 2.0 * (beta[i, j + 1] - beta[i, j - 1])
        + (beta[i - 1, j + 1] - beta[i - 1, j - 1])
    ) / (8.0 * dy)
    norm = np.sqrt(grad_x * grad_x + grad_y * grad_y)
    if norm < TINY_GRADIENT:
        return 0.0, 0.0
    return -grad_x / norm, -grad_y / norm


@numba.njit(cache=True)
def _y_strip_width(strip_volume, length, face_y, side, rz):
    """Width of a strip of x-length ``length`` and volume ``strip_volume`` on the y-face at face_y.

    In rz the strip's inner edge r_i solves length * |r_i^2 - face_y^2| / 2 = strip_volume,
    with r_i above the face for side 0 and below it for side 1; the width is
    written q / (face_y + r_i), q = 2 strip_volume / length, to avoid cancellation.
    """
    if not rz:
        return strip_volume / length
    q = 2.0 * strip_volume / length
    inward = 1.0 if side == 0 else -1.0
    inner_y = np.sqrt(max(face_y * face_y + inward * q, 0.0))
    return q / (face_y + inner_y)


@numba.njit(cache=True)
def strip_fraction(normal_x, normal_y, d, x0, x1, y0, y1, axis, side, strip_volume, rz):
    """Material fraction of the flux strip of volume ``strip_volume`` next to one face.

    ``axis`` 0: the strip spans the full y range on the x-face x0 (``side`` 0) or
    x1 (``side`` 1); ``axis`` 1: it spans the full x range on the y-face y0 or y1.
    Its width follows exactly from its volume.  Returns the material volume of
    the strip over ``strip_volume`` clipped to [0, 1], and 0 for an empty strip.
    """
    if strip_volume <= 0.0:
        return 0.0
    if axis == 0:
        # The volume is linear in the x-width in both geometries.
        width = min(strip_volume / rectangle_volume(0.0, 1.0, y0, y1, rz), x1 - x0)
        if side == 0:
            x1 = x0 + width
        else:
            x0 = x1 - width
    else:
        face_y = y0 if side == 0 else y1
        width = min(_y_strip_width(strip_volume, x1 - x0, face_y, side, rz), y1 - y0)
        if side == 0:
            y1 = y0 + width
        else:
            y0 = y1 - width
    fraction = cut_volume(normal_x, normal_y, d, x0, x1, y0, y1, rz) / strip_volume
    return min(max(fraction, 0.0), 1.0)
