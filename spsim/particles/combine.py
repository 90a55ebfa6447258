"""Particle combination (paper section 8), once per cycle after both sweeps.

Two particles of one material in one cell are combined when one is a daughter
of the other, when they are daughters of one mother, when they are closer
than ``merge_distance`` cell sizes, when one is smaller than
``small_volume`` of the cell's volume, or while the cell holds more than
``max_per_cell`` of them; a particle made from a particle-free donor's flux
(an inflow, section 7 fig. 6b) joins its nearest neighbour at once.  The
combined particle conserves mass, energy and volume (eq. 18); it sits at the
mother's place when a daughter rejoins her, else at the mass-weighted mean
place (eq. 17), and keeps the lineage of the mother, or of the heavier one.
"""

import numba

from spsim.particles.transport import CREATED, REMOVED


@numba.njit(cache=True)
def combine_particles(
    offsets, cell_volume_flat, cell_size, merge_distance, small_volume, max_per_cell,
    x, y, u, v, material, cell_i, density, energy, volume, mother, daughter, ident,
    x0, y0, peak_pressure,
):  # fmt: skip
    """Apply the combination criteria in every cell (particles sorted by cell, CSR
    ``offsets``), then the count limit; combined-away particles get
    ``cell_i = REMOVED``.  The criteria's constants are per material.

    ``merge`` and ``nearest`` are inner functions, which numba inlines: a call
    to a separate kernel increfs and decrefs every array it is given (~10 ns
    each), more than a merge's own work.
    """

    def merge(keep, gone, at_mother):
        """Combine particle ``gone`` into ``keep`` (eqs. 17, 18)."""
        m_keep = density[keep] * volume[keep]
        m_gone = density[gone] * volume[gone]
        mass = m_keep + m_gone
        w = m_gone / mass if mass > 0.0 else 0.5
        if not at_mother:
            x[keep] += (x[gone] - x[keep]) * w
            y[keep] += (y[gone] - y[keep]) * w
        u[keep] += (u[gone] - u[keep]) * w
        v[keep] += (v[gone] - v[keep]) * w
        energy[keep] = (energy[keep] * m_keep + energy[gone] * m_gone) / mass if mass > 0.0 else 0.0
        new_volume = volume[keep] + volume[gone]
        density[keep] = mass / new_volume
        volume[keep] = new_volume
        peak_pressure[keep] = max(peak_pressure[keep], peak_pressure[gone])
        if not at_mother and m_gone > m_keep:
            ident[keep], mother[keep], daughter[keep] = ident[gone], mother[gone], daughter[gone]
            x0[keep], y0[keep] = x0[gone], y0[gone]
        if mother[keep] == CREATED:
            mother[keep] = -1
        cell_i[gone] = REMOVED

    def nearest(p, start, stop):
        """The particle of p's material in p's cell nearest to p (-1 if none)."""
        best = -1
        best_d2 = 0.0
        for q in range(start, stop):
            if q == p or cell_i[q] == REMOVED or material[q] != material[p]:
                continue
            d2 = (x[q] - x[p]) ** 2 + (y[q] - y[p]) ** 2
            if best < 0 or d2 < best_d2:
                best, best_d2 = q, d2
        return best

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
                if (
                    mother[p] == CREATED
                    or volume[p] < small_volume[material[p]] * (cell_volume_flat[cell])
                ):
                    q = nearest(p, start, stop)
                    if q >= 0:
                        merge(q, p, False)
                        merged = True
                        continue
                for q in range(p + 1, stop):
                    if cell_i[q] == REMOVED or material[q] != material[p]:
                        continue
                    q_of_p = daughter[q] and mother[q] == ident[p]
                    p_of_q = daughter[p] and mother[p] == ident[q]
                    sisters = daughter[p] and daughter[q] and mother[p] == mother[q]
                    close2 = (merge_distance[material[p]] * cell_size) ** 2
                    near = (x[q] - x[p]) ** 2 + (y[q] - y[p]) ** 2 < close2
                    if q_of_p:
                        merge(p, q, True)
                    elif p_of_q:
                        merge(q, p, True)
                    elif sisters or near:
                        merge(p, q, False)
                    else:
                        continue
                    merged = True
                    break

    # While a material has more than its max_per_cell particles in a cell, its
    # smallest particle there joins its nearest neighbour (cells do not interact,
    # so this can follow the criteria in all cells).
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
                merge(nearest(smallest, start, stop), smallest, False)
