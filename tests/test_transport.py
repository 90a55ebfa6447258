"""The transport kernels of sections 5-6 (spsim/particles/transport.py), each on hand-built
cells with answers worked out by hand from the paper's rules.

The grids are of unit cells, one ghost layer (g = 1): cell index 1 is [0, 1], index 2 is
[1, 2]; x-sweeps unless said otherwise.  A particle is a box (centre, widths) holding a
volume; ``part`` is the fraction of it beyond a face (section 5.1), S the donor's
crossing volume (eq. 11), dV / S the scale of eq. 12, and what stays is a daughter on
the donor's side (eq. 13).
"""

import numpy as np
import pytest

from spsim.particles.store import FIELDS, Particles
from spsim.particles.transport import (
    CREATED,
    REMOVED,
    Face,
    Free,
    Sweep,
    Tally,
    boxes_hold_volumes,
    create,
    cross,
    crossing_part,
    crossing_scale,
    crossing_volume,
    fill_by_shares,
    free_volumes,
    grid_faces,
    line_bands,
    make_up_from_nearest,
    move_whole,
    split_off,
    transport_faces,
)

G = 1
CAPACITY = 16


def particles(**fields):
    """A store's arrays of CAPACITY slots, the first ones set from lists of ``fields``
    (cell 1, 1, material 0, density 1 and idents 0, 1, ... unless given)."""
    count = len(fields["x"])
    fields = {"cell_i": [1] * count, "cell_j": [1] * count, "density": [1.0] * count} | fields
    fields.setdefault("ident", list(range(count)))
    fields.setdefault("mother", [-1] * count)
    arrays = {name: np.zeros(CAPACITY, dtype=dtype) for name, dtype in FIELDS.items()}
    for name, values in fields.items():
        arrays[name][:count] = values
    return Particles(**arrays)


def transport(s, faces, cells, p, moved, n, next_ident, bands=1):
    """``transport_faces`` in ``bands`` bands (`line_bands`), their room within the
    arrays."""
    first_lines, rooms = line_bands(s, faces, bands, s.fraction.shape[0])
    assert n + rooms.sum() <= CAPACITY
    return transport_faces(s, faces, cells, p, moved, n, next_ident, first_lines, rooms)


def sweep(nx=2, ny=1, di=1, split=True, rz=False, nmat=2, particles_of=None, **arrays):
    """A sweep over unit cells (nx x ny, one ghost layer); ``arrays`` override the zero
    fluxes, unit fractions of material 0 and unit states; ``particles_of`` offsets."""
    shape = (nx + 2 * G, ny + 2 * G)
    fraction = np.zeros((nmat, *shape))
    fraction[0] = 1.0
    fields = {
        "x_all": np.arange(-G, nx + G + 1, dtype=float),
        "y_all": np.arange(-G, ny + G + 1, dtype=float),
        "pre_vol": np.ones(shape),
        "volume_flux": np.zeros(shape),
        "fraction": fraction,
        "mat_density": np.ones((nmat, *shape)),
        "mat_energy": np.ones((nmat, *shape)),
        "carried": np.ones(nmat, dtype=np.bool_),
        "holds": np.ones((nmat, *shape), dtype=np.bool_),
        "offsets": np.zeros(shape[0] * shape[1] + 1, dtype=np.int64),
        "mat_volume_flux": np.zeros((nmat, *shape)),
        "particle_mass_flux": np.zeros((nmat, *shape)),
        "particle_energy_flux": np.zeros((nmat, *shape)),
        "particle_face": np.zeros((nmat, *shape), dtype=np.bool_),
        "first_ident": np.zeros(shape, dtype=np.int64),
    } | arrays
    if particles_of is not None:  # particles per cell, in flat order
        fields["offsets"][1:] = np.cumsum(np.ravel(particles_of))
    fields.setdefault("order", np.arange(fields["offsets"][-1]))  # the particles in order
    return Sweep(di, 1 - di, split, rz, nj=shape[1], **fields)


