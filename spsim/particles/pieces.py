"""A split particle's piece of its cell: its box, cut by one straight line.

A particle's box is [x - extent_x / 2, x + extent_x / 2] x [y - extent_y / 2,
y + extent_y / 2]; in the box's unit coordinates s = (x' - x_low) / extent_x,
t = (y' - y_low) / extent_y its piece is where

    cut_s * s + cut_t * t <= cut_d,

the part of the box on the material's side of the interface through it (the
PLIC line of the particle's material, as a moment-of-fluid cell would hold it).
cut_s = cut_t = cut_d = 0 is the whole box.  Unit coordinates make the line
ride with the box: the Lagrangian step moves and stretches a box along the
axes (``spsim.particles.lagrange``), an affine map that carries a straight
interface onto a straight interface with the same unit-coordinate equation;
cutting a box at a face, or joining two boxes, only re-expresses the line in
the new box's coordinates (``sub_line``).

The functions take and return scalars only: numba calls them (they are not
inlined into the transport and combination kernels, whose compile time they
would multiply), at no reference-counting cost.

Measures are of volume: the area in planar geometry, the volume per radian
(the integral of r dA, y the radius) in rz.  The crossing part of section
5.1 is then the measure of the piece beyond a face over the piece's
(``piece_measure`` over sub-boxes), exact for any straight interface.
"""

import numba
import numpy as np


@numba.njit(cache=True)
def clamped_integrals(g0, g1):
    """For g linear in s from g0 (s = 0) to g1 (s = 1): the integrals over [0, 1] of
    clamp(g, 0, 1) and of clamp(g, 0, 1)^2 / 2, as sums of the parts of [g0, g1] in
    [0, 1] and above 1, each weighted by its share of the interval (no cancellation
    when g0 and g1 are close)."""
    low, high = min(g0, g1), max(g0, g1)
    if high == low:
        value = min(max(low, 0.0), 1.0)
        return value, 0.5 * value * value
    span = high - low
    area = 0.0
    moment = 0.0
    a, b = max(low, 0.0), min(high, 1.0)
    if b > a:
        share = (b - a) / span
        area += share * 0.5 * (a + b)
        moment += share * (a * a + a * b + b * b) / 6.0
    a = max(low, 1.0)
    if high > a:
        share = (high - a) / span
        area += share
        moment += 0.5 * share
    return area, moment


@numba.njit(cache=True)
def unit_piece(cut_s, cut_t, cut_d):
    """Area and t-moment (integral of t dA) of the unit square's part where
    cut_s * s + cut_t * t <= cut_d.  A line within 1e-100 of vertical is vertical (its
    t-intercepts would overflow; within 1e-12, the rounding showed as 3e-15 of a cut
    box's parts)."""
    if abs(cut_t) <= 1e-100 * abs(cut_s):
        cut_t = 0.0
    if cut_t > 0.0:  # t <= (cut_d - cut_s s) / cut_t
        return clamped_integrals(cut_d / cut_t, (cut_d - cut_s) / cut_t)
    if cut_t < 0.0:  # t >= (cut_d - cut_s s) / cut_t
        below, below_moment = clamped_integrals(cut_d / cut_t, (cut_d - cut_s) / cut_t)
        return 1.0 - below, 0.5 - below_moment
    if cut_s > 0.0:
        length = min(max(cut_d / cut_s, 0.0), 1.0)
    elif cut_s < 0.0:
        length = 1.0 - min(max(cut_d / cut_s, 0.0), 1.0)
    else:
        length = 1.0 if cut_d >= 0.0 else 0.0
    return length, 0.5 * length


@numba.njit(cache=True)
def sub_line(cut_s, cut_t, cut_d, s0, s1, t0, t1):
    """The line cut_s s + cut_t t <= cut_d in the unit coordinates of the sub-box
    [s0, s1] x [t0, t1] of its box (s = s0 + (s1 - s0) s')."""
    return cut_s * (s1 - s0), cut_t * (t1 - t0), cut_d - cut_s * s0 - cut_t * t0


@numba.njit(cache=True)
def box_measure(low_x, high_x, low_y, high_y, radial):
    """A box's volume: its area, or in rz (y the radius, y >= 0) its volume per radian."""
    width = high_x - low_x
    if not radial:
        return width * (high_y - low_y)
    return width * 0.5 * (high_y * high_y - low_y * low_y)


