"""Pieces of the MPI decomposition (spsim.mpi) that run in one process."""

import numpy as np
import pytest


@pytest.mark.parametrize("geometry", ["planar", "rz"])
def test_a_block_mesh_is_the_whole_grid_there(geometry):
    """A block's coordinates, volumes and areas, ghosts included, are the whole grid's
    (mirrored only at the grid's sides), and its stencil spacing is the grid's."""
    from spsim.mesh import GHOSTS, build_mesh

    whole = build_mesh(geometry, (0.0, 3.0), (0.0, 2.0), (30, 20))
    block = build_mesh(geometry, (0.0, 3.0), (0.0, 2.0), (30, 20), block=(10, 7, 11, 13))
    g = GHOSTS
    assert (block.nx, block.ny) == (11, 13) and block.shape == (11 + 2 * g + 1, 13 + 2 * g + 1)
    rows, columns = slice(10, 10 + block.shape[0]), slice(7, 7 + block.shape[1])
    assert np.array_equal(block.x_all, whole.x_all[rows])
    assert np.array_equal(block.y_all, whole.y_all[columns])
    for name in ("volume", "xarea", "yarea"):
        assert np.array_equal(getattr(block, name), getattr(whole, name)[rows, columns]), name
    assert np.array_equal(block.x_nodes, whole.x_nodes[10:22])
    assert (
        block.spacing
        == whole.spacing
        == (whole.x_all[1] - whole.x_all[0], whole.y_all[1] - whole.y_all[0])
    )