def face(i, j, at, sign, donor, acceptor, acceptor_inside=True):
    return Face(i, j, float(at), float(sign), *donor, *acceptor, acceptor_inside)


def tally(nmat=2):
    return Tally(np.zeros(nmat), np.zeros(nmat), np.zeros(nmat))


# The face x = 1 between cells (1, 1) and (2, 1), the flux leaving (1, 1).
RIGHT = face(2, 1, 1.0, 1.0, (1, 1), (2, 1))


# --- Section 5.1: the crossing part of one particle ---


@pytest.mark.parametrize(
    ("sign", "expected"),
    [(1.0, 0.3 / 0.8), (-1.0, 0.5 / 0.8)],  # box [0.5, 1.3]: 0.3 beyond x = 1, 0.5 before
)
def test_crossing_part_of_a_box(sign, expected):
    p = particles(x=[0.9], y=[0.5], extent_x=[0.8], extent_y=[1.0], volume=[0.8])
    assert crossing_part(p, 0, 1.0, sign, True, False, 1.0) == pytest.approx(expected, 1e-15)


def test_crossing_part_along_the_radius():
    """rz, a y-sweep: box r in [0.5, 1.3], face r = 1; volume per radian goes as r^2 / 2,
    so the part beyond is (1.3^2 - 1) / (1.3^2 - 0.5^2) = 0.69 / 1.44."""
    p = particles(x=[0.5], y=[0.9], extent_x=[1.0], extent_y=[0.8], volume=[0.72])
    part = crossing_part(p, 0, 1.0, 1.0, False, True, 1.0)
    assert part == pytest.approx(0.69 / 1.44, 1e-14)


def test_crossing_part_of_a_cut_box():
    """The unit box's triangle s + t <= 1 (area 1/2): left of x = 1/2 it holds
    integral_0^0.5 (1 - x) dx = 3/8, three quarters of it."""
    p = particles(
        x=[0.5], y=[0.5], extent_x=[1.0], extent_y=[1.0], cut_s=[1.0], cut_t=[1.0],
        cut_d=[1.0], volume=[0.5],
    )  # fmt: skip
    assert crossing_part(p, 0, 0.5, -1.0, True, False, 1.0) == pytest.approx(0.75, 1e-15)
    assert crossing_part(p, 0, 0.5, 1.0, True, False, 1.0) == pytest.approx(0.25, 1e-15)


def test_a_point_crosses_all_or_nothing():
    p = particles(x=[1.2, 0.8], y=[0.5, 0.5], volume=[0.3, 0.3])
    assert crossing_part(p, 0, 1.0, 1.0, True, False, 1.0) == 1.0
    assert crossing_part(p, 1, 1.0, 1.0, True, False, 1.0) == 0.0


def test_slivers_are_rounded_to_none_or_all():
    """A part (or a rest) under 1e-9 of the cell's volume would be a fragment of no use:
    box [0.5, 1 + 1e-11], 1e-11 of it beyond, crosses not at all; box [1 - 1e-11, 1.5]
    crosses whole; a particle under two slivers goes with its larger half."""
    p = particles(
        x=[0.75 + 0.5e-11, 1.25 - 0.5e-11, 1.0 + 0.25e-10], y=[0.5] * 3,
        extent_x=[0.5 + 1e-11, 0.5 + 1e-11, 1e-10], extent_y=[1.0] * 3,
        volume=[0.5, 0.5, 1e-10],
    )  # fmt: skip
    assert crossing_part(p, 0, 1.0, 1.0, True, False, 1.0) == 0.0
    assert crossing_part(p, 1, 1.0, 1.0, True, False, 1.0) == 1.0
    assert crossing_part(p, 2, 1.0, 1.0, True, False, 1.0) == 1.0  # 3/4 beyond


# --- Eq. 11: the crossing volume; eq. 12: its scale ---


