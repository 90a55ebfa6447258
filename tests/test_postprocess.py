"""`spsim export` and `spsim plot` on the paper's tests 1 and 4 (egak and sp, small):
meshio reads every exported file back with the run's arrays, ParaView opens the .pvd
series with every time step, the PNGs are images; bad input exits 2 with one line."""

import json
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET

import matplotlib.image
import meshio
import numpy as np
import pytest
from pvcheck import _ERROR
from simulate import CONFIGS
from typer.testing import CliRunner

import spsim
from spsim.cli import app
from spsim.export import FORMATS

SMALL = {
    "test1": ("paper/test1_cruciform.toml", {"mesh.cells": [20, 20], "run.t_end": 1.0,
                                             "output.every": 0.25}),
    "test4": ("paper/test4_converging_shell.toml", {"mesh.cells": [20, 20], "run.t_end": 0.1}),
}  # fmt: skip
RUNS = [f"{test}-{method}" for test in SMALL for method in ("egak", "sp")]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The four runs, by "<test>-<method>"."""
    folder = tmp_path_factory.mktemp("runs")
    results = {}
    for name in RUNS:
        test, method = name.split("-")
        deck, overrides = SMALL[test]
        results[name] = spsim.run(
            CONFIGS / deck, out=folder / name, set={**overrides, "run.method": method}
        )
    return results


def invoke(*args):
    return CliRunner().invoke(app, [str(arg) for arg in args])


def assert_grid(mesh: meshio.Mesh, fields) -> None:
    """``mesh`` is the grid of ``fields`` with all its arrays."""
    nx, ny = fields.shape
    assert len(mesh.points) == (nx + 1) * (ny + 1)
    np.testing.assert_array_equal(mesh.points[: nx + 1, 0], fields.x)
    np.testing.assert_array_equal(mesh.points[:: nx + 1, 1], fields.y)
    assert [block.type for block in mesh.cells] == ["quad"] and len(mesh.cells[0].data) == nx * ny
    for name in fields.cell:
        np.testing.assert_array_equal(mesh.cell_data[name][0], fields[name].T.ravel(), name)
    for name in fields.node:
        np.testing.assert_array_equal(mesh.point_data[name], fields[name].T.ravel(), name)


def assert_cloud(mesh: meshio.Mesh, particles) -> None:
    np.testing.assert_array_equal(mesh.points[:, :2], particles.positions)
    for name in particles:
        np.testing.assert_array_equal(mesh.point_data[name], particles[name], name)


def test_export_of_a_folder_named_relative_to_the_current_one(runs, tmp_path, monkeypatch):
    """``spsim export DIR --format xdmf`` with DIR relative: the xdmf writer works inside
    its output folder, and still reads the run where DIR says (it read DIR from there)."""
    result = runs[RUNS[0]]
    monkeypatch.chdir(result.folder.parent)
    cli = invoke("export", result.folder.name, "--format", "xdmf", "--out", tmp_path / "x")
    assert cli.exit_code == 0, cli.output
    with meshio.xdmf.TimeSeriesReader(tmp_path / "x" / "fields.xdmf") as reader:
        assert reader.num_steps == len(result.times)


@pytest.mark.parametrize("fmt", list(FORMATS))
@pytest.mark.parametrize("name", RUNS)
def test_export_reads_back_with_the_runs_arrays(runs, name, fmt, tmp_path):
    result = runs[name]
    out = tmp_path / fmt
    cli = invoke("export", result.folder, "--format", fmt, "--out", out)
    assert cli.exit_code == 0, cli.output
    ext = FORMATS[fmt][1]
    if fmt == "xdmf":
        with meshio.xdmf.TimeSeriesReader(out / "fields.xdmf") as reader:
            points, cells = reader.read_points_cells()
            assert reader.num_steps == len(result.times)
            for k in range(reader.num_steps):
                t, point_data, cell_data = reader.read_data(k)
                assert t == result.times[k]
                assert_grid(
                    meshio.Mesh(points, cells, point_data, cell_data), result.fields(index=k)
                )
    else:
        for k in range(len(result.times)):
            assert_grid(meshio.read(out / f"fields_{k:05d}{ext}"), result.fields(index=k))
    clouds = [k for k in range(len(result.particle_times)) if result.particles(index=k).count]
    assert bool(clouds) == name.endswith("sp")
    for k in clouds:
        assert_cloud(meshio.read(out / f"particles_{k:05d}{ext}"), result.particles(index=k))
    written = {path.name for path in out.iterdir()}
    expected = {"export.json"} | {f"particles_{k:05d}{ext}" for k in clouds}
    if fmt == "xdmf":  # heavy data in an .h5 beside each .xdmf
        expected |= {"fields.xdmf", "fields.h5"} | {f"particles_{k:05d}.h5" for k in clouds}
    else:
        expected |= {f"fields_{k:05d}{ext}" for k in range(len(result.times))}
    if fmt == "vtu":
        expected |= {"fields.pvd"} | ({"particles.pvd"} if clouds else set())
        for series, times in (("fields", result.times), ("particles", result.particle_times)):
            if (out / f"{series}.pvd").exists():
                entries = ET.parse(out / f"{series}.pvd").getroot().iter("DataSet")
                listed = [(float(e.get("timestep")), e.get("file")) for e in entries]
                steps = range(len(times)) if series == "fields" else clouds
                assert listed == [(times[k], f"{series}_{k:05d}.vtu") for k in steps]
    assert written == expected


PVD_SCRIPT = r"""
import json
import sys

