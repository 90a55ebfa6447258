"""Particle combination (paper section 8): which particles merge, and what a merge keeps.

Particles are boxes: a combination by lineage or closeness must not lose where the
material is, so it joins two boxes only when they fill their bounding box, or when
the material fills its cell.
"""

import numpy as np
import pytest

from spsim.particles import ParticleStore
from spsim.particles.combine import combine_particles
from spsim.particles.pieces import piece_measure
from spsim.particles.store import REMOVED
from spsim.particles.transport import CREATED

NI, NJ = 3, 1  # three unit cells in a row: cell c is [c, c + 1] x [0, 1]
X_NODES, Y_NODES = np.arange(NI + 1.0), np.arange(NJ + 1.0)


def combine(store: ParticleStore, fraction, max_per_cell=16, small_volume=0.0, rz=False):
    """Run the kernel (one material, merge distance one cell); returns which particles
    it combined away."""
    offsets = store.sort_by_cell(NI, NJ)
    p = store
    combine_particles(
        True, rz, offsets, NJ, X_NODES, Y_NODES, np.ones(NI * NJ),
        np.array([fraction], dtype=float), 1.0, np.array([1.0]), np.array([small_volume]),
        np.array([max_per_cell]), p.x, p.y, p.u, p.v, p.extent_x, p.extent_y, p.cut_s, p.cut_t,
        p.cut_d, p.material,
        p.cell_i, p.density, p.energy, p.volume, p.mother, p.daughter, p.ident, p.x0, p.y0,
        p.peak_pressure,
    )  # fmt: skip
    return p.cell_i == REMOVED


def box(x_low, x_high, y_low, y_high) -> dict:
    """Store fields of a particle filling the box, volume its area."""
    return {
        "x": 0.5 * (x_low + x_high), "y": 0.5 * (y_low + y_high),
        "extent_x": x_high - x_low, "extent_y": y_high - y_low,
        "volume": (x_high - x_low) * (y_high - y_low),
    }  # fmt: skip


def append_boxes(store, cell, boxes, **fields):
    columns = {name: [b[name] for b in boxes] for name in boxes[0]}
    store.append(**columns, cell_i=cell, cell_j=0, **fields)


def test_pieces_that_fill_a_box_join_into_it_and_conserve() -> None:
    store = ParticleStore()
    # Cell 0 (material in its left 0.6): a mother (ident 0) and her daughter side by side.
    append_boxes(
        store, 0, [box(0.0, 0.4, 0.0, 1.0), box(0.4, 0.6, 0.0, 1.0)],
        density=[2.0, 4.0], energy=[1.0, 4.0], mother=[-1, 0], daughter=[False, True],
    )  # fmt: skip
    # Cell 1 (material in an L): two pieces whose union is no box stay apart, though
    # they are within a cell of each other.
    append_boxes(store, 1, [box(1.0, 2.0, 0.0, 0.5), box(1.0, 1.5, 0.5, 1.0)], density=1.0)
    # Cell 2: the same L where the material fills the cell joins.
    append_boxes(store, 2, [box(2.0, 3.0, 0.0, 0.5), box(2.0, 2.5, 0.5, 1.0)], density=1.0)
    cell = store.cell_i.copy()
    volume, mass = store.volume.copy(), store.mass
    energy = mass * store.energy

    removed = combine(store, fraction=[0.6, 0.75, 1.0])

    assert store.ident[removed].tolist() == [1, 5]
    for c in range(NI):  # eq. 18: volume, mass and energy kept per cell
        here, kept = cell == c, (cell == c) & ~removed
        np.testing.assert_allclose(store.volume[kept].sum(), volume[here].sum(), rtol=1e-15)
        np.testing.assert_allclose(store.mass[kept].sum(), mass[here].sum(), rtol=1e-15)
        np.testing.assert_allclose(
            (store.mass * store.energy)[kept].sum(), energy[here].sum(), rtol=1e-15
        )
    mother = store.ident == 0  # the union of the two pieces, with the mother's lineage
    np.testing.assert_allclose(
        [store.x[mother][0], store.extent_x[mother][0], store.extent_y[mother][0]],
        [0.3, 0.6, 1.0],
    )
    assert store.mother[mother][0] == -1 and not store.daughter[mother][0]
    np.testing.assert_allclose(store.energy[mother], (0.8 * 1.0 + 0.8 * 4.0) / 1.6)
    filled = store.ident == 4  # the last particle of a full cell takes the cell's box
    assert [store.x[filled][0], store.extent_x[filled][0], store.extent_y[filled][0]] == [
        2.5, 1.0, 1.0,
    ]  # fmt: skip


