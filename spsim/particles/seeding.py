"""Initial particles: a regular k x k sub-lattice in every cell a material occupies.

The lattice splits the material's box in the cell (the whole cell, or where
the deck's regions cut it, the bounding box of the material there) into k x k
boxes, one per particle, each centred on its particle; with one particle per
cell, a material the cut leaves as an L gets one particle for each of its two
boxes.  Where a slanted or curved interface cuts the material's box, the
box's line (``spsim.setup.material_cuts``) cuts each of the k x k boxes too.
Each particle of material m in cell (i, j) takes the material's
density and specific energy there and an equal share of its box's part of its
volume, ``fraction * V / k^2`` for one box (for a cut box, the share of its
piece's volume), so the particles' volumes and
masses sum to the material's (paper eq. 16 and eq. 8).  In rz the lattice
and the equal split are the same as in planar: the shares are then not the
geometric volumes of the sub-boxes, but eq. 16 holds exactly.  Velocities
are the bilinear interpolation of the node velocities (paper section 2:
particle velocities are interpolated, not remembered).
"""

from collections.abc import Mapping
from math import isqrt

import numba
import numpy as np

from spsim.mesh import Mesh
from spsim.particles.pieces import piece_measure, sub_line
from spsim.particles.store import FIELDS, ParticleStore

# `seed_particles` seeds this many cells at a time.
SEEDED_CELLS = 1 << 16


def bilinear(nodal: np.ndarray, i: np.ndarray, j: np.ndarray, sx: np.ndarray, sy: np.ndarray):
    """Bilinear interpolation of a node array at local coordinates (sx, sy) in [0, 1]^2
    of cells (i, j) (node (i, j) is the cell's lower-left corner)."""
    return (
        (1.0 - sx) * (1.0 - sy) * nodal[i, j]
        + sx * (1.0 - sy) * nodal[i + 1, j]
        + (1.0 - sx) * sy * nodal[i, j + 1]
        + sx * sy * nodal[i + 1, j + 1]
    )


@numba.njit(cache=True)
def lattice_cuts(k, sx, sy, x_low, x_high, y_low, y_high, radial, cuts, measures):
    """The lines of the k x k boxes of cut boxes: particle p's box is the one centred on
    local coordinates (sx[p], sy[p]) of the box [x_low, x_high] x [y_low, y_high] whose
    line is ``cuts[p]`` (overwritten with the small box's line); ``measures[p]``
    receives the volume of its piece."""
    for p in range(sx.size):
        s0, t0 = sx[p] - 0.5 / k, sy[p] - 0.5 / k
        a, b, c = sub_line(cuts[p, 0], cuts[p, 1], cuts[p, 2], s0, s0 + 1.0 / k, t0, t0 + 1.0 / k)
        cuts[p, 0], cuts[p, 1], cuts[p, 2] = a, b, c
        width, height = (x_high[p] - x_low[p]) / k, (y_high[p] - y_low[p]) / k
        low_x, low_y = x_low[p] + s0 * k * width, y_low[p] + t0 * k * height
        measures[p] = piece_measure(low_x, low_x + width, low_y, low_y + height, a, b, c, radial)


