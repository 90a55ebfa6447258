"""Particle output (XDMF Polyvertex + HDF5), read back by h5py and by both ParaView readers."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from pvcheck import READERS, check_with_paraview

from spsim.io.particles import POINT_ARRAYS, ParticleWriter
from spsim.particles import ParticleStore

TIMES = [0.0, 0.25, 1.5]
CYCLES = [0, 4, 30]


def add_particles(store: ParticleStore, count: int) -> None:
    """Append `count` particles whose every field is a distinct function of the index."""
    k = len(store) + np.arange(count)
    store.append(
        x=0.5 + 0.125 * k,
        y=-1.0 + 0.375 * k,
        u=1.0 / (k + 3.0),
        v=-0.1 * k,
        material=k % 3,
        cell_i=3 + k,
        cell_j=4 + k,
        density=1.0 + 0.1 * k,
        energy=2.0 + k / 7.0,
        volume=0.01 * (k + 1.0),
        mother=np.where(k % 2 == 1, k - 1, -1),
        daughter=k % 2 == 1,
        x0=0.5 - 0.25 * k,
        y0=0.125 * k,
        peak_pressure=10.0 * k + 0.5,
        extent_x=0.5 / (k + 1.0),
        extent_y=0.25 + 0.125 * k,
    )


def expected_arrays(store: ParticleStore) -> dict[str, np.ndarray]:
    """The point arrays the writer should write for `store`."""
    return {
        "material": store.material,
        "mass": store.density * store.volume,
        "volume": store.volume,
        "density": store.density,
        "specific_internal_energy": store.energy,
        "mother": store.mother,
        "daughter": store.daughter.astype(np.int32),
        "ident": store.ident,
        "x0": store.x0,
        "y0": store.y0,
        "peak_pressure": store.peak_pressure,
        "velocity_x": store.u,
        "velocity_y": store.v,
        "extent_x": store.extent_x,
        "extent_y": store.extent_y,
    }


def write_series(out_dir: Path, counts: list[int]) -> tuple[ParticleWriter, list[dict]]:
    """Write one step per count: particles are removed (every other one, or all) and
    added between steps, so idents are not contiguous. Returns the writer and, per
    step, copies of the store's positions and expected point arrays."""
    writer = ParticleWriter(out_dir)
    store = ParticleStore()
    steps = []
    for k, count in enumerate(counts):
        drop = np.arange(len(store)) % 2 == 0 if count else np.ones(len(store), dtype=bool)
        store.remove(drop)
        add_particles(store, count - len(store))
        assert len(store) == count
        writer.write(TIMES[k], CYCLES[k], store)
        arrays = {name: values.copy() for name, values in expected_arrays(store).items()}
        steps.append({"x": store.x.copy(), "y": store.y.copy(), **arrays})
    writer.close()
    return writer, steps


@pytest.fixture(params=[[5, 3, 7], [5, 0, 7]], ids=["5-3-7", "5-0-7"])
def series(request, tmp_path: Path) -> tuple[ParticleWriter, list[int], list[dict]]:
    writer, steps = write_series(tmp_path / "out", request.param)
    return writer, request.param, steps


# --- HDF5 and XDMF as files ------------------------------------------------------------


def test_h5_holds_every_step(series) -> None:
    writer, counts, steps = series
    with h5py.File(writer.h5_path, "r") as h5:
        assert sorted(h5) == ["step_00000", "step_00001", "step_00002"]
        for k, (count, expected) in enumerate(zip(counts, steps, strict=True)):
            group = h5[f"step_{k:05d}"]
            assert dict(group.attrs) == {"time": TIMES[k], "cycle": CYCLES[k], "count": count}
            assert sorted(group) == sorted(["cycle", "geometry", "connectivity", *POINT_ARRAYS])
            assert group["cycle"][()].tolist() == [CYCLES[k]]
            assert group["connectivity"].dtype == np.int64
            assert group["connectivity"][()].tolist() == list(range(count))
            assert group["geometry"].shape == (count, 2)
            np.testing.assert_array_equal(group["geometry"][:, 0], expected["x"])
            np.testing.assert_array_equal(group["geometry"][:, 1], expected["y"])
            for name in POINT_ARRAYS:
                assert group[name].shape == (count,)
                assert group[name].dtype == expected[name].dtype
                np.testing.assert_array_equal(group[name][()], expected[name])