def test_small_and_new_particles_join_the_piece_they_complete() -> None:
    store = ParticleStore()
    # Cell 0: a small piece (ident 2) completes the box of particle 0, though particle 1
    # is nearer; it joins 0.  0 and 1 make no box together: they stay apart.
    append_boxes(
        store, 0,
        [box(0.0, 0.5, 0.0, 0.5), box(0.6, 0.9, 0.1, 0.4), box(0.5, 0.6, 0.0, 0.5)],
        density=1.0,
    )  # fmt: skip
    # Cell 1: a particle made from an inflow (CREATED) joins its neighbour even where
    # their union is no box: into one piece that holds both, their bounding box cut by
    # the moment-of-fluid line of their volume and centroid.
    append_boxes(
        store, 1, [box(1.0, 1.5, 0.0, 0.5), box(1.6, 1.7, 0.6, 0.7)], density=1.0,
        mother=[-1, CREATED],
    )  # fmt: skip
    # Cell 2: a round-off scrap whose box (the cell) is far bigger than its volume
    # joins the material's piece, which keeps its own box: the larger by volume.
    append_boxes(store, 2, [box(2.8, 3.0, 0.0, 0.5)], density=1.0)
    scrap = {"x": 2.25, "y": 0.5, "extent_x": 0.5, "extent_y": 1.0, "volume": 1e-12}
    append_boxes(store, 2, [scrap], density=1.0)
    removed = combine(store, fraction=[0.39, 0.26, 0.1], small_volume=0.06)
    assert store.ident[removed].tolist() == [2, 4, 6]
    kept = store.ident == 5
    np.testing.assert_allclose([store.x[kept][0], store.extent_x[kept][0]], [2.9, 0.2])
    joined = store.ident == 0
    np.testing.assert_allclose(
        [store.x[joined][0], store.extent_x[joined][0], store.volume[joined][0]],
        [0.3, 0.6, 0.3],
    )
    # Their centroid, (0.25 (1.25, 0.25) + 0.01 (1.65, 0.65)) / 0.26, lies on the
    # bounding box's diagonal: the line's normal is the diagonal's, s + t <= c in the box's
    # unit coordinates with the area 1 - (2 - c)^2 / 2 = 0.26 / 0.49.
    took = store.ident == 3
    np.testing.assert_allclose(
        [store.x[took][0], store.extent_x[took][0], store.y[took][0], store.extent_y[took][0],
         store.volume[took][0]], [1.35, 0.7, 0.35, 0.7, 0.26],
    )  # fmt: skip
    level = (2.0 - np.sqrt(2.0 * (1.0 - 0.26 / 0.49))) / np.sqrt(2.0)
    np.testing.assert_allclose(
        [store.cut_s[took][0], store.cut_t[took][0], store.cut_d[took][0]],
        [np.sqrt(0.5), np.sqrt(0.5), level], rtol=1e-8,
    )  # fmt: skip
    assert store.mother[~removed].tolist() == [-1, -1, -1, -1]  # CREATED is cleared


def test_count_limit_in_every_cell() -> None:
    """The count limit applies to each cell, whatever the cells before it held (six
    pieces apart, each holding its volume, their box's)."""
    store = ParticleStore()
    for c in range(NI):
        x = c + 0.05 + 0.9 * np.linspace(0.0, 1.0, 6)
        extent_y = 0.01 * (1.0 + np.arange(6))
        store.append(
            x=x, y=0.5, extent_x=0.01, extent_y=extent_y, cell_i=c, cell_j=0,
            volume=0.01 * extent_y, density=1.0,
        )  # fmt: skip
    removed = combine(store, fraction=[0.5, 0.5, 0.5], max_per_cell=2)
    assert np.bincount(store.cell_i[~removed], minlength=NI).tolist() == [2, 2, 2]


