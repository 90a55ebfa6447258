"""Particle transport through the faces of one directional sweep: the
monotonic split-particle algorithm (paper sections 5, 6) and, with splitting
off, the classical PIC transport it is compared with.

A particle is a box: its position (x, y) is the box's centre and
(``extent_x``, ``extent_y``) its widths, the part of its cell its material
occupies, cut where its material's interface crosses it by one straight line
(``cut_s``, ``cut_t``, ``cut_d``: ``spsim.particles.pieces``).  The part of a
particle's piece beyond a face of its logical cell, on the side the face's
flux leaves through, is its *crossing* part (by volume: along the radius of
rz); a box of no width is the paper's point particle, all or nothing
crosses.  Cutting a piece at a face gives both parts its line.  A particle
that crosses changes logical cell, its true position stays (section 5.2).

Per face, in a donor whose particles are of one material (with any
particle-free ones beside them, section 6), with the grid's volume flux dV and
the crossing volume S of the donor's particles (eq. 11):

* S >= dV: every crossing part splits off and moves, scaled by dV / S
  (eq. 12); the rest of each particle stays, a daughter on the donor's side of
  the face (eq. 13);
* S < dV: the crossing parts move whole; the particle-free materials give the
  rest, shared among them as the standard (PLIC) scheme shares the face, each
  up to what it holds (section 6); what is still missing is split off the
  particles nearest the face, their pieces moved onto it (section 5.1).

Where the donor's particles hold exactly their boxes' volumes, the boxes are
where the material is and the particle-free materials are the rest of the
cell.  Where they do not (a box bounding a curved piece of material, pieces
of unequal compression joined), the particle-free materials give at most
their PLIC shares before the particles make up the rest, and more only if the
particles run out: else a particle-free material at the far side of the cell
(vacuum behind a curved shell) would leak through.

The boxes say where the material is, so the order in which section 5.1 takes
a mixed donor's materials when its acceptor is pure follows from them.  A
donor holding several particle materials gives each material's PLIC share,
each particle material through its particles (crossing parts first, then its
particles nearest the face): their boxes are independent approximations and
may overlap.  PIC moves a particle whole when its centre crosses, and the
particle-free materials give their PLIC parts.  A particle leaving the grid,
or entering a cell that holds its material without particles (section 7, fig.
6a), is removed (its mass and energy join the cell's grid state); a carried
material entering from a donor that holds it without particles (an inflow, or
a cell outside the near-interface band) becomes a new particle, the slab of
its volume on the face (fig. 6b), that the combination step merges.
Daughters carry the ident of the original mother (section 5.2).

Each rule is a kernel of its own, over the store's arrays (``Particles``), the sweep's
grid state (``Sweep``) and the face (``Face``): `crossing_part` (section 5.1),
`crossing_volume` (eq. 11), `crossing_scale` (eq. 12), `cross` (eqs. 12, 13),
`make_up_from_nearest` (section 5.1), `free_volumes`, `fill_by_shares` and
`free_materials_give` (section 6), `create` (fig. 6b), `move_whole` (PIC);
`through_face` takes them in section 6's order for one face, `transport_faces` for
every face of a sweep.  Each is compiled once and called (LLVM inlines the small ones):
`transport_faces` passes the store's, the sweep's and the face's sums' tuples on
`by_reference`, as their addresses.  Passed by value, a call flattens their some forty
arrays into ~300 arguments, and the transport took 20-30 ms a cycle at 128^2
(scripts/bench.py); with every kernel on the path of every face and particle inlined
into `transport_faces` it took 3.1-3.3 ms of CPU, and its cold compile 73 s; by
reference 2.8-2.9 ms, and 12 s.
"""

from typing import NamedTuple

import numba
import numpy as np

from spsim.particles.pieces import piece_measure, slab_line, slab_measure, slab_width
from spsim.particles.store import REMOVED
from spsim.tuples import borrowed, by_reference, run_time

# Parts of the donor cell's volume: a particle holds its box's volume to EXACT; a crossing
# part or the rest of a particle under SLIVER is none or all of it; a missing volume under
# ROUND_OFF is round-off, not split off a particle (it would be a fragment of no use); a
# piece that fills its box to WHOLE of it is the whole box (its line is dropped).
EXACT = 1e-9
WHOLE = 1e-12
SLIVER = 1e-9
ROUND_OFF = 1e-13
# `line_bands`: the transport's work for a face with a flux and for each particle of its
# donor, against a face without one.
FLUX_FACE_WORK = 24
PARTICLE_WORK = 5
CREATED = -2  # ``mother`` of a particle made from a particle-free donor's flux


@numba.njit(cache=True)
def slab_volume(low, high, radial):
    """Volume per unit transverse size of the slab [low, high] along a sweep: its width,
    or along the radius of rz, (high^2 - low^2) / 2 over r >= 0."""
    if high <= low:
        return 0.0
    if not radial:
        return high - low
    low = max(low, 0.0)
    high = max(high, 0.0)
    return 0.5 * (high * high - low * low)


