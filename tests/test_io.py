"""Output writers: fields (XDMF + HDF5, read back by h5py and ParaView), history, run.json.

meshio is not used to read the fields back: its XDMF reader needs an explicit
Topology connectivity DataItem and `XY`/`XYZ` geometry, so it cannot read a
`2DRectMesh` + `VXVY` grid at all (`ReadError`; meshio 5.3, time_series.py).
"""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from pvcheck import READERS, check_with_paraview

from spsim.io import FieldWriter, HistoryWriter, write_run_json

NX, NY = 5, 3
X_NODES = np.linspace(0.0, 2.0, NX + 1)
Y_NODES = np.linspace(0.0, 1.0, NY + 1)
TIMES = [0.0, 0.125, 0.5]
CYCLES = [0, 7, 30]
# (i, j) solver indices to sample: corners and an interior cell, all distinct under i <-> j.
CELLS = [(0, 0), (NX - 1, 0), (0, NY - 1), (NX - 1, NY - 1), (2, 1)]
NODES = [(0, 0), (NX, 0), (0, NY), (NX, NY), (3, 1)]


def density(t: float) -> np.ndarray:
    """Cell field (nx, ny) in solver order: 1 + x + 10 y + 100 t at cell centres."""
    xc = 0.5 * (X_NODES[1:] + X_NODES[:-1])
    yc = 0.5 * (Y_NODES[1:] + Y_NODES[:-1])
    return 1.0 + xc[:, None] + 10.0 * yc[None, :] + 100.0 * t


