"""Particle combination (paper section 8), once per cycle after both sweeps.

Two particles of one material in one cell are combined when one is a daughter
of the other, when they are daughters of one mother, when they are closer
than ``merge_distance`` cell sizes, when one is smaller than
``small_volume`` of the cell's volume, or while the cell holds more than
``max_per_cell`` of them; a particle made from a particle-free donor's flux
(an inflow, section 7 fig. 6b) joins a neighbour at once.  The combined
particle conserves mass, energy and volume (eq. 18) and keeps the lineage of
the mother, or of the heavier one.

Particles are boxes (``spsim.particles.transport``), and a combination must
not lose where the material is: the first three criteria join two particles
only when their boxes together fill their bounding box (the pieces a split
cut apart, back together), when the material fills the cell, or when both
boxes bound curved pieces (they hold less than their volume: approximate
already, nothing exact is lost); the combined box is then that bounding box,
centred on its middle (in place of eq. 17's mass-weighted place, which is that
middle for pieces of one state).  Three or more pieces whose union is one box
or two are rebuilt as those boxes.  A small
particle joins the nearest particle it fills a box with, if any (a round-off
scrap, ``SCRAP``, joins anyway); a new (inflow) or surplus particle joins that
one, else the nearest, and two pieces that do not fit together become one
piece that holds their volume: their bounding box cut by the moment-of-fluid
line of their volume and centroid (``fitted_piece``).  Last, where a material's
pieces in a cell it does not fill do not all hold their volumes, they become
one particle, the cell cut by that line (``fit_material``): the transport
takes a piece for where its material is.
"""

from typing import NamedTuple

import numba
import numpy as np

from spsim.particles.boxes import one_or_two_boxes
from spsim.particles.pieces import (
    box_measure,
    fit_cut,
    fit_cut_near,
    fit_line,
    piece_measure,
    unit_piece,
)
from spsim.particles.store import REMOVED
from spsim.particles.transport import CREATED, EXACT, WHOLE
from spsim.remap.interfaces import PURE
from spsim.setup import SUBSAMPLES
from spsim.tuples import by_reference, run_time

# Two boxes "fill" their bounding box when it exceeds their areas by at most this part.
BOX_FILL = 1e-9
# A particle smaller than this part of its cell is round-off: it joins a neighbour anyway.
SCRAP = 1e-9
# Two pieces' lines are one where their unit normals and levels (in cell sizes) agree to
# the resolution the setup paints with, one sub-sample: the lines of a straight interface,
# fitted cell by cell to the painted volumes and centroids (``spsim.setup.material_cuts``),
# differ by that much.
SAME_LINE = 1.0 / SUBSAMPLES
# A material's refitted line (``fit_material``) lies within this angle of its cut pieces'
# mean normal: they are pieces of its interface, moved and split since their last fit.
NEAR_NORMAL = np.pi / 6.0
# The runs of cells, of equal shares of the particles, that threads combine in parallel.
COMBINED_RUNS = 64


@numba.njit(cache=True)
def is_cut_piece(low_x, high_x, low_y, high_y, cut_s, cut_t):
    """Whether a piece is its box cut by a line (a box of no width, to round-off, is a
    point, which has none)."""
    return (cut_s != 0.0 or cut_t != 0.0) and high_x > low_x and high_y > low_y


@numba.njit(cache=True)
def plane_line(low_x, high_x, low_y, high_y, cut_s, cut_t, cut_d):
    """A piece's line in the plane, n . q <= level with n a unit normal, from its box's
    unit coordinates (``spsim.particles.pieces``): (n_x, n_y, level)."""
    n_x, n_y = cut_s / (high_x - low_x), cut_t / (high_y - low_y)
    norm = np.hypot(n_x, n_y)
    return n_x / norm, n_y / norm, (cut_d + n_x * low_x + n_y * low_y) / norm


@numba.njit(cache=True)
def box_line(n_x, n_y, level, low_x, high_x, low_y, high_y):
    """The plane's line n . q <= level in the unit coordinates of a box."""
    return n_x * (high_x - low_x), n_y * (high_y - low_y), level - n_x * low_x - n_y * low_y


@numba.njit(cache=True)
def lines_agree(n_x, n_y, level, m_x, m_y, other, cell_size):
    """Whether two lines of the plane (unit normals, levels) are one, to ``SAME_LINE`` in
    normal and ``SAME_LINE`` cell sizes in level."""
    return (
        abs(m_x - n_x) <= SAME_LINE and abs(m_y - n_y) <= SAME_LINE
        and abs(other - level) <= SAME_LINE * cell_size
    )  # fmt: skip


@numba.njit(cache=True)
def same_line(
    p_low_x, p_high_x, p_low_y, p_high_y, p_s, p_t, p_d,
    q_low_x, q_high_x, q_low_y, q_high_y, q_s, q_t, q_d, cell_size,
):  # fmt: skip
    """Whether piece q is its box cut by piece p's line (p is cut): q's line is p's (to
    ``SAME_LINE``), or q is a whole box on the material's side of it."""
    n_x, n_y, level = plane_line(p_low_x, p_high_x, p_low_y, p_high_y, p_s, p_t, p_d)
    if is_cut_piece(q_low_x, q_high_x, q_low_y, q_high_y, q_s, q_t):
        m_x, m_y, other = plane_line(q_low_x, q_high_x, q_low_y, q_high_y, q_s, q_t, q_d)
        return lines_agree(n_x, n_y, level, m_x, m_y, other, cell_size)
    a, b, c = box_line(n_x, n_y, level, q_low_x, q_high_x, q_low_y, q_high_y)
    return unit_piece(a, b, c)[0] >= 1.0 - WHOLE