class Sweep(NamedTuple):
    """What the transport of one sweep reads, and (the last five) the face fluxes and
    idents it writes; see `transport_faces`.  Arrays are over the mesh's index space, the
    material ones with a leading material axis."""

    di: int  # the sweep's direction (1, 0) or (0, 1)
    dj: int
    split: bool  # split particles (sp) or move them whole (pic)
    rz: bool  # y is the radius
    x_all: np.ndarray  # node coordinates
    y_all: np.ndarray
    pre_vol: np.ndarray  # the cells' volumes before the sweep
    volume_flux: np.ndarray  # the grid's volume flux of each face
    fraction: np.ndarray
    mat_density: np.ndarray
    mat_energy: np.ndarray
    carried: np.ndarray  # per material: has particles
    holds: np.ndarray  # per material and cell: represented by particles there
    offsets: np.ndarray  # CSR of the particles over the flat cell index i * nj + j
    order: np.ndarray  # cell c's particles: order[offsets[c] : offsets[c + 1]], by ident
    nj: int
    mat_volume_flux: np.ndarray
    particle_mass_flux: np.ndarray
    particle_energy_flux: np.ndarray
    particle_face: np.ndarray
    first_ident: np.ndarray  # per face, the next ident at its start


class Face(NamedTuple):
    """Face (i, j) of a sweep, at coordinate ``at``, its flux leaving donor (d_i, d_j) for
    acceptor (a_i, a_j), towards ``sign`` along the sweep."""

    i: int
    j: int
    at: float
    sign: float
    d_i: int
    d_j: int
    a_i: int
    a_j: int
    acceptor_inside: bool


class Tally(NamedTuple):
    """A face's volume, mass and energy fluxes per material, without the sweep's sign."""

    volume: np.ndarray
    mass: np.ndarray
    energy: np.ndarray


class Free(NamedTuple):
    """Per material, the donor's particle-free volume, what it gives, and a bound on it."""

    volume: np.ndarray
    share: np.ndarray
    limit: np.ndarray


@numba.njit(cache=True)
def box(P, p, along_x):
    """Particle p's box along the sweep: (low, high)."""
    if along_x:
        return P.x[p] - 0.5 * P.extent_x[p], P.x[p] + 0.5 * P.extent_x[p]
    return P.y[p] - 0.5 * P.extent_y[p], P.y[p] + 0.5 * P.extent_y[p]


@numba.njit(cache=True)
def set_box(P, p, along_x, low, high):
    """Particle p's box along the sweep becomes [low, high]."""
    if along_x:
        P.x[p], P.extent_x[p] = 0.5 * (low + high), high - low
    else:
        P.y[p], P.extent_y[p] = 0.5 * (low + high), high - low


@numba.njit(cache=True)
def is_cut(P, p):
    """Whether a line cuts particle p's box."""
    return P.cut_s[p] != 0.0 or P.cut_t[p] != 0.0 or P.cut_d[p] != 0.0


@numba.njit(cache=True)
def cut_box(P, p, along_x, low, high):
    """Particle p's box cut to [low, high] along the sweep, its line with it; a piece that
    fills its new box (to ``WHOLE``) becomes that box, and one of no width a point."""
    if is_cut(P, p):
        box_low, box_high = box(P, p, along_x)
        if high > low and box_high > box_low:
            P.cut_s[p], P.cut_t[p], P.cut_d[p] = slab_line(
                box_low, box_high, P.cut_s[p], P.cut_t[p], P.cut_d[p], low, high, along_x, WHOLE
            )
        else:  # a box of no width: a point, which has no line
            P.cut_s[p], P.cut_t[p], P.cut_d[p] = 0.0, 0.0, 0.0
    set_box(P, p, along_x, low, high)


@numba.njit(cache=True)
def piece_between(P, p, low, high, along_x, rz):
    """The volume of particle p's piece in the range [low, high] of its box along the
    sweep (``spsim.particles.pieces``)."""
    return slab_measure(
        P.x[p] - 0.5 * P.extent_x[p], P.x[p] + 0.5 * P.extent_x[p],
        P.y[p] - 0.5 * P.extent_y[p], P.y[p] + 0.5 * P.extent_y[p],
        P.cut_s[p], P.cut_t[p], P.cut_d[p], low, high, along_x, rz,
    )  # fmt: skip


@numba.njit(cache=True)
def crossing_part(P, p, face, sign, along_x, rz, cell_volume):
    """The fraction of particle p's volume beyond the face at ``face``, on the side
    ``sign`` points to (section 5.1): its piece's part there (a box of no width: all or
    nothing), rounded to none or all where it or the rest would be a sliver (under
    ``SLIVER`` of ``cell_volume``, its cell's, which the split would leave as a fragment
    of no use); a particle under two slivers crosses whole when half of it is beyond."""
    radial = rz and not along_x
    low, high = box(P, p, along_x)
    cut = is_cut(P, p)
    whole = piece_between(P, p, low, high, along_x, rz) if cut else slab_volume(low, high, radial)
    if whole <= 0.0:
        centre = 0.5 * (low + high)
        return 1.0 if sign * (centre - face) > 0.0 else 0.0
    if cut and sign > 0.0:
        beyond = piece_between(P, p, max(low, face), high, along_x, rz)
    elif cut:
        beyond = piece_between(P, p, low, min(high, face), along_x, rz)
    elif sign > 0.0:
        beyond = slab_volume(max(low, face), high, radial)
    else:
        beyond = slab_volume(low, min(high, face), radial)
    part = min(beyond / whole, 1.0)
    sliver = SLIVER * cell_volume
    volume = P.volume[p]
    if volume < 2.0 * sliver:  # a particle this small goes whole, or not at all
        return 1.0 if part >= 0.5 else 0.0
    if part * volume < sliver:
        return 0.0
    if (1.0 - part) * volume < sliver:
        return 1.0
    return part


@numba.njit(cache=True)
def crossing_volume(P, moved, s, f, only, members):
    """Eq. 11: S, the crossing volume of the donor's particles (of material ``only``; -1:
    any) not yet moved, of its particles ``members`` (indices into P)."""
    crossing = 0.0
    for p in members:
        if not moved[p] and (only < 0 or P.material[p] == only):
            cell_volume = s.pre_vol[P.cell_i[p], P.cell_j[p]]
            crossing += P.volume[p] * crossing_part(
                P, p, f.at, f.sign, s.di == 1, s.rz, cell_volume
            )
    return crossing