def test_crossing_volume_sums_the_parts_of_the_unmoved():
    """S = 0.8 * 0.3 / 0.8 + 0.4 * 1 = 0.7 over material 0's unmoved particles; the moved
    one and material 1's are left out (all of material 1: 0.2 * 1; of any: 0.9)."""
    p = particles(
        x=[0.9, 1.1, 1.2, 1.2], y=[0.5] * 4, extent_x=[0.8, 0.2, 0.4, 0.4],
        extent_y=[1.0] * 4, volume=[0.8, 0.2, 0.4, 0.2], material=[0, 0, 0, 1],
    )  # fmt: skip
    moved = np.array([False, True, False, False] + [False] * (CAPACITY - 4))
    s = sweep()
    assert crossing_volume(p, moved, s, RIGHT, 0, np.arange(4)) == pytest.approx(0.7, 1e-15)
    assert crossing_volume(p, moved, s, RIGHT, 1, np.arange(4)) == pytest.approx(0.2, 1e-15)
    assert crossing_volume(p, moved, s, RIGHT, -1, np.arange(4)) == pytest.approx(0.9, 1e-15)


@pytest.mark.parametrize(
    ("flux", "crossing", "ratio"), [(0.3, 0.6, 0.5), (0.9, 0.6, 1.0), (0.3, 0.0, 1.0)]
)
def test_crossing_scale(flux, crossing, ratio):
    """dV / S where the crossing parts exceed the flux, else 1."""
    assert crossing_scale(flux, crossing) == ratio


# --- Section 5.2: daughters; eq. 12-13: a particle's crossing part moves ---


def test_a_daughter_remembers_the_original_mother():
    p = particles(x=[0.5, 0.5], y=[0.5, 0.5], volume=[0.5, 0.5], ident=[7, 9], mother=[-1, 3])
    p.daughter[1] = True
    n, next_ident = split_off(p, 0, 2, 20, 0.125, 1, 1)
    n, next_ident = split_off(p, 1, n, next_ident, 0.25, 2, 1)
    assert (n, next_ident) == (4, 22)
    assert p.volume[:4].tolist() == [0.375, 0.25, 0.125, 0.25]
    assert p.ident[2:4].tolist() == [20, 21] and p.mother[2:4].tolist() == [7, 3]
    assert p.daughter[2:4].all() and p.cell_i[2:4].tolist() == [1, 2]


def test_cross_scales_the_part_and_leaves_a_daughter():
    """Box [0.5, 1.3] of volume 0.8 (density 2, e 3), 3/8 beyond x = 1, scaled by 1/2:
    0.8 * 3/8 / 2 = 0.15 moves in the box [1, 1.3]; 0.65 stays as a daughter in the
    donor's slot, her box [0.5, 1]."""
    p = particles(x=[0.9], y=[0.5], extent_x=[0.8], extent_y=[1.0], volume=[0.8], ident=[5])
    p.density[0], p.energy[0] = 2.0, 3.0
    moved, t = np.zeros(CAPACITY, dtype=np.bool_), tally()
    n, next_ident = cross(p, moved, t, sweep(), RIGHT, 0, 3 / 8, 0.5, True, 1, 6)
    assert (n, next_ident) == (2, 7)
    assert p.volume[0] == pytest.approx(0.65, 1e-15) and p.volume[1] == pytest.approx(0.15, 1e-14)
    assert (p.x[0], p.extent_x[0], p.x[1], p.extent_x[1]) == pytest.approx((0.75, 0.5, 1.15, 0.3))
    assert (p.cell_i[0], p.cell_i[1]) == (1, 2)
    assert (p.ident[0], p.mother[0], p.daughter[0]) == (6, 5, True)  # the daughter stays
    assert (p.ident[1], p.daughter[1], moved[0], moved[1]) == (5, False, False, True)
    assert t.volume[0] == pytest.approx(0.15, 1e-14)
    assert t.mass[0] == pytest.approx(0.3, 1e-14) and t.energy[0] == pytest.approx(0.9, 1e-14)


