"""Particle transport through the faces of one directional sweep: the
monotonic split-particle algorithm (paper sections 5, 6) and, with splitting
off, the classical PIC transport it is compared with.

A particle crosses a face when its coordinate along the sweep lies beyond the
face of its logical cell on the side the face's flux leaves through; it then
changes logical cell (its true position stays, section 5.2).

Per face, the grid's volume flux dV is shared as the standard (PLIC) scheme
shares it: the particle-free materials of the donor give their PLIC
parts of the swept strip (section 6), and the particles must give the rest,
dV_p (all of dV in a cell of particle materials only) -- "the volume of matter
flowing out of the cell corresponds to the volume calculated according to
standard schemes" (the paper's abstract).  With crossing volume S (eq. 11):

* S >= dV_p: every crossing particle splits; the mother moves with
  V dV_p / S (eq. 12), a daughter of the rest stays on the face (eq. 13);
* S < dV_p: the crossing particles move whole, and the rest is taken from the
  donor's particles nearest to the face (those of the acceptor's material
  first when the acceptor is pure, section 5.1), split as needed: a daughter
  of the missing volume moves onto the face.

PIC moves crossing particles whole, whatever dV_p is, and the particle-free
materials give their PLIC parts.  A particle leaving the grid, or entering a
cell that holds its material without particles (section 7, fig. 6a), is
removed (its mass and energy join the cell's grid state); a carried material
entering from a donor that holds it without particles (an inflow, or a cell
outside the near-interface band) becomes a new particle on the face (fig. 6b)
that the combination step merges.
Daughters carry the ident of the original mother (section 5.2).
"""

import numba
import numpy as np

CREATED = -2  # ``mother`` of a particle made from a particle-free donor's flux
REMOVED = -1  # ``cell_i`` of a particle that left the grid


@numba.njit(cache=True, inline="always")
def _face_centre(di, face, x_all, y_all, i, j):
    """The centre of the sweep's face at ``face`` of cell (i, j): where daughters sit
    ("coordinates on the cell side", section 5.1)."""
    if di == 1:
        return face, 0.5 * (y_all[j] + y_all[j + 1])
    return 0.5 * (x_all[i] + x_all[i + 1]), face


@numba.njit(cache=True, inline="always")
def _beyond(p, di, x, y, face, sign):
    """Whether particle p lies beyond ``face`` on the side ``sign`` points to."""
    coordinate = x[p] if di == 1 else y[p]
    return sign * (coordinate - face) > 0.0