@numba.njit(cache=True)
def crossing_scale(target, crossing):
    """Eq. 12: the ratio dV / S that scales the crossing parts when they exceed the flux
    dV, else 1 (they move whole)."""
    return min(target / crossing, 1.0) if crossing > 0.0 else 1.0


@numba.njit(cache=True)
def boxes_hold_volumes(P, moved, members, cell_volume, rz):
    """Whether each of the donor's particles holds its box's volume (to ``EXACT`` of the
    cell's): then the boxes are where the material is, and the particle-free materials
    are the rest (section 6)."""
    for p in members:
        if moved[p]:
            continue
        held = piece_measure(
            P.x[p] - 0.5 * P.extent_x[p], P.x[p] + 0.5 * P.extent_x[p],
            P.y[p] - 0.5 * P.extent_y[p], P.y[p] + 0.5 * P.extent_y[p],
            P.cut_s[p], P.cut_t[p], P.cut_d[p], rz,
        )  # fmt: skip
        if abs(P.volume[p] - held) > EXACT * cell_volume:
            return False
    return True


@numba.njit(cache=True)
def split_off(P, p, n, next_ident, piece, ci, cj):
    """Split volume ``piece`` off particle p into a new daughter (slot n) in cell (ci, cj),
    with p's box for now: same state, and she remembers the original mother (section
    5.2).  Returns n, next_ident."""
    P.volume[p] -= piece
    P.x[n], P.y[n], P.u[n], P.v[n] = P.x[p], P.y[p], P.u[p], P.v[p]
    P.extent_x[n], P.extent_y[n] = P.extent_x[p], P.extent_y[p]
    P.cut_s[n], P.cut_t[n], P.cut_d[n] = P.cut_s[p], P.cut_t[p], P.cut_d[p]
    P.material[n] = P.material[p]
    P.cell_i[n], P.cell_j[n] = ci, cj
    P.density[n], P.energy[n], P.volume[n] = P.density[p], P.energy[p], piece
    P.mother[n] = P.mother[p] if P.daughter[p] and P.mother[p] >= 0 else P.ident[p]
    P.daughter[n] = True
    P.ident[n] = next_ident
    P.x0[n], P.y0[n], P.peak_pressure[n] = P.x0[p], P.y0[p], P.peak_pressure[p]
    return n + 1, next_ident + 1


@numba.njit(cache=True)
def swap(P, a, b):
    """Exchange the stored data of particles a and b."""
    P.x[a], P.x[b] = P.x[b], P.x[a]
    P.y[a], P.y[b] = P.y[b], P.y[a]
    P.u[a], P.u[b] = P.u[b], P.u[a]
    P.v[a], P.v[b] = P.v[b], P.v[a]
    P.extent_x[a], P.extent_x[b] = P.extent_x[b], P.extent_x[a]
    P.extent_y[a], P.extent_y[b] = P.extent_y[b], P.extent_y[a]
    P.cut_s[a], P.cut_s[b] = P.cut_s[b], P.cut_s[a]
    P.cut_t[a], P.cut_t[b] = P.cut_t[b], P.cut_t[a]
    P.cut_d[a], P.cut_d[b] = P.cut_d[b], P.cut_d[a]
    P.density[a], P.density[b] = P.density[b], P.density[a]
    P.energy[a], P.energy[b] = P.energy[b], P.energy[a]
    P.volume[a], P.volume[b] = P.volume[b], P.volume[a]
    P.x0[a], P.x0[b] = P.x0[b], P.x0[a]
    P.y0[a], P.y0[b] = P.y0[b], P.y0[a]
    P.peak_pressure[a], P.peak_pressure[b] = P.peak_pressure[b], P.peak_pressure[a]
    P.material[a], P.material[b] = P.material[b], P.material[a]
    P.cell_i[a], P.cell_i[b] = P.cell_i[b], P.cell_i[a]
    P.cell_j[a], P.cell_j[b] = P.cell_j[b], P.cell_j[a]
    P.mother[a], P.mother[b] = P.mother[b], P.mother[a]
    P.daughter[a], P.daughter[b] = P.daughter[b], P.daughter[a]
    P.ident[a], P.ident[b] = P.ident[b], P.ident[a]


@numba.njit(cache=True)
def move_across(P, moved, tally, p, a_i, a_j, inside):
    """Particle p crosses into cell (a_i, a_j), or leaves the grid (``inside`` false):
    its logical cell changes, its true position stays (section 5.2); tally what it
    carries."""
    k = P.material[p]
    mass = P.density[p] * P.volume[p]
    tally.volume[k] += P.volume[p]
    tally.mass[k] += mass
    tally.energy[k] += mass * P.energy[p]
    moved[p] = True
    if inside:
        P.cell_i[p], P.cell_j[p] = a_i, a_j
    else:
        P.cell_i[p], P.cell_j[p] = REMOVED, REMOVED


