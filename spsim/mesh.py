"""Grid geometry: a fixed, uniform rectilinear grid with ghost layers.

Index space (shared by every field, see DESIGN.md "A suggested house"): arrays
have the node shape ``(nx + 2g + 1, ny + 2g + 1)`` with ``g = GHOSTS``, index
``[i, j]`` with ``i`` along x.  Cell ``(i, j)`` has node ``(i, j)`` as its
lower-left corner, x-face ``(i, j)`` as its left face and y-face ``(i, j)`` as
its bottom face; cell and face arrays leave their last row/column unused.
Interior cells are ``g <= i < g + nx``, ``g <= j < g + ny``; interior and
boundary nodes ``g <= i <= g + nx``, ``g <= j <= g + ny``.

Geometry ``planar``: volumes are areas per unit depth, face areas are lengths.
"""

from dataclasses import dataclass

import numpy as np

# Three layers: the second-order fluxes of the remap on the first ghost face
# (needed by the boundary nodes' momentum remap) see two cells upwind.
GHOSTS = 3


@dataclass(frozen=True)
class Mesh:
    """Uniform planar grid over ``[x0, x1] x [y0, y1]`` with ``nx x ny`` cells."""

    nx: int
    ny: int
    x_nodes: np.ndarray  # (nx + 1,) interior and boundary node coordinates
    y_nodes: np.ndarray  # (ny + 1,)
    dx: float
    dy: float
    volume: np.ndarray  # cell volumes, full index space
    xarea: np.ndarray  # areas of x-faces (normal along x)
    yarea: np.ndarray  # areas of y-faces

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


def planar_mesh(x: tuple[float, float], y: tuple[float, float], cells: tuple[int, int]) -> Mesh:
    """Build the uniform planar grid of a deck's ``[mesh]`` table."""
    nx, ny = cells
    x_nodes = np.linspace(x[0], x[1], nx + 1)
    y_nodes = np.linspace(y[0], y[1], ny + 1)
    dx = (x[1] - x[0]) / nx
    dy = (y[1] - y[0]) / ny
    shape = (nx + 2 * GHOSTS + 1, ny + 2 * GHOSTS + 1)
    return Mesh(
        nx=nx,
        ny=ny,
        x_nodes=x_nodes,
        y_nodes=y_nodes,
        dx=dx,
        dy=dy,
        volume=np.full(shape, dx * dy),
        xarea=np.full(shape, dy),
        yarea=np.full(shape, dx),
    )
