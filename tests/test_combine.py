"""Particle combination (paper section 8): which particles merge, and what a merge keeps."""

import numpy as np

from spsim.particles import ParticleStore
from spsim.particles.combine import combine_particles
from spsim.particles.transport import CREATED, REMOVED

NI, NJ = 3, 1  # three cells of volume 1 in a row


def combine(store: ParticleStore, max_per_cell: int) -> np.ndarray:
    """Run the kernel (one material, merge distance 0.01, no small-volume rule);
    returns which particles it combined away."""
    offsets = store.sort_by_cell(NI, NJ)
    p = store
    combine_particles(
        offsets, np.ones(NI * NJ), 1.0, np.array([0.01]), np.array([0.0]),
        np.array([max_per_cell]), p.x, p.y, p.u, p.v, p.material, p.cell_i, p.density,
        p.energy, p.volume, p.mother, p.daughter, p.ident, p.x0, p.y0, p.peak_pressure,
    )  # fmt: skip
    return p.cell_i == REMOVED


def test_combination_rules_and_conservation() -> None:
    store = ParticleStore()
    # Cell 0: a mother (ident 0) and her daughter, which rejoins her at her place.
    store.append(
        x=[0.1, 0.9], y=[0.1, 0.9], cell_i=0, cell_j=0, volume=[1.0, 0.5],
        density=[2.0, 4.0], energy=[1.0, 4.0], mother=[-1, 0], daughter=[False, True],
    )  # fmt: skip
    # Cell 1: five particles far apart, at most three a cell: the two smallest join
    # their nearest neighbours.
    store.append(
        x=[1.1, 1.9, 1.1, 1.9, 1.5], y=[0.1, 0.1, 0.9, 0.9, 0.5], cell_i=1, cell_j=0,
        volume=[0.3, 0.25, 0.2, 0.15, 0.1], density=1.0, energy=[1.0, 2.0, 3.0, 4.0, 5.0],
    )  # fmt: skip
    # Cell 2: a particle made from an inflow joins its nearest neighbour.
    store.append(
        x=[2.1, 2.2, 2.9], y=[0.5, 0.5, 0.5], cell_i=2, cell_j=0, volume=[0.4, 0.1, 0.5],
        density=1.0, energy=[1.0, 3.0, 1.0], mother=[-1, CREATED, -1],
    )  # fmt: skip
    cell = store.cell_i.copy()
    volume, mass = store.volume.copy(), store.mass
    energy = mass * store.energy

    removed = combine(store, max_per_cell=3)

    assert store.ident[removed].tolist() == [1, 5, 6, 8]
    for c in range(NI):  # eq. 18: volume, mass and energy kept per cell
        here, kept = cell == c, (cell == c) & ~removed
        assert store.volume[kept].sum() == volume[here].sum()
        np.testing.assert_allclose(store.mass[kept].sum(), mass[here].sum(), rtol=1e-15)
        np.testing.assert_allclose(
            (store.mass * store.energy)[kept].sum(), energy[here].sum(), rtol=1e-15
        )
    mother = store.ident == 0
    assert [store.x[mother], store.y[mother], store.volume[mother]] == [[0.1], [0.1], [1.5]]
    np.testing.assert_allclose(store.energy[mother], (2.0 * 1.0 + 2.0 * 4.0) / 4.0)
    joined = store.ident == 7  # the inflow's neighbour: mass-weighted place (eq. 17)
    np.testing.assert_allclose(store.x[joined], (0.4 * 2.1 + 0.1 * 2.2) / 0.5)
    assert store.mother[~removed].tolist() == [-1] * 6  # CREATED is cleared


def test_count_limit_in_every_cell() -> None:
    """The count limit applies to each cell, whatever the cells before it held."""
    store = ParticleStore()
    rng = np.random.default_rng(3)
    for c in range(NI):
        x = c + 0.05 + 0.9 * np.linspace(0.0, 1.0, 6)
        store.append(x=x, y=0.5, cell_i=c, cell_j=0, volume=rng.random(6) + 0.1, density=1.0)
    removed = combine(store, max_per_cell=2)
    assert np.bincount(store.cell_i[~removed], minlength=NI).tolist() == [2, 2, 2]
