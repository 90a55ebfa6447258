"""Initial particles: a regular k x k sub-lattice in every cell a material occupies.

The lattice splits the material's box in the cell (the whole cell, or where
the deck's regions cut it, the bounding box of the material there) into k x k
boxes, one per particle, each centred on its particle.  Each particle of
material m in cell (i, j) takes the material's density and specific energy
there and an equal share of its volume, ``fraction * V / k^2``, so the
particles' volumes and masses sum to the material's (paper eq. 16 and eq.
8).  In rz the lattice and the equal split are the same as in planar: the
shares are then not the geometric volumes of the sub-boxes, but eq. 16 holds
exactly.  Velocities are the bilinear interpolation of the node velocities
(paper section 2: particle velocities are interpolated, not remembered).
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
) -> slice:
    """Append ``per_cell[m]`` particles (a perfect square) of each material m in
    every interior cell where ``fraction[m] > 0``; returns the slice of the new
    particles in ``store``.

    ``fraction``, ``mat_density``, ``mat_energy`` are (nmat, *mesh.shape), the
    node velocities ``xvel``, ``yvel`` mesh.shape; ``boxes`` (nmat, 4, nx, ny), the
    material's box in each interior cell (x_low, x_high, y_low, y_high;
    ``spsim.setup.material_boxes``), None for whole cells.  Particles come material by
    material, each material's cells in (i, j) order.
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
        ci, cj = ci + offset_i, cj + offset_j
        # Local coordinates of the centres of a k x k split of the unit square, per cell.
        lattice = (np.arange(k) + 0.5) / k
        lx, ly = np.meshgrid(lattice, lattice, indexing="ij")
        i, j = np.repeat(ci, count), np.repeat(cj, count)
        sx, sy = np.tile(lx.ravel(), ci.size), np.tile(ly.ravel(), ci.size)
        if boxes is None:
            x_low, x_high = mesh.x_all[i], mesh.x_all[i + 1]
            y_low, y_high = mesh.y_all[j], mesh.y_all[j + 1]
        else:
            x_low, x_high, y_low, y_high = boxes[m][:, i - offset_i, j - offset_j]
        width, height = (x_high - x_low) / k, (y_high - y_low) / k
        columns["x"].append(x_low + sx * (x_high - x_low))
        columns["y"].append(y_low + sy * (y_high - y_low))
        columns["extent_x"].append(width)
        columns["extent_y"].append(height)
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
        columns["volume"].append(fraction[m, i, j] * mesh.volume[i, j] / count)
    return store.append(**{name: np.concatenate(parts) for name, parts in columns.items()})
