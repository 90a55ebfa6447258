"""Ghost layers: each fill mode against hand-built expectations."""

import numpy as np
import pytest

from spsim.hydro.boundary import ALL_SIDES, COPY, EVEN, FIXED, MIRROR, ODD, XMIN, YMAX
from spsim.hydro.boundary import fill_ghosts as fill_stack
from spsim.mesh import GHOSTS as G


def fill_ghosts(field, nx, ny, node, modes, values):
    """One field's ghosts on all four sides."""
    fill_stack(field[np.newaxis], nx, ny, node, modes, values[np.newaxis], ALL_SIDES, XMIN, YMAX)


def numbered(nx, ny):
    """A node-shaped array whose interior holds distinct values, ghosts NaN."""
    field = np.full((nx + 2 * G + 1, ny + 2 * G + 1), np.nan)
    return field


def test_cell_mirror_copy_fixed():
    nx, ny = 4, 5
    field = numbered(nx, ny)
    interior = np.arange(nx * ny, dtype=float).reshape(nx, ny) + 1.0
    field[G : G + nx, G : G + ny] = interior
    modes = np.array([MIRROR, COPY, FIXED, MIRROR])
    fill_ghosts(field, nx, ny, False, modes, np.array([0.0, 0.0, 7.0, 0.0]))
    for k in range(1, G + 1):
        # xmin mirrors about the face: ghost G-k holds cell G+k-1.
        np.testing.assert_array_equal(field[G - k, G : G + ny], interior[k - 1])
        # xmax copies the last cell.
        np.testing.assert_array_equal(field[G + nx - 1 + k, G : G + ny], interior[-1])
        # ymin is fixed (over every column, corners included), ymax mirrors.
        assert np.all(field[:, G - k] == 7.0)
        np.testing.assert_array_equal(field[G : G + nx, G + ny - 1 + k], interior[:, ny - k])


def test_node_odd_even_fixed():
    nx, ny = 4, 3
    field = numbered(nx, ny)
    interior = np.arange((nx + 1) * (ny + 1), dtype=float).reshape(nx + 1, ny + 1) + 1.0
    field[G : G + nx + 1, G : G + ny + 1] = interior
    modes = np.array([ODD, EVEN, FIXED, COPY])
    fill_ghosts(field, nx, ny, True, modes, np.array([0.0, 0.0, 2.5, 0.0]))
    rows = slice(G + 1, G + ny)  # rows away from the y sides' overrides
    assert np.all(field[G, rows] == 0.0)  # odd: the boundary node is zero
    for k in range(1, G + 1):
        np.testing.assert_array_equal(field[G - k, rows], -interior[k, 1:ny])
        np.testing.assert_array_equal(field[G + nx + k, rows], interior[nx - k, 1:ny])
        assert np.all(field[:, G - k] == 2.5)  # fixed: ghosts ...
        np.testing.assert_array_equal(field[:, G + ny + k], field[:, G + ny])
    assert np.all(field[:, G] == 2.5)  # ... and the boundary node


@pytest.mark.parametrize("ny", [1, 2])
def test_thin_grid_mirror_stays_inside(ny):
    """A grid thinner than the ghost layers mirrors its far end instead of reading ghosts."""
    nx = 3
    field = numbered(nx, ny)
    field[G : G + nx, G : G + ny] = np.arange(nx * ny, dtype=float).reshape(nx, ny) + 1.0
    modes = np.array([MIRROR, MIRROR, MIRROR, MIRROR])
    fill_ghosts(field, nx, ny, False, modes, np.zeros(4))
    used = field[: nx + 2 * G, : ny + 2 * G]
    assert np.all(np.isfinite(used))
    assert set(np.unique(used[G, :])) <= set(field[G, G : G + ny])