@numba.njit(cache=True)
def create(P, moved, tally, s, f, m, share, rho, e, n, next_ident):
    """A particle-free donor's flux ``share`` of material m (state rho, e) becomes a new
    particle in the acceptor (section 7, fig. 6b): the slab of that volume on the face's
    acceptor side, marked CREATED so that the combination step joins it to a neighbour
    at once.  PIC's particles are points, and this one is where the matter it carries
    went, the middle of that slab; it stays a particle of its own (an inflow merged into
    its neighbour crossed the next face as one clump and emptied the cells behind it).
    Returns n, next_ident."""
    a_i, a_j = f.a_i, f.a_j
    P.x[n] = 0.5 * (s.x_all[a_i] + s.x_all[a_i + 1])
    P.y[n] = 0.5 * (s.y_all[a_j] + s.y_all[a_j + 1])
    P.extent_x[n] = s.x_all[a_i + 1] - s.x_all[a_i]
    P.extent_y[n] = s.y_all[a_j + 1] - s.y_all[a_j]
    P.cut_s[n], P.cut_t[n], P.cut_d[n] = 0.0, 0.0, 0.0
    along_x = s.di == 1
    width = share / s.pre_vol[a_i, a_j] * (P.extent_x[n] if along_x else P.extent_y[n])
    if not s.split:
        P.extent_x[n] = P.extent_y[n] = 0.0
        middle = f.at + 0.5 * f.sign * width
        set_box(P, n, along_x, middle, middle)
    elif f.sign > 0.0:
        set_box(P, n, along_x, f.at, f.at + width)
    else:
        set_box(P, n, along_x, f.at - width, f.at)
    P.u[n], P.v[n] = 0.0, 0.0
    P.material[n] = m
    P.cell_i[n], P.cell_j[n] = a_i, a_j
    P.density[n], P.energy[n], P.volume[n] = rho, e, share
    P.mother[n] = CREATED if s.split else -1
    P.daughter[n] = False
    P.ident[n] = next_ident
    P.x0[n], P.y0[n], P.peak_pressure[n] = P.x[n], P.y[n], 0.0
    moved[n] = True
    tally.mass[m] += share * rho
    tally.energy[m] += share * rho * e
    return n + 1, next_ident + 1


@numba.njit(cache=True)
def cross(P, moved, tally, s, f, p, part, ratio, inside, n, next_ident):
    """Particle p's part beyond the face (``part`` of it, `crossing_part`) moves, its
    volume scaled by ``ratio`` (eq. 12); the rest stays in the donor as a daughter, her
    box the part on the donor's side (eq. 13).  Returns n, next_ident."""
    along_x = s.di == 1
    face, sign = f.at, f.sign
    low, high = box(P, p, along_x)
    stay = P.volume[p] * (1.0 - part * ratio)
    mover = p
    if stay > 0.0:
        n, next_ident = split_off(P, p, n, next_ident, stay, f.d_i, f.d_j)
        # The daughter takes the mother's slot, so she stays among the donor's
        # particles (its other face may need her); the mother moves from the new slot.
        mover = n - 1
        swap(P, p, mover)
        moved[p] = False  # not beyond the face: free for the other face
        if sign > 0.0:
            cut_box(P, p, along_x, min(low, face), face)
        else:
            cut_box(P, p, along_x, face, max(high, face))
        if not inside:  # her mother is removed: she becomes ordinary
            P.daughter[p] = False
            P.mother[p] = -1
    if sign > 0.0:
        cut_box(P, mover, along_x, max(low, face), max(high, face))
    else:
        cut_box(P, mover, along_x, min(low, face), min(high, face))
    move_across(P, moved, tally, mover, f.a_i, f.a_j, inside)
    return n, next_ident


@numba.njit(cache=True)
def nearest_to_face(P, moved, f, only, members, along_x):
    """The donor's particle (of material ``only``; -1: any) not yet moved whose box is
    nearest the face, the first of equals; -1 if there is none."""
    best = -1
    best_distance = 0.0
    for p in members:
        if moved[p] or (only >= 0 and P.material[p] != only):
            continue
        low, high = box(P, p, along_x)
        distance = f.at - high if f.sign > 0.0 else low - f.at
        if best < 0 or distance < best_distance:
            best, best_distance = p, distance
    return best


@numba.njit(cache=True)
def make_up_from_nearest(P, moved, tally, s, f, missing, only, members, n, next_ident):
    """delta V > 0: the donor's particles nearest the face (of material ``only``; -1: any)
    make up ``missing`` volume, the last one split: the slab of her box on the face side,
    of the missing volume, moves onto the face (section 5.1); a round-off remainder
    (``ROUND_OFF`` of the cell) is left.  Returns what is still missing, n, next_ident."""
    along_x = s.di == 1
    face, sign = f.at, f.sign
    while missing > ROUND_OFF * s.pre_vol[f.d_i, f.d_j]:
        best = nearest_to_face(P, moved, f, only, members, along_x)
        if best < 0:
            break  # the donor has no particle left: its volume cannot be made up
        inside = f.acceptor_inside and s.holds[P.material[best], f.a_i, f.a_j]
        low, high = box(P, best, along_x)
        mover = best
        piece = P.volume[best]
        if piece > missing:
            piece = missing
            n, next_ident = split_off(P, best, n, next_ident, missing, f.a_i, f.a_j)
            mover = n - 1
            width = (high - low) * piece / (piece + P.volume[best])
            if is_cut(P, best):  # the slab that holds the piece's share of the piece
                width = slab_width(
                    P.x[best] - 0.5 * P.extent_x[best], P.x[best] + 0.5 * P.extent_x[best],
                    P.y[best] - 0.5 * P.extent_y[best], P.y[best] + 0.5 * P.extent_y[best],
                    P.cut_s[best], P.cut_t[best], P.cut_d[best],
                    piece / (piece + P.volume[best]), along_x, sign > 0.0, s.rz,
                )  # fmt: skip
            if sign > 0.0:
                cut_box(P, mover, along_x, high - width, high)
                cut_box(P, best, along_x, low, high - width)
            else:
                cut_box(P, mover, along_x, low, low + width)
                cut_box(P, best, along_x, low + width, high)
        else:
            width = high - low
        # The slab moves onto the face: a translation, its line unchanged in its box.
        if sign > 0.0:
            set_box(P, mover, along_x, face, face + width)
        else:
            set_box(P, mover, along_x, face - width, face)
        missing -= piece
        move_across(P, moved, tally, mover, f.a_i, f.a_j, inside)
    return missing, n, next_ident