@numba.njit(cache=True)
def joined_line(
    p_low_x, p_high_x, p_low_y, p_high_y, p_s, p_t, p_d, p_volume,
    q_low_x, q_high_x, q_low_y, q_high_y, q_s, q_t, q_d, q_volume,
    low_x, high_x, low_y, high_y, approximate, rz,
):  # fmt: skip
    """The line of the union of pieces p and q (one of them cut) in the unit coordinates
    of its box [low_x, high_x] x [low_y, high_y]: the cut one's line where the other is
    a whole box, else the line of their volume-weighted mean normal whose piece holds
    their volumes (for two approximate pieces, their pieces' volumes); (0, 0, 0) where
    the union fills the box."""
    n_x, n_y, level = 0.0, 0.0, 0.0
    held = 0.0
    volume_sum = p_volume + q_volume
    lines = 0
    largest, l_x, l_y = -1.0, 0.0, 0.0
    for low, high, bottom, top, a, b, c, volume in (
        (p_low_x, p_high_x, p_low_y, p_high_y, p_s, p_t, p_d, p_volume),
        (q_low_x, q_high_x, q_low_y, q_high_y, q_s, q_t, q_d, q_volume),
    ):
        held += piece_measure(low, high, bottom, top, a, b, c, rz)
        if is_cut_piece(low, high, bottom, top, a, b):
            m_x, m_y, other = plane_line(low, high, bottom, top, a, b, c)
            n_x, n_y = n_x + volume * m_x, n_y + volume * m_y
            lines += 1
            if volume > largest:  # the larger cut piece's line, where the normals cancel
                largest, level, l_x, l_y = volume, other, m_x, m_y
    whole = box_measure(low_x, high_x, low_y, high_y, rz)
    if largest < 0.0 or whole <= 0.0:
        return 0.0, 0.0, 0.0
    norm = np.hypot(n_x, n_y)
    if norm <= 1e-3 * largest:
        n_x, n_y, norm = l_x, l_y, 1.0
    a, b, c = box_line(n_x / norm, n_y / norm, level, low_x, high_x, low_y, high_y)
    if lines == 2 or approximate:
        norm = np.hypot(a, b)
        a, b = a / norm, b / norm
        fill = (held if approximate else volume_sum) / whole
        c = fit_line(a, b, min(fill, 1.0), low_y, high_y - low_y, rz)
    if unit_piece(a, b, c)[0] >= 1.0 - WHOLE:
        return 0.0, 0.0, 0.0
    return a, b, c


@numba.njit(cache=True)
def piece_centroid(low_x, high_x, low_y, high_y, cut_s, cut_t, cut_d):
    """The area centroid of a piece in the plane (its box's centre where no line cuts
    it, or where the line leaves nothing)."""
    area, moment_t = unit_piece(cut_s, cut_t, cut_d)
    if (cut_s == 0.0 and cut_t == 0.0) or area <= 0.0:
        return 0.5 * (low_x + high_x), 0.5 * (low_y + high_y)
    moment_s = unit_piece(cut_t, cut_s, cut_d)[1]
    return (
        low_x + (high_x - low_x) * moment_s / area, low_y + (high_y - low_y) * moment_t / area
    )  # fmt: skip


@numba.njit(cache=True)
def fitted_piece(
    p_low_x, p_high_x, p_low_y, p_high_y, p_s, p_t, p_d, p_volume,
    q_low_x, q_high_x, q_low_y, q_high_y, q_s, q_t, q_d, q_volume,
    cell_low_x, cell_high_x, cell_low_y, cell_high_y, rz,
):  # fmt: skip
    """One piece for two pieces that do not fit together (a lossy join): the bounding
    box of their boxes in the cell (the cell, where their volumes would overflow it),
    cut by the moment-of-fluid line (``fit_cut``) whose piece holds their volumes and
    lies nearest their volume-weighted centroid.  Returns the box (low_x, high_x,
    low_y, high_y) and its line (zeros: the whole box)."""
    low_x, high_x = (
        max(min(p_low_x, q_low_x), cell_low_x),
        min(max(p_high_x, q_high_x), cell_high_x),
    )
    low_y, high_y = (
        max(min(p_low_y, q_low_y), cell_low_y),
        min(max(p_high_y, q_high_y), cell_high_y),
    )
    total = p_volume + q_volume
    whole = box_measure(low_x, high_x, low_y, high_y, rz)
    if total >= (1.0 - WHOLE) * whole:
        low_x, high_x, low_y, high_y = cell_low_x, cell_high_x, cell_low_y, cell_high_y
        whole = box_measure(low_x, high_x, low_y, high_y, rz)
    fill = total / whole if whole > 0.0 else 1.0
    if fill >= 1.0 - WHOLE or high_x <= low_x or high_y <= low_y:
        return low_x, high_x, low_y, high_y, 0.0, 0.0, 0.0
    p_x, p_y = piece_centroid(p_low_x, p_high_x, p_low_y, p_high_y, p_s, p_t, p_d)
    q_x, q_y = piece_centroid(q_low_x, q_high_x, q_low_y, q_high_y, q_s, q_t, q_d)
    centroid_x = (p_volume * p_x + q_volume * q_x) / total
    centroid_y = (p_volume * p_y + q_volume * q_y) / total
    a, b, c = fit_cut(
        fill, (centroid_x - low_x) / (high_x - low_x), (centroid_y - low_y) / (high_y - low_y),
        low_y, high_y - low_y, rz,
    )  # fmt: skip
    return low_x, high_x, low_y, high_y, a, b, c