def seed_particles(
    mesh: Mesh,
    fraction: np.ndarray,
    mat_density: np.ndarray,
    mat_energy: np.ndarray,
    xvel: np.ndarray,
    yvel: np.ndarray,
    per_cell: Mapping[int, int],
    store: ParticleStore,
    boxes: np.ndarray | None = None,
    shares: np.ndarray | None = None,
    cuts: np.ndarray | None = None,
) -> slice:
    """Append ``per_cell[m]`` particles (a perfect square) of each material m in
    every interior cell where ``fraction[m] > 0``; returns the slice of the new
    particles in ``store``.

    ``fraction``, ``mat_density``, ``mat_energy`` are (nmat, *mesh.shape), the
    node velocities ``xvel``, ``yvel`` mesh.shape; ``boxes`` (nmat, 2, 4, nx, ny) and
    ``shares`` (nmat, 2, nx, ny), the material's boxes in each interior cell (x_low,
    x_high, y_low, y_high) and their parts of its volume
    (``spsim.setup.material_boxes``), None for whole cells, and ``cuts`` (nmat, 2, 3,
    nx, ny) the lines cutting them.  With one particle per cell, each box with a part
    gets one; with more, the lattice fills the bounding box of both (cut by the first
    box's line, which only a single box has).  Particles come material by material and
    box by box, each in (i, j) order; a small box of a cut box that holds none of its
    piece gets none.
    """
    interior = mesh.interior
    offset_i, offset_j = interior[0].start, interior[1].start
    seeded_from = len(store)
    for m, count in sorted(per_cell.items()):
        k = isqrt(count)
        if count < 1 or k * k != count:
            raise ValueError(f"particles per cell of material {m} must be a perfect square >= 1")
        ci, cj = np.nonzero(fraction[m][interior] > 0.0)
        if boxes is None:  # the whole cells
            x_low, x_high = mesh.x_nodes[ci], mesh.x_nodes[ci + 1]
            y_low, y_high = mesh.y_nodes[cj], mesh.y_nodes[cj + 1]
            whole = np.zeros((3, ci.size))
            pieces = [((x_low, x_high, y_low, y_high), np.ones(ci.size), whole)]
        elif k == 1:  # a particle for each of the material's boxes (two in an L)
            pieces = [
                (boxes[m, b][:, ci, cj], shares[m, b][ci, cj], cuts[m, b][:, ci, cj])
                for b in range(2)
            ]
        else:  # a lattice in the bounding box of both
            first, second = boxes[m, 0][:, ci, cj], boxes[m, 1][:, ci, cj]
            bounds = (np.minimum(first[0], second[0]), np.maximum(first[1], second[1]),
                      np.minimum(first[2], second[2]), np.maximum(first[3], second[3]))  # fmt: skip
            pieces = [(bounds, np.ones(ci.size), cuts[m, 0][:, ci, cj])]
        for box, share, cut in pieces:
            here = np.flatnonzero(share > 0.0)
            # a run of cells at a time into the store: all at once, their temporaries
            # held several times the particles' memory (the set-up's peak)
            for run in range(0, here.size, SEEDED_CELLS):
                cells = here[run : run + SEEDED_CELLS]
                seeded = _lattice(
                    mesh, m, k, ci[cells] + offset_i, cj[cells] + offset_j,
                    [side[cells] for side in box], share[cells], cut[:, cells], fraction,
                    mat_density, mat_energy, xvel, yvel,
                )  # fmt: skip
                some = seeded["volume"] > 0.0  # a small box of a cut box may hold none
                store.append(**{name: values[some] for name, values in seeded.items()})
    return slice(seeded_from, len(store))


def _lattice(mesh, m, k, c_i, c_j, box, share, cut, fraction, mat_density, mat_energy,
             xvel, yvel) -> dict[str, np.ndarray]:  # fmt: skip
    """The k x k particles of material m in each of the cells (c_i, c_j): the lattice of
    the cells' boxes ``box`` (x_low, x_high, y_low, y_high) cut by the lines ``cut``
    (3 x cells), holding ``share`` of the material's volume (`seed_particles`), in cell
    order, each cell's in lattice order; their fields by name."""
    count = k * k
    # Local coordinates of the centres of a k x k split of the unit square.
    lattice = (np.arange(k) + 0.5) / k
    lx, ly = np.meshgrid(lattice, lattice, indexing="ij")
    i, j = np.repeat(c_i, count), np.repeat(c_j, count)
    sx, sy = np.tile(lx.ravel(), c_i.size), np.tile(ly.ravel(), c_i.size)
    x_low, x_high, y_low, y_high = (np.repeat(side, count) for side in box)
    lines = np.ascontiguousarray(np.repeat(cut, count, axis=1).T)
    part = np.repeat(share, count)
    volume = part * fraction[m, i, j] * mesh.volume[i, j] / count
    sliced = np.any(lines != 0.0, axis=1)
    if sliced.any():  # the cut boxes' small boxes: their lines, their pieces' shares
        measures = np.zeros(i.size)
        lattice_cuts(k, sx, sy, x_low, x_high, y_low, y_high, mesh.rz, lines, measures)
        pieces_sum = np.bincount(np.repeat(np.arange(c_i.size), count), measures)
        by_piece = measures / np.repeat(pieces_sum, count)
        by_piece = part * by_piece * fraction[m, i, j] * mesh.volume[i, j]
        volume = np.where(sliced, by_piece, volume)
    x, y = x_low + sx * (x_high - x_low), y_low + sy * (y_high - y_low)
    # Local coordinates of the particles in their cells, for the velocities.
    sx = (x - mesh.x_all[i]) / (mesh.x_all[i + 1] - mesh.x_all[i])
    sy = (y - mesh.y_all[j]) / (mesh.y_all[j + 1] - mesh.y_all[j])
    return {
        "x": x, "y": y, "u": bilinear(xvel, i, j, sx, sy), "v": bilinear(yvel, i, j, sx, sy),
        "material": np.full(i.size, m, dtype=FIELDS["material"]), "cell_i": i, "cell_j": j,
        "density": mat_density[m, i, j], "energy": mat_energy[m, i, j], "volume": volume,
        "extent_x": (x_high - x_low) / k, "extent_y": (y_high - y_low) / k,
        "cut_s": lines[:, 0], "cut_t": lines[:, 1], "cut_d": lines[:, 2],
    }  # fmt: skip
