"""PLIC geometry kernels: hand-computed cuts, quadrature in rz, and properties
(complement, monotonicity, line-constant round trip), Youngs normals, flux strips."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spsim.remap.plic import (
    cut_volume,
    line_constant,
    rectangle_volume,
    strip_fraction,
    youngs_normal,
)

# Tolerance for values that are exact in real arithmetic and computed by a handful of
# operations on O(1) numbers: a few ulps (2.2e-16 each) with margin.
ROUND_OFF = 1e-14

UNIT = (0.0, 1.0, 0.0, 1.0)


@pytest.mark.parametrize(
    ("normal", "d", "expected"),
    [
        ((1.0, 0.0), 0.5, 0.5),  # x <= 1/2: half
        ((0.0, -1.0), -0.75, 0.25),  # y >= 3/4: a quarter
        ((1.0, 1.0), 1.0, 0.5),  # x + y <= 1, through the corners (1, 0), (0, 1)
        ((-1.0, -1.0), -1.0, 0.5),  # its complement
        ((0.6, 0.3), 0.18, 0.3 * 0.6 / 2),  # x/0.3 + y/0.6 <= 1: corner triangle a*b/2
        ((1.0, 1.0), -0.1, 0.0),  # misses the square: empty
        ((1.0, 1.0), 2.1, 1.0),  # beyond the far corner: full
        ((1.0, 1.0), 0.0, 0.0),  # touches the corner (0, 0) only
        ((1.0, 1.0), 2.0, 1.0),  # touches the corner (1, 1) only
        ((0.0, 0.0), 0.0, 1.0),  # zero normal, d >= 0: full
        ((0.0, 0.0), -1.0, 0.0),  # zero normal, d < 0: empty
    ],
)
def test_cut_volume_unit_square(normal, d, expected):
    assert cut_volume(*normal, d, *UNIT, False) == pytest.approx(expected, abs=ROUND_OFF)


def test_cut_volume_offset_corner_triangle():
    # Triangle with legs a = 0.4 (along x) and b = 0.7 (along y) at corner (2, -1) of a 1 x 2 cell.
    a, b, x0, y0 = 0.4, 0.7, 2.0, -1.0
    d = b * x0 + a * y0 + a * b
    volume = cut_volume(b, a, d, x0, x0 + 1.0, y0, y0 + 2.0, False)
    assert volume == pytest.approx(a * b / 2, rel=ROUND_OFF)


@pytest.mark.parametrize("y0", [0.0, 0.5])
def test_rz_axis_aligned_cut(y0):
    x0, x1, y1, r = 0.2, 1.3, 2.0, 1.1
    expected = (x1 - x0) * (r**2 - y0**2) / 2
    assert cut_volume(0.0, 1.0, r, x0, x1, y0, y1, True) == pytest.approx(expected, rel=ROUND_OFF)
    assert rectangle_volume(x0, x1, y0, y1, True) == pytest.approx(
        (x1 - x0) * (y1**2 - y0**2) / 2, rel=ROUND_OFF
    )


def test_rz_diagonal_cut_against_quadrature():
    # Material x + r <= c in [0.2, 1] x [0.1, 0.9].  At radius r its x-extent is exact,
    # L(r) = clip(c - r - x0, 0, x1 - x0), so only the r-integral of f = r L(r) is by the
    # midpoint rule.  f is continuous and piecewise quadratic with |f''| = |2 L'| <= 2, and
    # f' jumps by <= r <= 0.9 at two kinks: the error is <= (0.8/24) * 2 h^2 + 2 * 0.9 h^2 / 8
    # < 0.3 h^2 = 5e-12 for h = 0.8 / 2e5; 1e-10 leaves margin for the summation round-off.
    x0, x1, y0, y1, c = 0.2, 1.0, 0.1, 0.9, 1.05
    n = 200_000
    h = (y1 - y0) / n
    r = y0 + (np.arange(n) + 0.5) * h
    quadrature = np.sum(r * np.clip(c - r - x0, 0.0, x1 - x0)) * h
    assert cut_volume(1.0, 1.0, c, x0, x1, y0, y1, True) == pytest.approx(quadrature, abs=1e-10)


# ---------------------------------------------------------------- properties

AXIS_NORMALS = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]


@st.composite
def cells(draw):
    """A cell with corners in [-1, 3] and sides in [0.1, 2]; rz cells have y0 >= 0, often 0."""
    rz = draw(st.booleans())
    x0 = draw(st.floats(-1.0, 1.0))
    y_start = st.one_of(st.just(0.0), st.floats(0.0, 1.0)) if rz else st.floats(-1.0, 1.0)
    y0 = draw(y_start)
    width = draw(st.floats(0.1, 2.0))
    height = draw(st.floats(0.1, 2.0))
    return x0, x0 + width, y0, y0 + height, rz


@st.composite
def normals(draw):
    """Unit normals: the axis directions, or any angle."""
    if draw(st.booleans()):
        return draw(st.sampled_from(AXIS_NORMALS))
    angle = draw(st.floats(0.0, 2.0 * math.pi))
    return math.cos(angle), math.sin(angle)


def corner_levels(normal, cell):
    x0, x1, y0, y1, _ = cell
    return [normal[0] * x + normal[1] * y for x in (x0, x1) for y in (y0, y1)]


@st.composite
def line_constants(draw, normal, cell):
    """A d through a corner, or anywhere from before the first corner to past the last."""
    levels = corner_levels(normal, cell)
    if draw(st.booleans()):
        return draw(st.sampled_from(levels))
    lo, hi = min(levels), max(levels)
    return lo + draw(st.floats(-0.2, 1.2)) * (hi - lo)


# The clipped polygon's volume is a sum of <= 5 shoelace terms, each bounded by ~2x the cell
# volume, so its round-off is ~10 * 2 * 2.2e-16 ~ 5e-15 of the cell volume; 1e-13 is safe.
VOLUME_ROUND_OFF = 1e-13


@settings(max_examples=200, deadline=None)
@given(data=st.data(), cell=cells(), normal=normals())
def test_complement(data, cell, normal):
    d = data.draw(line_constants(normal, cell))
    nx, ny = normal
    total = cut_volume(nx, ny, d, *cell) + cut_volume(-nx, -ny, -d, *cell)
    # The two sides clip at bit-identical points, so only the shoelace round-off
    # (~5e-15 relative, see VOLUME_ROUND_OFF) separates the sum from the cell volume.
    assert total == pytest.approx(rectangle_volume(*cell), rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(data=st.data(), cell=cells(), normal=normals())
def test_monotone_in_d(data, cell, normal):
    d_a = data.draw(line_constants(normal, cell))
    d_b = data.draw(line_constants(normal, cell))
    d_small, d_large = min(d_a, d_b), max(d_a, d_b)
    small = cut_volume(*normal, d_small, *cell)
    large = cut_volume(*normal, d_large, *cell)
    volume = rectangle_volume(*cell)
    assert -VOLUME_ROUND_OFF * volume <= small <= large + VOLUME_ROUND_OFF * volume
    assert large <= volume * (1.0 + VOLUME_ROUND_OFF)


@settings(max_examples=200, deadline=None)
@given(
    cell=cells(),
    normal=normals(),
    fraction=st.one_of(st.sampled_from([0.0, 1.0, 1e-9, 1.0 - 1e-9]), st.floats(0.0, 1.0)),
)
def test_line_constant_round_trip(cell, normal, fraction):
    d = line_constant(*normal, fraction, *cell)
    levels = corner_levels(normal, cell)
    # d lies in the corner bracket up to the round-off of adding the cell origin (|d| < 5).
    assert min(levels) - ROUND_OFF <= d <= max(levels) + ROUND_OFF
    achieved = cut_volume(*normal, d, *cell) / rectangle_volume(*cell)
    # The solve reaches 1e-14 in local coordinates; returning d = origin + d_local rounds d
    # by an ulp of |d| < 5 (8.9e-16) and the fraction changes by that times dF/dd, which for
    # these cells is <= chord * r_max / volume <= 2 (1/width + 1/height) = 40: < 4e-14.
    assert achieved == pytest.approx(fraction, abs=1e-12)


def test_line_constant_extremes_are_corner_values():
    normal, cell = (0.6, -0.8), (0.5, 1.5, 0.0, 2.0, True)
    levels = corner_levels(normal, cell)
    assert line_constant(*normal, 0.0, *cell) == pytest.approx(min(levels), abs=ROUND_OFF)
    assert line_constant(*normal, 1.0, *cell) == pytest.approx(max(levels), abs=ROUND_OFF)


# ---------------------------------------------------------------- Youngs normals


def youngs_at_center(field, dx=0.5, dy=0.25):
    """Youngs normal at the center of a 3x3 field sampled at cell centers (i along x)."""
    x = (np.arange(3) - 1.0) * dx
    y = (np.arange(3) - 1.0) * dy
    return youngs_normal(field(x[:, None], y[None, :]) + np.zeros((3, 3)), 1, 1, dx, dy)


def test_youngs_normal_ramp_in_x():
    normal = youngs_at_center(lambda x, y: 0.5 + 0.3 * x)
    # One division of exact stencil sums: round-off.
    assert normal == pytest.approx((-1.0, 0.0), abs=ROUND_OFF)


def test_youngs_normal_diagonal_ramp():
    normal = youngs_at_center(lambda x, y: 0.5 + 0.2 * (x + y))
    assert normal == pytest.approx((-1.0 / math.sqrt(2), -1.0 / math.sqrt(2)), abs=ROUND_OFF)


def test_youngs_normal_constant_field_is_zero():
    # Exactly zero: the stencil differences of equal values cancel exactly.
    assert youngs_at_center(lambda x, y: 0.7 + 0.0 * x) == (0.0, 0.0)


# ---------------------------------------------------------------- flux strips


@pytest.mark.parametrize(
    ("width", "side", "expected"),
    [
        (0.2, 0, 1.0),  # [0, 0.2] inside x < 0.3
        (0.5, 0, 0.6),  # [0, 0.5]: 0.3 of 0.5
        (0.5, 1, 0.0),  # [0.5, 1]: beyond the interface
        (0.8, 1, 0.125),  # [0.2, 1]: 0.1 of 0.8
    ],
)
def test_strip_fraction_planar_axis_aligned(width, side, expected):
    # Material x < 0.3 of the unit square; x-strips of height 1 have volume = width.
    fraction = strip_fraction(1.0, 0.0, 0.3, *UNIT, 0, side, width, False)
    assert fraction == pytest.approx(expected, abs=ROUND_OFF)


@pytest.mark.parametrize("side", [0, 1])
def test_strip_fraction_planar_y_strip(side):
    # Material y >= 0.6 in [0, 2] x [0, 1]; a y-strip of volume 0.6 is 0.3 high.
    fraction = strip_fraction(0.0, -1.0, -0.6, 0.0, 2.0, 0.0, 1.0, 1, side, 0.6, False)
    assert fraction == pytest.approx([0.0, 1.0][side], abs=ROUND_OFF)


@pytest.mark.parametrize("side", [0, 1])
@pytest.mark.parametrize("y0", [0.0, 0.4])
def test_strip_fraction_rz_y_strips(side, y0):
    x0, x1, y1 = 0.1, 0.9, 1.5
    normal, d = (1.5, 0.8), 1.3  # runs from the bottom to the top edge: crosses every y-strip
    strip_volume = 0.3 * rectangle_volume(x0, x1, y0, y1, True)
    # The strip's other edge from (x1 - x0)(r_b^2 - r_a^2)/2 = strip_volume, in closed form.
    if side == 0:
        r_a, r_b = y0, math.sqrt(y0**2 + 2 * strip_volume / (x1 - x0))
    else:
        r_a, r_b = math.sqrt(y1**2 - 2 * strip_volume / (x1 - x0)), y1
    expected = cut_volume(*normal, d, x0, x1, r_a, r_b, True) / strip_volume
    fraction = strip_fraction(*normal, d, x0, x1, y0, y1, 1, side, strip_volume, True)
    # The two computations of the strip edge differ by round-off only.
    assert fraction == pytest.approx(expected, abs=ROUND_OFF)
    assert 0.0 < fraction < 1.0


@pytest.mark.parametrize("side", [0, 1])
def test_strip_fraction_rz_x_strip(side):
    # Material z <= 0.5 in [0, 1] x [0.5, 1.5]: x-strips are linear in width in rz too.
    cell = (0.0, 1.0, 0.5, 1.5)
    strip_volume = 0.25 * rectangle_volume(*cell, True)  # width 0.25
    fraction = strip_fraction(1.0, 0.0, 0.5, *cell, 0, side, strip_volume, True)
    assert fraction == pytest.approx([1.0, 0.0][side], abs=ROUND_OFF)


@settings(max_examples=200, deadline=None)
@given(
    cell=cells(),
    normal=normals(),
    fraction=st.floats(0.0, 1.0),
    axis=st.sampled_from([0, 1]),
    side=st.sampled_from([0, 1]),
)
def test_full_strip_is_the_cell_fraction(cell, normal, fraction, axis, side):
    d = line_constant(*normal, fraction, *cell)
    volume = rectangle_volume(*cell)
    cell_fraction = cut_volume(*normal, d, *cell) / volume
    strip = strip_fraction(*normal, d, *cell[:4], axis, side, volume, cell[4])
    # The full-volume strip is the cell up to the round-off in its recomputed edge
    # (an ulp of coordinates < 3, times dF/dd <= 40, see the round trip): < 1e-13.
    assert strip == pytest.approx(cell_fraction, abs=1e-12)


def test_empty_strip():
    assert strip_fraction(1.0, 0.0, 0.3, *UNIT, 1, 0, 0.0, True) == 0.0
