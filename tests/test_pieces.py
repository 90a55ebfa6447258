"""A split particle's piece: its box cut by a line (spsim/particles/pieces.py)."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from spsim.particles.pieces import (
    clamped_integrals,
    fit_cut,
    fit_line,
    piece_measure,
    sub_line,
    unit_piece,
)


@pytest.mark.parametrize(
    ("line", "area", "moment"),
    [
        ((0.0, 0.0, 0.0), 1.0, 0.5),  # the whole box
        ((0.0, 1.0, 0.3), 0.3, 0.045),  # t <= 0.3
        ((0.0, -1.0, -0.3), 0.7, 0.455),  # t >= 0.3: (1 - 0.09) / 2
        ((1.0, 0.0, 0.4), 0.4, 0.2),  # s <= 0.4
        ((-1.0, 0.0, -0.4), 0.6, 0.3),  # s >= 0.4
        ((1.0, 1.0, 1.0), 0.5, 1.0 / 6.0),  # the triangle s + t <= 1
        ((1.0, 1.0, 0.5), 0.125, 0.125 / 6.0),  # legs 0.5, centroid t = 1/6
        ((1.0, 1.0, 1.5), 0.875, 0.5 - 0.125 * (1.0 - 1.0 / 6.0)),  # the square less it
        ((2.0, 1.0, 3.5), 1.0, 0.5),  # the line misses the square
        ((2.0, 1.0, -0.1), 0.0, 0.0),
    ],
)
def test_unit_piece_by_hand(line, area, moment):
    got_area, got_moment = unit_piece(*line)
    assert got_area == pytest.approx(area, abs=1e-15)
    assert got_moment == pytest.approx(moment, abs=1e-15)


def test_clamped_integrals_of_close_ends():
    """Ends 1e-13 apart inside (0, 1): the mean, not a cancellation's noise."""
    area, moment = clamped_integrals(0.4, 0.4 + 1e-13)
    assert area == pytest.approx(0.4 + 0.5e-13, rel=1e-15)
    assert moment == pytest.approx(0.5 * 0.4**2, rel=1e-12)


def _sampled(line, n=400):
    """Area and t-moment of the unit square's part under the line, by n^2 midpoints."""
    s, t = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n, indexing="ij")
    inside = line[0] * s + line[1] * t <= line[2]
    return inside.mean(), (inside * t).mean()


@settings(max_examples=50, deadline=None)
@given(
    st.floats(0.0, 2.0 * np.pi),
    st.floats(-1.5, 1.5),
)
@example(5e-324, 1.0)
def test_unit_piece_against_samples(angle, level):
    """Any line: the exact area and moment within the midpoint rule's error."""
    line = (np.cos(angle), np.sin(angle), level)
    area, moment = unit_piece(*line)
    sampled_area, sampled_moment = _sampled(line)
    assert abs(area - sampled_area) < 4.0 / 400
    assert abs(moment - sampled_moment) < 4.0 / 400


@settings(max_examples=100, deadline=None)
@given(
    st.floats(0.0, 2.0 * np.pi),
    st.floats(-1.0, 2.0),
    st.floats(0.05, 0.95),
    st.booleans(),
    st.booleans(),
)
@example(1e-13, 1.0, 0.5, False, False)  # nearly vertical: not rounded to vertical
@example(5e-324, 1.0, 0.5, False, False)  # t-intercepts that overflow
def test_a_cut_box_is_the_sum_of_its_parts(angle, level, where, along_x, radial):
    """Cutting a box in two at any place, each part's line from ``sub_line``: the two
    pieces' volumes sum to the whole piece's (planar and rz)."""
    a, b, c = np.cos(angle), np.sin(angle), level
    low_x, high_x, low_y, high_y = 1.0, 1.5, 0.2, 0.45
    whole = piece_measure(low_x, high_x, low_y, high_y, a, b, c, radial)
    if along_x:
        cut = low_x + where * (high_x - low_x)
        first = piece_measure(low_x, cut, low_y, high_y, *sub_line(a, b, c, 0, where, 0, 1), radial)
        second = piece_measure(
            cut, high_x, low_y, high_y, *sub_line(a, b, c, where, 1, 0, 1), radial
        )
    else:
        cut = low_y + where * (high_y - low_y)
        first = piece_measure(low_x, high_x, low_y, cut, *sub_line(a, b, c, 0, 1, 0, where), radial)
        second = piece_measure(
            low_x, high_x, cut, high_y, *sub_line(a, b, c, 0, 1, where, 1), radial
        )
    assert first + second == pytest.approx(whole, abs=1e-15)


def test_rz_measure_is_the_integral_of_r():
    """The piece y <= 0.5 of the box [0, 2] x [0, 1] in rz: 2 * 0.5^2 / 2."""
    assert piece_measure(0.0, 2.0, 0.0, 1.0, 0.0, 1.0, 0.5, True) == pytest.approx(0.25)
    assert piece_measure(0.0, 2.0, 1.0, 2.0, 0.0, 0.0, 0.0, True) == pytest.approx(3.0)


@pytest.mark.parametrize("radial", [False, True])
@pytest.mark.parametrize("fill", [0.01, 0.3, 0.5, 0.87])
def test_fit_line_holds_its_fill(fill, radial):
    a, b = np.cos(0.7), np.sin(0.7)
    level = fit_line(a, b, fill, 0.5, 0.25, radial)
    whole = piece_measure(0.0, 1.0, 0.5, 0.75, 0.0, 0.0, 0.0, radial)
    assert piece_measure(0.0, 1.0, 0.5, 0.75, a, b, level, radial) == pytest.approx(
        fill * whole, rel=1e-13
    )


@pytest.mark.parametrize("degrees", [5.0, 30.0, 45.0, 100.0, 200.0, 290.0])
def test_moment_of_fluid_recovers_a_line(degrees):
    """From a straight cut's fill and centroid alone, fit_cut finds its line."""
    a, b = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    level = 0.5 * (a + b) + 0.1 * abs(a)  # through the square, off its centre
    area, moment_t = unit_piece(a, b, level)
    _, moment_s = unit_piece(b, a, level)
    fitted = fit_cut(area, moment_s / area, moment_t / area, 0.0, 1.0, False)
    assert fitted[0] == pytest.approx(a, abs=1e-6)
    assert fitted[1] == pytest.approx(b, abs=1e-6)
    assert fitted[2] == pytest.approx(level, abs=1e-6)


@pytest.mark.parametrize("along_x", [True, False])
@pytest.mark.parametrize("at_high", [True, False])
def test_slab_width_holds_its_share(along_x, at_high):
    """The slab at either end of a cut box, along either axis, that holds 30 % of the
    piece: its measure is 30 % of the piece's."""
    from spsim.particles.pieces import slab_measure, slab_width

    box = (1.0, 1.5, 0.2, 0.45)
    line = (np.cos(0.7), np.sin(0.7), 0.9)
    width = slab_width(*box, *line, 0.3, along_x, at_high, False)
    low, high = (box[0], box[1]) if along_x else (box[2], box[3])
    slab = (high - width, high) if at_high else (low, low + width)
    whole = piece_measure(*box, *line, False)
    assert slab_measure(*box, *line, *slab, along_x, False) == pytest.approx(0.3 * whole, rel=1e-12)
