"""spsim from Python: load_deck, run and open, against the command line and the files."""

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from simulate import CONFIGS
from test_deck import BAD_DECKS, SOD, write_deck

import spsim

TUBE = {"mesh.cells": [50, 2], "mesh.y": [0.0, 0.04]}
SQUARE = {"mesh.cells": [16, 16]}
# Every shipped deck with overrides that make it small; each runs to its own t_end but
# test 3's, whose 100 time units on 16^2 take thousands of cycles.
SHIPPED = {
    "sod.toml": TUBE,
    "two_gamma_tube.toml": TUBE,
    "paper/test1_cruciform.toml": SQUARE,
    "paper/test2_steady_shock.toml": {"mesh.cells": [50, 4]},
    "paper/test3_point_explosion.toml": {**SQUARE, "run.t_end": 10.0, "output.every": 5.0},
    "paper/test3_point_explosion_planar.toml": {
        **SQUARE,
        "run.t_end": 10.0,
        "output.every": 5.0,
    },  # fmt: skip
    "paper/test4_converging_shell.toml": {**SQUARE, "run.t_end": 0.2},
    "verification/blast_box.toml": SQUARE,
    "verification/noh_rz.toml": SQUARE,
    "verification/sedov_rz.toml": SQUARE,
}
# The particle methods too, on the deck that has particles in every shipped deck's form.
CASES = [(deck, overrides) for deck, overrides in sorted(SHIPPED.items())] + [
    ("paper/test1_cruciform.toml", {**SQUARE, "run.t_end": 1.0, "run.method": method})
    for method in ("sp", "pic")
]
# run.json entries that differ between any two runs.
VOLATILE = {"pid", "host", "wall_seconds", "cell_updates_per_second"}


def test_every_shipped_deck_is_covered():
    shipped = {str(path.relative_to(CONFIGS)) for path in CONFIGS.rglob("*.toml")}
    assert shipped == set(SHIPPED)


def h5_contents(path: Path) -> dict:
    """Every dataset and attribute of an HDF5 file, by path."""
    found = {}
    with h5py.File(path, "r") as h5:

        def visit(name, item):
            found[name, "attrs"] = dict(item.attrs)
            if isinstance(item, h5py.Dataset):
                found[name] = item[()]

        h5.visititems(visit)
    return found


def assert_same_output(a: Path, b: Path) -> None:
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    for name in names:
        if name.endswith(".h5"):
            first, second = h5_contents(a / name), h5_contents(b / name)
            assert first.keys() == second.keys()
            for key, value in first.items():
                if isinstance(value, dict):
                    assert value == second[key], (name, key)
                else:
                    np.testing.assert_array_equal(value, second[key], err_msg=f"{name} {key}")
        elif name == "run.json":
            first, second = (json.loads((f / name).read_text()) for f in (a, b))
            for info in (first, second):
                for key in VOLATILE:
                    info.pop(key)
            assert first == second
        elif name != ".spsim.lock":
            assert (a / name).read_bytes() == (b / name).read_bytes(), name


