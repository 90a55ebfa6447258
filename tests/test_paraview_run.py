"""End to end: a small Sod tube run through the CLI, its fields.xdmf read by both ParaView readers.

Both readers load every array as they open the file (nothing unticked) and must report
no error; what they read must match the deck and the run's own fields.h5.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from pvcheck import READERS, check_with_paraview

NX, NY = 40, 2
X_DOMAIN = (0.0, 1.0)
Y_DOMAIN = (0.0, 0.05)  # square cells, as in configs/sod.toml
T_END, EVERY = 0.2, 0.05
CELL_ARRAYS = ["density", "pressure", "specific_internal_energy", "sound_speed"]
POINT_ARRAYS = ["velocity_x", "velocity_y"]
# Solver cells (i, j) sampled at t_end: rarefaction, contact and shock, in both rows.
LATE_CELLS = [(10, 0), (27, 1), (34, 1)]

DECK = f"""\
# Sod's shock tube (configs/sod.toml) on a 40x2 mesh with output every 0.05.
[run]
title = "Sod shock tube, 40x2"
method = "egak"
t_end = {T_END!r}
cfl = 0.5

[mesh]
geometry = "planar"
x = [{X_DOMAIN[0]!r}, {X_DOMAIN[1]!r}]
y = [{Y_DOMAIN[0]!r}, {Y_DOMAIN[1]!r}]
cells = [{NX}, {NY}]

[boundary]
xmin = {{ kind = "wall" }}
xmax = {{ kind = "wall" }}
ymin = {{ kind = "wall" }}
ymax = {{ kind = "wall" }}

[[material]]
name = "gas"
eos = {{ kind = "ideal_gas", gamma = 1.4 }}

[[region]]
material = "gas"
shape = {{ kind = "everywhere" }}
rho = 1.0
p = 1.0

[[region]]
material = "gas"
shape = {{ kind = "half_plane", point = [0.5, 0.0], normal = [-1.0, 0.0] }}
rho = 0.125
p = 0.1

[output]
every = {EVERY!r}
"""


def cell_id(i: int, j: int) -> int:
    """VTK's flat cell id of solver cell (i, j): x varies fastest."""
    return i + NX * j


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess, Path]:
    """Run the deck once through the CLI; returns the process and the output folder."""
    tmp_path = tmp_path_factory.mktemp("sod40")
    deck, out = tmp_path / "sod40.toml", tmp_path / "out"
    deck.write_text(DECK)
    proc = subprocess.run(
        [sys.executable, "-m", "spsim", "run", str(deck), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=600,
        stdin=subprocess.DEVNULL,
    )
    return proc, out


def snapshots(out: Path) -> list[tuple[float, int, dict[str, np.ndarray]]]:
    """(time, cycle, {name: array as stored}) of every snapshot in fields.h5, in order."""
    with h5py.File(out / "fields.h5", "r") as h5:
        steps = sorted(name for name in h5 if name.startswith("step_"))
        return [
            (
                float(h5[s].attrs["time"]),
                int(h5[s].attrs["cycle"]),
                {name: h5[s][name][()] for name in h5[s]},
            )
            for s in steps
        ]


def test_run_exits_ok(run: tuple[subprocess.CompletedProcess, Path]) -> None:
    proc, out = run
    assert proc.returncode == 0, f"stdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    assert sorted(p.name for p in out.iterdir()) == [
        ".spsim.lock",
        "fields.h5",
        "fields.xdmf",
        "history.csv",
        "run.json",
    ]


@pytest.mark.parametrize("reader", READERS)
def test_paraview_reads_run(run: tuple[subprocess.CompletedProcess, Path], reader: str) -> None:
    proc, out = run
    assert proc.returncode == 0, f"stdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    stored = snapshots(out)
    times = [t for t, _, _ in stored]
    assert times[0] == 0.0
    assert times[-1] == T_END
    # Every 0.05 from 0 to t_end; 3 * 0.05 is 0.15000000000000002 in floating point.
    assert times == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2], rel=1e-12, abs=0.0)
    last = len(times) - 1

    samples = [
        {"array": name, "time_index": 0, "ids": [cell_id(0, 0), cell_id(NX - 1, NY - 1)]}
        for name in ["density", "pressure"]
    ]
    samples.append(
        {"array": "density", "time_index": last, "ids": [cell_id(i, j) for i, j in LATE_CELLS]}
    )
    samples += [{"array": "cycle", "time_index": k, "ids": [0]} for k in range(len(times))]
    got = check_with_paraview(out / "fields.xdmf", reader, {"samples": samples})

    assert got["times"] == times
    for step in got["steps"]:
        assert step["data_type"] == "vtkRectilinearGrid"
        assert step["n_cells"] == NX * NY == 80
        assert step["n_points"] == (NX + 1) * (NY + 1) == 41 * 3
        assert step["bounds"] == [*X_DOMAIN, *Y_DOMAIN, 0.0, 0.0]
        assert sorted(step["cell_arrays"]) == sorted(CELL_ARRAYS)
        assert sorted(step["point_arrays"]) == sorted(POINT_ARRAYS)
        assert step["field_arrays"] == ["cycle"]

    by_key = {(s["array"], s["time_index"]): s for s in got["samples"]}
    for name, first, last_cell in [("density", 1.0, 0.125), ("pressure", 1.0, 0.1)]:
        initial = by_key[name, 0]
        assert initial["association"] == "cell"
        assert (initial["n_components"], initial["n_tuples"]) == (1, NX * NY)
        assert initial["values"] == [[first], [last_cell]]

    final = by_key["density", last]
    assert final["association"] == "cell"
    assert (final["n_components"], final["n_tuples"]) == (1, NX * NY)
    rho = stored[last][2]["density"]
    assert rho.shape == (NY, NX)  # stored (ny, nx), x fastest: VTK's flat cell order
    flat = rho.ravel()
    assert final["values"] == [[flat[cell_id(i, j)]] for i, j in LATE_CELLS]
    assert final["values"] == [[rho[j, i]] for i, j in LATE_CELLS]
    assert final["min"] == [rho.min()]
    assert final["max"] == [rho.max()]
    assert len({v[0] for v in final["values"]}) == len(LATE_CELLS)  # cells tell apart

    for k, (_, cycle, _) in enumerate(stored):
        assert by_key["cycle", k]["association"] == "field"
        assert by_key["cycle", k]["values"] == [[cycle]]
