"""Initial particles: a regular k x k sub-lattice in every cell a material occupies.

The lattice splits the material's box in the cell (the whole cell, or where
the deck's regions cut it, the bounding box of the material there) into k x k
boxes, one per particle, each centred on its particle; with one particle per
cell, a material the cut leaves as an L gets one particle for each of its two
boxes.  Each particle of material m in cell (i, j) takes the material's
density and specific energy there and an equal share of its box's part of its
volume, ``fraction * V / k^2`` for one box, so the particles' volumes and
masses sum to the material's (paper eq. 16 and eq. 8).  In rz the lattice
and the equal split are the same as in planar: the shares are then not the
geometric volumes of the sub-boxes, but eq. 16 holds exactly.  Velocities
are the bilinear interpolation of the node velocities (paper section 2:
particle velocities are interpolated, not remembered).
"""

from collections.abc import Mapping
from math import isqrt

import numpy as np

from spsim.mesh import Mesh
from spsim.particles.store import FIELDS, ParticleStore


def bilinear(nodal: np.ndarray, i: np.ndarray, j: np.ndarray, sx: np.ndarray, sy: np.ndarray):
    """Bilinear interpolation of a node array at local coordinates (sx, sy) in [0, 1]^2
    of cells (i, j) (node (i, j) is the cell's lower-left corner)."""
    return (
        (1.0 - sx) * (1.0 - sy) * nodal[i, j]
        + sx * (1.0 - sy) * nodal[i + 1, j]
        + (1.0 - sx) * sy * nodal[i, j + 1]
        + sx * sy * nodal[i + 1, j + 1]
    )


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
) -> slice:
    """Append ``per_cell[m]`` particles (a perfect square) of each material m in
    every interior cell where ``fraction[m] > 0``; returns the slice of the new
    particles in ``store``.

    ``fraction``, ``mat_density``, ``mat_energy`` are (nmat, *mesh.shape), the
    node velocities ``xvel``, ``yvel`` mesh.shape; ``boxes`` (nmat, 2, 4, nx, ny) and
    ``shares`` (nmat, 2, nx, ny), the material's boxes in each interior cell (x_low,
    x_high, y_low, y_high) and their parts of its volume
    (``spsim.setup.material_boxes``), None for whole cells.  With one particle per
    cell, each box with a part gets one; with more, the lattice fills the bounding box
    of both.  Particles come material by material and box by box, each in (i, j)
    order.
    """
    interior = mesh.interior
    offset_i, offset_j = interior[0].start, interior[1].start
    names = (
        "x",
        "y",
        "u",
        "v",
        "material",
        "cell_i",
        "cell_j",
        "density",
        "energy",
        "volume",
        "extent_x",
        "extent_y",
    )
    columns = {name: [np.zeros(0, dtype=FIELDS[name])] for name in names}
    for m, count in sorted(per_cell.items()):
        k = isqrt(count)
        if count < 1 or k * k != count:
            raise ValueError(f"particles per cell of material {m} must be a perfect square >= 1")
        ci, cj = np.nonzero(fraction[m][interior] > 0.0)
        if boxes is None:  # the whole cells
            x_low, x_high = mesh.x_nodes[ci], mesh.x_nodes[ci + 1]
            y_low, y_high = mesh.y_nodes[cj], mesh.y_nodes[cj + 1]
            pieces = [((x_low, x_high, y_low, y_high), np.ones(ci.size))]
        elif k == 1:  # a particle for each of the material's boxes (two in an L)
            pieces = [(boxes[m, b][:, ci, cj], shares[m, b][ci, cj]) for b in range(2)]
        else:  # a lattice in the bounding box of both
            first, second = boxes[m, 0][:, ci, cj], boxes[m, 1][:, ci, cj]
            bounds = (np.minimum(first[0], second[0]), np.maximum(first[1], second[1]),
                      np.minimum(first[2], second[2]), np.maximum(first[3], second[3]))  # fmt: skip
            pieces = [(bounds, np.ones(ci.size))]
        # Local coordinates of the centres of a k x k split of the unit square.
        lattice = (np.arange(k) + 0.5) / k
        lx, ly = np.meshgrid(lattice, lattice, indexing="ij")
        for (x_low, x_high, y_low, y_high), share in pieces:
            here = share > 0.0
            c_i, c_j = ci[here] + offset_i, cj[here] + offset_j
            i, j = np.repeat(c_i, count), np.repeat(c_j, count)
            sx, sy = np.tile(lx.ravel(), c_i.size), np.tile(ly.ravel(), c_i.size)
            x_low, x_high = np.repeat(x_low[here], count), np.repeat(x_high[here], count)
            y_low, y_high = np.repeat(y_low[here], count), np.repeat(y_high[here], count)
            columns["x"].append(x_low + sx * (x_high - x_low))
            columns["y"].append(y_low + sy * (y_high - y_low))
            columns["extent_x"].append((x_high - x_low) / k)
            columns["extent_y"].append((y_high - y_low) / k)
            # Local coordinates of the particles in their cells, for the velocities.
            sx = (columns["x"][-1] - mesh.x_all[i]) / (mesh.x_all[i + 1] - mesh.x_all[i])
            sy = (columns["y"][-1] - mesh.y_all[j]) / (mesh.y_all[j + 1] - mesh.y_all[j])
            columns["u"].append(bilinear(xvel, i, j, sx, sy))
            columns["v"].append(bilinear(yvel, i, j, sx, sy))
            columns["material"].append(np.full(i.size, m))
            columns["cell_i"].append(i)
            columns["cell_j"].append(j)
            columns["density"].append(mat_density[m, i, j])
            columns["energy"].append(mat_energy[m, i, j])
            part = np.repeat(share[here], count)
            columns["volume"].append(part * fraction[m, i, j] * mesh.volume[i, j] / count)
    return store.append(**{name: np.concatenate(parts) for name, parts in columns.items()})