@pytest.mark.parametrize("rz", [False, True])
def test_a_staircase_of_pieces_is_rebuilt_as_the_boxes_of_its_union(rz) -> None:
    """Cell 0 holds the L [0, 1]^2 minus [0.35, 1]^2 in six pieces, cut so that no two
    make a box and no straight line parts them into two groups that each do (a
    re-entrant corner after diagonal transport, test 1): they become two particles,
    the L's two boxes, holding the pieces' volume, mass and energy (eq. 18), shared by
    the boxes' volumes (in rz, y the radius: width * (y_high^2 - y_low^2) / 2)."""
    store = ParticleStore()
    pieces = [
        box(0.0, 0.1, 0.0, 0.2), box(0.0, 0.2, 0.2, 1.0), box(0.1, 1.0, 0.0, 0.1),
        box(0.1, 0.2, 0.1, 0.2), box(0.2, 0.35, 0.1, 1.0), box(0.35, 1.0, 0.1, 0.35),
    ]  # fmt: skip
    append_boxes(store, 0, pieces, density=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
                 energy=[1.0, 0.0, 2.0, 0.0, 3.0, 1.0])  # fmt: skip
    if rz:  # each piece holds its volume, its box's integral of r dA
        low, high = store.y - 0.5 * store.extent_y, store.y + 0.5 * store.extent_y
        store.volume[:] = store.extent_x * (high**2 - low**2) / 2.0
    volume, mass = store.volume.sum(), store.mass.sum()
    energy = (store.mass * store.energy).sum()

    removed = combine(store, fraction=[0.5775, 0.6, 0.0], rz=rz)

    kept = ~removed & (store.cell_i == 0)
    assert np.count_nonzero(kept) == 2
    boxes = sorted(
        (store.x[p] - 0.5 * store.extent_x[p], store.x[p] + 0.5 * store.extent_x[p],
         store.y[p] - 0.5 * store.extent_y[p], store.y[p] + 0.5 * store.extent_y[p])
        for p in np.flatnonzero(kept)
    )  # fmt: skip
    np.testing.assert_allclose(boxes, [(0.0, 0.35, 0.0, 1.0), (0.35, 1.0, 0.0, 0.35)], atol=1e-15)
    sizes = np.array([(b[1] - b[0]) * ((b[3] ** 2 - b[2] ** 2) / 2 if rz else b[3] - b[2])
                      for b in boxes])  # fmt: skip
    order = np.argsort(store.x[kept] - 0.5 * store.extent_x[kept])
    np.testing.assert_allclose(store.volume[kept][order], sizes * volume / sizes.sum(), rtol=1e-14)
    np.testing.assert_allclose(store.mass[kept].sum(), mass, rtol=1e-14)
    np.testing.assert_allclose((store.mass * store.energy)[kept].sum(), energy, rtol=1e-14)
    np.testing.assert_allclose(store.density[kept], mass / volume, rtol=1e-14)


def test_boxes_bounding_a_curved_piece_join_on_closeness() -> None:
    """A box that holds less than its area bounds a curved piece (a cut cell of a
    circle, test 4): its geometry is approximate already, so two such particles join
    on the paper's closeness criterion though their union is no box, and become the
    cell cut by the moment-of-fluid line that holds their volume (the transport takes
    a piece for where its material is).  Exact boxes in the same places (cell 1) stay
    apart."""
    store = ParticleStore()
    append_boxes(store, 0, [box(0.0, 0.5, 0.0, 0.5), box(0.6, 0.9, 0.1, 0.4)], density=1.0)
    store.volume[:2] *= 0.8  # curved pieces: 80 % of their boxes
    append_boxes(store, 1, [box(1.0, 1.5, 0.0, 0.5), box(1.6, 1.9, 0.1, 0.4)], density=1.0)
    removed = combine(store, fraction=[0.28, 0.34, 0.0])
    assert removed.tolist() == [False, True, False, False]
    np.testing.assert_allclose(store.volume[0], 0.8 * (0.25 + 0.09))
    np.testing.assert_allclose([store.x[0], store.y[0], store.extent_x[0], store.extent_y[0]],
                               [0.5, 0.5, 1.0, 1.0])  # fmt: skip
    held = piece_measure(0.0, 1.0, 0.0, 1.0, store.cut_s[0], store.cut_t[0], store.cut_d[0], False)
    np.testing.assert_allclose(held, store.volume[0], rtol=1e-12)
    # their volume-weighted centroid (0.2 (0.25, 0.25) + 0.072 (0.75, 0.25)) / 0.272 is
    # low and left of the cell's centre: the piece is on that side of its line
    assert store.cut_s[0] > 0.0 and store.cut_t[0] > 0.0