@numba.njit(cache=True)
def cell_side_line(members, n, x, y, extent_x, extent_y, cut_s, cut_t, cut_d, volume,
                   low_x, high_x, low_y, high_y, cell_size, rz):  # fmt: skip
    """Whether the pieces ``members[:n]`` of a material in the cell [low_x, high_x] x
    [low_y, high_y] (some cut, each holding its volume) fill the cell's side of one line:
    the cut ones' lines agree with their volume-weighted mean (to ``SAME_LINE``), the
    whole boxes lie on its material side, and the mean normal's line through the cell
    that holds their volumes is that line (to ``SAME_LINE`` cell sizes).  Returns
    (whether, cut_s, cut_t, cut_d) with the line in the cell's unit coordinates."""
    n_x, n_y, level, weight, total = 0.0, 0.0, 0.0, 0.0, 0.0
    for k in range(n):
        p = members[k]
        total += volume[p]
        p_low_x, p_high_x = x[p] - 0.5 * extent_x[p], x[p] + 0.5 * extent_x[p]
        p_low_y, p_high_y = y[p] - 0.5 * extent_y[p], y[p] + 0.5 * extent_y[p]
        if is_cut_piece(p_low_x, p_high_x, p_low_y, p_high_y, cut_s[p], cut_t[p]):
            m_x, m_y, other = plane_line(p_low_x, p_high_x, p_low_y, p_high_y, cut_s[p],
                                         cut_t[p], cut_d[p])  # fmt: skip
            n_x, n_y = n_x + volume[p] * m_x, n_y + volume[p] * m_y
            level += volume[p] * other
            weight += volume[p]
    norm = np.hypot(n_x, n_y)
    if weight <= 0.0 or norm <= 0.0:
        return False, 0.0, 0.0, 0.0
    n_x, n_y, level = n_x / norm, n_y / norm, level / weight
    for k in range(n):
        p = members[k]
        p_low_x, p_high_x = x[p] - 0.5 * extent_x[p], x[p] + 0.5 * extent_x[p]
        p_low_y, p_high_y = y[p] - 0.5 * extent_y[p], y[p] + 0.5 * extent_y[p]
        if is_cut_piece(p_low_x, p_high_x, p_low_y, p_high_y, cut_s[p], cut_t[p]):
            m_x, m_y, other = plane_line(p_low_x, p_high_x, p_low_y, p_high_y, cut_s[p],
                                         cut_t[p], cut_d[p])  # fmt: skip
            if not lines_agree(n_x, n_y, level, m_x, m_y, other, cell_size):
                return False, 0.0, 0.0, 0.0
        else:
            a, b, c = box_line(n_x, n_y, level, p_low_x, p_high_x, p_low_y, p_high_y)
            if unit_piece(a, b, c + SAME_LINE * cell_size)[0] < 1.0 - WHOLE:
                return False, 0.0, 0.0, 0.0
    a, b, c = box_line(n_x, n_y, level, low_x, high_x, low_y, high_y)
    norm = np.hypot(a, b)
    a, b = a / norm, b / norm
    fill = total / box_measure(low_x, high_x, low_y, high_y, rz)
    c = fit_line(a, b, min(fill, 1.0), low_y, high_y - low_y, rz)
    _, _, fitted = plane_line(low_x, high_x, low_y, high_y, a, b, c)
    if abs(fitted - level) > SAME_LINE * cell_size:
        return False, 0.0, 0.0, 0.0
    return True, a, b, c


class Combination(NamedTuple):
    """What the combination's steps read and write: the grid's (see `combine_particles`),
    then the particles' fields (``spsim.particles.store.FIELDS``, less ``cell_j``)."""

    boxes: bool
    rz: bool
    nj: int
    x_all: np.ndarray
    y_all: np.ndarray
    cell_volume_flat: np.ndarray
    fraction_flat: np.ndarray
    cell_size: float
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    extent_x: np.ndarray
    extent_y: np.ndarray
    cut_s: np.ndarray
    cut_t: np.ndarray
    cut_d: np.ndarray
    material: np.ndarray
    cell_i: np.ndarray
    density: np.ndarray
    energy: np.ndarray
    volume: np.ndarray
    mother: np.ndarray
    daughter: np.ndarray
    ident: np.ndarray
    x0: np.ndarray
    y0: np.ndarray
    peak_pressure: np.ndarray


