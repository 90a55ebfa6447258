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
"""

import numba
import numpy as np

from spsim.particles.pieces import piece_measure, slab_line, slab_measure, slab_width

# Parts of the donor cell's volume: a particle holds its box's volume to EXACT; a crossing
# part or the rest of a particle under SLIVER is none or all of it; a missing volume under
# ROUND_OFF is round-off, not split off a particle (it would be a fragment of no use); a
# piece that fills its box to WHOLE of it is the whole box (its line is dropped).
EXACT = 1e-9
WHOLE = 1e-12
SLIVER = 1e-9
ROUND_OFF = 1e-13
CREATED = -2  # ``mother`` of a particle made from a particle-free donor's flux
REMOVED = -1  # ``cell_i`` of a particle that left the grid


@numba.njit(cache=True, inline="always")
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


@numba.njit(cache=True)
def _fill_by_shares(volume, free, share):
    """Share ``volume`` among the particle-free materials in proportion to their PLIC
    shares ``share`` (their held volumes ``free`` where all shares are zero), none
    giving more than it holds; the excess goes to those with room (section 6).
    ``share`` is overwritten with what each gives."""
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
def transport_sweep(
    di, dj, split, rz, g, nx, ny, x_all, y_all, volume_flux, carried, holds, fraction,
    pre_vol, mat_density, mat_energy, offsets, nj,
    x, y, u, v, extent_x, extent_y, cut_s, cut_t, cut_d, material, cell_i, cell_j, density,
    energy, volume, mother,
    daughter, ident, x0, y0, peak_pressure, moved, n, next_ident,
    mat_volume_flux, particle_mass_flux, particle_energy_flux, particle_face,
):  # fmt: skip
    """Move particle volume through every face of the sweep with an interior cell beside it.

    On entry ``mat_volume_flux`` holds the grid's (PLIC) split of each face's
    flux; on the faces with an interior cell beside them it is replaced by what
    the particles and the particle-free materials carry, and, where a carried
    material's flux is its particles' (marked per material in ``particle_face``),
    ``particle_mass_flux`` / ``particle_energy_flux`` receive its mass and
    energy fluxes.  ``holds[m, i, j]``: cell (i, j) represents material m by
    particles (always, for a material with particles everywhere; near the
    interface only, section 7, for the others).  A carried material flowing from
    a cell that does not hold it into one that does becomes a new particle
    (fig. 6b); its particles flowing into a cell that does not hold it are
    removed into that cell's grid state (fig. 6a).  ``fraction`` and ``pre_vol``
    give what the donor holds of its particle-free materials; ``rz``: y is the
    radius.  Particles are sorted by cell
    (``offsets``: CSR over the flat cell index i*nj + j) and the arrays have
    room for one new particle per particle and per face after ``n``.
    Returns the new ``n`` and ``next_ident``.

    The steps of a face are inner functions, which numba inlines: a call to a
    separate kernel increfs and decrefs every array it is given (~10 ns each),
    and they would need some 30 each, on every face.  ``given``, ``mass_flux``
    and ``energy_flux`` are the current face's volume, mass and energy fluxes
    per material, without the sweep's sign.
    """
    nmat = mat_volume_flux.shape[0]
    radial = rz and dj == 1  # the sweep runs along the radius
    for p in range(n):
        moved[p] = False
    given = np.zeros(nmat)
    mass_flux = np.zeros(nmat)
    energy_flux = np.zeros(nmat)
    free_volume = np.zeros(nmat)
    free_share = np.zeros(nmat)
    free_limit = np.zeros(nmat)

    def box(p):
        """Particle p's box along the sweep: (low, high)."""
        if di == 1:
            return x[p] - 0.5 * extent_x[p], x[p] + 0.5 * extent_x[p]
        return y[p] - 0.5 * extent_y[p], y[p] + 0.5 * extent_y[p]

    def set_box(p, low, high):
        if di == 1:
            x[p], extent_x[p] = 0.5 * (low + high), high - low
        else:
            y[p], extent_y[p] = 0.5 * (low + high), high - low

    def is_cut(p):
        return cut_s[p] != 0.0 or cut_t[p] != 0.0 or cut_d[p] != 0.0

    def cut_box(p, low, high):
        """Particle p's box cut to [low, high] along the sweep, its line with it; a piece
        that fills its new box (to ``WHOLE``) becomes that box, and one of no width a
        point."""
        if is_cut(p):
            box_low, box_high = box(p)
            if high > low and box_high > box_low:
                cut_s[p], cut_t[p], cut_d[p] = slab_line(
                    box_low, box_high, cut_s[p], cut_t[p], cut_d[p], low, high, di == 1, WHOLE
                )
            else:  # a box of no width: a point, which has no line
                cut_s[p], cut_t[p], cut_d[p] = 0.0, 0.0, 0.0
        set_box(p, low, high)

    def measure(p, low, high):
        """The volume of particle p's piece in the range [low, high] of its box along the
        sweep (``spsim.particles.pieces``)."""
        return slab_measure(
            x[p] - 0.5 * extent_x[p], x[p] + 0.5 * extent_x[p], y[p] - 0.5 * extent_y[p],
            y[p] + 0.5 * extent_y[p], cut_s[p], cut_t[p], cut_d[p], low, high, di == 1, rz,
        )  # fmt: skip

    def crossing_part(p, face, sign):
        """The fraction of particle p's volume beyond the face, on the side ``sign``
        points to: its box's part there (a box of no width: all or nothing), rounded to
        none or all where it or the rest would be a sliver (under ``SLIVER`` of the
        cell's volume, which the split would leave as a fragment of no use); a particle
        under two slivers crosses whole when half of it is beyond."""
        low, high = box(p)
        cut = is_cut(p)
        whole = measure(p, low, high) if cut else slab_volume(low, high, radial)
        if whole <= 0.0:
            centre = 0.5 * (low + high)
            return 1.0 if sign * (centre - face) > 0.0 else 0.0
        if cut and sign > 0.0:
            beyond = measure(p, max(low, face), high)
        elif cut:
            beyond = measure(p, low, min(high, face))
        elif sign > 0.0:
            beyond = slab_volume(max(low, face), high, radial)
        else:
            beyond = slab_volume(low, min(high, face), radial)
        part = min(beyond / whole, 1.0)
        sliver = SLIVER * pre_vol[cell_i[p], cell_j[p]]
        if volume[p] < 2.0 * sliver:  # a particle this small goes whole, or not at all
            return 1.0 if part >= 0.5 else 0.0
        if part * volume[p] < sliver:
            return 0.0
        if (1.0 - part) * volume[p] < sliver:
            return 1.0
        return part

    def boxes_hold_volumes(start, stop, cell_volume):
        """Whether each of the donor's particles holds its box's volume (to ``EXACT`` of
        the cell's): then the boxes are where the material is, and the particle-free
        materials are the rest."""
        for p in range(start, stop):
            if moved[p]:
                continue
            held = piece_measure(
                x[p] - 0.5 * extent_x[p], x[p] + 0.5 * extent_x[p], y[p] - 0.5 * extent_y[p],
                y[p] + 0.5 * extent_y[p], cut_s[p], cut_t[p], cut_d[p], rz,
            )  # fmt: skip
            if abs(volume[p] - held) > EXACT * cell_volume:
                return False
        return True

    def split_off(p, n, next_ident, piece, ci, cj):
        """Split volume ``piece`` off particle p into a new daughter (slot n) in cell
        (ci, cj), with p's box for now: same state, and she remembers the original
        mother (section 5.2).  Returns n, next_ident."""
        volume[p] -= piece
        x[n], y[n], u[n], v[n] = x[p], y[p], u[p], v[p]
        extent_x[n], extent_y[n] = extent_x[p], extent_y[p]
        cut_s[n], cut_t[n], cut_d[n] = cut_s[p], cut_t[p], cut_d[p]
        material[n] = material[p]
        cell_i[n], cell_j[n] = ci, cj
        density[n], energy[n], volume[n] = density[p], energy[p], piece
        mother[n] = mother[p] if daughter[p] and mother[p] >= 0 else ident[p]
        daughter[n] = True
        ident[n] = next_ident
        x0[n], y0[n], peak_pressure[n] = x0[p], y0[p], peak_pressure[p]
        return n + 1, next_ident + 1

    def swap(a, b):
        """Exchange the stored data of particles a and b.  (Field by field: a loop over
        a tuple of the captured arrays would swap copies in an inner function.)"""
        x[a], x[b] = x[b], x[a]
        y[a], y[b] = y[b], y[a]
        u[a], u[b] = u[b], u[a]
        v[a], v[b] = v[b], v[a]
        extent_x[a], extent_x[b] = extent_x[b], extent_x[a]
        extent_y[a], extent_y[b] = extent_y[b], extent_y[a]
        cut_s[a], cut_s[b] = cut_s[b], cut_s[a]
        cut_t[a], cut_t[b] = cut_t[b], cut_t[a]
        cut_d[a], cut_d[b] = cut_d[b], cut_d[a]
        density[a], density[b] = density[b], density[a]
        energy[a], energy[b] = energy[b], energy[a]
        volume[a], volume[b] = volume[b], volume[a]
        x0[a], x0[b] = x0[b], x0[a]
        y0[a], y0[b] = y0[b], y0[a]
        peak_pressure[a], peak_pressure[b] = peak_pressure[b], peak_pressure[a]
        material[a], material[b] = material[b], material[a]
        cell_i[a], cell_i[b] = cell_i[b], cell_i[a]
        cell_j[a], cell_j[b] = cell_j[b], cell_j[a]
        mother[a], mother[b] = mother[b], mother[a]
        daughter[a], daughter[b] = daughter[b], daughter[a]
        ident[a], ident[b] = ident[b], ident[a]

    def move(p, a_i, a_j, inside):
        """Particle p crosses into cell (a_i, a_j) (or leaves the grid); tally what it
        carries."""
        k = material[p]
        mass = density[p] * volume[p]
        given[k] += volume[p]
        mass_flux[k] += mass
        energy_flux[k] += mass * energy[p]
        moved[p] = True
        if inside:
            cell_i[p], cell_j[p] = a_i, a_j
        else:
            cell_i[p], cell_j[p] = REMOVED, REMOVED

    def create(m, share, rho, e, face, sign, a_i, a_j, n, next_ident):
        """A particle-free donor's flux ``share`` of material m (state rho, e) becomes a
        new particle in cell (a_i, a_j), marked CREATED so that the combination step
        joins it to a neighbour at once (section 7, fig. 6b): the slab of that volume on
        the face's acceptor side (PIC: a point at the face's centre, as the classical
        method's particles are points).  Returns n, next_ident."""
        x[n], y[n] = 0.5 * (x_all[a_i] + x_all[a_i + 1]), 0.5 * (y_all[a_j] + y_all[a_j + 1])
        extent_x[n], extent_y[n] = x_all[a_i + 1] - x_all[a_i], y_all[a_j + 1] - y_all[a_j]
        cut_s[n], cut_t[n], cut_d[n] = 0.0, 0.0, 0.0
        width = share / pre_vol[a_i, a_j] * (extent_x[n] if di == 1 else extent_y[n])
        if not split:
            width = extent_x[n] = extent_y[n] = 0.0
        if sign > 0.0:
            set_box(n, face, face + width)
        else:
            set_box(n, face - width, face)
        u[n], v[n] = 0.0, 0.0
        material[n] = m
        cell_i[n], cell_j[n] = a_i, a_j
        density[n], energy[n], volume[n] = rho, e, share
        mother[n] = CREATED
        daughter[n] = False
        ident[n] = next_ident
        x0[n], y0[n], peak_pressure[n] = x[n], y[n], 0.0
        moved[n] = True
        mass_flux[m] += share * rho
        energy_flux[m] += share * rho * e
        return n + 1, next_ident + 1

    def cross(p, ratio, face, sign, d_i, d_j, a_i, a_j, inside, n, next_ident):
        """Particle p's part beyond the face moves, its volume scaled by ``ratio``
        (eq. 12); the rest stays in the donor as a daughter, her box the part on the
        donor's side (eq. 13).  Returns n, next_ident."""
        part = crossing_part(p, face, sign)
        low, high = box(p)
        stay = volume[p] * (1.0 - part * ratio)
        mover = p
        if stay > 0.0:
            n, next_ident = split_off(p, n, next_ident, stay, d_i, d_j)
            # The daughter takes the mother's slot, so she stays among the donor's
            # particles (its other face may need her); the mother moves from the new slot.
            mover = n - 1
            swap(p, mover)
            moved[p] = False  # not beyond the face: free for the other face
            if sign > 0.0:
                cut_box(p, min(low, face), face)
            else:
                cut_box(p, face, max(high, face))
            if not inside:  # her mother is removed: she becomes ordinary
                daughter[p] = False
                mother[p] = -1
        if sign > 0.0:
            cut_box(mover, max(low, face), max(high, face))
        else:
            cut_box(mover, min(low, face), min(high, face))
        move(mover, a_i, a_j, inside)
        return n, next_ident

    def force_split(missing, face, sign, d_i, d_j, a_i, a_j, acceptor_inside, start, stop,
                    only, n, next_ident):  # fmt: skip
        """delta V > 0: the donor's particles nearest the face (of material ``only``; -1:
        any) make up ``missing`` volume, the last one split: the slab of her box on the
        face side, of the missing volume, moves onto the face (section 5.1); a round-off
        remainder (``ROUND_OFF`` of the cell) is left.  Returns what is still missing, n,
        next_ident."""
        while missing > ROUND_OFF * pre_vol[d_i, d_j]:
            best = -1
            best_distance = 0.0
            for p in range(start, stop):
                if moved[p] or (only >= 0 and material[p] != only):
                    continue
                low, high = box(p)
                distance = face - high if sign > 0.0 else low - face
                if best < 0 or distance < best_distance:
                    best, best_distance = p, distance
            if best < 0:
                break  # the donor has no particle left: its volume cannot be made up
            inside = acceptor_inside and holds[material[best], a_i, a_j]
            low, high = box(best)
            mover = best
            piece = volume[best]
            if piece > missing:
                piece = missing
                n, next_ident = split_off(best, n, next_ident, missing, a_i, a_j)
                mover = n - 1
                width = (high - low) * piece / (piece + volume[best])
                if is_cut(best):  # the slab that holds the piece's share of the piece
                    width = slab_width(
                        x[best] - 0.5 * extent_x[best], x[best] + 0.5 * extent_x[best],
                        y[best] - 0.5 * extent_y[best], y[best] + 0.5 * extent_y[best],
                        cut_s[best], cut_t[best], cut_d[best], piece / (piece + volume[best]),
                        di == 1, sign > 0.0, rz,
                    )  # fmt: skip
                if sign > 0.0:
                    cut_box(mover, high - width, high)
                    cut_box(best, low, high - width)
                else:
                    cut_box(mover, low, low + width)
                    cut_box(best, low + width, high)
            else:
                width = high - low
            # The slab moves onto the face: a translation, its line unchanged in its box.
            if sign > 0.0:
                set_box(mover, face, face + width)
            else:
                set_box(mover, face - width, face)
            missing -= piece
            move(mover, a_i, a_j, inside)
        return missing, n, next_ident

    def free_materials_give(face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, n,
                            next_ident):  # fmt: skip
        """The particle-free materials of the donor give ``free_share`` (section 6); a carried
        one becomes a particle if the acceptor holds it with particles (fig. 6b).
        Returns the volume given, n, next_ident."""
        gave = 0.0
        for m in range(nmat):
            if free_share[m] <= 0.0:
                continue
            gave += free_share[m]
            given[m] += free_share[m]
            if not carried[m]:
                continue
            if acceptor_inside and holds[m, a_i, a_j]:
                n, next_ident = create(
                    m, free_share[m], mat_density[m, d_i, d_j], mat_energy[m, d_i, d_j], face,
                    sign, a_i, a_j, n, next_ident,
                )  # fmt: skip
            else:
                particle_face[m, i, j] = False  # grid to grid: the grid's flux
        return gave, n, next_ident

    def cross_parts(target, only, face, sign, d_i, d_j, a_i, a_j, acceptor_inside, start,
                    stop, n, next_ident):  # fmt: skip
        """The crossing parts of the donor's particles (of material ``only``; -1: any)
        move, scaled by eq. 12 where together they exceed ``target`` (eq. 11).
        Returns the volume moved, n, next_ident."""
        crossing = 0.0
        for p in range(start, stop):
            if not moved[p] and (only < 0 or material[p] == only):
                crossing += volume[p] * crossing_part(p, face, sign)
        ratio = min(target / crossing, 1.0) if crossing > 0.0 else 1.0
        for p in range(start, stop):
            if moved[p] or (only >= 0 and material[p] != only):
                continue
            if crossing_part(p, face, sign) > 0.0:
                inside = acceptor_inside and holds[material[p], a_i, a_j]
                n, next_ident = cross(
                    p, ratio, face, sign, d_i, d_j, a_i, a_j, inside, n, next_ident
                )
        return crossing * ratio, n, next_ident

    def shares_through_particles(face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, start,
                                 stop, n, next_ident):  # fmt: skip
        """A donor holding several particle materials: every material gives its PLIC share,
        the particle-free ones directly, each particle material through its particles
        (their crossing parts, split by eq. 12 if they exceed the share, else made up
        from its particles nearest the face).  Returns n, next_ident."""
        for m in range(nmat):
            target = abs(mat_volume_flux[m, i, j])
            free_share[m] = 0.0 if carried[m] and holds[m, d_i, d_j] else target
            if free_share[m] > 0.0 or target <= 0.0:
                continue
            gave, n, next_ident = cross_parts(
                target, m, face, sign, d_i, d_j, a_i, a_j, acceptor_inside, start, stop, n,
                next_ident,
            )  # fmt: skip
            if gave < target:
                _, n, next_ident = force_split(
                    target - gave, face, sign, d_i, d_j, a_i, a_j, acceptor_inside, start,
                    stop, m, n, next_ident,
                )  # fmt: skip
        _, n, next_ident = free_materials_give(
            face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, n, next_ident
        )
        return n, next_ident

    def through_face(face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, n, next_ident):
        """Interior donor (d_i, d_j) gives its flux through face (i, j): sections 5.1, 6, 7
        (see the module's docstring).  A carried material the donor holds without
        particles is particle-free there; it becomes a particle if the acceptor holds it
        with particles (fig. 6b).  Returns n, next_ident.
        """
        start, stop = offsets[d_i * nj + d_j], offsets[d_i * nj + d_j + 1]
        total = abs(volume_flux[i, j])
        carried_here = 0
        for m in range(nmat):
            if carried[m] and holds[m, d_i, d_j] and fraction[m, d_i, d_j] > 0.0:
                carried_here += 1
        if split and carried_here > 1:
            return shares_through_particles(
                face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, start, stop, n,
                next_ident,
            )  # fmt: skip
        if split:
            gave, n, next_ident = cross_parts(
                total, -1, face, sign, d_i, d_j, a_i, a_j, acceptor_inside, start, stop, n,
                next_ident,
            )  # fmt: skip
            missing = total - gave
        else:
            for p in range(start, stop):
                if not moved[p] and sign * ((x[p] if di == 1 else y[p]) - face) > 0.0:
                    move(p, a_i, a_j, acceptor_inside and holds[material[p], a_i, a_j])
            missing = 0.0
        # The particle-free materials: what the donor still holds of each, and its PLIC share.
        for m in range(nmat):
            free_volume[m] = 0.0
            free_share[m] = 0.0
            if carried[m] and holds[m, d_i, d_j]:
                continue
            free_volume[m] = fraction[m, d_i, d_j] * pre_vol[d_i, d_j]
            if sign > 0.0 and volume_flux[i - di, j - dj] < 0.0:  # it left by the low face too
                free_volume[m] -= abs(mat_volume_flux[m, i - di, j - dj])
            free_volume[m] = max(free_volume[m], 0.0)
            free_share[m] = abs(mat_volume_flux[m, i, j])
        capped = split and not boxes_hold_volumes(start, stop, pre_vol[d_i, d_j])
        if split:
            for m in range(nmat):
                free_limit[m] = min(free_volume[m], free_share[m]) if capped else free_volume[m]
            _fill_by_shares(missing, free_limit, free_share)
        gave, n, next_ident = free_materials_give(
            face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, n, next_ident
        )
        missing -= gave
        if split and missing > 0.0:
            missing, n, next_ident = force_split(
                missing, face, sign, d_i, d_j, a_i, a_j, acceptor_inside, start, stop, -1, n,
                next_ident,
            )  # fmt: skip
        if capped and missing > 0.0:
            for m in range(nmat):
                free_limit[m] = max(free_volume[m] - free_share[m], 0.0)
                free_share[m] = free_limit[m]
            _fill_by_shares(missing, free_limit, free_share)
            gave, n, next_ident = free_materials_give(
                face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, n, next_ident
            )
        return n, next_ident

    hi_i = g + nx + 1 if di == 1 else g + nx
    hi_j = g + ny + 1 if dj == 1 else g + ny
    for i in range(g, hi_i):
        for j in range(g, hi_j):
            for m in range(nmat):
                particle_face[m, i, j] = carried[m]
            given[:] = 0.0
            mass_flux[:] = 0.0
            energy_flux[:] = 0.0
            flux = volume_flux[i, j]
            sign = 1.0 if flux > 0.0 else -1.0
            if flux > 0.0:
                d_i, d_j, a_i, a_j = i - di, j - dj, i, j
            else:
                d_i, d_j, a_i, a_j = i, j, i - di, j - dj
            face = x_all[i] if di == 1 else y_all[j]
            donor_inside = g <= d_i < g + nx and g <= d_j < g + ny
            acceptor_inside = g <= a_i < g + nx and g <= a_j < g + ny
            if flux == 0.0:
                pass
            elif not donor_inside:
                # Matter entering from outside the grid is particle-free: carried materials
                # become particles where the acceptor holds them so.
                for m in range(nmat):
                    free_share[m] = abs(mat_volume_flux[m, i, j])
                _, n, next_ident = free_materials_give(
                    face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, n, next_ident
                )
            else:
                n, next_ident = through_face(
                    face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, n, next_ident
                )
            for m in range(nmat):
                mat_volume_flux[m, i, j] = sign * given[m]
                particle_mass_flux[m, i, j] = sign * mass_flux[m]
                particle_energy_flux[m, i, j] = sign * energy_flux[m]
    return n, next_ident