def test_cross_out_of_the_grid_leaves_an_ordinary_particle():
    p = particles(x=[0.9], y=[0.5], extent_x=[0.8], extent_y=[1.0], volume=[0.8])
    moved = np.zeros(CAPACITY, dtype=np.bool_)
    cross(p, moved, tally(), sweep(), RIGHT, 0, 3 / 8, 1.0, False, 1, 1)  # 3/8 beyond
    assert p.volume[0] == pytest.approx(0.5, 1e-15) and p.cell_i[1] == REMOVED
    assert (p.mother[0], p.daughter[0]) == (-1, False)


# --- Section 5.1: volume still missing comes from the particles nearest the face ---


def test_the_nearest_particle_gives_the_missing_volume():
    """Boxes [0, 0.5] (A) and [0.5, 1] (B), 0.5 each.  Missing 0.2: B's slab [0.8, 1]
    splits off and moves onto the face, [1, 1.2].  Missing 0.7: B moves whole, onto
    [1, 1.5], then A's slab [0.3, 0.5] onto [1, 1.2]."""
    for missing, volumes, boxes in [
        (0.2, [0.5, 0.3, 0.2], [(0.25, 0.5), (0.65, 0.3), (1.1, 0.2)]),
        (0.7, [0.3, 0.5, 0.2], [(0.15, 0.3), (1.25, 0.5), (1.1, 0.2)]),
    ]:
        p = particles(x=[0.25, 0.75], y=[0.5] * 2, extent_x=[0.5] * 2, extent_y=[1.0] * 2,
                      volume=[0.5, 0.5])  # fmt: skip
        moved, t = np.zeros(CAPACITY, dtype=np.bool_), tally()
        s = sweep()
        left, n, _ = make_up_from_nearest(p, moved, t, s, RIGHT, missing, -1, np.arange(2), 2, 2)
        assert n == 3 and abs(left) < 1e-15
        assert p.volume[:3] == pytest.approx(volumes, abs=1e-15)
        assert p.x[:3] == pytest.approx([b[0] for b in boxes], abs=1e-15)
        assert p.extent_x[:3] == pytest.approx([b[1] for b in boxes], abs=1e-15)
        assert t.volume[0] == pytest.approx(missing, 1e-15)


# --- Section 6: the particle-free materials' part of the flux ---


def test_fill_by_shares_caps_at_what_a_material_holds():
    """0.6 shared equally is 0.3 each; material 0 holds 0.1, its excess 0.2 goes to 1."""
    share = np.array([0.5, 0.5])
    fill_by_shares(0.6, np.array([0.1, 1.0]), share)
    assert share == pytest.approx([0.1, 0.5], abs=1e-15)
    share = np.array([0.0, 0.0])  # no PLIC shares: in proportion to what they hold
    fill_by_shares(0.15, np.array([0.1, 0.2]), share)
    assert share == pytest.approx([0.05, 0.1], abs=1e-15)


def test_free_volumes_leave_out_what_left_by_the_low_face():
    """Donor (2, 1) of the face x = 2 holds 0.4 of particle-free material 1, and 0.1 left
    through its low face x = 1 in this sweep: 0.3 remains; its PLIC share is 0.25.
    Material 0 is held by particles: nothing."""
    s = sweep(nx=3)
    s.holds[1] = False
    s.fraction[:, 2, 1] = [0.6, 0.4]
    s.volume_flux[2, 1] = -0.1
    s.mat_volume_flux[1, 2, 1] = -0.1
    s.mat_volume_flux[:, 3, 1] = [0.35, 0.25]
    free = Free(np.zeros(2), np.zeros(2), np.zeros(2))
    free_volumes(s, face(3, 1, 2.0, 1.0, (2, 1), (3, 1)), free)
    assert free.volume == pytest.approx([0.0, 0.3], abs=1e-15)
    assert free.share.tolist() == [0.0, 0.25]