@numba.njit(cache=True)
def sides(C, p):
    """Particle p's box: low_x, high_x, low_y, high_y."""
    return (
        C.x[p] - 0.5 * C.extent_x[p], C.x[p] + 0.5 * C.extent_x[p],
        C.y[p] - 0.5 * C.extent_y[p], C.y[p] + 0.5 * C.extent_y[p],
    )  # fmt: skip


@numba.njit(cache=True)
def set_box(C, p, low_x, high_x, low_y, high_y):
    """Particle p's box becomes [low_x, high_x] x [low_y, high_y]."""
    C.x[p], C.y[p] = 0.5 * (low_x + high_x), 0.5 * (low_y + high_y)
    C.extent_x[p], C.extent_y[p] = high_x - low_x, high_y - low_y


@numba.njit(cache=True)
def union_box(C, p, q):
    """The bounding box of particles p's and q's boxes: low_x, high_x, low_y, high_y."""
    p_low_x, p_high_x, p_low_y, p_high_y = sides(C, p)
    q_low_x, q_high_x, q_low_y, q_high_y = sides(C, q)
    return (
        min(p_low_x, q_low_x), max(p_high_x, q_high_x),
        min(p_low_y, q_low_y), max(p_high_y, q_high_y),
    )  # fmt: skip


@numba.njit(cache=True)
def box_volume(C, low_x, high_x, low_y, high_y):
    """A box's volume per radian in rz (y the radius), its area in planar."""
    return box_measure(low_x, high_x, low_y, high_y, C.rz)


@numba.njit(cache=True)
def is_cut(C, p):
    """Whether a line cuts particle p's box (not one of its sides)."""
    low_x, high_x, low_y, high_y = sides(C, p)
    return is_cut_piece(low_x, high_x, low_y, high_y, C.cut_s[p], C.cut_t[p])


@numba.njit(cache=True)
def holds_box(C, p):
    """Whether particle p holds its piece's volume (its piece is where its material
    is, not a curved piece the box and line approximate)."""
    low_x, high_x, low_y, high_y = sides(C, p)
    held = piece_measure(low_x, high_x, low_y, high_y, C.cut_s[p], C.cut_t[p], C.cut_d[p], C.rz)
    return C.volume[p] >= (1.0 - EXACT) * held


@numba.njit(cache=True)
def one_line(C, p, q):
    """Whether p's and q's pieces are their boxes cut by one line (or by none)."""
    if not is_cut(C, p) and not is_cut(C, q):
        return True
    if not is_cut(C, p):
        p, q = q, p
    p_low_x, p_high_x, p_low_y, p_high_y = sides(C, p)
    q_low_x, q_high_x, q_low_y, q_high_y = sides(C, q)
    return same_line(
        p_low_x, p_high_x, p_low_y, p_high_y, C.cut_s[p], C.cut_t[p], C.cut_d[p],
        q_low_x, q_high_x, q_low_y, q_high_y, C.cut_s[q], C.cut_t[q], C.cut_d[q], C.cell_size,
    )  # fmt: skip


@numba.njit(cache=True)
def joinable(C, p, q, cell):
    """Whether p and q together fill their bounding box, cut by one line (the pieces a
    split cut apart, back together), or their material its cell, or both are
    approximate (curved) pieces."""
    if not C.boxes or C.fraction_flat[C.material[p], cell] >= PURE:
        return True
    if not holds_box(C, p) and not holds_box(C, q):  # both approximate: nothing exact lost
        return True
    low_x, high_x, low_y, high_y = union_box(C, p, q)
    area = C.extent_x[p] * C.extent_y[p] + C.extent_x[q] * C.extent_y[q]
    if (high_x - low_x) * (high_y - low_y) > (1.0 + BOX_FILL) * area:
        return False
    return one_line(C, p, q)


@numba.njit(cache=True)
def join_boxes(C, keep, gone, cell):
    """``keep`` takes the union of the two pieces (``joinable``): the bounding box of
    their boxes within the cell, cut by their line (``joined_line``)."""
    i, j = cell // C.nj, cell % C.nj
    approximate = not holds_box(C, keep) and not holds_box(C, gone)
    pure = C.fraction_flat[C.material[keep], cell] >= PURE
    cut = is_cut(C, keep) or is_cut(C, gone)
    k_low_x, k_high_x, k_low_y, k_high_y = sides(C, keep)
    g_low_x, g_high_x, g_low_y, g_high_y = sides(C, gone)
    low_x = max(min(k_low_x, g_low_x), C.x_all[i])
    high_x = min(max(k_high_x, g_high_x), C.x_all[i + 1])
    low_y = max(min(k_low_y, g_low_y), C.y_all[j])
    high_y = min(max(k_high_y, g_high_y), C.y_all[j + 1])
    a, b, c = 0.0, 0.0, 0.0
    if cut and not pure:
        a, b, c = joined_line(
            k_low_x, k_high_x, k_low_y, k_high_y, C.cut_s[keep], C.cut_t[keep], C.cut_d[keep],
            C.volume[keep], g_low_x, g_high_x, g_low_y, g_high_y, C.cut_s[gone], C.cut_t[gone],
            C.cut_d[gone], C.volume[gone], low_x, high_x, low_y, high_y, approximate, C.rz,
        )  # fmt: skip
    set_box(C, keep, low_x, high_x, low_y, high_y)
    C.cut_s[keep], C.cut_t[keep], C.cut_d[keep] = a, b, c