def cut_box(x_low, x_high, y_low, y_high, n_x, n_y, level) -> dict:
    """Store fields of a particle holding the box cut by the line n . q <= level (n a unit
    normal), its volume the piece's area (``spsim.particles.pieces``)."""
    from spsim.particles.pieces import piece_measure

    width, height = x_high - x_low, y_high - y_low
    a, b, c = n_x * width, n_y * height, level - n_x * x_low - n_y * y_low
    fields = box(x_low, x_high, y_low, y_high)
    fields.update(cut_s=a, cut_t=b, cut_d=c)
    fields["volume"] = piece_measure(x_low, x_high, y_low, y_high, a, b, c, False)
    return fields


SLANT = (np.sin(0.4), np.cos(0.4))  # a unit normal 23 degrees off the y axis


def plane_line_of(store, p):
    from spsim.particles.combine import plane_line

    return plane_line(
        store.x[p] - 0.5 * store.extent_x[p], store.x[p] + 0.5 * store.extent_x[p],
        store.y[p] - 0.5 * store.extent_y[p], store.y[p] + 0.5 * store.extent_y[p],
        store.cut_s[p], store.cut_t[p], store.cut_d[p],
    )  # fmt: skip


def test_pieces_of_one_slanted_line_join_with_it() -> None:
    """Cell 0: a cut piece and her daughter, split at x = 0.4, join into the box of both,
    cut by the same line, holding their volume.  Cell 1: two pieces of different
    lines (a corner of the material) that make a box stay apart."""
    store = ParticleStore()
    level = 0.5 * SLANT[0] + 0.6 * SLANT[1]  # through (0.5, 0.6)
    append_boxes(
        store, 0, [cut_box(0.0, 0.4, 0.0, 1.0, *SLANT, level),
                   cut_box(0.4, 1.0, 0.0, 1.0, *SLANT, level)],
        density=1.0, mother=[-1, 0], daughter=[False, True],
    )  # fmt: skip
    other = (SLANT[1], SLANT[0])
    append_boxes(
        store, 1, [cut_box(1.0, 1.5, 0.0, 1.0, *SLANT, level + SLANT[0]),
                   cut_box(1.5, 2.0, 0.0, 1.0, *other, 1.5 * other[0] + 0.6 * other[1])],
        density=1.0,
    )  # fmt: skip
    volume = store.volume.copy()
    removed = combine(store, fraction=[volume[:2].sum(), volume[2:].sum(), 0.0])
    assert removed.tolist() == [False, True, False, False]
    np.testing.assert_allclose(store.volume[0], volume[:2].sum(), rtol=1e-15)
    np.testing.assert_allclose([store.x[0], store.extent_x[0]], [0.5, 1.0])
    np.testing.assert_allclose(plane_line_of(store, 0), (*SLANT, level), atol=1e-14)


def test_a_staircase_along_one_line_becomes_the_cell_cut_by_it() -> None:
    """Cell 0 holds the part of the cell under a slanted line in four pieces of a
    staircase (no two make a box; a straight interface after diagonal transport): they
    become one particle, the cell cut by that line, with their volume, mass and
    energy (eq. 18)."""
    store = ParticleStore()
    level = 0.5 * SLANT[0] + 0.55 * SLANT[1]
    pieces = [
        cut_box(0.0, 0.3, 0.0, 0.7, *SLANT, level), cut_box(0.0, 0.6, 0.7, 1.0, *SLANT, level),
        cut_box(0.3, 1.0, 0.0, 0.4, *SLANT, level), cut_box(0.3, 1.0, 0.4, 0.7, *SLANT, level),
    ]  # fmt: skip
    pieces.append(cut_box(0.6, 1.0, 0.7, 1.0, *SLANT, level))  # the line misses it: empty
    pieces = [p for p in pieces if p["volume"] > 0.0]
    append_boxes(store, 0, pieces, density=[1.0, 2.0, 3.0, 4.0][: len(pieces)], energy=1.0)
    volume, mass = store.volume.sum(), store.mass.sum()
    removed = combine(store, fraction=[volume, 0.0, 0.0])
    kept = np.flatnonzero(~removed)
    assert kept.size == 1
    p = kept[0]
    np.testing.assert_allclose([store.x[p], store.y[p], store.extent_x[p]], [0.5, 0.5, 1.0])
    np.testing.assert_allclose(store.volume[p], volume, rtol=1e-15)
    np.testing.assert_allclose(store.mass[p], mass, rtol=1e-15)
    np.testing.assert_allclose(plane_line_of(store, p), (*SLANT, level), atol=1e-12)