def velocity(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Node fields (nx+1, ny+1): ((1 + t) x, -(1 + t) y)."""
    xn, yn = np.meshgrid(X_NODES, Y_NODES, indexing="ij")
    return (1.0 + t) * xn, -(1.0 + t) * yn


def write_step(writer: FieldWriter, k: int) -> None:
    vx, vy = velocity(TIMES[k])
    writer.write(
        TIMES[k], CYCLES[k], {"density": density(TIMES[k])}, {"velocity_x": vx, "velocity_y": vy}
    )


@pytest.fixture
def series(tmp_path: Path) -> Path:
    """A finished 3-step series; returns the .xdmf path."""
    writer = FieldWriter(tmp_path / "out", X_NODES, Y_NODES)
    for k in range(len(TIMES)):
        write_step(writer, k)
    writer.close()
    return writer.xdmf_path


def cell_id(i: int, j: int) -> int:
    """VTK's flat cell id of solver cell (i, j): x varies fastest."""
    return i + NX * j


def point_id(i: int, j: int) -> int:
    return i + (NX + 1) * j


# --- HDF5 and XDMF as files ------------------------------------------------------------


def test_h5_layout_is_transposed_solver_order(series: Path) -> None:
    with h5py.File(series.parent / "fields.h5", "r") as h5:
        assert sorted(h5) == ["step_00000", "step_00001", "step_00002", "x", "y"]
        np.testing.assert_array_equal(h5["x"][()], X_NODES)
        np.testing.assert_array_equal(h5["y"][()], Y_NODES)
        for k, t in enumerate(TIMES):
            step = h5[f"step_{k:05d}"]
            assert step.attrs["time"] == t
            assert step.attrs["cycle"] == CYCLES[k]
            assert step["cycle"].dtype == np.int64
            assert step["cycle"][()].tolist() == [CYCLES[k]]
            rho, (vx, vy) = density(t), velocity(t)
            assert step["density"].shape == (NY, NX)
            assert step["density"].dtype == np.float64
            np.testing.assert_array_equal(step["density"][()], rho.T)
            assert step["velocity_x"].shape == (NY + 1, NX + 1)
            np.testing.assert_array_equal(step["velocity_x"][()], vx.T)
            assert step["velocity_y"].shape == (NY + 1, NX + 1)
            np.testing.assert_array_equal(step["velocity_y"][()], vy.T)
            assert sorted(step) == ["cycle", "density", "velocity_x", "velocity_y"]  # no vector


def assert_xdmf_consistent(xdmf: Path, n_steps: int) -> None:
    """The .xdmf parses, lists `n_steps` grids, and every DataItem matches its h5 dataset."""
    grids = ET.parse(xdmf).getroot().findall("./Domain/Grid/Grid")
    assert [float(g.find("Time").get("Value")) for g in grids] == TIMES[:n_steps]
    with h5py.File(xdmf.parent / "fields.h5", "r") as h5:
        for grid in grids:
            assert grid.find("Topology").attrib == {
                "TopologyType": "2DRectMesh",
                "Dimensions": f"{NY + 1} {NX + 1}",
            }
            assert grid.find("Geometry").get("GeometryType") == "VXVY"
            for item in grid.iter("DataItem"):
                file_name, path = item.text.split(":")
                assert file_name == "fields.h5"
                dataset = h5[path]
                assert item.get("Dimensions") == " ".join(map(str, dataset.shape))
                assert item.get("NumberType") == {"f": "Float", "i": "Int"}[dataset.dtype.kind]
                assert item.get("Precision") == str(dataset.dtype.itemsize)
        for grid in grids:
            attributes = {a.get("Name"): a.attrib for a in grid.iter("Attribute")}
            assert {n: a["Center"] for n, a in attributes.items()} == {
                "cycle": "Grid",
                "density": "Cell",
                "velocity_x": "Node",
                "velocity_y": "Node",
            }
            assert {a["AttributeType"] for a in attributes.values()} == {"Scalar"}


def test_xdmf_is_complete_after_every_write(tmp_path: Path) -> None:
    writer = FieldWriter(tmp_path, X_NODES, Y_NODES)
    for k in range(len(TIMES)):
        write_step(writer, k)
        assert_xdmf_consistent(writer.xdmf_path, k + 1)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["fields.h5", "fields.xdmf"]
    writer.close()


def test_field_writer_rejects_bad_input(tmp_path: Path) -> None:
    writer = FieldWriter(tmp_path, X_NODES, Y_NODES)
    vx, vy = velocity(0.0)
    with pytest.raises(ValueError, match="shape"):
        writer.write(0.0, 0, {"density": density(0.0).T}, {})
    with pytest.raises(ValueError, match="taken"):
        writer.write(0.0, 0, {"velocity_x": density(0.0)}, {"velocity_x": vx, "velocity_y": vy})
    with pytest.raises(ValueError, match="taken"):
        writer.write(0.0, 0, {"cycle": density(0.0)}, {})
    write_step(writer, 0)
    with pytest.raises(ValueError, match="increase"):
        write_step(writer, 0)
    writer.close()
    with pytest.raises(RuntimeError, match="closed"):
        write_step(writer, 1)
    assert_xdmf_consistent(writer.xdmf_path, 1)  # failed writes changed nothing
    with pytest.raises(ValueError, match="increasing"):
        FieldWriter(tmp_path, X_NODES[::-1], Y_NODES)


# --- ParaView ----------------------------------------------------------------------------

# Both readers load every array with their defaults (nothing unticked) and report no error:
# check_with_paraview fails the test on any reader error on stderr. (FieldWriter writes no
# node vector: ParaView 5.11's XDMF2 reader cannot read one on a 2D mesh.)


@pytest.mark.parametrize("reader", READERS)
def test_paraview_reads_series(series: Path, reader: str) -> None:
    samples = [
        {"array": "density", "time_index": k, "ids": [cell_id(i, j) for i, j in CELLS]}
        for k in range(len(TIMES))
    ]
    samples += [
        {"array": name, "time_index": 2, "ids": [point_id(i, j) for i, j in NODES]}
        for name in ["velocity_x", "velocity_y"]
    ]
    samples += [{"array": "cycle", "time_index": k, "ids": [0]} for k in range(len(TIMES))]
    got = check_with_paraview(series, reader, {"samples": samples})

    assert got["times"] == TIMES
    for step in got["steps"]:
        assert step["data_type"] == "vtkRectilinearGrid"
        assert step["n_cells"] == NX * NY
        assert step["n_points"] == (NX + 1) * (NY + 1)
        assert step["bounds"] == [0.0, 2.0, 0.0, 1.0, 0.0, 0.0]
        assert step["cell_arrays"] == ["density"]
        assert sorted(step["point_arrays"]) == ["velocity_x", "velocity_y"]
        assert step["field_arrays"] == ["cycle"]

    by_key = {(s["array"], s["time_index"]): s for s in got["samples"]}
    for k, t in enumerate(TIMES):
        rho = by_key["density", k]
        assert rho["association"] == "cell"
        assert (rho["n_components"], rho["n_tuples"]) == (1, NX * NY)
        assert rho["values"] == [[density(t)[i, j]] for i, j in CELLS]
        assert rho["min"] == [density(t).min()]
        assert rho["max"] == [density(t).max()]
        assert rho["mean"] == pytest.approx([density(t).mean()], rel=1e-14)
        cycle = by_key["cycle", k]
        assert cycle["association"] == "field"
        assert cycle["values"] == [[CYCLES[k]]]

    vx, vy = velocity(TIMES[2])
    for name, expected in [("velocity_x", vx), ("velocity_y", vy)]:
        got_v = by_key[name, 2]
        assert got_v["association"] == "point"
        assert (got_v["n_components"], got_v["n_tuples"]) == (1, (NX + 1) * (NY + 1))
        assert got_v["values"] == [[expected[i, j]] for i, j in NODES]
        assert got_v["min"] == [expected.min()]
        assert got_v["max"] == [expected.max()]


@pytest.mark.parametrize("reader", READERS)
def test_paraview_reads_series_while_it_is_written(tmp_path: Path, reader: str) -> None:
    writer = FieldWriter(tmp_path, X_NODES, Y_NODES)
    write_step(writer, 0)
    write_step(writer, 1)
    sample = {"array": "density", "time_index": 1, "ids": [cell_id(NX - 1, 0)]}
    got = check_with_paraview(writer.xdmf_path, reader, {"samples": [sample]})
    assert got["times"] == TIMES[:2]
    assert sorted(got["steps"][1]["point_arrays"]) == ["velocity_x", "velocity_y"]
    assert got["samples"][0]["values"] == [[density(TIMES[1])[NX - 1, 0]]]
    writer.close()


# --- history.csv ------------------------------------------------------------------------


def test_history_rows_are_flushed_and_exact(tmp_path: Path) -> None:
    path = tmp_path / "history.csv"
    history = HistoryWriter(path, ["time", "dt", "mass", "particles"])
    rows = [
        {"time": 0.0, "dt": 0.1 + 0.2, "mass": np.float64(1 / 3), "particles": 400},
        {"time": 0.3, "dt": 1e-300, "mass": np.float32(0.1), "particles": np.int64(398)},
    ]
    for n, row in enumerate(rows, start=1):
        history.append(row)
        lines = path.read_text().splitlines()  # visible before close: flushed
        assert len(lines) == 1 + n
    history.close()

    with open(path, newline="") as f:
        read = list(csv.DictReader(f))
    assert list(read[0]) == ["time", "dt", "mass", "particles"]
    for row, back in zip(rows, read, strict=True):
        assert float(back["time"]) == row["time"]
        assert float(back["dt"]) == row["dt"]
        assert float(back["mass"]) == float(row["mass"])
        assert back["particles"] == str(int(row["particles"]))
    assert read[0]["dt"] == repr(0.1 + 0.2)


def test_history_rejects_missing_or_unknown_columns(tmp_path: Path) -> None:
    history = HistoryWriter(tmp_path / "history.csv", ["time", "dt"])
    with pytest.raises(ValueError, match="missing columns \\['dt'\\]"):
        history.append({"time": 1.0})
    with pytest.raises(ValueError, match="unknown columns \\['mass'\\]"):
        history.append({"time": 1.0, "dt": 0.5, "mass": 2.0})
    history.close()
    with pytest.raises(ValueError, match="duplicate"):
        HistoryWriter(tmp_path / "other.csv", ["time", "time"])


# --- run.json ---------------------------------------------------------------------------


def test_run_json_converts_numpy_and_replaces_atomically(tmp_path: Path) -> None:
    path = tmp_path / "run.json"
    path.write_text("old")
    info = {
        "title": "test",
        "cells": np.array([100, 4]),
        "dt_min": np.float32(0.5),
        "cycles": np.int64(87),
        "ok": np.bool_(True),
        "totals": {"mass": np.arange(3.0)},
        "out": tmp_path,
    }
    write_run_json(path, info)
    text = path.read_text()
    assert json.loads(text) == {
        "title": "test",
        "cells": [100, 4],
        "dt_min": 0.5,
        "cycles": 87,
        "ok": True,
        "totals": {"mass": [0.0, 1.0, 2.0]},
        "out": str(tmp_path),
    }
    assert text.startswith('{\n  "title": "test",\n')
    assert [p.name for p in tmp_path.iterdir()] == ["run.json"]
    with pytest.raises(TypeError, match="not JSON serialisable"):
        write_run_json(path, {"bad": object()})
    assert json.loads(path.read_text())["cycles"] == 87  # a failed write leaves the old file