@numba.njit(cache=True)
def cross_parts(P, moved, tally, s, f, target, only, members, n, next_ident):
    """The crossing parts of the donor's particles (of material ``only``; -1: any) move,
    scaled by eq. 12 where together they exceed ``target`` (eq. 11).
    Returns the volume moved, n, next_ident."""
    crossing = crossing_volume(P, moved, s, f, only, members)
    ratio = crossing_scale(target, crossing)
    along_x = s.di == 1
    for p in members:
        if moved[p] or (only >= 0 and P.material[p] != only):
            continue
        cell_volume = s.pre_vol[P.cell_i[p], P.cell_j[p]]
        part = crossing_part(P, p, f.at, f.sign, along_x, s.rz, cell_volume)
        if part > 0.0:
            inside = f.acceptor_inside and s.holds[P.material[p], f.a_i, f.a_j]
            n, next_ident = cross(P, moved, tally, s, f, p, part, ratio, inside, n, next_ident)
    return crossing * ratio, n, next_ident


@numba.njit(cache=True)
def move_whole(P, moved, tally, s, f, members):
    """PIC: the donor's particles whose centres are beyond the face cross whole."""
    along_x = s.di == 1
    for p in members:
        if not moved[p] and f.sign * ((P.x[p] if along_x else P.y[p]) - f.at) > 0.0:
            inside = f.acceptor_inside and s.holds[P.material[p], f.a_i, f.a_j]
            move_across(P, moved, tally, p, f.a_i, f.a_j, inside)


@numba.njit(cache=True)
def fill_by_shares(volume, free, share):
    """Share ``volume`` among the particle-free materials in proportion to their PLIC
    shares ``share`` (their held volumes ``free`` where all shares are zero), none giving
    more than it holds; the excess goes to those with room (section 6).  ``share`` is
    overwritten with what each gives."""
    nmat = free.shape[0]
    weights = 0.0
    for m in range(nmat):
        weights += share[m]
    if weights <= 0.0:
        for m in range(nmat):
            share[m] = free[m]
            weights += free[m]
    if weights <= 0.0 or volume <= 0.0:
        share[:] = 0.0
        return
    for m in range(nmat):
        share[m] = volume * share[m] / weights
    for _ in range(nmat):
        excess = 0.0
        room = 0.0
        for m in range(nmat):
            if share[m] > free[m]:
                excess += share[m] - free[m]
                share[m] = free[m]
            room += free[m] - share[m]
        if excess <= 0.0 or room <= 0.0:
            return
        taken = min(excess, room)
        for m in range(nmat):
            share[m] += taken * (free[m] - share[m]) / room


@numba.njit(cache=True)
def free_volumes(s, f, free):
    """The donor's particle-free materials (section 6): ``free.volume``, what it still
    holds of each (less what left by its low face in this sweep), ``free.share`` their
    PLIC shares of the face; zero for the materials it holds by particles."""
    d_i, d_j, i, j = f.d_i, f.d_j, f.i, f.j
    for m in range(free.volume.shape[0]):
        free.volume[m] = 0.0
        free.share[m] = 0.0
        if s.carried[m] and s.holds[m, d_i, d_j]:
            continue
        free.volume[m] = s.fraction[m, d_i, d_j] * s.pre_vol[d_i, d_j]
        if f.sign > 0.0 and s.volume_flux[i - s.di, j - s.dj] < 0.0:  # it left by the low face
            free.volume[m] -= abs(s.mat_volume_flux[m, i - s.di, j - s.dj])
        free.volume[m] = max(free.volume[m], 0.0)
        free.share[m] = abs(s.mat_volume_flux[m, i, j])


@numba.njit(cache=True)
def free_materials_give(P, moved, tally, s, f, share, n, next_ident):
    """The donor's particle-free materials give ``share`` (section 6); a carried one
    becomes a particle if the acceptor holds it with particles (fig. 6b), else its flux
    is the grid's.  Returns the volume given, n, next_ident."""
    gave = 0.0
    for m in range(share.shape[0]):
        if share[m] <= 0.0:
            continue
        gave += share[m]
        tally.volume[m] += share[m]
        if not s.carried[m]:
            continue
        if f.acceptor_inside and s.holds[m, f.a_i, f.a_j]:
            rho, e = s.mat_density[m, f.d_i, f.d_j], s.mat_energy[m, f.d_i, f.d_j]
            n, next_ident = create(P, moved, tally, s, f, m, share[m], rho, e, n, next_ident)
        else:
            s.particle_face[m, f.i, f.j] = False  # grid to grid: the grid's flux
    return gave, n, next_ident