@numba.njit(cache=True)
def merge_state(C, keep, gone, at_mother):
    """Combine particle ``gone``'s state, volume and lineage into ``keep`` (eq. 18)
    and remove ``gone``; their places are the caller's."""
    m_keep = C.density[keep] * C.volume[keep]
    m_gone = C.density[gone] * C.volume[gone]
    mass = m_keep + m_gone
    w = m_gone / mass if mass > 0.0 else 0.5
    C.u[keep] += (C.u[gone] - C.u[keep]) * w
    C.v[keep] += (C.v[gone] - C.v[keep]) * w
    C.energy[keep] = (
        (C.energy[keep] * m_keep + C.energy[gone] * m_gone) / mass if mass > 0.0 else 0.0
    )
    new_volume = C.volume[keep] + C.volume[gone]
    C.density[keep] = mass / new_volume if new_volume > 0.0 else C.density[keep]
    C.volume[keep] = new_volume
    C.peak_pressure[keep] = max(C.peak_pressure[keep], C.peak_pressure[gone])
    if not at_mother and m_gone > m_keep:
        C.ident[keep], C.mother[keep], C.daughter[keep] = (
            C.ident[gone],
            C.mother[gone],
            C.daughter[gone],
        )
        C.x0[keep], C.y0[keep] = C.x0[gone], C.y0[gone]
    if C.mother[keep] == CREATED:
        C.mother[keep] = -1
    C.cell_i[gone] = REMOVED


@numba.njit(cache=True)
def join_members(C, members, n):
    """The heaviest of ``members[:n]`` takes the others' state, volume and lineage
    (eq. 18); returns it."""
    keep = members[0]
    for c in range(n):
        if C.density[members[c]] * C.volume[members[c]] > C.density[keep] * C.volume[keep]:
            keep = members[c]
    for c in range(n):
        if members[c] != keep:
            merge_state(C, keep, members[c], run_time(False))
    return keep


@numba.njit(cache=True)
def merge(C, keep, gone, at_mother, cell):
    """Combine particle ``gone`` into ``keep`` (eq. 18), ``keep`` taking the place
    and piece of both."""
    m_keep = C.density[keep] * C.volume[keep]
    m_gone = C.density[gone] * C.volume[gone]
    w = m_gone / (m_keep + m_gone) if m_keep + m_gone > 0.0 else 0.5
    if not C.boxes:
        if not at_mother:
            C.x[keep] += (C.x[gone] - C.x[keep]) * w
            C.y[keep] += (C.y[gone] - C.y[keep]) * w
    elif joinable(C, keep, gone, cell):  # the union is their bounding box, in the cell
        join_boxes(C, keep, gone, cell)
    elif min(C.volume[keep], C.volume[gone]) <= EXACT * C.cell_volume_flat[cell]:
        if C.volume[gone] > C.volume[keep]:  # beside round-off, the larger piece holds both
            C.x[keep], C.y[keep] = C.x[gone], C.y[gone]
            C.extent_x[keep], C.extent_y[keep] = C.extent_x[gone], C.extent_y[gone]
            C.cut_s[keep], C.cut_t[keep], C.cut_d[keep] = (
                C.cut_s[gone],
                C.cut_t[gone],
                C.cut_d[gone],
            )
    else:  # a lossy join: one piece of their volume and centroid
        i, j = cell // C.nj, cell % C.nj
        k_low_x, k_high_x, k_low_y, k_high_y = sides(C, keep)
        g_low_x, g_high_x, g_low_y, g_high_y = sides(C, gone)
        low_x, high_x, low_y, high_y, a, b, c = fitted_piece(
            k_low_x, k_high_x, k_low_y, k_high_y, C.cut_s[keep], C.cut_t[keep], C.cut_d[keep],
            C.volume[keep], g_low_x, g_high_x, g_low_y, g_high_y, C.cut_s[gone], C.cut_t[gone],
            C.cut_d[gone], C.volume[gone], C.x_all[i], C.x_all[i + 1], C.y_all[j],
            C.y_all[j + 1], C.rz,
        )  # fmt: skip
        set_box(C, keep, low_x, high_x, low_y, high_y)
        C.cut_s[keep], C.cut_t[keep], C.cut_d[keep] = a, b, c
    merge_state(C, keep, gone, at_mother)


@numba.njit(cache=True)
def partner(C, p, start, stop, cell):
    """The particle of p's material in p's cell to take p: the nearest it is joinable
    with, else the nearest (-1 if none)."""
    best = -1
    best_d2 = 0.0
    best_joinable = False
    for q in range(start, stop):
        if q == p or C.cell_i[q] == REMOVED or C.material[q] != C.material[p]:
            continue
        d2 = (C.x[q] - C.x[p]) ** 2 + (C.y[q] - C.y[p]) ** 2
        fits = joinable(C, p, q, cell)
        if best < 0 or (fits and not best_joinable) or (fits == best_joinable and d2 < best_d2):
            best, best_d2, best_joinable = q, d2, fits
    return best


