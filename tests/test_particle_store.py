"""Particle store (append, growth, compaction, sorting, per-cell sums) and initial seeding."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spsim.deck import Deck
from spsim.mesh import GHOSTS, build_mesh
from spsim.particles import ParticleStore, cell_sums, seed_particles
from spsim.particles.store import FIELDS
from spsim.setup import material_boxes

# --- store -------------------------------------------------------------------------------


def filled_store(n: int, ni: int = 5, nj: int = 4, seed: int = 0) -> ParticleStore:
    """A store of n particles with random positions, cells, materials and states."""
    rng = np.random.default_rng(seed)
    store = ParticleStore()
    store.append(
        x=rng.random(n),
        y=rng.random(n),
        u=rng.random(n),
        v=rng.random(n),
        material=rng.integers(0, 3, n),
        cell_i=rng.integers(0, ni, n),
        cell_j=rng.integers(0, nj, n),
        density=rng.random(n) + 0.5,
        energy=rng.random(n),
        volume=rng.random(n),
        mother=rng.integers(-1, n, n),
        daughter=rng.random(n) < 0.5,
        peak_pressure=rng.random(n),
    )
    return store


def snapshot(store: ParticleStore) -> dict[str, np.ndarray]:
    return {name: getattr(store, name).copy() for name in FIELDS}


def test_trim_gives_back_what_a_cycle_did_not_need() -> None:
    """A store seeded with 10 000 particles, 9 000 then combined away: the first trim
    sees the room asked for in its cycle (the 10 000) and keeps the arrays; the next,
    asked for none beyond the 1 000 left (``MIN_CAPACITY``: at least 1 024), gives all
    but twice that back, every particle kept.  Room asked for in the cycle (a sweep's
    reserve) is kept, and a store within TRIM times its need is left as it is."""
    from spsim.particles.store import MIN_CAPACITY, TRIM

    store = filled_store(10_000)
    store.compact(np.arange(10_000) % 10 == 0)
    kept = snapshot(store)
    store.trim()
    assert store.capacity == 10_000
    store.trim()
    assert store.capacity == 2 * MIN_CAPACITY and len(store) == 1_000
    for name, values in kept.items():
        np.testing.assert_array_equal(getattr(store, name), values)
    assert store.next_ident == 10_000
    store.reserve(TRIM * MIN_CAPACITY - len(store))  # grows to 4 096 ...
    store.trim()
    store.trim()  # ... the need of 1 000 within TRIM times: kept
    assert store.capacity == TRIM * MIN_CAPACITY


def test_append_grows_geometrically_and_keeps_data() -> None:
    store = ParticleStore()
    assert len(store) == 0 and store.capacity == 0
    assert store.append(x=[1.0, 2.0, 3.0], y=[4.0, 5.0, 6.0], material=2) == slice(0, 3)
    assert store.capacity == 3
    before = snapshot(store)
    assert store.append(x=np.arange(5.0), density=np.full(5, 7.0)) == slice(3, 8)
    assert store.capacity == 8  # at least the needed size
    store.append(x=[9.0])
    assert (len(store), store.capacity) == (9, 16)  # doubles
    for name, values in before.items():
        np.testing.assert_array_equal(getattr(store, name)[:3], values)
    assert store.material.tolist() == [2, 2, 2] + [0] * 6
    assert store.x.tolist() == [1.0, 2.0, 3.0, 0.0, 1.0, 2.0, 3.0, 4.0, 9.0]
    # Defaults: history position = position, no mother, no cell, not a daughter.
    np.testing.assert_array_equal(store.x0, store.x)
    np.testing.assert_array_equal(store.y0, store.y)
    assert store.mother.tolist() == [-1] * 9
    assert store.cell_i.tolist() == [-1] * 9 and store.cell_j.tolist() == [-1] * 9
    assert not store.daughter.any()
    assert store.ident.tolist() == list(range(9))
    for name, dtype in FIELDS.items():
        assert getattr(store, name).dtype == dtype
    np.testing.assert_array_equal(store.mass, store.density * store.volume)


def test_fields_are_views_of_the_live_part() -> None:
    store = ParticleStore(capacity=10)
    store.append(x=np.zeros(4))
    assert store.x.size == 4 and store.capacity == 10
    view = store.x
    view[1] = 5.0
    store.energy = np.arange(4.0)
    assert store.x.tolist() == [0.0, 5.0, 0.0, 0.0]
    assert store.energy.tolist() == [0.0, 1.0, 2.0, 3.0]
    with pytest.raises(AttributeError):
        store.ident = np.zeros(4, dtype=np.int64)


def test_append_rejects_bad_fields() -> None:
    store = ParticleStore()
    with pytest.raises(ValueError, match="unknown particle field 'weight'"):
        store.append(x=[1.0], weight=[2.0])
    with pytest.raises(ValueError, match="idents are assigned"):
        store.append(x=[1.0], ident=[3])
    with pytest.raises(ValueError, match="'material' of type float64"):
        store.append(material=[1.5])
    with pytest.raises(ValueError, match="one length"):
        store.append(x=[1.0, 2.0], y=[1.0])
    with pytest.raises(ValueError, match="one length"):
        store.append(x=1.0)
    assert len(store) == 0


def test_compaction_is_stable_and_idents_are_never_reused() -> None:
    store = filled_store(10)
    before = snapshot(store)
    keep = np.array([1, 0, 0, 1, 1, 0, 1, 0, 0, 1], dtype=bool)
    store.compact(keep)
    for name, values in before.items():
        np.testing.assert_array_equal(getattr(store, name), values[keep])
    store.remove(store.ident == 3)
    assert store.ident.tolist() == [0, 4, 6, 9]
    store.append(x=np.zeros(3))
    assert store.ident.tolist() == [0, 4, 6, 9, 10, 11, 12]
    store.compact(np.zeros(len(store), dtype=bool))
    assert len(store) == 0
    store.append(x=[1.0])
    assert store.ident.tolist() == [13]
    with pytest.raises(ValueError, match="shape"):
        store.compact(np.ones(3, dtype=bool))


def assert_sorted_and_grouped(store: ParticleStore, before: dict, offsets, ni: int, nj: int):
    """Sorting permuted every field as sorting by (flat cell, ident) does, and the offsets
    group the particles of each cell (brute force over the cells), in ident order."""
    flat = before["cell_i"].astype(np.int64) * nj + before["cell_j"]
    perm = np.lexsort((before["ident"], flat))
    for name, values in before.items():
        np.testing.assert_array_equal(getattr(store, name), values[perm])
    assert offsets.shape == (ni * nj + 1,) and offsets[0] == 0 and offsets[-1] == len(store)
    for i in range(ni):
        for j in range(nj):
            here = (before["cell_i"] == i) & (before["cell_j"] == j)
            start, stop = offsets[i * nj + j], offsets[i * nj + j + 1]
            assert store.ident[start:stop].tolist() == sorted(before["ident"][here].tolist())


def test_sort_by_cell_and_offsets_match_brute_force_grouping() -> None:
    store = filled_store(200, ni=6, nj=5)
    store.remove(np.arange(200) % 7 == 0)  # idents no longer contiguous
    store.append(x=np.zeros(10), cell_i=np.full(10, 2), cell_j=np.arange(10) % 5)
    before = snapshot(store)
    assert_sorted_and_grouped(store, before, store.sort_by_cell(6, 5), 6, 5)
    # Sorted already: nothing moves, the offsets are the same.
    view = store.x
    np.testing.assert_array_equal(store.sort_by_cell(6, 5), store.sort_by_cell(6, 5))
    assert np.shares_memory(view, store.x)


def test_cell_order_is_the_sort_without_moving_the_particles() -> None:
    """``cell_order``: the offsets of ``sort_by_cell``, and the order that puts every
    field as the sort does; the particles stay where they are (in order already: the
    order is the identity)."""
    store = filled_store(200, ni=6, nj=5, seed=3)
    store.remove(np.arange(200) % 7 == 0)
    store.append(x=np.zeros(10), cell_i=np.full(10, 2), cell_j=np.arange(10) % 5)
    before = snapshot(store)
    offsets, order = store.cell_order(6, 5)
    for name, values in before.items():
        np.testing.assert_array_equal(getattr(store, name), values)  # not moved
    sorted_offsets = store.sort_by_cell(6, 5)
    np.testing.assert_array_equal(offsets, sorted_offsets)
    for name, values in before.items():
        np.testing.assert_array_equal(getattr(store, name), values[order])
    offsets, order = store.cell_order(6, 5)
    np.testing.assert_array_equal(offsets, sorted_offsets)
    np.testing.assert_array_equal(order, np.arange(len(store)))


def test_sort_by_cell_moves_a_few_particles_in_place() -> None:
    """Two particles of a cell out of ident order (as the combination leaves them):
    the sort exchanges just those, in the backing arrays it has."""
    store = filled_store(100, ni=4, nj=3, seed=5)
    offsets = store.sort_by_cell(4, 3)
    a = offsets[np.flatnonzero(np.diff(offsets) >= 2)[0]]
    for name in FIELDS.keys() - {"ident"}:
        field = getattr(store, name)
        field[[a, a + 1]] = field[[a + 1, a]]
    before = snapshot(store)
    view = store.x
    assert_sorted_and_grouped(store, before, store.sort_by_cell(4, 3), 4, 3)
    assert np.shares_memory(view, store.x)


def test_sort_by_cell_rejects_unplaced_particles() -> None:
    store = ParticleStore()
    store.append(cell_i=[1, 0], cell_j=[0, 0])
    store.sort_by_cell(2, 1)
    assert store.cell_i.tolist() == [0, 1]
    store.append(cell_i=[5], cell_j=[0])
    with pytest.raises(ValueError, match="outside"):
        store.sort_by_cell(2, 1)
    store.append(cell_i=[0], cell_j=[-1])
    with pytest.raises(ValueError, match="outside"):
        store.sort_by_cell(6, 1)


def run_cell_sums(store: ParticleStore, nmat: int, ni: int, nj: int):
    """cell_sums of the store, sorted by cell first (it reads the particles by cell)."""
    sums = tuple(np.full((nmat, ni, nj), np.nan) for _ in range(3))  # overwritten
    cell_sums(
        store.sort_by_cell(ni, nj),
        store.cell_i,
        store.cell_j,
        store.material,
        store.density,
        store.volume,
        store.energy,
        nmat,
        ni,
        nj,
        *sums,
    )
    return sums


def test_cell_sums_match_bincount() -> None:
    nmat, ni, nj = 3, 5, 4
    store = filled_store(300, ni, nj, seed=3)
    volume, mass, energy = run_cell_sums(store, nmat, ni, nj)
    flat = (store.material.astype(np.int64) * ni + store.cell_i) * nj + store.cell_j
    for got, weights in [
        (volume, store.volume),
        (mass, store.mass),
        (energy, store.mass * store.energy),
    ]:
        expected = np.bincount(flat, weights=weights, minlength=nmat * ni * nj)
        np.testing.assert_allclose(got.ravel(), expected, rtol=1e-13, atol=0)


def test_cell_sums_rejects_indices_out_of_range() -> None:
    store = ParticleStore()
    store.append(cell_i=[0], cell_j=[0], material=[2])
    with pytest.raises(ValueError, match="out of range"):
        run_cell_sums(store, 2, 1, 1)


def test_cell_sums_take_each_cells_particles_in_their_order_and_reject_strays() -> None:
    """A cell's sums add its particles in the store's order, as the store holds them
    (the round-off is the order's: (1 - 1) + 1e-17 against (1e-17 - 1) + 1), leave out
    the removed ones, and a particle outside its cell's row (offsets not the store's)
    is an error, not a wrong sum."""
    from spsim.particles.store import REMOVED

    def volume_sums(volumes, offsets=None):
        store = ParticleStore()
        n = len(volumes)
        store.append(cell_i=[0] * (n - 1) + [1], cell_j=[0] * n, volume=volumes,
                     density=[1.0] * n)  # fmt: skip
        offsets = store.sort_by_cell(2, 1) if offsets is None else offsets
        store.cell_i[-1] = REMOVED
        sums = tuple(np.full((1, 2, 1), np.nan) for _ in range(3))
        cell_sums(offsets, store.cell_i, store.cell_j, store.material, store.density,
                  store.volume, store.energy, 1, 2, 1, *sums)  # fmt: skip
        return sums[0][0, :, 0].tolist()

    assert volume_sums([1.0, -1.0, 1e-17, 5.0]) == [1e-17, 0.0]
    assert volume_sums([1e-17, -1.0, 1.0, 5.0]) == [0.0, 0.0]
    with pytest.raises(ValueError, match="outside its cell's row"):
        volume_sums([1.0, 2.0, 3.0], offsets=np.array([0, 1, 3]))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 60))
def test_remove_grouped_gives_the_offsets_a_new_sort_gives(seed, n) -> None:
    """Removing from a sorted store keeps its order: the offsets remove_grouped returns
    are those of sorting again, and the particles are where that sort leaves them."""
    store = filled_store(n, ni=4, nj=3, seed=seed)
    offsets = store.sort_by_cell(4, 3)
    gone = np.random.default_rng(seed).random(n) < 0.4
    regrouped = store.remove_grouped(gone, offsets)
    before = snapshot(store)
    np.testing.assert_array_equal(regrouped, store.sort_by_cell(4, 3))
    np.testing.assert_array_equal(store.ident, before["ident"])


@settings(max_examples=40, deadline=None)
@given(
    steps=st.lists(st.tuples(st.integers(0, 12), st.integers(0, 2**32 - 1)), min_size=1, max_size=8)
)
def test_store_matches_a_list_model(steps) -> None:
    """Random appends, adoptions in front (an MPI neighbour's copies, their idents kept)
    and removals (anywhere, or of the ends only, as of the copies) agree with a list of
    (ident, x, cell) records, and the sorted store's offsets group it by cell."""
    ni, nj = 3, 4
    store, model, next_ident, adopted = ParticleStore(), [], 0, 10**6
    for count, seed in steps:
        rng = np.random.default_rng(seed)
        x = rng.random(count)
        ci, cj = rng.integers(0, ni, count), rng.integers(0, nj, count)
        if rng.random() < 0.3:
            fields = {name: np.zeros(count, dtype=dtype) for name, dtype in FIELDS.items()}
            fields |= {"x": x, "cell_i": ci, "cell_j": cj}
            fields["ident"] = np.arange(adopted, adopted + count)
            store.adopt(fields, front=True)
            model = [(adopted + k, x[k], ci[k], cj[k]) for k in range(count)] + model
            adopted += count
        else:
            store.append(x=x, cell_i=ci, cell_j=cj)
            model += [(next_ident + k, x[k], ci[k], cj[k]) for k in range(count)]
            next_ident += count
        assert store.capacity >= len(store)
        drop = rng.random(len(store)) < 0.3
        if rng.random() < 0.3:  # a few at each end
            ends = np.arange(len(store))
            drop = (ends < rng.integers(0, 4)) | (ends >= len(store) - rng.integers(0, 4))
        store.remove(drop)
        model = [record for record, gone in zip(model, drop, strict=True) if not gone]
        assert len(store) == len(model)
        assert store.ident.tolist() == [record[0] for record in model]
        assert store.x.tolist() == [record[1] for record in model]
        if rng.random() < 0.5:  # sorting between appends and removals moves every field
            offsets = store.sort_by_cell(ni, nj)
            model.sort(key=lambda record: (record[2] * nj + record[3], record[0]))
            assert offsets[-1] == len(model)
            assert store.ident.tolist() == [record[0] for record in model]
    before = snapshot(store)
    assert_sorted_and_grouped(store, before, store.sort_by_cell(ni, nj), ni, nj)


# --- seeding -----------------------------------------------------------------------------


def seeding_case(geometry: str, cells: tuple[int, int], seed: int):
    """A mesh, three materials with random fractions (some cells empty of each), random
    densities and energies, and a linear node velocity field."""
    mesh = build_mesh(geometry, (0.0, 1.5), (0.0, 1.0), cells)
    rng = np.random.default_rng(seed)
    nmat = 3
    fraction = rng.random((nmat, *mesh.shape)) * (rng.random((nmat, *mesh.shape)) < 0.7)
    density = 1.0 + rng.random((nmat, *mesh.shape))
    energy = rng.random((nmat, *mesh.shape))
    xn, yn = np.meshgrid(mesh.x_all, mesh.y_all, indexing="ij")
    velocity = (0.5 + 2.0 * xn - 3.0 * yn, -1.0 + 0.25 * xn + 4.0 * yn)
    return mesh, fraction, density, energy, velocity


def check_seeding(geometry: str, cells: tuple[int, int], seed: int, per_cell: dict) -> None:
    """Per cell and material: particle count, volumes (eq. 16) and masses summing to the
    material's, positions inside the cell, states and the linear velocity reproduced."""
    mesh, fraction, density, energy, (xvel, yvel) = seeding_case(geometry, cells, seed)
    store = ParticleStore()
    store.append(x=[7.0])  # seeding appends after existing particles
    new = seed_particles(mesh, fraction, density, energy, xvel, yvel, per_cell, store)
    assert new == slice(1, len(store))
    nmat, ni, nj = fraction.shape
    keep = np.zeros(len(store), dtype=bool)
    keep[new] = True
    store.compact(keep)

    volume, mass, _ = run_cell_sums(store, nmat, ni, nj)
    for m in range(nmat):
        occupied = np.zeros(mesh.shape, dtype=bool)
        occupied[mesh.interior] = fraction[m][mesh.interior] > 0
        if m not in per_cell:
            assert not (store.material == m).any()
            continue
        mine = store.material == m
        assert mine.sum() == per_cell[m] * occupied.sum()
        counts = np.zeros(mesh.shape, dtype=np.int64)
        np.add.at(counts, (store.cell_i[mine], store.cell_j[mine]), 1)
        np.testing.assert_array_equal(counts, per_cell[m] * occupied)
        material_volume = fraction[m] * mesh.volume
        np.testing.assert_allclose(volume[m][occupied], material_volume[occupied], rtol=1e-14)
        material_mass = density[m] * material_volume
        np.testing.assert_allclose(mass[m][occupied], material_mass[occupied], rtol=1e-14)
        assert (volume[m][~occupied] == 0).all()
        i, j = store.cell_i[mine], store.cell_j[mine]
        np.testing.assert_array_equal(store.density[mine], density[m, i, j])
        np.testing.assert_array_equal(store.energy[mine], energy[m, i, j])

    i, j = store.cell_i, store.cell_j
    assert ((i >= GHOSTS) & (i < GHOSTS + mesh.nx) & (j >= GHOSTS) & (j < GHOSTS + mesh.ny)).all()
    assert ((mesh.x_all[i] < store.x) & (store.x < mesh.x_all[i + 1])).all()
    assert ((mesh.y_all[j] < store.y) & (store.y < mesh.y_all[j + 1])).all()
    # Bilinear interpolation of a linear field is exact.
    np.testing.assert_allclose(store.u, 0.5 + 2.0 * store.x - 3.0 * store.y, rtol=0, atol=1e-14)
    np.testing.assert_allclose(store.v, -1.0 + 0.25 * store.x + 4.0 * store.y, rtol=0, atol=1e-14)
    assert (store.mother == -1).all() and not store.daughter.any()
    np.testing.assert_array_equal(store.x0, store.x)
    np.testing.assert_array_equal(store.y0, store.y)
    assert (store.peak_pressure == 0).all()
    assert len(np.unique(store.ident)) == len(store)


@pytest.mark.parametrize("geometry", ["planar", "rz"])
def test_seeding_conserves_material_volume_and_mass(geometry: str) -> None:
    check_seeding(geometry, (4, 3), seed=1, per_cell={0: 4, 2: 9})


def test_seeding_lattice_positions() -> None:
    """One material filling a 2 x 1 grid, 4 particles a cell: the quarter points."""
    mesh = build_mesh("planar", (0.0, 2.0), (0.0, 1.0), (2, 1))
    fraction = np.zeros((1, *mesh.shape))
    fraction[0][mesh.interior] = 1.0
    zero = np.zeros(mesh.shape)
    store = ParticleStore()
    seed_particles(mesh, fraction, fraction, fraction, zero, zero, {0: 4}, store)
    assert store.x.tolist() == [0.25, 0.25, 0.75, 0.75, 1.25, 1.25, 1.75, 1.75]
    assert store.y.tolist() == [0.25, 0.75] * 4
    assert store.cell_i.tolist() == [GHOSTS] * 4 + [GHOSTS + 1] * 4
    assert store.volume.tolist() == [0.25] * 8


def seeding_boxes_deck(shape) -> Deck:
    """Material b in ``shape`` over a everywhere, on a 2 x 1 grid of unit cells."""
    return Deck.model_validate(
        {
            "run": {"method": "sp", "t_end": 1.0},
            "mesh": {"x": [0.0, 2.0], "y": [0.0, 1.0], "cells": [2, 1]},
            "material": [
                {"name": "a", "eos": {"kind": "ideal_gas", "gamma": 1.4}},
                {"name": "b", "eos": {"kind": "ideal_gas", "gamma": 1.4},
                 "particles": {"per_cell": 4}},
            ],
            "region": [
                {"material": "a", "shape": {"kind": "everywhere"}, "rho": 1.0, "p": 1.0},
                {"material": "b", "shape": shape, "rho": 1.0, "p": 1.0},
            ],
        }
    )  # fmt: skip


def test_seeding_boxes_tile_the_material_in_each_cell() -> None:
    """Each particle is a box of the k x k split of its material's box in the cell: the
    whole cell, or where a region cuts it, the bounding box of the material there
    (``material_boxes``, from the sub-samples: exact for a cut along sample lines)."""
    deck = seeding_boxes_deck({"kind": "box", "x": [0.0, 1.5], "y": [0.0, 1.0]})
    mesh = build_mesh("planar", (0.0, 2.0), (0.0, 1.0), (2, 1))
    boxes, shares, cuts = material_boxes(mesh, deck.region, ["a", "b"])
    np.testing.assert_allclose(boxes[1, 0][:, :, 0].T, [[0.0, 1.0, 0.0, 1.0], [1.0, 1.5, 0.0, 1.0]])
    np.testing.assert_allclose(boxes[0, 0][:, 1, 0], [1.5, 2.0, 0.0, 1.0])
    np.testing.assert_array_equal(shares[1, 1], 0.0)  # one box each
    fraction = np.zeros((2, *mesh.shape))
    fraction[1][mesh.interior] = [[1.0], [0.5]]
    zero = np.zeros(mesh.shape)
    store = ParticleStore()
    seed_particles(
        mesh, fraction, fraction, fraction, zero, zero, {1: 4}, store, boxes, shares, cuts
    )
    right = store.cell_i == GHOSTS + 1
    assert store.x[right].tolist() == [1.125, 1.125, 1.375, 1.375]
    assert store.extent_x[right].tolist() == [0.25] * 4
    assert store.extent_x[~right].tolist() == [0.5] * 4
    assert store.extent_y.tolist() == [0.5] * 8
    assert store.volume[right].tolist() == [0.125] * 4  # eq. 16: they fill beta V


def test_seeding_an_l_gives_one_particle_per_box() -> None:
    """A cell the region leaves as an L (a re-entrant corner): with one particle per cell,
    two particles, the L's two boxes, with their parts of the volume (eq. 16)."""
    corner = [[0.5, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0], [0.0, 0.5], [0.5, 0.5]]
    deck = seeding_boxes_deck({"kind": "polygon", "points": corner})
    mesh = build_mesh("planar", (0.0, 2.0), (0.0, 1.0), (2, 1))
    boxes, shares, cuts = material_boxes(mesh, deck.region, ["a", "b"])
    fraction = np.zeros((2, *mesh.shape))
    fraction[1][mesh.interior] = [[0.75], [1.0]]
    zero = np.zeros(mesh.shape)
    store = ParticleStore()
    seed_particles(
        mesh, fraction, fraction, fraction, zero, zero, {1: 1}, store, boxes, shares, cuts
    )
    left = store.cell_i == GHOSTS
    pieces = sorted(
        zip(store.x[left], store.y[left], store.extent_x[left], store.extent_y[left],
            store.volume[left], strict=True)
    )  # fmt: skip
    np.testing.assert_allclose(pieces, [[0.25, 0.75, 0.5, 0.5, 0.25], [0.75, 0.5, 0.5, 1.0, 0.5]])
    assert np.count_nonzero(~left) == 1


def test_seeding_rejects_non_square_counts() -> None:
    mesh, fraction, density, energy, (xvel, yvel) = seeding_case("planar", (2, 2), 0)
    for count in (0, 2, 8):
        with pytest.raises(ValueError, match="perfect square"):
            seed_particles(mesh, fraction, density, energy, xvel, yvel, {0: count}, ParticleStore())


@settings(max_examples=25, deadline=None)
@given(
    geometry=st.sampled_from(["planar", "rz"]),
    cells=st.tuples(st.integers(1, 6), st.integers(1, 6)),
    seed=st.integers(0, 2**32 - 1),
    per_cell=st.dictionaries(st.integers(0, 2), st.sampled_from([1, 4, 9, 16, 25]), max_size=3),
)
def test_seeding_properties(geometry, cells, seed, per_cell) -> None:
    check_seeding(geometry, cells, seed, per_cell)


def test_absorb_fragments_gives_a_fragment_to_the_largest_particle_and_empties_gone_cells():
    """By hand, on two cells of one row: in cell (0, 0) material 0 took in a fragment of
    mass 2 and energy 6; its two largest particles are equal, the first in the store
    takes it all at its own volume (mass 1 + 2, energy (1 * 1 + 6) / 3); material 1 there
    took nothing.  In cell (0, 1) material 0 is gone: its particles are removed, a removed
    one left as it is, material 1's kept.  Eq. 8's mass and energy: the cells' totals
    grow by exactly the fragment."""
    from spsim.particles.fragments import absorb_fragments
    from spsim.particles.store import REMOVED

    store = ParticleStore()
    store.append(
        cell_i=[0, 0, 0, 0, 0, 0, 0], cell_j=[0, 0, 0, 0, 1, 1, 1],
        material=[0, 0, 0, 1, 0, 0, 1], volume=[0.5, 1.0, 1.0, 2.0, 1.0, 1.0, 1.0],
        density=[1.0] * 7, energy=[1.0] * 7,
    )  # fmt: skip
    offsets = store.sort_by_cell(1, 2)
    store.cell_i[5] = REMOVED
    received_mass, received_energy = np.zeros((2, 1, 2)), np.zeros((2, 1, 2))
    received_mass[0, 0, 0], received_energy[0, 0, 0] = 2.0, 6.0
    gone = np.zeros((2, 1, 2), dtype=bool)
    gone[0, 0, 1] = True
    absorb_fragments(
        offsets, store.material, store.cell_i, store.cell_j, store.density, store.energy,
        store.volume, received_mass, received_energy, gone, REMOVED,
    )  # fmt: skip
    assert store.density.tolist() == [1.0, 3.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    assert store.energy.tolist() == [1.0, 7.0 / 3.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    assert store.cell_i.tolist() == [0, 0, 0, 0, REMOVED, REMOVED, 0]
    mass = store.density[:3] * store.volume[:3]
    assert (mass.sum(), (mass * store.energy[:3]).sum()) == (2.5 + 2.0, 2.5 + 6.0)