from paraview import simple

found = {}
for path in sys.argv[2:]:
    reader = simple.PVDReader(FileName=path)
    times = reader.TimestepValues
    times = [times] if isinstance(times, float) else list(times)
    steps = []
    for t in times:
        reader.UpdatePipeline(t)
        data = reader.GetClientSideObject().GetOutputDataObject(0)
        cells, points = data.GetCellData(), data.GetPointData()
        steps.append({
            "n_cells": data.GetNumberOfCells(),
            "n_points": data.GetNumberOfPoints(),
            "cell_arrays": sorted(cells.GetArrayName(i) for i in range(cells.GetNumberOfArrays())),
            "point_arrays": sorted(
                points.GetArrayName(i) for i in range(points.GetNumberOfArrays())
            ),
        })
    found[path] = {"times": times, "steps": steps}
json.dump(found, open(sys.argv[1], "w"))
"""


def pvpython_read(paths) -> dict:
    pvpython = shutil.which("pvpython")
    if pvpython is None:
        if os.environ.get("SPSIM_REQUIRE_PARAVIEW"):
            pytest.fail("pvpython (ParaView) is not on PATH and SPSIM_REQUIRE_PARAVIEW is set")
        pytest.skip("pvpython (ParaView) is not on PATH")
    with tempfile.TemporaryDirectory(prefix="pvd-") as tmp:
        script, result = f"{tmp}/read.py", f"{tmp}/out.json"
        with open(script, "w") as file:
            file.write(PVD_SCRIPT)
        proc = subprocess.run(
            [pvpython, script, result, *map(str, paths)],
            capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL,
        )  # fmt: skip
        errors = [line for line in proc.stderr.splitlines() if _ERROR.search(line)]
        assert proc.returncode == 0 and not errors, proc.stderr
        with open(result) as file:
            return json.load(file)


def test_paraview_opens_the_pvd_series_with_every_time_step(runs, tmp_path):
    expect = {}
    for name in ("test1-sp", "test4-sp"):
        result, out = runs[name], tmp_path / name
        assert invoke("export", result.folder, "--out", out).exit_code == 0
        fields = result.fields()
        nx, ny = fields.shape
        expect[out / "fields.pvd"] = (
            list(result.times),
            nx * ny,
            sorted(fields.cell),
            sorted(fields.node),
        )
        clouds = [k for k in range(len(result.particle_times)) if result.particles(index=k).count]
        expect[out / "particles.pvd"] = (
            [result.particle_times[k] for k in clouds],
            None,
            [],
            sorted(result.particles()),
        )
    found = pvpython_read(expect)
    for path, (times, n_cells, cell_arrays, point_arrays) in expect.items():
        read = found[str(path)]
        assert read["times"] == pytest.approx(times, rel=1e-15, abs=0) and len(times) > 1
        assert len(read["steps"]) == len(times)
        for step in read["steps"]:
            if n_cells is not None:
                assert step["n_cells"] == n_cells
            assert step["cell_arrays"] == cell_arrays and step["point_arrays"] == point_arrays


def assert_image(path, size) -> None:
    """A PNG of ``size`` (width, height) pixels that is not blank."""
    image = matplotlib.image.imread(path)
    assert image.shape[1::-1] == size
    rgb = image[..., :3].reshape(-1, 3)
    assert rgb.std() > 0.05 and len(np.unique(rgb, axis=0)) > 50


@pytest.mark.parametrize("name", RUNS)
def test_plot_writes_a_map_and_a_history(runs, name, tmp_path):
    result = runs[name]
    options = ["--particles"] if name.endswith("sp") else []
    cli = invoke("plot", result.folder, "--out", tmp_path, "--time", result.times[1], *options)
    assert cli.exit_code == 0, cli.output
    paths = cli.stdout.split()
    assert [os.path.basename(p) for p in paths] == [
        f"density_t{result.times[1]:.6g}.png",
        "history.png",
    ]
    assert_image(paths[0], (800, 600))
    assert_image(paths[1], (1000, 750))


def test_plot_a_node_field_into_the_run_folder(runs):
    result = runs["test4-egak"]
    cli = invoke("plot", result.folder, "--field", "velocity_x")
    assert cli.exit_code == 0, cli.output
    assert_image(result.folder / "plots" / f"velocity_x_t{result.times[-1]:.6g}.png", (800, 600))


def assert_bad_input(cli, *words) -> None:
    assert cli.exit_code == 2, cli.output
    lines = cli.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), cli.stderr
    assert all(word in lines[0] for word in words), lines[0]
    assert cli.stdout == ""


def test_export_bad_input_exits_2_and_writes_nothing(runs, tmp_path):
    folder = runs["test1-egak"].folder
    assert_bad_input(invoke("export", tmp_path / "missing"), "missing", "no such folder")
    not_a_run = tmp_path / "notes"
    not_a_run.mkdir()
    assert_bad_input(invoke("export", not_a_run), "not the output folder of an spsim run")
    assert_bad_input(invoke("export", folder, "--format", "stl"), "--format stl", "vtu")
    out = tmp_path / "taken"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    assert_bad_input(invoke("export", folder, "--out", out), str(out), "not empty", "--overwrite")
    assert_bad_input(invoke("export", folder, "--out", out, "--overwrite"), "no export.json")
    assert list(not_a_run.iterdir()) == [] and [p.name for p in out.iterdir()] == ["mine.txt"]
    assert not (folder / "export").exists() and not (tmp_path / "missing").exists()


def test_plot_bad_input_exits_2_and_writes_nothing(runs, tmp_path):
    folder = runs["test1-egak"].folder
    assert_bad_input(invoke("plot", tmp_path / "missing"), "missing", "no such folder")
    assert_bad_input(invoke("plot", tmp_path), "not the output folder of an spsim run")
    assert_bad_input(invoke("plot", folder, "--time", 2.5), "--time 2.5", "t = 0.0 to 1.0")
    assert_bad_input(invoke("plot", folder, "--field", "temperature"), "--field temperature")
    assert_bad_input(invoke("plot", folder, "--particles"), "wrote no particles")
    assert list(tmp_path.iterdir()) == [] and not (folder / "plots").exists()


def test_plot_of_a_damaged_folder_exits_2_and_writes_nothing(runs, tmp_path):
    """run.json unreadable, history.csv with a row that is not its header's columns, or
    a first line that is no header: bad input, named, and no plots folder."""
    import shutil

    damaged = tmp_path / "run"
    shutil.copytree(runs["test1-egak"].folder, damaged)
    history = (damaged / "history.csv").read_text()
    for name, text, message in (
        ("run.json", "{bad", "no readable run.json"),
        ("history.csv", history.splitlines()[0] + "\n1,2\n", "history.csv: cannot read"),
        ("history.csv", "\n", "history.csv: cannot read"),
    ):
        kept = (damaged / name).read_text()
        (damaged / name).write_text(text)
        assert_bad_input(invoke("plot", damaged), message)
        assert not (damaged / "plots").exists()
        (damaged / name).write_text(kept)
