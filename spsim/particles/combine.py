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
from spsim.particles.transport import CREATED, EXACT, REMOVED, WHOLE
from spsim.remap.interfaces import PURE
from spsim.setup import SUBSAMPLES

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


@numba.njit(cache=True)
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

    The steps are inner functions, which numba inlines: a call to a separate kernel
    increfs and decrefs every array it is given (~10 ns each), more than a merge's own
    work.
    """

    most = 0  # scratch for one cell's pieces of a material (rebuild)
    for cell in range(offsets.size - 1):
        most = max(most, offsets[cell + 1] - offsets[cell])
    members = np.empty(most, dtype=np.int64)
    edges_x = np.empty(2 * most, dtype=np.float64)
    edges_y = np.empty(2 * most, dtype=np.float64)
    covered = np.zeros((2 * most, 2 * most), dtype=np.bool_)

    def sides(p):
        """Particle p's box: low_x, high_x, low_y, high_y."""
        return (
            x[p] - 0.5 * extent_x[p], x[p] + 0.5 * extent_x[p],
            y[p] - 0.5 * extent_y[p], y[p] + 0.5 * extent_y[p],
        )  # fmt: skip

    def set_box(p, low_x, high_x, low_y, high_y):
        x[p], y[p] = 0.5 * (low_x + high_x), 0.5 * (low_y + high_y)
        extent_x[p], extent_y[p] = high_x - low_x, high_y - low_y

    def union_box(p, q):
        """The bounding box of particles p's and q's boxes: low_x, high_x, low_y, high_y."""
        p_low_x, p_high_x, p_low_y, p_high_y = sides(p)
        q_low_x, q_high_x, q_low_y, q_high_y = sides(q)
        return (
            min(p_low_x, q_low_x), max(p_high_x, q_high_x),
            min(p_low_y, q_low_y), max(p_high_y, q_high_y),
        )  # fmt: skip

    def box_volume(low_x, high_x, low_y, high_y):
        """A box's volume per radian in rz (y the radius), its area in planar."""
        return box_measure(low_x, high_x, low_y, high_y, rz)

    def is_cut(p):
        low_x, high_x, low_y, high_y = sides(p)
        return is_cut_piece(low_x, high_x, low_y, high_y, cut_s[p], cut_t[p])

    def holds_box(p):
        """Whether particle p holds its piece's volume (its piece is where its material
        is, not a curved piece the box and line approximate)."""
        low_x, high_x, low_y, high_y = sides(p)
        held = piece_measure(low_x, high_x, low_y, high_y, cut_s[p], cut_t[p], cut_d[p], rz)
        return volume[p] >= (1.0 - EXACT) * held

    def one_line(p, q):
        """Whether p's and q's pieces are their boxes cut by one line (or by none)."""
        if not is_cut(p) and not is_cut(q):
            return True
        if not is_cut(p):
            p, q = q, p
        p_low_x, p_high_x, p_low_y, p_high_y = sides(p)
        q_low_x, q_high_x, q_low_y, q_high_y = sides(q)
        return same_line(
            p_low_x, p_high_x, p_low_y, p_high_y, cut_s[p], cut_t[p], cut_d[p],
            q_low_x, q_high_x, q_low_y, q_high_y, cut_s[q], cut_t[q], cut_d[q], cell_size,
        )  # fmt: skip

    def joinable(p, q, cell):
        """Whether p and q together fill their bounding box, cut by one line (the pieces a
        split cut apart, back together), or their material its cell, or both are
        approximate (curved) pieces."""
        if not boxes or fraction_flat[material[p], cell] >= PURE:
            return True
        if not holds_box(p) and not holds_box(q):  # both approximate: nothing exact lost
            return True
        low_x, high_x, low_y, high_y = union_box(p, q)
        area = extent_x[p] * extent_y[p] + extent_x[q] * extent_y[q]
        if (high_x - low_x) * (high_y - low_y) > (1.0 + BOX_FILL) * area:
            return False
        return one_line(p, q)

    def join_boxes(keep, gone, cell):
        """``keep`` takes the union of the two pieces (``joinable``): the bounding box of
        their boxes within the cell, cut by their line (``joined_line``)."""
        i, j = cell // nj, cell % nj
        approximate = not holds_box(keep) and not holds_box(gone)
        pure = fraction_flat[material[keep], cell] >= PURE
        cut = is_cut(keep) or is_cut(gone)
        k_low_x, k_high_x, k_low_y, k_high_y = sides(keep)
        g_low_x, g_high_x, g_low_y, g_high_y = sides(gone)
        low_x = max(min(k_low_x, g_low_x), x_all[i])
        high_x = min(max(k_high_x, g_high_x), x_all[i + 1])
        low_y = max(min(k_low_y, g_low_y), y_all[j])
        high_y = min(max(k_high_y, g_high_y), y_all[j + 1])
        a, b, c = 0.0, 0.0, 0.0
        if cut and not pure:
            a, b, c = joined_line(
                k_low_x, k_high_x, k_low_y, k_high_y, cut_s[keep], cut_t[keep], cut_d[keep],
                volume[keep], g_low_x, g_high_x, g_low_y, g_high_y, cut_s[gone], cut_t[gone],
                cut_d[gone], volume[gone], low_x, high_x, low_y, high_y, approximate, rz,
            )  # fmt: skip
        set_box(keep, low_x, high_x, low_y, high_y)
        cut_s[keep], cut_t[keep], cut_d[keep] = a, b, c

    def merge_state(keep, gone, at_mother):
        """Combine particle ``gone``'s state, volume and lineage into ``keep`` (eq. 18)
        and remove ``gone``; their places are the caller's."""
        m_keep = density[keep] * volume[keep]
        m_gone = density[gone] * volume[gone]
        mass = m_keep + m_gone
        w = m_gone / mass if mass > 0.0 else 0.5
        u[keep] += (u[gone] - u[keep]) * w
        v[keep] += (v[gone] - v[keep]) * w
        energy[keep] = (energy[keep] * m_keep + energy[gone] * m_gone) / mass if mass > 0.0 else 0.0
        new_volume = volume[keep] + volume[gone]
        density[keep] = mass / new_volume if new_volume > 0.0 else density[keep]
        volume[keep] = new_volume
        peak_pressure[keep] = max(peak_pressure[keep], peak_pressure[gone])
        if not at_mother and m_gone > m_keep:
            ident[keep], mother[keep], daughter[keep] = ident[gone], mother[gone], daughter[gone]
            x0[keep], y0[keep] = x0[gone], y0[gone]
        if mother[keep] == CREATED:
            mother[keep] = -1
        cell_i[gone] = REMOVED

    def join_members(n):
        """The heaviest of ``members[:n]`` takes the others' state, volume and lineage
        (eq. 18); returns it."""
        keep = members[0]
        for c in range(n):
            if density[members[c]] * volume[members[c]] > density[keep] * volume[keep]:
                keep = members[c]
        for c in range(n):
            if members[c] != keep:
                merge_state(keep, members[c], False)
        return keep

    def merge(keep, gone, at_mother, cell):
        """Combine particle ``gone`` into ``keep`` (eq. 18), ``keep`` taking the place
        and piece of both."""
        m_keep = density[keep] * volume[keep]
        m_gone = density[gone] * volume[gone]
        w = m_gone / (m_keep + m_gone) if m_keep + m_gone > 0.0 else 0.5
        if not boxes:
            if not at_mother:
                x[keep] += (x[gone] - x[keep]) * w
                y[keep] += (y[gone] - y[keep]) * w
        elif joinable(keep, gone, cell):  # the union is their bounding box, in the cell
            join_boxes(keep, gone, cell)
        elif min(volume[keep], volume[gone]) <= EXACT * cell_volume_flat[cell]:
            if volume[gone] > volume[keep]:  # beside round-off, the larger piece holds both
                x[keep], y[keep] = x[gone], y[gone]
                extent_x[keep], extent_y[keep] = extent_x[gone], extent_y[gone]
                cut_s[keep], cut_t[keep], cut_d[keep] = cut_s[gone], cut_t[gone], cut_d[gone]
        else:  # a lossy join: one piece of their volume and centroid
            i, j = cell // nj, cell % nj
            k_low_x, k_high_x, k_low_y, k_high_y = sides(keep)
            g_low_x, g_high_x, g_low_y, g_high_y = sides(gone)
            low_x, high_x, low_y, high_y, a, b, c = fitted_piece(
                k_low_x, k_high_x, k_low_y, k_high_y, cut_s[keep], cut_t[keep], cut_d[keep],
                volume[keep], g_low_x, g_high_x, g_low_y, g_high_y, cut_s[gone], cut_t[gone],
                cut_d[gone], volume[gone], x_all[i], x_all[i + 1], y_all[j], y_all[j + 1], rz,
            )  # fmt: skip
            set_box(keep, low_x, high_x, low_y, high_y)
            cut_s[keep], cut_t[keep], cut_d[keep] = a, b, c
        merge_state(keep, gone, at_mother)

    def partner(p, start, stop, cell):
        """The particle of p's material in p's cell to take p: the nearest it is joinable
        with, else the nearest (-1 if none)."""
        best = -1
        best_d2 = 0.0
        best_joinable = False
        for q in range(start, stop):
            if q == p or cell_i[q] == REMOVED or material[q] != material[p]:
                continue
            d2 = (x[q] - x[p]) ** 2 + (y[q] - y[p]) ** 2
            fits = joinable(p, q, cell)
            if best < 0 or (fits and not best_joinable) or (fits == best_joinable and d2 < best_d2):
                best, best_d2, best_joinable = q, d2, fits
        return best

    def sorted_edges(edges, n, low, high):
        """Sort ``edges[:n]`` (cut to [low, high]), dropping near-duplicates; their count."""
        tolerance = BOX_FILL * cell_size
        for a in range(n):
            edges[a] = min(max(edges[a], low), high)
        edges[:n].sort()
        count = 1
        for a in range(1, n):
            if edges[a] > edges[count - 1] + tolerance:
                edges[count] = edges[a]
                count += 1
        return count

    def edge_range(edges, count, centre, extent):
        """The sub-rectangle index range [first, last) a box of this centre and extent
        spans between ``edges[:count + 1]`` (which hold its sides)."""
        tolerance = BOX_FILL * cell_size
        first = np.searchsorted(edges[: count + 1], centre - 0.5 * extent - tolerance)
        last = np.searchsorted(edges[: count + 1], centre + 0.5 * extent - tolerance)
        return first, last

    def rebuild_on_line(start, stop, cell, k):
        """Material k's pieces in the cell, some cut, that fill the cell's side of one line
        (``cell_side_line``: the pieces of one straight interface that the transport cut
        apart, a staircase no two of which make a box) become one particle, the cell cut
        by that line, of their combined state (eq. 18).  Returns whether they did."""
        n = 0
        cut = False
        for p in range(start, stop):
            if cell_i[p] != REMOVED and material[p] == k:
                if not holds_box(p):
                    return False
                cut = cut or is_cut(p)
                members[n] = p
                n += 1
        if n < 2 or not cut:
            return False
        i, j = cell // nj, cell % nj
        fills, a, b, c = cell_side_line(
            members, n, x, y, extent_x, extent_y, cut_s, cut_t, cut_d, volume, x_all[i],
            x_all[i + 1], y_all[j], y_all[j + 1], cell_size, rz,
        )  # fmt: skip
        if not fills:
            return False
        keep = join_members(n)
        set_box(keep, x_all[i], x_all[i + 1], y_all[j], y_all[j + 1])
        cut_s[keep], cut_t[keep], cut_d[keep] = a, b, c
        return True

    def rebuild(start, stop, cell, k):
        """Material k's pieces in the cell, three or more of which no two make a box (a
        staircase at a re-entrant corner of the material): where they do not overlap
        and their union is one box, or two that one straight cut parts (an L), they
        become one particle per box, of their combined state (eq. 18), the volume
        shared by the boxes' volumes."""
        n = 0
        for p in range(start, stop):
            if cell_i[p] != REMOVED and material[p] == k:
                if is_cut(p):
                    return  # a piece of a slanted interface: not a staircase of boxes
                members[n] = p
                n += 1
        if n < 3:
            return
        i, j = cell // nj, cell % nj
        for a in range(n):
            edges_x[2 * a], edges_x[2 * a + 1], edges_y[2 * a], edges_y[2 * a + 1] = sides(
                members[a]
            )
        columns = sorted_edges(edges_x, 2 * n, x_all[i], x_all[i + 1]) - 1
        rows = sorted_edges(edges_y, 2 * n, y_all[j], y_all[j + 1]) - 1
        covered[:columns, :rows] = False
        for c in range(n):  # each piece covers its sub-rectangles; two covering one overlap
            p = members[c]
            a0, a1 = edge_range(edges_x, columns, x[p], extent_x[p])
            b0, b1 = edge_range(edges_y, rows, y[p], extent_y[p])
            for a in range(a0, a1):
                for b in range(b0, b1):
                    if covered[a, b]:
                        return  # the pieces overlap (boxes bounding a curved material)
                    covered[a, b] = True
        count, first, second = one_or_two_boxes(covered, columns, rows)
        if count == 0:
            return
        keep = join_members(n)
        other = members[0] if members[0] != keep else members[1]
        box_a = (edges_x[first[0]], edges_x[first[1]], edges_y[first[2]], edges_y[first[3]])
        set_box(keep, box_a[0], box_a[1], box_a[2], box_a[3])
        if count == 1:
            return
        box_b = (edges_x[second[0]], edges_x[second[1]], edges_y[second[2]], edges_y[second[3]])
        volume_a = box_volume(box_a[0], box_a[1], box_a[2], box_a[3])
        volume_b = box_volume(box_b[0], box_b[1], box_b[2], box_b[3])
        total = volume[keep]
        # ``other`` comes back as the second box's particle: the combined state, its
        # share of the volume, a daughter of the combined particle's lineage.
        cell_i[other] = cell_i[keep]
        density[other], energy[other] = density[keep], energy[keep]
        u[other], v[other] = u[keep], v[keep]
        x0[other], y0[other], peak_pressure[other] = x0[keep], y0[keep], peak_pressure[keep]
        mother[other] = mother[keep] if daughter[keep] else ident[keep]
        daughter[other] = True
        volume[keep] = total * volume_a / (volume_a + volume_b)
        volume[other] = total - volume[keep]
        set_box(other, box_b[0], box_b[1], box_b[2], box_b[3])

    def fit_material(start, stop, cell, k):
        """Material k's pieces in a cell it does not fill, where one of them does not
        hold its volume (its box bounds less or more of the material: eq. 12's scaling
        of a share, an rz stretch): they become one particle of their combined state
        (eq. 18), the cell cut by the moment-of-fluid line whose piece holds their
        volume and lies nearest their volume-weighted centroid (``fit_cut``; within
        ``NEAR_NORMAL`` of their cut pieces' volume-weighted normal where they have
        one).  Else the transport would take such a box for where the material is,
        and move the material through a face its interface is far from."""
        n = 0
        exact = True
        total, centroid_x, centroid_y = 0.0, 0.0, 0.0
        normal_x, normal_y = 0.0, 0.0
        for p in range(start, stop):
            if cell_i[p] != REMOVED and material[p] == k:
                low_x, high_x, low_y, high_y = sides(p)
                held = piece_measure(low_x, high_x, low_y, high_y, cut_s[p], cut_t[p],
                                     cut_d[p], rz)  # fmt: skip
                exact = exact and abs(volume[p] - held) <= EXACT * cell_volume_flat[cell]
                p_x, p_y = piece_centroid(low_x, high_x, low_y, high_y, cut_s[p], cut_t[p],
                                          cut_d[p])  # fmt: skip
                total += volume[p]
                centroid_x += volume[p] * p_x
                centroid_y += volume[p] * p_y
                if is_cut_piece(low_x, high_x, low_y, high_y, cut_s[p], cut_t[p]):
                    m_x, m_y, _ = plane_line(low_x, high_x, low_y, high_y, cut_s[p], cut_t[p],
                                             cut_d[p])  # fmt: skip
                    normal_x += volume[p] * m_x
                    normal_y += volume[p] * m_y
                members[n] = p
                n += 1
        if exact or total <= 0.0:
            return
        keep = join_members(n)
        i, j = cell // nj, cell % nj
        low_x, high_x, low_y, high_y = x_all[i], x_all[i + 1], y_all[j], y_all[j + 1]
        set_box(keep, low_x, high_x, low_y, high_y)
        fill = total / box_volume(low_x, high_x, low_y, high_y)
        cut_s[keep], cut_t[keep], cut_d[keep] = 0.0, 0.0, 0.0
        if fill >= 1.0 - WHOLE:
            return
        centroid_s = (centroid_x / total - low_x) / (high_x - low_x)
        centroid_t = (centroid_y / total - low_y) / (high_y - low_y)
        if np.hypot(normal_x, normal_y) > 0.0:
            angle = np.arctan2(normal_y * (high_y - low_y), normal_x * (high_x - low_x))
            cut_s[keep], cut_t[keep], cut_d[keep] = fit_cut_near(
                fill, centroid_s, centroid_t, angle, NEAR_NORMAL, low_y, high_y - low_y, rz
            )
        else:
            cut_s[keep], cut_t[keep], cut_d[keep] = fit_cut(
                fill, centroid_s, centroid_t, low_y, high_y - low_y, rz
            )

    for cell in range(offsets.size - 1):
        start, stop = offsets[cell], offsets[cell + 1]
        if stop - start < 2:
            continue
        merged = True
        while merged:
            merged = False
            for p in range(start, stop):
                if cell_i[p] == REMOVED:
                    continue
                # One merge per particle p, at one call site (each call of an inner
                # function is a copy of it to compile): keep takes gone.
                keep, gone, at_mother = -1, -1, False
                small = volume[p] < small_volume[material[p]] * cell_volume_flat[cell]
                scrap = volume[p] < SCRAP * cell_volume_flat[cell]
                if mother[p] == CREATED or small:
                    q = partner(p, start, stop, cell)
                    if q >= 0 and (mother[p] == CREATED or scrap or joinable(p, q, cell)):
                        keep, gone = q, p
                if keep < 0:
                    for q in range(p + 1, stop):
                        if cell_i[q] == REMOVED or material[q] != material[p]:
                            continue
                        if not joinable(p, q, cell):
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
                    merge(keep, gone, at_mother, cell)
                    merged = True
        if boxes:
            for k in range(max_per_cell.size):
                if fraction_flat[k, cell] < PURE and not rebuild_on_line(start, stop, cell, k):
                    rebuild(start, stop, cell, k)

    # While a material has more than its max_per_cell particles in a cell, its
    # smallest particle there joins a neighbour (cells do not interact, so this can
    # follow the criteria in all cells).
    for cell in range(offsets.size - 1):
        start, stop = offsets[cell], offsets[cell + 1]
        for k in range(max_per_cell.size):
            while True:
                count = 0
                smallest = -1
                for p in range(start, stop):
                    if cell_i[p] != REMOVED and material[p] == k:
                        count += 1
                        if smallest < 0 or volume[p] < volume[smallest]:
                            smallest = p
                if count <= max_per_cell[k]:
                    break
                merge(partner(smallest, start, stop, cell), smallest, False, cell)
            if boxes and 0.0 < fraction_flat[k, cell] < PURE:
                fit_material(start, stop, cell, k)
            if boxes and count == 1 and fraction_flat[k, cell] >= PURE:
                # The one particle of a material that fills its cell: the cell's box.
                i, j = cell // nj, cell % nj
                set_box(smallest, x_all[i], x_all[i + 1], y_all[j], y_all[j + 1])
                cut_s[smallest], cut_t[smallest], cut_d[smallest] = 0.0, 0.0, 0.0
