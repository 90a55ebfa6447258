"""Grid geometry: a fixed, uniform rectilinear grid with ghost layers.

Index space (shared by every field, see DESIGN.md "A suggested house"): arrays
have the node shape ``(nx + 2g + 1, ny + 2g + 1)`` with ``g = GHOSTS``, index
``[i, j]`` with ``i`` along x.  Cell ``(i, j)`` has node ``(i, j)`` as its
lower-left corner, x-face ``(i, j)`` as its left face and y-face ``(i, j)`` as
its bottom face; cell and face arrays leave their last row/column unused.
Interior cells are ``g <= i < g + nx``, ``g <= j < g + ny``; interior and
boundary nodes ``g <= i <= g + nx``, ``g <= j <= g + ny``.

Geometry ``planar``: volumes are areas per unit depth, face areas lengths.
Geometry ``rz``: x is the symmetry axis z, y the radius r; volumes and areas
are per radian (``V = dx (r_top^2 - r_bottom^2) / 2``, x-face area
``(r_top^2 - r_bottom^2) / 2``, y-face area ``dx r_face``).  Ghost cells
across the axis mirror it (their volumes are those of the cells they mirror).
"""

from dataclasses import dataclass

import numpy as np

# Three layers: the second-order fluxes of the remap on the first ghost face
# (needed by the boundary nodes' momentum remap) see two cells upwind.
# The grid kernels read it as a compile-time constant and loop from zero,
# ``for row in prange(nx): i = GHOSTS + row``: numba then proves every index
# non-negative and drops its negative-index (wraparound) test, which otherwise
# keeps the loops from vectorising (1.5-2.4x slower).  Numba's cache does not see
# a change here: delete the ``*.nbi``/``*.nbc`` files after one.
GHOSTS = 3


@dataclass(frozen=True)
class Mesh:
    """Uniform grid over ``[x0, x1] x [y0, y1]`` with ``nx x ny`` cells."""

    geometry: str
    nx: int
    ny: int
    x_nodes: np.ndarray  # (nx + 1,) interior and boundary node coordinates
    y_nodes: np.ndarray  # (ny + 1,)
    dx: float
    dy: float
    x_all: np.ndarray  # node coordinates with ghosts, (nx + 2g + 1,)
    y_all: np.ndarray  # (ny + 2g + 1,)
    volume: np.ndarray  # cell volumes, full index space
    xarea: np.ndarray  # areas of x-faces (normal along x)
    yarea: np.ndarray  # areas of y-faces
    # x_all[1] - x_all[0], y_all[1] - y_all[0] of the whole grid, the spacing the kernels
    # derive from the coordinates (so that every block of the grid has the same)
    spacing: tuple[float, float]
    y_sides: tuple[float, float]  # the whole grid's y_all[g], y_all[g + ny]: its y sides

    @property
    def rz(self) -> bool:
        return self.geometry == "rz"

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of every array of the simulation (node shape with ghosts)."""
        return (self.nx + 2 * GHOSTS + 1, self.ny + 2 * GHOSTS + 1)

    @property
    def interior(self) -> tuple[slice, slice]:
        """Index of the interior cells."""
        return (slice(GHOSTS, GHOSTS + self.nx), slice(GHOSTS, GHOSTS + self.ny))

    @property
    def nodes(self) -> tuple[slice, slice]:
        """Index of the interior and boundary nodes."""
        return (slice(GHOSTS, GHOSTS + self.nx + 1), slice(GHOSTS, GHOSTS + self.ny + 1))

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates of the interior cells, each of shape (nx, ny)."""
        xc = 0.5 * (self.x_nodes[1:] + self.x_nodes[:-1])
        yc = 0.5 * (self.y_nodes[1:] + self.y_nodes[:-1])
        return np.meshgrid(xc, yc, indexing="ij")


def build_mesh(geometry: str, x, y, cells, block=None) -> Mesh:
    """The uniform grid of a deck's ``[mesh]`` table; with ``block = (i0, j0, nx, ny)``
    the part of it holding the ``nx x ny`` interior cells from cell ``(i0, j0)`` on, with
    its ghost layers: the whole grid's cells there, mirrored only where the block's
    side is the grid's (``spsim.parallel``)."""
    nx, ny = cells
    g = GHOSTS
    dx = (x[1] - x[0]) / nx
    dy = (y[1] - y[0]) / ny
    x_all = x[0] + dx * np.arange(-g, nx + g + 1)
    y_all = y[0] + dy * np.arange(-g, ny + g + 1)
    shape = (nx + 2 * g + 1, ny + 2 * g + 1)
    # Radial measures of the cells (per radian) and of the y-faces; in the ghost
    # layers they mirror the interior, so a wall (the axis or any r = const) is
    # an exact mirror and the boundary nodes' dual cells stay symmetric.  The
    # last row/column of cell-like arrays is padding.
    if geometry == "rz":
        ring = np.abs(y_all[1:] ** 2 - y_all[:-1] ** 2) / 2.0
        radius = np.abs(y_all)
    else:
        ring = np.full(shape[1] - 1, dy)
        radius = np.ones(shape[1])
    ring = np.append(_mirror_ghosts(ring, g, ny, about_entry=False), ring[-1])
    radius = _mirror_ghosts(radius, g, ny + 1, about_entry=True)
    spacing = (float(x_all[1] - x_all[0]), float(y_all[1] - y_all[0]))
    y_sides = (float(y_all[g]), float(y_all[g + ny]))
    if block is not None:
        i0, j0, nx, ny = block
        shape = (nx + 2 * g + 1, ny + 2 * g + 1)
        x_all = x_all[i0 : i0 + shape[0]]
        y_all, ring, radius = (a[j0 : j0 + shape[1]] for a in (y_all, ring, radius))
    volume = np.broadcast_to(dx * ring, shape).copy()
    xarea = np.broadcast_to(ring, shape).copy()
    yarea = np.broadcast_to(dx * radius, shape).copy()
    return Mesh(
        geometry=geometry,
        nx=nx,
        ny=ny,
        x_nodes=x_all[g : g + nx + 1].copy(),
        y_nodes=y_all[g : g + ny + 1].copy(),
        dx=dx,
        dy=dy,
        x_all=x_all,
        y_all=y_all,
        volume=volume,
        xarea=xarea,
        yarea=yarea,
        spacing=spacing,
        y_sides=y_sides,
    )


def _mirror_ghosts(values: np.ndarray, g: int, n: int, about_entry: bool) -> np.ndarray:
    """Copy of ``values`` whose g ghost entries on each side mirror the interior ones
    (entries g .. g+n-1): about the boundary entries themselves (faces, which lie on
    the boundary) or about the boundary between entries (cells).  A grid thinner
    than the ghost layers repeats its far end."""
    mirrored = values.copy()
    for k in range(1, g + 1):
        offset = min(k if about_entry else k - 1, n - 1)
        mirrored[g - k] = values[g + offset]
        mirrored[g + n - 1 + k] = values[g + n - 1 - offset]
    return mirrored