@numba.njit(cache=True)
def cross_without_share(P, moved, tally, s, f, target, members):
    """A donor holding several particle materials: the particles of a material whose PLIC
    share ``target`` of the face is none, but that lie wholly beyond it, cross whole
    (into the acceptor, or out of the grid).  Else nothing moves them: a fragment's tiny
    particle, its material's share none at every face, stayed in its cell while the
    Lagrangian step took it on, out through an outflow corner and beyond the grid.  The
    other materials' shares give up its volume, in proportion, so the face passes the
    grid's flux.  ``target`` per material, changed in place."""
    along_x = s.di == 1
    gone = 0.0
    for p in members:
        if moved[p] or target[P.material[p]] > 0.0:
            continue
        low, high = box(P, p, along_x)
        if (high if f.sign > 0.0 else -low) <= f.sign * f.at:
            continue  # wholly on the donor's side: none of it crosses (`crossing_part`)
        cell_volume = s.pre_vol[P.cell_i[p], P.cell_j[p]]
        if crossing_part(P, p, f.at, f.sign, along_x, s.rz, cell_volume) == 1.0:
            gone += P.volume[p]
            inside = f.acceptor_inside and s.holds[P.material[p], f.a_i, f.a_j]
            move_across(P, moved, tally, p, f.a_i, f.a_j, inside)
    if gone <= 0.0:
        return
    total = 0.0
    for m in range(target.shape[0]):
        total += target[m]
    scale = max(1.0 - gone / total, 0.0) if total > 0.0 else 0.0
    for m in range(target.shape[0]):
        target[m] *= scale


@numba.njit(cache=True)
def shares_through_particles(P, moved, tally, free, s, f, members, n, next_ident):
    """A donor holding several particle materials: every material gives its PLIC share,
    the particle-free ones directly, each particle material through its particles (their
    crossing parts, split by eq. 12 if they exceed the share, else made up from its
    particles nearest the face), once the particles wholly beyond it of a material with
    no share have crossed (`cross_without_share`).  Returns n, next_ident."""
    for m in range(free.share.shape[0]):
        free.limit[m] = abs(s.mat_volume_flux[m, f.i, f.j])  # each material's share
    cross_without_share(P, moved, tally, s, f, free.limit, members)
    for m in range(free.share.shape[0]):
        target = free.limit[m]
        free.share[m] = 0.0 if s.carried[m] and s.holds[m, f.d_i, f.d_j] else target
        if free.share[m] > 0.0 or target <= 0.0:
            continue
        gave, n, next_ident = cross_parts(P, moved, tally, s, f, target, m, members, n, next_ident)
        if gave < target:
            _, n, next_ident = make_up_from_nearest(
                P, moved, tally, s, f, target - gave, m, members, n, next_ident
            )
    _, n, next_ident = free_materials_give(P, moved, tally, s, f, free.share, n, next_ident)
    return n, next_ident


@numba.njit(cache=True)
def through_face(P, moved, tally, free, s, f, n, next_ident):
    """Interior donor (d_i, d_j) gives its flux through the face: sections 5.1, 6, 7 (see
    the module's docstring).  A carried material the donor holds without particles is
    particle-free there; it becomes a particle if the acceptor holds it with particles
    (fig. 6b).  Returns n, next_ident."""
    d_i, d_j = f.d_i, f.d_j
    nmat = free.share.shape[0]
    members = s.order[s.offsets[d_i * s.nj + d_j] : s.offsets[d_i * s.nj + d_j + 1]]
    total = abs(s.volume_flux[f.i, f.j])
    carried_here = 0
    for m in range(nmat):
        if s.carried[m] and s.holds[m, d_i, d_j] and s.fraction[m, d_i, d_j] > 0.0:
            carried_here += 1
    if s.split and carried_here > 1:
        return shares_through_particles(P, moved, tally, free, s, f, members, n, next_ident)
    if s.split:
        gave, n, next_ident = cross_parts(
            P, moved, tally, s, f, total, run_time(-1), members, n, next_ident
        )
        missing = total - gave
    else:
        move_whole(P, moved, tally, s, f, members)
        missing = 0.0
    free_volumes(s, f, free)
    capped = s.split and not boxes_hold_volumes(P, moved, members, s.pre_vol[d_i, d_j], s.rz)
    if s.split:
        for m in range(nmat):
            free.limit[m] = min(free.volume[m], free.share[m]) if capped else free.volume[m]
        fill_by_shares(missing, free.limit, free.share)
    gave, n, next_ident = free_materials_give(P, moved, tally, s, f, free.share, n, next_ident)
    missing -= gave
    if s.split and missing > 0.0:
        missing, n, next_ident = make_up_from_nearest(
            P, moved, tally, s, f, missing, run_time(-1), members, n, next_ident
        )
    if capped and missing > 0.0:
        for m in range(nmat):
            free.limit[m] = max(free.volume[m] - free.share[m], 0.0)
            free.share[m] = free.limit[m]
        fill_by_shares(missing, free.limit, free.share)
        gave, n, next_ident = free_materials_give(P, moved, tally, s, f, free.share, n, next_ident)
    return n, next_ident


@numba.njit(cache=True)
def face_of(s, cells, i, j):
    """Face (i, j) of the sweep, its donor and acceptor by its flux's sign, and whether
    each is a cell of the grid (``cells``: its first and last-plus-one i and j); also
    whether the donor is."""
    flux = s.volume_flux[i, j]
    sign = 1.0 if flux > 0.0 else -1.0
    if flux > 0.0:
        d_i, d_j, a_i, a_j = i - s.di, j - s.dj, i, j
    else:
        d_i, d_j, a_i, a_j = i, j, i - s.di, j - s.dj
    at = s.x_all[i] if s.di == 1 else s.y_all[j]
    i_lo, i_hi, j_lo, j_hi = cells
    donor_inside = i_lo <= d_i < i_hi and j_lo <= d_j < j_hi
    acceptor_inside = i_lo <= a_i < i_hi and j_lo <= a_j < j_hi
    return Face(i, j, at, sign, d_i, d_j, a_i, a_j, acceptor_inside), donor_inside


