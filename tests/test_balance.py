"""The load balance's work count and its sides (``spsim.mpi.balance``), without MPI;
runs whose blocks move: ``tests/test_mpi.py``."""

import numpy as np

from spsim.mesh import GHOSTS
from spsim.mpi.balance import (
    CELL_WORK,
    MOVING_WORK,
    PARTICLE_WORK,
    balanced_ranges,
    block_work,
    heaviest,
)
from spsim.mpi.layout import split


def test_a_block_counts_each_cell_its_particles_and_the_flow_by_column_and_row():
    """A 2 x 3 block (one ghost layer's worth of index space around it): one particle in
    cell (0, 0), three in (1, 2), whose far corner node moves; columns and rows summed by
    hand."""
    g, nx, ny = GHOSTS, 2, 3
    shape = (nx + 2 * g + 1, ny + 2 * g + 1)
    counts = np.zeros(shape, np.int64)
    counts[g, g], counts[g + 1, g + 2] = 1, 3
    offsets = np.concatenate(([0], np.cumsum(counts.ravel())))
    xvel, yvel = np.zeros(shape), np.zeros(shape)
    yvel[g + 2, g + 3] = -0.5  # the node at the top right of cell (1, 2)
    column, row = np.zeros(nx, np.int64), np.zeros(ny, np.int64)
    block_work(offsets, shape[1], g, nx, ny, xvel, yvel, column, row)
    still, moving = PARTICLE_WORK, PARTICLE_WORK + MOVING_WORK
    assert list(column) == [3 * CELL_WORK + still, 3 * CELL_WORK + 3 * moving]
    assert list(row) == [2 * CELL_WORK + still, 2 * CELL_WORK, 2 * CELL_WORK + 3 * moving]


def test_work_the_same_in_every_column_keeps_the_even_split_as_heavy():
    for cells, parts in ((512, 2), (513, 2), (100, 7), (9, 3)):
        work = np.full(cells, 5, np.int64)
        ranges = balanced_ranges(work, parts, GHOSTS)
        assert heaviest(work, ranges) == heaviest(work, split(cells, parts))


def test_the_sides_share_the_work_and_each_range_is_wide_enough():
    # the first 40 columns carry 9 times the rest's work a column: their share is
    # 360 of 420, so two ranges of 210 split them at column 23 and a third of the way
    work = np.array([9] * 40 + [1] * 60, np.int64)
    assert balanced_ranges(work, 2, GHOSTS) == [(0, 23), (23, 77)]
    assert balanced_ranges(work, 3, GHOSTS) == [(0, 16), (16, 15), (31, 69)]
    # all the work in the first column: every range still holds GHOSTS columns
    work = np.array([1000] + [0] * 19, np.int64)
    ranges = balanced_ranges(work, 4, GHOSTS)
    assert [count for _, count in ranges] == [3, 3, 3, 11]
    assert sum(count for _, count in ranges) == 20
    assert [first for first, _ in ranges] == [0, 3, 6, 9]