@numba.njit(cache=True)
def sorted_edges(C, edges, n, low, high):
    """Sort ``edges[:n]`` (cut to [low, high]), dropping near-duplicates; their count."""
    tolerance = BOX_FILL * C.cell_size
    for a in range(n):
        edges[a] = min(max(edges[a], low), high)
    edges[:n].sort()
    count = 1
    for a in range(1, n):
        if edges[a] > edges[count - 1] + tolerance:
            edges[count] = edges[a]
            count += 1
    return count


@numba.njit(cache=True)
def edge_range(C, edges, count, centre, extent):
    """The sub-rectangle index range [first, last) a box of this centre and extent
    spans between ``edges[:count + 1]`` (which hold its sides)."""
    tolerance = BOX_FILL * C.cell_size
    first = np.searchsorted(edges[: count + 1], centre - 0.5 * extent - tolerance)
    last = np.searchsorted(edges[: count + 1], centre + 0.5 * extent - tolerance)
    return first, last


@numba.njit(cache=True)
def rebuild_on_line(C, members, start, stop, cell, k):
    """Material k's pieces in the cell, some cut, that fill the cell's side of one line
    (``cell_side_line``: the pieces of one straight interface that the transport cut
    apart, a staircase no two of which make a box) become one particle, the cell cut
    by that line, of their combined state (eq. 18).  Returns whether they did."""
    n = run_time(0)
    cut = False
    for p in range(start, stop):
        if C.cell_i[p] != REMOVED and C.material[p] == k:
            if not holds_box(C, p):
                return False
            cut = cut or is_cut(C, p)
            members[n] = p
            n += 1
    if n < 2 or not cut:
        return False
    i, j = cell // C.nj, cell % C.nj
    fills, a, b, c = cell_side_line(
        members, n, C.x, C.y, C.extent_x, C.extent_y, C.cut_s, C.cut_t, C.cut_d, C.volume,
        C.x_all[i], C.x_all[i + 1], C.y_all[j], C.y_all[j + 1], C.cell_size, C.rz,
    )  # fmt: skip
    if not fills:
        return False
    keep = join_members(C, members, n)
    set_box(C, keep, C.x_all[i], C.x_all[i + 1], C.y_all[j], C.y_all[j + 1])
    C.cut_s[keep], C.cut_t[keep], C.cut_d[keep] = a, b, c
    return True


@numba.njit(cache=True)
def rebuild(C, members, edges_x, edges_y, covered, start, stop, cell, k):
    """Material k's pieces in the cell, three or more of which no two make a box (a
    staircase at a re-entrant corner of the material): where they do not overlap
    and their union is one box, or two that one straight cut parts (an L), they
    become one particle per box, of their combined state (eq. 18), the volume
    shared by the boxes' volumes."""
    n = run_time(0)
    for p in range(start, stop):
        if C.cell_i[p] != REMOVED and C.material[p] == k:
            if is_cut(C, p):
                return  # a piece of a slanted interface: not a staircase of boxes
            members[n] = p
            n += 1
    if n < 3:
        return
    i, j = cell // C.nj, cell % C.nj
    for a in range(n):
        edges_x[2 * a], edges_x[2 * a + 1], edges_y[2 * a], edges_y[2 * a + 1] = sides(
            C, members[a]
        )
    columns = sorted_edges(C, edges_x, 2 * n, C.x_all[i], C.x_all[i + 1]) - 1
    rows = sorted_edges(C, edges_y, 2 * n, C.y_all[j], C.y_all[j + 1]) - 1
    covered[:columns, :rows] = False
    for c in range(n):  # each piece covers its sub-rectangles; two covering one overlap
        p = members[c]
        a0, a1 = edge_range(C, edges_x, columns, C.x[p], C.extent_x[p])
        b0, b1 = edge_range(C, edges_y, rows, C.y[p], C.extent_y[p])
        for a in range(a0, a1):
            for b in range(b0, b1):
                if covered[a, b]:
                    return  # the pieces overlap (boxes bounding a curved material)
                covered[a, b] = True
    count, first, second = one_or_two_boxes(covered, columns, rows)
    if count == 0:
        return
    keep = join_members(C, members, n)
    other = members[0] if members[0] != keep else members[1]
    box_a = (edges_x[first[0]], edges_x[first[1]], edges_y[first[2]], edges_y[first[3]])
    set_box(C, keep, box_a[0], box_a[1], box_a[2], box_a[3])
    if count == 1:
        return
    box_b = (edges_x[second[0]], edges_x[second[1]], edges_y[second[2]], edges_y[second[3]])
    volume_a = box_volume(C, box_a[0], box_a[1], box_a[2], box_a[3])
    volume_b = box_volume(C, box_b[0], box_b[1], box_b[2], box_b[3])
    total = C.volume[keep]
    # ``other`` comes back as the second box's particle: the combined state, its
    # share of the volume, a daughter of the combined particle's lineage.
    C.cell_i[other] = C.cell_i[keep]
    C.density[other], C.energy[other] = C.density[keep], C.energy[keep]
    C.u[other], C.v[other] = C.u[keep], C.v[keep]
    C.x0[other], C.y0[other], C.peak_pressure[other] = C.x0[keep], C.y0[keep], C.peak_pressure[keep]
    C.mother[other] = C.mother[keep] if C.daughter[keep] else C.ident[keep]
    C.daughter[other] = True
    C.volume[keep] = total * volume_a / (volume_a + volume_b)
    C.volume[other] = total - C.volume[keep]
    set_box(C, other, box_b[0], box_b[1], box_b[2], box_b[3])