def test_boxes_hold_volumes_to_a_billionth():
    p = particles(x=[0.25, 0.75], y=[0.5] * 2, extent_x=[0.5] * 2, extent_y=[1.0] * 2,
                  volume=[0.5, 0.5 + 2e-9])  # fmt: skip
    moved = np.zeros(CAPACITY, dtype=np.bool_)
    assert boxes_hold_volumes(p, moved, np.arange(1), 1.0, False)
    assert not boxes_hold_volumes(p, moved, np.arange(2), 1.0, False)
    moved[1] = True
    assert boxes_hold_volumes(p, moved, np.arange(2), 1.0, False)


# --- Fig. 6b: a particle-free donor's carried material becomes a particle ---


@pytest.mark.parametrize(
    ("split", "box", "mother"), [(True, (1.125, 0.25), CREATED), (False, (1.125, 0.0), -1)]
)
def test_create_puts_the_slab_on_the_face(split, box, mother):
    """0.25 of material 1 (rho 2, e 3) into the unit cell [1, 2]: the slab [1, 1.25],
    marked CREATED for the combination to join; PIC: a point in the middle of that slab,
    where the matter went, a particle of its own."""
    p = particles(x=[0.5], y=[0.5], volume=[1.0])
    moved, t = np.zeros(CAPACITY, dtype=np.bool_), tally()
    n, next_ident = create(p, moved, t, sweep(split=split), RIGHT, 1, 0.25, 2.0, 3.0, 1, 4)
    assert (n, next_ident) == (2, 5) and moved[1]
    assert (p.x[1], p.extent_x[1]) == box
    assert (p.y[1], p.extent_y[1]) == ((0.5, 1.0) if split else (0.5, 0.0))
    assert (p.material[1], p.cell_i[1], p.mother[1], p.ident[1]) == (1, 2, mother, 4)
    assert (p.volume[1], t.mass[1], t.energy[1]) == (0.25, 0.5, 1.5)
    assert t.volume[1] == 0.0  # the caller tallies the volume it gives


# --- PIC: whole particles by their centres ---


def test_pic_moves_the_particles_whose_centres_cross():
    p = particles(x=[0.9, 1.1, 1.3], y=[0.5] * 3, volume=[0.2, 0.3, 0.1])
    moved, t = np.zeros(CAPACITY, dtype=np.bool_), tally()
    move_whole(p, moved, t, sweep(split=False), RIGHT, np.arange(3))
    assert p.cell_i[:3].tolist() == [1, 2, 2] and moved[:3].tolist() == [False, True, True]
    assert t.volume[0] == pytest.approx(0.4, 1e-15) and p.x[1] == 1.1  # positions stay


# --- A sweep: the fill order of section 6, and diagonal moves (section 5.2) ---


def two_materials_donor(flux):
    """Cell (1, 1) half material 0 (a particle, box [0, 0.5]) and half particle-free
    material 1, which PLIC places at the face x = 1 (its share: all the flux up to 0.5)."""
    s = sweep(nx=2, particles_of=[0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0])
    s.holds[1] = False
    s.fraction[:, 1, 1] = [0.5, 0.5]
    s.volume_flux[2, 1] = flux
    s.mat_volume_flux[:, 2, 1] = [max(flux - 0.5, 0.0), min(flux, 0.5)]
    p = particles(x=[0.25], y=[0.5], extent_x=[0.5], extent_y=[1.0], volume=[0.5])
    return s, p