def grid_faces(g, nx, ny, di):
    """``transport_faces``' ``faces`` and ``cells`` of a sweep along (di, 1 - di) on
    the nx x ny grid of g ghost layers: the faces with a cell of the grid beside them,
    and its cells (first and last-plus-one i, then j)."""
    return (g, g + nx + di, g, g + ny + 1 - di), (g, g + nx, g, g + ny)


@numba.njit(cache=True)
def transport_band(s, cells, P, moved, faces, first_slot, provisional_ident, counts):
    """The sweep's ``faces`` (first and last-plus-one i, then j) in row order, a band of
    its lines (`transport_faces`): its new particles go to the slots from ``first_slot``
    on, with idents from ``provisional_ident`` on (one slot and one ident each);
    ``s.first_ident[i, j]`` receives the first slot of face (i, j) and ``counts[i, j]``
    how many particles it made.  Returns the count of them."""
    moved, counts = borrowed((moved, counts))
    nmat = s.mat_volume_flux.shape[0]
    sums = np.zeros((6, nmat))  # a face's Tally, then its Free
    tally = by_reference(Tally(sums[0], sums[1], sums[2]))
    free = by_reference(Free(sums[3], sums[4], sums[5]))
    n, next_ident = first_slot, provisional_ident
    # the face loop's own arrays as locals (read through s, a store to any array reloads them)
    first_ident, particle_face, carried = s.first_ident, s.particle_face, s.carried
    volume_flux, mat_volume_flux = s.volume_flux, s.mat_volume_flux
    particle_mass_flux, particle_energy_flux = s.particle_mass_flux, s.particle_energy_flux
    for i in range(faces[0], faces[1]):
        for j in range(faces[2], faces[3]):
            first_ident[i, j] = n
            counts[i, j] = 0
            for m in range(nmat):
                particle_face[m, i, j] = carried[m]
            if volume_flux[i, j] == 0.0:  # nothing crosses: the empty tally's fluxes,
                for m in range(nmat):  # signed as face_of signs no flux (-1)
                    mat_volume_flux[m, i, j] = -0.0
                    particle_mass_flux[m, i, j] = -0.0
                    particle_energy_flux[m, i, j] = -0.0
                continue
            sums[:3] = 0.0  # the tally
            f, donor_inside = face_of(s, cells, i, j)
            if not donor_inside:
                # Matter entering from outside the grid is particle-free: carried materials
                # become particles where the acceptor holds them so.
                for m in range(nmat):
                    free.share[m] = abs(mat_volume_flux[m, i, j])
                _, n, next_ident = free_materials_give(
                    P, moved, tally, s, f, free.share, n, next_ident
                )
            else:
                n, next_ident = through_face(P, moved, tally, free, s, f, n, next_ident)
            counts[i, j] = n - first_ident[i, j]
            for m in range(nmat):
                mat_volume_flux[m, i, j] = f.sign * tally.volume[m]
                particle_mass_flux[m, i, j] = f.sign * tally.mass[m]
                particle_energy_flux[m, i, j] = f.sign * tally.energy[m]
    return n - first_slot


@numba.njit(cache=True)
def band_faces(s, faces, first_lines, band):
    """The faces of band ``band``: its lines (j for a sweep along x, i along y) from
    ``first_lines[band]`` to ``first_lines[band + 1]``, every face along them."""
    if s.di == 1:
        return faces[0], faces[1], first_lines[band], first_lines[band + 1]
    return first_lines[band], first_lines[band + 1], faces[2], faces[3]


@numba.njit(cache=True)
def line_bands(s, faces, bands, nmat):
    """The sweep's lines in ``bands`` runs of about equal work (`transport_faces`), in
    units of a face without a flux, which `transport_band` only marks (about 15 ns); a
    face with a flux costs ``FLUX_FACE_WORK`` more, and ``PARTICLE_WORK`` more for each
    particle of its donor (fitted to the time of runs of 16 to 64 lines taken alone, at
    128^2 and 512^2 on CloverLeaf's problem: 0.3-0.6 us a face, 0.08 us a particle).  A
    band of as many faces as another but all the moving ones took the time of both.
    Returns each band's first line, then the end, and each band's room: the most
    particles its faces can make.  A face without a flux makes none; one with a flux
    reads only its donor's particles (new ones go to slots after them) and makes at most
    its donor's particles and 2 per material: `cross_parts` splits each at most once;
    `make_up_from_nearest` splits at most its last one, once per material (a donor of
    several particle materials) or once in all; the particle-free materials make one
    per material (`free_materials_give`), and a second time only where the particles
    ran out (`through_face`: then none was made up by a split).  The store reserves that
    much (``ParticleHydro.particle_fluxes``), not a particle per face of the grid."""
    lines = (faces[2], faces[3]) if s.di == 1 else (faces[0], faces[1])
    work = np.zeros(lines[1] - lines[0], dtype=np.int64)
    room = np.zeros_like(work)
    for i in range(faces[0], faces[1]):
        for j in range(faces[2], faces[3]):
            line = (j if s.di == 1 else i) - lines[0]
            work[line] += 1
            if s.volume_flux[i, j] == 0.0:
                continue
            donor = i * s.nj + j - (s.di * s.nj + s.dj if s.volume_flux[i, j] > 0.0 else 0)
            held = s.offsets[donor + 1] - s.offsets[donor]
            work[line] += FLUX_FACE_WORK + PARTICLE_WORK * held
            room[line] += held + 2 * nmat
    total = work.sum()
    first_lines = np.empty(bands + 1, dtype=np.int64)
    rooms = np.zeros(bands, dtype=np.int64)
    line, done = 0, 0
    for band in range(bands):
        first_lines[band] = lines[0] + line
        while line < work.size and (
            band == bands - 1 or (done + work[line]) * bands <= total * (band + 1)
        ):  # the last band takes what is left
            done += work[line]
            rooms[band] += room[line]
            line += 1
    first_lines[bands] = lines[1]
    return first_lines, rooms