@numba.njit(cache=True)
def fit_material(C, members, start, stop, cell, k):
    """Material k's pieces in a cell it does not fill, where one of them does not
    hold its volume (its box bounds less or more of the material: eq. 12's scaling
    of a share, an rz stretch): they become one particle of their combined state
    (eq. 18), the cell cut by the moment-of-fluid line whose piece holds their
    volume and lies nearest their volume-weighted centroid (``fit_cut``; within
    ``NEAR_NORMAL`` of their cut pieces' volume-weighted normal where they have
    one).  Else the transport would take such a box for where the material is,
    and move the material through a face its interface is far from."""
    n = run_time(0)
    exact = True
    total, centroid_x, centroid_y = 0.0, 0.0, 0.0
    normal_x, normal_y = 0.0, 0.0
    for p in range(start, stop):
        if C.cell_i[p] != REMOVED and C.material[p] == k:
            low_x, high_x, low_y, high_y = sides(C, p)
            held = piece_measure(low_x, high_x, low_y, high_y, C.cut_s[p], C.cut_t[p],
                                 C.cut_d[p], C.rz)  # fmt: skip
            exact = exact and abs(C.volume[p] - held) <= EXACT * C.cell_volume_flat[cell]
            p_x, p_y = piece_centroid(low_x, high_x, low_y, high_y, C.cut_s[p], C.cut_t[p],
                                      C.cut_d[p])  # fmt: skip
            total += C.volume[p]
            centroid_x += C.volume[p] * p_x
            centroid_y += C.volume[p] * p_y
            if is_cut_piece(low_x, high_x, low_y, high_y, C.cut_s[p], C.cut_t[p]):
                m_x, m_y, _ = plane_line(low_x, high_x, low_y, high_y, C.cut_s[p], C.cut_t[p],
                                         C.cut_d[p])  # fmt: skip
                normal_x += C.volume[p] * m_x
                normal_y += C.volume[p] * m_y
            members[n] = p
            n += 1
    if exact or total <= 0.0:
        return
    keep = join_members(C, members, n)
    i, j = cell // C.nj, cell % C.nj
    low_x, high_x, low_y, high_y = C.x_all[i], C.x_all[i + 1], C.y_all[j], C.y_all[j + 1]
    set_box(C, keep, low_x, high_x, low_y, high_y)
    fill = total / box_volume(C, low_x, high_x, low_y, high_y)
    C.cut_s[keep], C.cut_t[keep], C.cut_d[keep] = 0.0, 0.0, 0.0
    if fill >= 1.0 - WHOLE:
        return
    centroid_s = (centroid_x / total - low_x) / (high_x - low_x)
    centroid_t = (centroid_y / total - low_y) / (high_y - low_y)
    if np.hypot(normal_x, normal_y) > 0.0:
        angle = np.arctan2(normal_y * (high_y - low_y), normal_x * (high_x - low_x))
        C.cut_s[keep], C.cut_t[keep], C.cut_d[keep] = fit_cut_near(
            fill, centroid_s, centroid_t, angle, NEAR_NORMAL, low_y, high_y - low_y, C.rz
        )
    else:
        C.cut_s[keep], C.cut_t[keep], C.cut_d[keep] = fit_cut(
            fill, centroid_s, centroid_t, low_y, high_y - low_y, C.rz
        )


@numba.njit(cache=True)
def equal_shares(offsets, runs):
    """The first cell of each of ``runs`` runs of cells holding equal shares of the
    particles (CSR ``offsets``), then the count of cells."""
    bounds = np.empty(runs + 1, dtype=np.int64)
    cell = 0
    for run in range(runs):
        while cell < offsets.size - 1 and offsets[cell] * runs < offsets[-1] * run:
            cell += 1
        bounds[run] = cell
    bounds[runs] = offsets.size - 1
    return bounds


@numba.njit(cache=True, parallel=True)
def combine_particles(
    boxes, rz, offsets, nj, x_all, y_all, cell_volume_flat, fraction_flat, cell_size,
    merge_distance, small_volume, max_per_cell, x, y, u, v, extent_x, extent_y, cut_s, cut_t,
    cut_d, material,
    cell_i, density, energy, volume, mother, daughter, ident, x0, y0, peak_pressure,
):  # fmt: skip
    """Apply the combination criteria in every cell (particles sorted by cell, CSR
    ``offsets`` over the flat index i*nj + j; ``fraction_flat[m, cell]`` the materials'
    fractions), then the count limit; combined-away particles get
    ``cell_i = REMOVED``.  The criteria's constants are per material.  With ``boxes``
    (sp) the rules for boxes hold and the one particle left of a material that fills its
    cell takes the cell's box; without (pic, whose particles are points), any two may
    join and the result sits at the mother's place or the mass-weighted one (eq. 17).

    Cells do not interact, so the threads combine runs of cells holding equal shares of
    the particles (``COMBINED_RUNS``), each as a serial pass would (`combine_cells`): the
    result does not depend on the thread count.
    """
    C = by_reference(
        Combination(
            boxes, rz, nj, x_all, y_all, cell_volume_flat, fraction_flat, cell_size, x, y, u,
            v, extent_x, extent_y, cut_s, cut_t, cut_d, material, cell_i, density, energy,
            volume, mother, daughter, ident, x0, y0, peak_pressure,
        )
    )  # fmt: skip
    bounds = equal_shares(offsets, COMBINED_RUNS)
    for run in numba.prange(COMBINED_RUNS):
        first, last = bounds[run], bounds[run + 1]
        combine_cells(C, offsets, merge_distance, small_volume, max_per_cell, first, last)