@pytest.mark.parametrize(("flux", "given"), [(0.3, (0.0, 0.3)), (0.7, (0.2, 0.5))])
def test_particle_free_material_gives_before_the_particles_split(flux, given):
    """Section 6: no particle crosses (S = 0); the particle-free material gives its part,
    up to all it holds (0.5), and only then is the particle split (flux 0.7: 0.2 off
    the slab [0.3, 0.5], moved onto the face)."""
    s, p = two_materials_donor(flux)
    moved = np.zeros(CAPACITY, dtype=np.bool_)
    n, _ = transport(s, *grid_faces(G, 2, 1, 1), p, moved, 1, 1)
    assert s.mat_volume_flux[:, 2, 1] == pytest.approx(given, abs=1e-15)
    assert n == (1 if flux < 0.5 else 2)
    assert p.volume[0] == pytest.approx(0.5 - given[0], 1e-15)
    if n == 2:
        assert (p.x[1], p.extent_x[1], p.cell_i[1]) == (pytest.approx(1.1), pytest.approx(0.2), 2)
        assert s.particle_mass_flux[0, 2, 1] == pytest.approx(0.2, 1e-15)


@pytest.mark.parametrize(("donor", "at", "acceptor"), [(2, 2.0, REMOVED), (1, 1.0, 2)])
def test_a_particle_of_a_material_with_no_share_beyond_the_face_crosses(donor, at, acceptor):
    """A donor holding two particle materials: material 0's box fills the cell, material
    1 is a point particle of 1e-16 (a fragment's) beyond the face x = ``at``, and PLIC
    gives it no share of the flux 0.3.  It crosses whole, out of the grid through the
    outflow face x = 2 (its mass in the face's flux, which the grid's mass follows) or
    into cell 2 through x = 1, material 0 giving up its volume: the face passes 0.3.
    It stayed in its cell, the Lagrangian step taking it on out of the grid."""
    of = np.zeros((4, 3), dtype=np.int64)
    of[donor, 1] = 2
    s = sweep(nx=2, particles_of=of)
    s.fraction[:, donor, 1] = [1.0 - 1e-16, 1e-16]
    face_i = donor + 1
    s.volume_flux[face_i, 1] = 0.3
    s.mat_volume_flux[:, face_i, 1] = [0.3, 0.0]
    p = particles(
        x=[at - 0.5, at + 0.1], y=[0.5, 0.5], extent_x=[1.0, 0.0], extent_y=[1.0, 1.0],
        volume=[1.0 - 1e-16, 1e-16], density=[1.0, 3.0], material=[0, 1],
        cell_i=[donor, donor],
    )  # fmt: skip
    moved = np.zeros(CAPACITY, dtype=np.bool_)
    transport(s, *grid_faces(G, 2, 1, 1), p, moved, 2, 2)
    assert p.cell_i[1] == acceptor and p.volume[1] == 1e-16
    assert s.mat_volume_flux[1, face_i, 1] == 1e-16
    assert s.particle_mass_flux[1, face_i, 1] == 3e-16
    assert s.mat_volume_flux[:, face_i, 1].sum() == pytest.approx(0.3, abs=1e-16)  # 2 ulps


def test_the_room_a_sweep_reserves_bounds_what_its_faces_make():
    """`line_bands`' room: none for a face without a flux; for one with a flux its
    donor's particles and 2 per material.  Cell (2, 1) of three, one particle filling
    it, flows out through both its faces (0.3 each): each face splits a slab off it
    (section 5.1), two new particles from one, within the room of 2 x (1 + 2)."""
    s = sweep(nx=3, nmat=1, particles_of=[0, 0, 0] + [0, 0, 0] + [0, 1, 0] + [0] * 6)
    p = particles(x=[1.5], y=[0.5], extent_x=[1.0], extent_y=[1.0], volume=[1.0],
                  cell_i=[2])  # fmt: skip
    faces, cells = grid_faces(G, 3, 1, 1)
    assert line_bands(s, faces, 1, 1)[1].tolist() == [0]
    s.volume_flux[2, 1], s.volume_flux[3, 1] = -0.3, 0.3
    s.mat_volume_flux[0, 2, 1], s.mat_volume_flux[0, 3, 1] = -0.3, 0.3
    assert line_bands(s, faces, 1, 1)[1].tolist() == [6]
    moved = np.zeros(CAPACITY, dtype=np.bool_)
    n, _ = transport(s, faces, cells, p, moved, 1, 1)
    assert n == 3 and p.cell_i[:3].tolist() == [2, 1, 3]
    assert p.volume[:3] == pytest.approx([0.4, 0.3, 0.3], abs=1e-15)