@numba.njit(cache=True)
def piece_measure(low_x, high_x, low_y, high_y, cut_s, cut_t, cut_d, radial):
    """The volume of the piece of the box [low_x, high_x] x [low_y, high_y] on the
    material's side of the line (in the box's unit coordinates): area, or in rz the
    integral of r dA (y the radius, y >= 0)."""
    if cut_s == 0.0 and cut_t == 0.0 and cut_d == 0.0:
        return box_measure(low_x, high_x, low_y, high_y, radial)
    width, height = high_x - low_x, high_y - low_y
    if width <= 0.0 or height <= 0.0:
        return 0.0
    area, moment = unit_piece(cut_s, cut_t, cut_d)
    if not radial:
        return width * height * area
    return width * height * (low_y * area + height * moment)


@numba.njit(cache=True)
def slab_measure(low_x, high_x, low_y, high_y, cut_s, cut_t, cut_d, low, high, along_x, radial):
    """The volume of the piece of the box [low_x, high_x] x [low_y, high_y] (its line in
    the box's unit coordinates) in the range [low, high] along x (``along_x``) or y."""
    if high <= low:
        return 0.0
    if along_x:
        width = high_x - low_x
        a, b, c = sub_line(cut_s, cut_t, cut_d, (low - low_x) / width, (high - low_x) / width,
                           0.0, 1.0)  # fmt: skip
        return piece_measure(low, high, low_y, high_y, a, b, c, radial)
    height = high_y - low_y
    a, b, c = sub_line(cut_s, cut_t, cut_d, 0.0, 1.0, (low - low_y) / height,
                       (high - low_y) / height)  # fmt: skip
    return piece_measure(low_x, high_x, low, high, a, b, c, radial)


@numba.njit(cache=True)
def slab_width(low_x, high_x, low_y, high_y, cut_s, cut_t, cut_d, share, along_x, at_high, radial):
    """The width of the slab at the high (``at_high``) or low end of the box along x
    (``along_x``) or y that holds ``share`` (in [0, 1]) of its piece's volume:
    bisection on the monotone slab measure."""
    low, high = (low_x, high_x) if along_x else (low_y, high_y)
    whole = piece_measure(low_x, high_x, low_y, high_y, cut_s, cut_t, cut_d, radial)
    target = share * whole
    narrow, wide = 0.0, high - low
    for _ in range(64):
        width = 0.5 * (narrow + wide)
        if at_high:
            held = slab_measure(low_x, high_x, low_y, high_y, cut_s, cut_t, cut_d, high - width,
                                high, along_x, radial)  # fmt: skip
        else:
            held = slab_measure(low_x, high_x, low_y, high_y, cut_s, cut_t, cut_d, low,
                                low + width, along_x, radial)  # fmt: skip
        if held < target:
            narrow = width
        else:
            wide = width
    return 0.5 * (narrow + wide)


@numba.njit(cache=True)
def slab_line(box_low, box_high, cut_s, cut_t, cut_d, low, high, along_x, whole):
    """The line of a box cut to [low, high] along x (``along_x``) or y, in the new box's
    unit coordinates, (box_low, box_high) its sides along the cut; (0, 0, 0) where the
    piece fills the new box to ``whole`` of it (or the line is parallel to the cut
    and outside it)."""
    width = box_high - box_low
    s0, s1 = (low - box_low) / width, (high - box_low) / width
    if along_x:
        a, b, c = sub_line(cut_s, cut_t, cut_d, s0, s1, 0.0, 1.0)
    else:
        a, b, c = sub_line(cut_s, cut_t, cut_d, 0.0, 1.0, s0, s1)
    if (a == 0.0 and b == 0.0) or unit_piece(a, b, c)[0] >= 1.0 - whole:
        return 0.0, 0.0, 0.0
    return a, b, c