@numba.njit(cache=True)
def combine_cells(C, offsets, merge_distance, small_volume, max_per_cell, first, last):
    """`combine_particles` in the cells ``first .. last - 1``, which it alone reads and
    writes.  The steps are kernels of their own on the arrays' `Combination`, which they
    take `by_reference` (as this does from `combine_particles`): passed by value, a call
    flattens its ~30 arrays into ~200 arguments.
    """
    # the fields this reads itself, as locals (read through C, a store reloads them)
    boxes, nj, x_all, y_all, cell_size = C.boxes, C.nj, C.x_all, C.y_all, C.cell_size
    cell_volume_flat, fraction_flat = C.cell_volume_flat, C.fraction_flat
    x, y, cut_s, cut_t, cut_d, material = C.x, C.y, C.cut_s, C.cut_t, C.cut_d, C.material
    cell_i, volume, mother, daughter, ident = C.cell_i, C.volume, C.mother, C.daughter, C.ident

    most = 0  # scratch for one cell's pieces of a material (rebuild)
    for cell in range(first, last):
        most = max(most, offsets[cell + 1] - offsets[cell])
    members = np.empty(most, dtype=np.int64)
    edges_x = np.empty(2 * most, dtype=np.float64)
    edges_y = np.empty(2 * most, dtype=np.float64)
    covered = np.zeros((2 * most, 2 * most), dtype=np.bool_)

    for cell in range(first, last):
        start, stop = offsets[cell], offsets[cell + 1]
        if stop - start < 2:
            continue
        merged = True
        while merged:
            merged = False
            for p in range(start, stop):
                if cell_i[p] == REMOVED:
                    continue
                # One merge per particle p: keep takes gone.
                keep, gone, at_mother = run_time(-1), run_time(-1), run_time(False)
                small = volume[p] < small_volume[material[p]] * cell_volume_flat[cell]
                scrap = volume[p] < SCRAP * cell_volume_flat[cell]
                if mother[p] == CREATED or small:
                    q = partner(C, p, start, stop, cell)
                    if q >= 0 and (mother[p] == CREATED or scrap or joinable(C, p, q, cell)):
                        keep, gone = q, p
                if keep < 0:
                    for q in range(p + 1, stop):
                        if cell_i[q] == REMOVED or material[q] != material[p]:
                            continue
                        if not joinable(C, p, q, cell):
                            continue
                        q_of_p = daughter[q] and mother[q] == ident[p]
                        p_of_q = daughter[p] and mother[p] == ident[q]
                        sisters = daughter[p] and daughter[q] and mother[p] == mother[q]
                        close2 = (merge_distance[material[p]] * cell_size) ** 2
                        near = (x[q] - x[p]) ** 2 + (y[q] - y[p]) ** 2 < close2
                        if q_of_p:
                            keep, gone, at_mother = p, q, True
                        elif p_of_q:
                            keep, gone, at_mother = q, p, True
                        elif sisters or near:
                            keep, gone = p, q
                        else:
                            continue
                        break
                if keep >= 0:
                    merge(C, keep, gone, at_mother, cell)
                    merged = True
        if boxes:
            for k in range(max_per_cell.size):
                if fraction_flat[k, cell] < PURE and not rebuild_on_line(
                    C, members, start, stop, cell, k
                ):
                    rebuild(C, members, edges_x, edges_y, covered, start, stop, cell, k)

    # While a material has more than its max_per_cell particles in a cell, its
    # smallest particle there joins a neighbour (cells do not interact, so this can
    # follow the criteria in all cells).
    i, j = first // nj, first % nj  # of the cell, stepped along (a division per cell is slow)
    for cell in range(first, last):
        start, stop = offsets[cell], offsets[cell + 1]
        for k in range(max_per_cell.size):
            while True:
                count = 0
                smallest = run_time(-1)
                for p in range(start, stop):
                    if cell_i[p] != REMOVED and material[p] == k:
                        count += 1
                        if smallest < 0 or volume[p] < volume[smallest]:
                            smallest = p
                if count <= max_per_cell[k]:
                    break
                merge(C, partner(C, smallest, start, stop, cell), smallest, run_time(False), cell)
            if boxes and 0.0 < fraction_flat[k, cell] < PURE:
                fit_material(C, members, start, stop, cell, k)
            if boxes and count == 1 and fraction_flat[k, cell] >= PURE:
                # The one particle of a material that fills its cell: the cell's box.
                set_box(C, smallest, x_all[i], x_all[i + 1], y_all[j], y_all[j + 1])
                cut_s[smallest], cut_t[smallest], cut_d[smallest] = 0.0, 0.0, 0.0
        j += 1
        if j == nj:
            i, j = i + 1, 0