def test_a_sweep_without_room_for_what_it_can_make_is_refused():
    """The bands write their new particles unchecked: arrays shorter than the room
    `line_bands` gives are an error before any is written, not a write beyond them."""
    s = sweep(nx=3, nmat=1, particles_of=[0, 0, 0] + [0, 0, 0] + [0, 1, 0] + [0] * 6)
    s.volume_flux[3, 1] = s.mat_volume_flux[0, 3, 1] = 0.3
    p = particles(x=[1.5], y=[0.5], extent_x=[1.0], extent_y=[1.0], volume=[1.0],
                  cell_i=[2])  # fmt: skip
    faces, cells = grid_faces(G, 3, 1, 1)
    first_lines, rooms = line_bands(s, faces, 1, 1)
    short = Particles(*(field[:3] for field in p))  # room for 2 after the one: needs 3
    with pytest.raises(ValueError, match="no room"):
        transport_faces(s, faces, cells, short, np.zeros(3, np.bool_), 1, 1, first_lines, rooms)
    assert p.volume[0] == 1.0


@pytest.mark.parametrize("bands", [1, 2, 3])
def test_a_diagonal_move_is_two_logical_moves(bands):
    """A particle whose box [1.1, 1.5]^2 lies beyond both faces of its logical cell (1, 1),
    with fluxes of 0.5 through x = 1 and y = 1: the x-sweep takes it to (2, 1), the
    y-sweep to (2, 2), its box where it is (section 5.2)."""
    p = particles(x=[1.3], y=[1.3], extent_x=[0.4], extent_y=[0.4], volume=[0.16])
    moved = np.zeros(CAPACITY, dtype=np.bool_)
    for di, flux_face, cell in [(1, (2, 1), (2, 1)), (0, (2, 2), (2, 2))]:
        of = np.zeros((4, 4), dtype=np.int64)
        of[p.cell_i[0], p.cell_j[0]] = 1
        s = sweep(nx=2, ny=2, di=di, nmat=1, particles_of=of)
        s.volume_flux[flux_face] = 0.16
        s.mat_volume_flux[0][flux_face] = 0.16
        n, _ = transport(s, *grid_faces(G, 2, 2, di), p, moved, 1, 1, bands)
        assert n == 1 and (p.cell_i[0], p.cell_j[0]) == cell
        assert s.mat_volume_flux[0][flux_face] == 0.16
    box = (p.x[0], p.y[0], p.extent_x[0], p.extent_y[0], p.volume[0])
    assert box == pytest.approx((1.3, 1.3, 0.4, 0.4, 0.16), abs=1e-15)