@numba.njit(cache=True)
def transport_sweep(
    di, dj, split, g, nx, ny, x_all, y_all, volume_flux, carried, holds, mat_density,
    mat_energy, offsets, nj,
    x, y, u, v, material, cell_i, cell_j, density, energy, volume, mother, daughter, ident,
    x0, y0, peak_pressure, moved, n, next_ident,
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
    removed into that cell's grid state (fig. 6a).  Particles are sorted by cell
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
    for p in range(n):
        moved[p] = False
    given = np.zeros(nmat)
    mass_flux = np.zeros(nmat)
    energy_flux = np.zeros(nmat)

    def split_off(p, n, next_ident, piece, at_x, at_y, ci, cj):
        """Split volume ``piece`` off particle p into a new daughter (slot n) at (at_x, at_y)
        in cell (ci, cj): same state, and she remembers the original mother (section 5.2).
        Returns n, next_ident."""
        volume[p] -= piece
        x[n], y[n], u[n], v[n] = at_x, at_y, u[p], v[p]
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

    def create(m, share, rho, e, at_x, at_y, a_i, a_j, n, next_ident):
        """A particle-free donor's flux ``share`` of material m (state rho, e) becomes a
        new particle on the face in cell (a_i, a_j), marked CREATED so that the
        combination step joins it to a neighbour at once (section 7, fig. 6b).
        Returns n, next_ident."""
        x[n], y[n], u[n], v[n] = at_x, at_y, 0.0, 0.0
        material[n] = m
        cell_i[n], cell_j[n] = a_i, a_j
        density[n], energy[n], volume[n] = rho, e, share
        mother[n] = CREATED
        daughter[n] = False
        ident[n] = next_ident
        x0[n], y0[n], peak_pressure[n] = at_x, at_y, 0.0
        moved[n] = True
        mass_flux[m] += share * rho
        energy_flux[m] += share * rho * e
        return n + 1, next_ident + 1

    def material_gives(m, target, face, sign, d_i, d_j, a_i, a_j, inside, start, stop,
                       n, next_ident):  # fmt: skip
        """The particles of material m in donor (d_i, d_j) (``start:stop``) give volume
        ``target`` through the face into (a_i, a_j) (removed unless ``inside``).
        Returns n, next_ident."""
        crossing = 0.0
        for p in range(start, stop):
            if material[p] == m and not moved[p] and _beyond(p, di, x, y, face, sign):
                crossing += volume[p]
        if crossing >= target:
            # delta V <= 0: every crossing particle splits (eqs. 12, 13).
            ratio = target / crossing
            for p in range(start, stop):
                if material[p] != m or moved[p] or not _beyond(p, di, x, y, face, sign):
                    continue
                stay = volume[p] * (1.0 - ratio)
                mover = p
                if stay > 0.0:
                    at_x, at_y = _face_centre(di, face, x_all, y_all, d_i, d_j)
                    n, next_ident = split_off(p, n, next_ident, stay, at_x, at_y, d_i, d_j)
                    # The daughter takes the mother's slot, so she stays among the donor's
                    # particles (its other face may need her); the mother moves from the
                    # new slot.
                    mover = n - 1
                    swap(p, mover)
                    moved[p] = False  # on the face, not beyond it: free for the other face
                    if not inside:  # her mother is removed: she becomes ordinary
                        daughter[p] = False
                        mother[p] = -1
                move(mover, a_i, a_j, inside)
            return n, next_ident
        for p in range(start, stop):
            if material[p] == m and not moved[p] and _beyond(p, di, x, y, face, sign):
                move(p, a_i, a_j, inside)
        # delta V > 0: the particles nearest the face make up the rest (section 5.1).
        missing = target - crossing
        while missing > 0.0:
            best = -1
            best_distance = 0.0
            for p in range(start, stop):
                if material[p] != m or moved[p]:
                    continue
                distance = abs((x[p] if di == 1 else y[p]) - face)
                if best < 0 or distance < best_distance:
                    best, best_distance = p, distance
            if best < 0:
                break  # the donor has no particle of m left: its volume cannot be made up
            at_x, at_y = _face_centre(di, face, x_all, y_all, d_i, d_j)
            if volume[best] <= missing:
                missing -= volume[best]
                x[best], y[best] = at_x, at_y
                move(best, a_i, a_j, inside)
            else:
                n, next_ident = split_off(best, n, next_ident, missing, at_x, at_y, a_i, a_j)
                move(n - 1, a_i, a_j, inside)
                missing = 0.0
        return n, next_ident

    def through_face(face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, n, next_ident):
        """Interior donor (d_i, d_j) gives its flux through face (i, j): sections 5.1, 6, 7.

        Every material gives its part of the flux as the standard (PLIC) scheme shares
        it (``mat_volume_flux``): particle-free materials directly, particle materials
        through their particles.  PIC moves the crossing particles whole instead.  A
        carried material the donor holds without particles flows as grid matter,
        becoming a particle if the acceptor holds it with particles (fig. 6b).
        Returns n, next_ident.
        """
        start, stop = offsets[d_i * nj + d_j], offsets[d_i * nj + d_j + 1]
        for m in range(nmat):
            share = abs(mat_volume_flux[m, i, j])
            if not carried[m]:
                given[m] += share
            elif not holds[m, d_i, d_j]:
                given[m] += share
                if share > 0.0 and acceptor_inside and holds[m, a_i, a_j]:
                    at_x, at_y = _face_centre(di, face, x_all, y_all, a_i, a_j)
                    n, next_ident = create(
                        m, share, mat_density[m, d_i, d_j], mat_energy[m, d_i, d_j], at_x,
                        at_y, a_i, a_j, n, next_ident,
                    )  # fmt: skip
                else:
                    particle_face[m, i, j] = False  # grid to grid: the grid's flux
        if not split:
            for p in range(start, stop):
                if not moved[p] and _beyond(p, di, x, y, face, sign):
                    move(p, a_i, a_j, acceptor_inside)
            return n, next_ident
        for m in range(nmat):
            target = abs(mat_volume_flux[m, i, j])
            if carried[m] and holds[m, d_i, d_j] and target > 0.0:
                # Into a cell holding m without particles, the particles are removed into
                # its grid state (fig. 6a).
                inside = acceptor_inside and holds[m, a_i, a_j]
                n, next_ident = material_gives(
                    m, target, face, sign, d_i, d_j, a_i, a_j, inside, start, stop, n,
                    next_ident,
                )  # fmt: skip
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
                # Matter entering from outside the grid: carried materials become particles.
                at_x, at_y = _face_centre(di, face, x_all, y_all, a_i, a_j)
                for m in range(nmat):
                    share = abs(mat_volume_flux[m, i, j])
                    given[m] = share
                    if not carried[m] or share == 0.0:
                        continue
                    if not holds[m, a_i, a_j]:
                        particle_face[m, i, j] = False  # grid to grid: the grid's flux
                        continue
                    n, next_ident = create(
                        m, share, mat_density[m, d_i, d_j], mat_energy[m, d_i, d_j], at_x,
                        at_y, a_i, a_j, n, next_ident,
                    )  # fmt: skip
            else:
                n, next_ident = through_face(
                    face, sign, d_i, d_j, a_i, a_j, acceptor_inside, i, j, n, next_ident
                )
            for m in range(nmat):
                mat_volume_flux[m, i, j] = sign * given[m]
                particle_mass_flux[m, i, j] = sign * mass_flux[m]
                particle_energy_flux[m, i, j] = sign * energy_flux[m]
    return n, next_ident