@numba.njit(cache=True)
def fit_line(normal_s, normal_t, fill, low_y, height, radial):
    """The level cut_d of the line normal_s s + normal_t t <= cut_d in a box's unit
    coordinates (its lower y side ``low_y``, its height ``height``) whose piece holds
    ``fill`` (in [0, 1]) of the box's volume: the Illinois variant of regula falsi on
    the monotone measure, bracketed, to the bracket's round-off (10-20 measures where
    bisection took 64; the moment-of-fluid fits call this thousands of times)."""
    low = min(normal_s, 0.0) + min(normal_t, 0.0)
    high = max(normal_s, 0.0) + max(normal_t, 0.0)
    whole = piece_measure(0.0, 1.0, low_y, low_y + height, 0.0, 0.0, 0.0, radial)
    target = fill * whole
    miss_low, miss_high = -target, whole - target
    if miss_low >= 0.0:
        return low
    if miss_high <= 0.0:
        return high
    kept = 0  # which end stayed last time: its miss is halved if it stays again
    for _ in range(64):
        level = (low * miss_high - high * miss_low) / (miss_high - miss_low)
        if not low < level < high:
            level = 0.5 * (low + high)
            if not low < level < high:
                break  # the bracket is two adjacent doubles
        miss = piece_measure(0.0, 1.0, low_y, low_y + height, normal_s, normal_t, level,
                             radial) - target  # fmt: skip
        if miss == 0.0:
            return level
        if miss < 0.0:
            low, miss_low = level, miss
            if kept == 1:
                miss_high *= 0.5
            kept = 1
        else:
            high, miss_high = level, miss
            if kept == -1:
                miss_low *= 0.5
            kept = -1
        if high - low <= 4e-16 * max(abs(low), abs(high), 1.0):
            break
    return 0.5 * (low + high)


@numba.njit(cache=True)
def fit_cut(fill, centroid_s, centroid_t, low_y, height, radial):
    """Moment of fluid in one box: the line (cut_s, cut_t, cut_d), unit normal in the
    box's unit coordinates, whose piece holds ``fill`` of the box's volume and whose
    centroid (of area, in unit coordinates) lies nearest (centroid_s, centroid_t).
    A scan of the normal's angle, refined by golden sections."""
    best_angle = 0.0
    best_miss = np.inf
    steps = 72
    for k in range(steps):
        angle = 2.0 * np.pi * k / steps
        miss = _centroid_miss(angle, fill, centroid_s, centroid_t, low_y, height, radial)
        if miss < best_miss:
            best_angle, best_miss = angle, miss
    return fit_cut_near(
        fill, centroid_s, centroid_t, best_angle, 2.0 * np.pi / steps, low_y, height, radial
    )


@numba.njit(cache=True)
def fit_cut_near(fill, centroid_s, centroid_t, angle, spread, low_y, height, radial):
    """``fit_cut`` with the normal's angle known to within ``spread`` of ``angle``:
    golden sections over that bracket alone."""
    low, high = angle - spread, angle + spread
    golden = 0.5 * (np.sqrt(5.0) - 1.0)
    a = high - golden * (high - low)
    b = low + golden * (high - low)
    miss_a = _centroid_miss(a, fill, centroid_s, centroid_t, low_y, height, radial)
    miss_b = _centroid_miss(b, fill, centroid_s, centroid_t, low_y, height, radial)
    for _ in range(48):
        if miss_a < miss_b:
            high, b, miss_b = b, a, miss_a
            a = high - golden * (high - low)
            miss_a = _centroid_miss(a, fill, centroid_s, centroid_t, low_y, height, radial)
        else:
            low, a, miss_a = a, b, miss_b
            b = low + golden * (high - low)
            miss_b = _centroid_miss(b, fill, centroid_s, centroid_t, low_y, height, radial)
    angle = 0.5 * (low + high)
    normal_s, normal_t = np.cos(angle), np.sin(angle)
    return normal_s, normal_t, fit_line(normal_s, normal_t, fill, low_y, height, radial)


@numba.njit(cache=True)
def _centroid_miss(angle, fill, centroid_s, centroid_t, low_y, height, radial):
    """Squared distance from (centroid_s, centroid_t) of the area centroid of the piece
    with normal angle ``angle`` holding ``fill`` of its box."""
    normal_s, normal_t = np.cos(angle), np.sin(angle)
    level = fit_line(normal_s, normal_t, fill, low_y, height, radial)
    area, moment_t = unit_piece(normal_s, normal_t, level)
    _, moment_s = unit_piece(normal_t, normal_s, level)  # s and t exchanged
    if area <= 0.0:
        return np.inf
    return (moment_s / area - centroid_s) ** 2 + (moment_t / area - centroid_t) ** 2