def test_xdmf_lists_the_steps_with_particles(series) -> None:
    writer, counts, _ = series
    listed = [k for k, count in enumerate(counts) if count > 0]
    root = ET.parse(writer.xdmf_path).getroot()
    grids = root.findall("./Domain/Grid/Grid")
    assert [g.get("Name") for g in grids] == [f"step_{k:05d}" for k in listed]
    assert [float(g.find("Time").get("Value")) for g in grids] == [TIMES[k] for k in listed]
    with h5py.File(writer.h5_path, "r") as h5:
        for grid, k in zip(grids, listed, strict=True):
            assert grid.find("Topology").attrib == {
                "TopologyType": "Polyvertex",
                "NumberOfElements": str(counts[k]),
                "NodesPerElement": "1",
            }
            assert grid.find("Geometry").get("GeometryType") == "XY"
            for item in grid.iter("DataItem"):
                file_name, path = item.text.split(":")
                assert file_name == "particles.h5" and path.startswith(f"/step_{k:05d}/")
                dataset = h5[path]
                assert item.get("Dimensions") == " ".join(map(str, dataset.shape))
                assert item.get("NumberType") == {"f": "Float", "i": "Int"}[dataset.dtype.kind]
                assert item.get("Precision") == str(dataset.dtype.itemsize)
            centers = {a.get("Name"): a.get("Center") for a in grid.iter("Attribute")}
            assert centers == {"cycle": "Grid"} | {name: "Node" for name in POINT_ARRAYS}


def test_xdmf_waits_for_a_step_with_particles(tmp_path: Path) -> None:
    """An empty temporal collection crashes the XDMF2 reader: no .xdmf until there is a
    step to list."""
    writer = ParticleWriter(tmp_path)
    store = ParticleStore()
    writer.write(0.0, 0, store)
    assert not writer.xdmf_path.exists()
    add_particles(store, 2)
    writer.write(1.0, 5, store)
    grids = ET.parse(writer.xdmf_path).getroot().findall("./Domain/Grid/Grid")
    assert [g.get("Name") for g in grids] == ["step_00001"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["particles.h5", "particles.xdmf"]


def test_particle_writer_rejects_bad_use(tmp_path: Path) -> None:
    writer = ParticleWriter(tmp_path)
    store = ParticleStore()
    add_particles(store, 1)
    writer.write(1.0, 0, store)
    with pytest.raises(ValueError, match="increase"):
        writer.write(1.0, 1, store)
    writer.close()
    with pytest.raises(RuntimeError, match="closed"):
        writer.write(2.0, 2, store)
    with h5py.File(writer.h5_path, "r") as h5:
        assert sorted(h5) == ["step_00000"]  # failed writes changed nothing


# --- ParaView ----------------------------------------------------------------------------


@pytest.mark.parametrize("reader", READERS)
def test_paraview_reads_particles(series, reader: str) -> None:
    """Point counts, array names, every value of every listed step, bounds and times;
    check_with_paraview fails the test on any reader error or warning."""
    writer, counts, steps = series
    listed = [k for k, count in enumerate(counts) if count > 0]
    samples = [
        {"array": name, "time_index": t, "ids": list(range(counts[k]))}
        for t, k in enumerate(listed)
        for name in POINT_ARRAYS
    ]
    samples += [{"array": "cycle", "time_index": t, "ids": [0]} for t in range(len(listed))]
    got = check_with_paraview(writer.xdmf_path, reader, {"samples": samples})

    assert got["times"] == [TIMES[k] for k in listed]
    for step, k in zip(got["steps"], listed, strict=True):
        assert step["data_type"] == "vtkUnstructuredGrid"
        assert (step["n_points"], step["n_cells"]) == (counts[k], counts[k])
        x, y = steps[k]["x"], steps[k]["y"]
        assert step["bounds"] == [x.min(), x.max(), y.min(), y.max(), 0.0, 0.0]
        assert step["point_arrays"] == list(POINT_ARRAYS)
        assert step["cell_arrays"] == []
        assert step["field_arrays"] == ["cycle"]
    listed_at = {t: k for t, k in enumerate(listed)}
    for sample in got["samples"]:
        k = listed_at[sample["time_index"]]
        if sample["array"] == "cycle":
            assert sample["association"] == "field"
            assert sample["values"] == [[CYCLES[k]]]
            continue
        expected = steps[k][sample["array"]]
        assert sample["association"] == "point"
        assert (sample["n_components"], sample["n_tuples"]) == (1, counts[k])
        assert sample["values"] == [[value] for value in expected.tolist()]