@numba.njit(cache=True)
def serial_idents(s, faces, counts, n, first, final):
    """The idents a serial pass over the faces in row order (face by face, i then j)
    gives out: ``s.first_ident`` (each face's first slot on entry) becomes each face's
    first ident, and ``final[k - n]`` the ident of the particle made in slot k.
    Returns their count."""
    s = by_reference(s)
    total = 0
    for i in range(faces[0], faces[1]):
        for j in range(faces[2], faces[3]):
            for k in range(counts[i, j]):
                final[s.first_ident[i, j] + k - n] = first + total + k
            s.first_ident[i, j] = first + total
            total += counts[i, j]
    return total


@numba.njit(cache=True)
def gather_new(P, n, made, band_slot):
    """The bands' new particles (``made[b]`` from slot ``band_slot[b]``) to the slots
    from ``n`` on, in band order."""
    P = by_reference(P)
    to = n
    for band in range(made.size):
        for k in range(band_slot[band], band_slot[band] + made[band]):
            swap(P, k, to)  # to <= k: slot to is free, or an earlier band's
            to += 1


@numba.njit(cache=True)
def renumber(P, start, stop, first, final):
    """The idents and mothers of particles ``start .. stop - 1`` that are provisional
    (from ``first`` on) become their entries in ``final``."""
    for p in range(start, stop):
        if P.ident[p] >= first:
            P.ident[p] = final[P.ident[p] - first]
        if P.mother[p] >= first:
            P.mother[p] = final[P.mother[p] - first]


@numba.njit(cache=True, parallel=True)
def transport_faces(s, faces, cells, P, moved, n, next_ident, first_lines, rooms):
    """Move particle volume through the sweep's ``faces`` (first and last-plus-one i, then
    j: ``grid_faces``), in row order, on the grid of ``cells`` (likewise; a face with a
    donor outside it is an inflow).  ``s.first_ident[i, j]`` receives the next ident at
    the start of face (i, j): the idents given out there are those up to the next face's.

    On entry ``s.mat_volume_flux`` holds the grid's (PLIC) split of each face's flux; on
    these faces it is replaced by what the particles and the particle-free materials
    carry, and, where a carried material's flux is its particles' (marked per material in
    ``s.particle_face``), ``s.particle_mass_flux`` / ``s.particle_energy_flux`` receive
    its mass and energy fluxes.  ``s.holds[m, i, j]``: cell (i, j) represents material m
    by particles (always, for a material with particles everywhere; near the interface
    only, section 7, for the others).  A carried material flowing from a cell that does
    not hold it into one that does becomes a new particle (fig. 6b); its particles
    flowing into a cell that does not hold it are removed into that cell's grid state
    (fig. 6a).  ``P``: the particle store's arrays (``spsim.particles.store.Particles``),
    a cell's particles found through ``s.offsets`` and ``s.order`` (wherever they lie: the
    sweep need not move them into order), with room for ``rooms.sum()`` new particles
    after ``n``, and ``moved`` at least as long.  Returns the new ``n`` and ``next_ident``.

    A face reads and writes only the particles and fluxes of its line along the sweep,
    so bands of lines (one per thread: a band's rows are runs in memory) of about equal
    work (`line_bands`: each band's ``first_lines`` and ``rooms``) are taken in parallel
    (`transport_band`), each into slots of its own, and the new particles then get the
    idents a serial pass gives them (`serial_idents`, `renumber`) and the slots after
    ``n`` (`gather_new`): every particle is the one band's, only their slots differ, and
    ordering them by cell and ident (``ParticleStore.cell_order``, before every step
    that reads the particles in their order) makes them one.  The result does not depend on
    the count of bands."""
    bands = rooms.size
    # plain loops and np.empty: an array expression or np.zeros here is one more parallel
    # loop to compile
    band_slot, made = np.empty_like(rooms), np.empty_like(rooms)
    slot = n
    for band in range(bands):
        band_slot[band] = slot
        slot += rooms[band]
    if slot > min(P.x.size, moved.size):  # the bands write without a check
        raise ValueError("the particle arrays have no room for what the sweep can make")
    for p in numba.prange(n):
        moved[p] = False
    counts = np.empty_like(s.first_ident)  # each band writes its faces' counts
    # the tuples' addresses, not their ~300 flattened arrays, into the parallel loops
    sweep, particles = by_reference(s), by_reference(P)
    for band in numba.prange(bands):
        made[band] = transport_band(
            sweep, cells, particles, moved, band_faces(sweep, faces, first_lines, band),
            band_slot[band], next_ident + band_slot[band] - n, counts,
        )  # fmt: skip
    for band in range(bands):
        if made[band] > rooms[band]:
            raise RuntimeError("a band of the transport made more particles than it has room for")
    if bands == 1:  # the slots and idents are already the serial ones
        for i in range(faces[0], faces[1]):
            for j in range(faces[2], faces[3]):
                s.first_ident[i, j] += next_ident - n
        return n + made[0], next_ident + made[0]
    final = np.empty(slot - n, dtype=np.int64)
    total = serial_idents(s, faces, counts, n, next_ident, final)
    for band in numba.prange(bands):  # a daughter made at a face may hold her mother's slot
        renumber(particles, band * n // bands, (band + 1) * n // bands, next_ident, final)
        renumber(particles, band_slot[band], band_slot[band] + made[band], next_ident, final)
    gather_new(P, n, made, band_slot)
    return n + total, next_ident + total