def test_bands_of_lines_give_the_serial_pass(monkeypatch):
    """The transport takes bands of a sweep's lines in parallel (one per thread): for
    every count of bands, every particle (by ident: only the slots of the new ones
    differ), face flux and face's first ident is the one band's, on the sweeps of test
    4's shell under sp (round interfaces, mixed cells, splits and new particles in both
    directions)."""
    import copy

    from simulate import CONFIGS, run

    import spsim.methods

    differences, sweeps = [], []

    def every_band_count(s, faces, cells, P, moved, n, next_ident, first_lines, rooms):
        results = []
        for count in (1, 2, 3, 7):
            args = copy.deepcopy((s, P, moved))
            bands = line_bands(s, faces, count, s.fraction.shape[0])
            assert bands[1].sum() == rooms.sum()  # the room does not depend on the bands
            n_new, ident = transport_faces(args[0], faces, cells, args[1], args[2], n,
                                           next_ident, *bands)  # fmt: skip
            results.append((n_new, ident, args[0], args[1]))
        one_band = results[0]
        for n_new, ident, s_b, P_b in results[1:]:
            by_ident = np.argsort(P_b.ident[:n_new])
            one_by_ident = np.argsort(one_band[3].ident[:n_new])
            particles_same = all(
                np.array_equal(a[:n_new][by_ident], b[:n_new][one_by_ident])
                for a, b in zip(P_b, one_band[3], strict=True)
            )
            sweep_same = all(
                np.array_equal(a, b)
                for a, b in zip(s_b, one_band[2], strict=True)
                if isinstance(a, np.ndarray)
            )
            same = (n_new, ident) == one_band[:2] and particles_same and sweep_same
            differences.append(not same)
        sweeps.append(one_band[0] - n)
        return transport_faces(s, faces, cells, P, moved, n, next_ident, first_lines, rooms)

    monkeypatch.setattr(spsim.methods, "transport_faces", every_band_count)
    run(CONFIGS / "paper/test4_converging_shell.toml",
        ["mesh.cells=[22,22]", "run.t_end=0.05", "run.method=sp"])  # fmt: skip
    assert len(sweeps) >= 10 and sum(sweeps) > 0  # sweeps that made particles
    assert not any(differences)


@pytest.mark.parametrize("method", ["sp", "pic"])
def test_the_transport_reads_the_particles_through_the_order(monkeypatch, method):
    """A sweep's transport finds each cell's particles through ``s.order`` wherever they
    lie (``ParticleStore.cell_order``: the store is not sorted before a sweep): with the
    particles scrambled and the order scrambled to match, every particle (by ident),
    face flux and face's first ident is the one of the store as it was, on the sweeps of
    test 4's shell."""
    import copy

    from simulate import CONFIGS, run

    import spsim.methods

    differences, sweeps = [], []
    rng = np.random.default_rng(4)

    def scrambled_too(s, faces, cells, P, moved, n, next_ident, first_lines, rooms):
        plain = copy.deepcopy((s, P))
        n_plain, ident_plain = transport_faces(
            plain[0], faces, cells, plain[1], moved.copy(), n, next_ident, first_lines, rooms
        )
        perm = rng.permutation(n)  # new position q holds particle perm[q]
        where = np.empty(n, dtype=np.int64)
        where[perm] = np.arange(n)
        P_s = copy.deepcopy(P)
        for field in P_s:
            field[:n] = field[perm]
        s_s = copy.deepcopy(s)._replace(order=where[s.order])
        n_s, ident_s = transport_faces(
            s_s, faces, cells, P_s, moved.copy(), n, next_ident, first_lines, rooms
        )
        by_ident, plain_by_ident = np.argsort(P_s.ident[:n_s]), np.argsort(plain[1].ident[:n_s])
        same = (n_s, ident_s) == (n_plain, ident_plain) and all(
            np.array_equal(a[:n_s][by_ident], b[:n_s][plain_by_ident])
            for a, b in zip(P_s, plain[1], strict=True)
        ) and all(
            np.array_equal(a, b)
            for name, a, b in zip(s._fields, s_s, plain[0], strict=True)
            if isinstance(a, np.ndarray) and name != "order"
        )  # fmt: skip
        differences.append(not same)
        sweeps.append(n_plain - n)
        return transport_faces(s, faces, cells, P, moved, n, next_ident, first_lines, rooms)

    monkeypatch.setattr(spsim.methods, "transport_faces", scrambled_too)
    run(CONFIGS / "paper/test4_converging_shell.toml",
        ["mesh.cells=[22,22]", "run.t_end=0.05", f"run.method={method}"])  # fmt: skip
    assert len(sweeps) >= 10 and (method == "pic" or sum(sweeps) > 0)
    assert not any(differences)