@pytest.mark.parametrize(
    ("deck", "values"), CASES, ids=[f"{d}-{v.get('run.method', 'egak')}" for d, v in CASES]
)
def test_api_run_gives_the_command_lines_output(deck, values, tmp_path):
    path, overrides = CONFIGS / deck, spsim.overrides(values)
    result = spsim.run(path, out=tmp_path / "api", set=values)
    sets = [arg for override in overrides for arg in ("--set", override)]
    command = [
        sys.executable,
        "-m",
        "spsim",
        "run",
        str(path),
        *sets,
        "--out",
        str(tmp_path / "cli"),
    ]
    cli = subprocess.run([*command, "--quiet"], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    assert isinstance(result, spsim.Result) and result.status == "ok"
    assert_same_output(tmp_path / "api", tmp_path / "cli")


# SOD on a 7 x 4 grid of unit-by-half cells, a dense box in its lower left corner.
NON_SQUARE = (
    SOD.replace("t_end = 0.2", "t_end = 0.01")
    .replace("x = [0.0, 1.0]\ny = [0.0, 0.1]\ncells = [20, 2]",
             "x = [0.0, 7.0]\ny = [0.0, 2.0]\ncells = [7, 4]")
    .replace('{ kind = "half_plane", point = [0.5, 0.0], normal = [-1.0, 0.0] }\n'
             "rho = 0.125\np = 0.1",
             '{ kind = "box", x = [0.0, 2.0], y = [0.0, 1.0] }\nrho = 3.0\np = 1.0')
)  # fmt: skip


@pytest.fixture(scope="module")
def non_square(tmp_path_factory):
    assert NON_SQUARE.count("[7, 4]") == 1 and NON_SQUARE.count("rho = 3.0") == 1
    """A 7 x 4 grid whose density differs along x and along y: 3 in the cells with
    x < 2 and y < 1, 1 elsewhere (at t = 0)."""
    folder = tmp_path_factory.mktemp("nonsquare")
    return spsim.run(write_deck(folder, NON_SQUARE), out=folder / "out")


def test_open_gives_the_files_arrays_in_i_j_order(non_square):
    result = spsim.open(non_square.folder)
    first = result.fields(0.0)
    assert first.shape == (7, 4) and first.cell == [
        "density", "pressure", "sound_speed", "specific_internal_energy",
    ]  # fmt: skip
    assert first.node == ["velocity_x", "velocity_y"]
    np.testing.assert_array_equal(first.x, np.arange(8.0))
    np.testing.assert_array_equal(first.y, np.linspace(0.0, 2.0, 5))
    expected = np.where((first.xc[:, None] < 2) & (first.yc[None, :] < 1), 3.0, 1.0)
    np.testing.assert_array_equal(first["density"], expected)
    with h5py.File(result.folder / "fields.h5") as h5:
        np.testing.assert_array_equal(result.times, [0.0, 0.01])
        for k, step in enumerate(["step_00000", "step_00001"]):
            fields = result.fields(index=k)
            assert fields.time == h5[step].attrs["time"] and fields.cycle == h5[step].attrs["cycle"]
            for name in fields:
                assert fields[name].shape == h5[step][name].shape[::-1]
                np.testing.assert_array_equal(fields[name], h5[step][name][()].T)
            assert fields["velocity_x"].shape == (8, 5)


def test_open_reads_history_and_run_json(non_square):
    result = spsim.open(non_square.folder)
    assert result.info["status"] == "ok" and result.deck.mesh.cells == (7, 4)
    history = result.history
    assert list(history)[:3] == ["time", "dt", "cycle"]
    np.testing.assert_array_equal(history["cycle"], np.arange(len(history["time"])))
    assert history["time"][-1] == 0.01 and history["mass"][0] == pytest.approx(12 * 1.0 + 2 * 3.0)


def test_snapshot_times(non_square):
    result = spsim.open(non_square.folder)
    assert result.fields().time == 0.01 and result.fields(0.004).time == 0.0
    for bad in (-1.0, 0.02):
        with pytest.raises(spsim.ResultError, match="outside the run's field snapshots"):
            result.fields(bad)
    with pytest.raises(spsim.ResultError, match="no particles"):
        result.particles()
    with pytest.raises(KeyError, match="no such array"):
        result.fields()["densty"]


def test_open_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(spsim.ResultError, match="no such folder"):
        spsim.open(tmp_path / "missing")
    with pytest.raises(spsim.ResultError, match="not the output folder of an spsim run"):
        spsim.open(tmp_path)


def test_load_deck_raises_the_command_lines_messages(tmp_path):
    (old, new), where, reason = BAD_DECKS[4]
    path = write_deck(tmp_path, SOD.replace(old, new))
    with pytest.raises(spsim.DeckError) as caught:
        spsim.load_deck(path)
    cli = subprocess.run([sys.executable, "-m", "spsim", "validate", str(path)],
                         capture_output=True, text=True)  # fmt: skip
    assert cli.returncode == 2
    assert cli.stderr == "".join(f"error: {problem}\n" for problem in caught.value.problems)
    assert where in caught.value.problems[0] and reason in caught.value.problems[0]


def test_load_deck_takes_python_values_or_strings(tmp_path):
    path = write_deck(tmp_path)
    deck = spsim.load_deck(path, set={"mesh.cells": (40, 3), "material[0].eos.gamma": 5 / 3,
                                      "run.method": "egak", "run.check": True})  # fmt: skip
    assert deck.mesh.cells == (40, 3) and deck.material[0].eos.gamma == 5 / 3 and deck.run.check
    assert spsim.load_deck(path, set=["mesh.cells=[40,3]"]).mesh.cells == (40, 3)
    with pytest.raises(spsim.DeckError, match=r"--set run.t_end=-1: .*greater than 0|t_end"):
        spsim.load_deck(path, set={"run.t_end": -1})


def test_overrides_write_any_value_as_toml(tmp_path):
    title = 'a "quoted" \\ back\tslash\nnewline, é, \U0001f600'
    values = {"run.title": title, "run.t_end": 0.25, "run.max_cycles": 7, "run.check": False,
              "mesh.x": (0.0, 2.0), "boundary.xmax": {"kind": "pressure", "p": 0.5}}  # fmt: skip
    deck = spsim.load_deck(write_deck(tmp_path), set=values)
    assert deck.run.title == title and deck.run.t_end == 0.25 and deck.run.max_cycles == 7
    assert deck.mesh.x == (0.0, 2.0) and deck.boundary.xmax.p == 0.5
    assert spsim.overrides({"mesh.cells": np.array([3, 4])}) == ["mesh.cells=[3, 4]"]


def test_threads_are_checked(tmp_path):
    with pytest.raises(spsim.DeckError, match="run.threads = 0: must be between 1 and"):
        spsim.run(write_deck(tmp_path), out=tmp_path / "o", threads=0)
    assert not (tmp_path / "o").exists()
    result = spsim.run(write_deck(tmp_path), out=tmp_path / "o", threads=1)
    assert result.status == "ok" and result.info["threads"] == 1  # run.json records it


def test_run_refuses_bad_input_and_writes_nothing(tmp_path, non_square):
    with pytest.raises(spsim.FolderError, match="already exists and is not empty"):
        spsim.run(write_deck(tmp_path), out=non_square.folder)
    deck = spsim.load_deck(write_deck(tmp_path))
    with pytest.raises(spsim.DeckError, match="overrides with a deck path"):
        spsim.run(deck, out=tmp_path / "o", set={"run.t_end": 1.0})
    with pytest.raises(spsim.DeckError, match="t_end"):
        spsim.run(write_deck(tmp_path, SOD.replace("t_end = 0.2", "t_end = 0")), tmp_path / "p")
    assert not (tmp_path / "o").exists() and not (tmp_path / "p").exists()


def test_run_a_deck_object_and_a_failed_run(tmp_path):
    deck = spsim.load_deck(write_deck(tmp_path), set={"run.max_cycles": 2})
    with pytest.raises(spsim.SimulationError, match="max_cycles = 2"):
        spsim.run(deck, out=tmp_path / "o")
    failed = spsim.open(tmp_path / "o")
    assert failed.status == "failed" and failed.info["deck"] == "deck"
    assert failed.history["cycle"][-1] == 2
