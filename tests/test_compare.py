"""`spsim compare` and its metrics: hand-computed cases, and compare on a tiny deck.

The compare runs are real `spsim run` processes on a 12 x 2 shock tube (a few
cycles each); a failing method is made by replacing its command line.
"""

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_deck import write_deck
from typer.testing import CliRunner

from spsim.cli import app
from spsim.compare import driver
from spsim.compare.exact.translation import polygon_fractions, translated_fractions
from spsim.compare.metrics import (
    bounds_excess,
    flatness,
    peak,
    relative_change,
    step_cell_averages,
    symmetry_spread,
)
from spsim.compare.problem import metric_descriptions, run_metrics
from spsim.compare.runs import RunOutput
from spsim.deck import load_deck
from spsim.io.fields import FieldWriter
from spsim.io.history import HistoryWriter

sys.path.insert(0, str(Path(__file__).parent))
from test_multimaterial import cross_fraction  # noqa: E402

runner = CliRunner()

TUBE = """
[run]
title = "tiny tube"
t_end = 0.02

[mesh]
x = [0.0, 1.0]
y = [0.0, 0.2]
cells = [12, 2]

[[material]]
name = "gas"
eos = { kind = "ideal_gas", gamma = 1.4 }
particles = { per_cell = 1 }

[[region]]
material = "gas"
shape = { kind = "everywhere" }
rho = 1.0
p = 1.0

[[region]]
material = "gas"
shape = { kind = "half_plane", point = [0.5, 0.0], normal = [-1.0, 0.0] }
rho = 0.125
p = 0.1

[compare]
exact = { kind = "riemann" }
density_bounds = true
symmetry = { center = [0.5, 0.0], r = [0.0, 0.3] }
history_max = ["kinetic_energy"]
history_final = ["mass"]

[compare.plot]
profile = { start = [0.0, 0.1], end = [1.0, 0.1] }
radial = { center = [0.5, 0.0] }
map = { particles = true }
history = ["kinetic_energy", "particles"]
"""

STEADY_SHOCK = """
[run]
t_end = 10.0

[mesh]
x = [0.0, 50.0]
y = [0.0, 2.0]
cells = [50, 2]

[[material]]
name = "gas"
eos = { kind = "ideal_gas", gamma = 3.0 }

[[region]]
material = "gas"
shape = { kind = "everywhere" }
rho = 1.0
e = 0.0

[boundary]
xmin = { kind = "inflow", material = "gas", rho = 2.0, e = 2.0, u = [2.0, 0.0] }

[compare]
exact = { kind = "steady_shock", shock_speed = 4.0, density = [2.0, 1.0], plateau = [24.0, 38.0] }
density_bounds = true
history_max = ["mass"]
"""


def test_step_cell_averages():
    averages = step_cell_averages([0.0, 1.0, 2.0, 3.0], 1.25, 2.0, 1.0)
    np.testing.assert_allclose(averages, [2.0, 1.25, 1.0])


def test_bounds_excess():
    assert bounds_excess([1.0, 5.0, 10.0], 1.0, 10.0) == (0.0, 0.0)
    assert bounds_excess([0.5, 11.0], 1.0, 10.0) == pytest.approx((0.5, 0.1))
    assert bounds_excess([-0.2, 1.0], 0.0, 1.0) == pytest.approx((0.2, 0.0))


def test_flatness():
    std, deviation = flatness([2.0, 2.0, 2.2, 1.8], 2.0)
    assert std == pytest.approx(np.sqrt(0.02)) and deviation == pytest.approx(0.1)


def test_symmetry_spread_of_a_known_radial_field():
    radius = np.array([0.1, 0.15, 0.3, 0.35, 0.9])
    values = np.array([1.0, 2.0, 5.0, 5.5, 100.0])  # the last one lies beyond the shells
    spread, std = symmetry_spread(radius, values, [0.0, 0.2, 0.4, 0.6])
    assert spread == pytest.approx(1.0) and std == pytest.approx(0.5)
    with pytest.raises(ValueError):
        symmetry_spread(radius, values, [2.0, 3.0])


def test_peak_and_relative_change():
    assert peak(np.array([0.0, 0.1, 0.2]), np.array([1.0, 3.0, 2.0])) == (3.0, 0.1)
    assert relative_change([2.0, 4.0, 3.0]) == pytest.approx(0.25)
    assert relative_change([0.0, 0.0]) == 0.0


def test_polygon_fractions_are_exact():
    nodes = np.linspace(0.0, 1.0, 3)
    triangle = [[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]]  # clockwise: either order works
    np.testing.assert_allclose(polygon_fractions(triangle, nodes, nodes), [[1, 0.5], [0.5, 0]])
    cross = load_deck(write_deck_from_paper("test1_cruciform.toml")).region[-1].shape
    x = np.linspace(0.0, 12.0, 61)
    for shift in (0.0, 0.333, 7.08):
        fractions = translated_fractions(cross, (shift, shift), x, x)
        np.testing.assert_allclose(fractions, cross_fraction(x, x, shift), atol=1e-12)


def test_polygon_fractions_are_whole_away_from_the_edges():
    """A 4096-gon disc on 120^2: the quadrant areas' differences carry round-off of
    about 1e-9 of a cell (it once made far cells 'mixed'); cells the boundary does not
    meet are exactly 0 or 1, and the fractions still sum to the polygon's area."""
    angle = np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False)
    disc = np.array([9.8, 9.8]) + 1.5 * np.column_stack([np.cos(angle), np.sin(angle)])
    nodes = np.linspace(0.0, 12.0, 121)
    fractions = polygon_fractions(disc, nodes, nodes)
    centres = 0.5 * (nodes[1:] + nodes[:-1])
    radius = np.hypot(*np.meshgrid(centres - 9.8, centres - 9.8, indexing="ij"))
    away = np.abs(radius - 1.5) > 0.1 * np.sqrt(2.0)
    np.testing.assert_array_equal(fractions[away], (radius[away] < 1.5).astype(float))
    x, y = disc.T
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert fractions.sum() * 0.1**2 == pytest.approx(area, rel=1e-13)


def write_deck_from_paper(name: str) -> Path:
    return Path(__file__).resolve().parent.parent / "configs" / "paper" / name


def fake_run(folder: Path, deck_text: str, density: np.ndarray, history: dict) -> RunOutput:
    """A run folder holding one snapshot of `density` (nx, ny) and the given history."""
    deck = load_deck(write_deck(folder, deck_text))
    (x0, x1), (y0, y1) = deck.mesh.x, deck.mesh.y
    nx, ny = deck.mesh.cells
    writer = FieldWriter(folder, np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1))
    still = {"velocity_x": np.zeros((nx + 1, ny + 1)), "velocity_y": np.zeros((nx + 1, ny + 1))}
    writer.write(deck.run.t_end, 1, {"density": density}, still)
    writer.close()
    log = HistoryWriter(folder / "history.csv", list(history))
    for values in zip(*history.values(), strict=True):
        log.append(dict(zip(history, values, strict=True)))
    log.close()
    return deck, RunOutput(folder)


def test_steady_shock_metrics_of_a_step_profile(tmp_path):
    density = np.where(np.arange(50) < 40, 2.0, 1.0)[:, None] * np.ones((1, 2))
    density[30, 0] = 2.2  # one bump on the plateau (24 <= x <= 38: cells 24..37)
    history = {"time": [0.0, 4.0, 10.0], "mass": [1.0, 3.0, 2.0], "particles": [8, 6, 7]}
    deck, run = fake_run(tmp_path, STEADY_SHOCK, density, history)
    metrics = run_metrics(deck, run)
    assert list(metrics) == list(metric_descriptions(deck))
    # The column means cross 1.5 half-way between the centres at 39.5 and 40.5.
    assert metrics["shock_position"] == pytest.approx(40.0)
    assert metrics["shock_position_exact"] == 40.0
    assert metrics["density_l1"] == pytest.approx(0.1)  # column 30's mean is 2.1, dx = 1
    on_plateau = density[24:38].ravel()
    assert metrics["plateau_std"] == pytest.approx(on_plateau.std())
    assert metrics["plateau_deviation"] == pytest.approx(0.1)
    assert metrics["overshoot"] == pytest.approx(0.1) and metrics["undershoot"] == 0.0
    assert (metrics["max_mass"], metrics["time_of_max_mass"]) == (3.0, 4.0)
    assert metrics["particles_at_max_mass"] == 6


def test_a_profile_without_a_shock_keeps_the_other_metrics(tmp_path):
    """PIC's emptied cells: the profile never crosses the mid density, so the shock
    position is nan, and the plateau and bound metrics are still measured."""
    column = np.where(np.arange(50) < 40, 2.0, 1.0)
    column[0] = 0.0  # the inflow cell emptied: the profile starts below 1.5
    column[30] = 3.0  # and one cell of the plateau got too much
    density = column[:, None] * np.ones((1, 2))
    history = {"time": [0.0, 10.0], "mass": [1.0, 1.0]}
    deck, run = fake_run(tmp_path, STEADY_SHOCK, density, history)
    metrics = run_metrics(deck, run)
    assert np.isnan(metrics["shock_position"])
    assert metrics["plateau_std"] == pytest.approx(density[24:38].std())
    assert metrics["undershoot"] == pytest.approx(1.0) and metrics["overshoot"] == 0.5


def invoke(*args):
    return runner.invoke(app, [str(arg) for arg in args])


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def test_compare_writes_tables_and_plots(tmp_path):
    deck = write_deck(tmp_path, TUBE)
    out = tmp_path / "cmp"
    result = invoke("compare", deck, "--out", out, "--set", "run.cfl=0.4", "--quiet")
    assert result.exit_code == 0, result.output
    rows = read_csv(out / "compare.csv")
    assert [row["method"] for row in rows] == ["sp", "pic", "egak"]
    for row in rows:
        assert row["status"] == "ok" and row["cells"] == "24" and int(row["cycles"]) > 0
        assert float(row["density_l1"]) < 0.1 and row["max_kinetic_energy"]
        assert abs(float(row["mass_change"])) < 1e-12  # walls: a closed box
        assert float(row["final_mass"]) == pytest.approx(0.5625 * 0.2)
        assert (out / row["method"] / "run.json").is_file()
    assert rows[0]["particles_initial"] == "24" and rows[2]["particles_initial"] == ""
    text = (out / "compare.md").read_text()
    for name in ("profile", "radial", "map", "history"):
        assert (out / f"{name}.png").stat().st_size > 1000
        assert f"({name}.png)" in text
    assert "--set run.cfl=0.4" in text and "| density_l1 |" in text


def test_a_failing_method_is_reported_and_the_others_run(tmp_path, monkeypatch):
    real = driver.run_command

    def command(deck, method, overrides, folder):
        if method == "pic":
            return [sys.executable, "-c", "import sys; sys.exit('error: pic broke down')"]
        return real(deck, method, overrides, folder)

    monkeypatch.setattr(driver, "run_command", command)
    out = tmp_path / "cmp"
    result = invoke("compare", write_deck(tmp_path, TUBE), "--methods", "pic,egak", "--out", out)
    assert result.exit_code == 1
    pic, egak = read_csv(out / "compare.csv")
    assert (pic["status"], pic["reason"]) == ("failed", "pic broke down")
    assert egak["status"] == "ok" and egak["density_l1"]
    assert "pic: pic broke down" in (out / "compare.md").read_text()


def test_terminated_compare_stops_its_runs(tmp_path):
    """SIGTERM to compare: its runs still going get SIGTERM too (each keeps its output,
    run.json "interrupted"), none is left running, and compare exits 143."""
    out = tmp_path / "cmp"
    deck = write_deck_from_paper("test4_converging_shell.toml")
    command = [sys.executable, "-m", "spsim", "compare", str(deck), "--methods", "sp,egak",
               "--out", str(out), "--quiet"]  # fmt: skip
    with subprocess.Popen(command, stderr=subprocess.PIPE, text=True) as proc:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not all(
            (out / method / "history.csv").exists() for method in ("sp", "egak")
        ):
            time.sleep(0.1)
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        stderr = proc.communicate(timeout=60)[1]
    assert proc.returncode == 143, stderr
    for method in ("sp", "egak"):
        assert json.loads((out / method / "run.json").read_text())["status"] == "interrupted"
    assert not (out / "compare.csv").exists()


def test_a_ctrl_c_while_compare_draws_its_report_is_quiet(tmp_path, monkeypatch):
    """Ctrl-C after the runs, while the plots are drawn: exit 130 and "interrupted", no
    KeyboardInterrupt traceback and no tables."""
    import spsim.compare.plots

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(spsim.compare.plots, "draw_plots", interrupted)
    out = tmp_path / "cmp"
    try:
        result = invoke(
            "compare", write_deck(tmp_path, TUBE), "--methods", "egak", "--out", out, "--quiet"
        )
    except KeyboardInterrupt:
        pytest.fail("compare let the KeyboardInterrupt through (a traceback)")
    assert (result.exit_code, result.stderr) == (130, "interrupted\n")
    assert (out / "egak" / "run.json").is_file() and not (out / "compare.csv").exists()


def test_an_interrupted_compare_folder_is_reused_with_overwrite(tmp_path, monkeypatch):
    """A compare stopped before its tables leaves a folder that --overwrite replaces
    (compare.json, written as compare starts, marks it), and that without it is kept."""
    import spsim.compare.plots

    def interrupted(*args):
        raise KeyboardInterrupt

    deck, out = write_deck(tmp_path, TUBE), tmp_path / "cmp"
    args = ("compare", deck, "--methods", "egak", "--out", out, "--quiet")
    monkeypatch.setattr(spsim.compare.plots, "draw_plots", interrupted)
    assert invoke(*args).exit_code == 130
    monkeypatch.undo()
    assert not (out / "compare.csv").exists()
    refused = invoke(*args)
    assert refused.exit_code == 2 and "--overwrite" in refused.stderr
    result = invoke(*args, "--overwrite")
    assert result.exit_code == 0, result.output
    assert [row["status"] for row in read_csv(out / "compare.csv")] == ["ok"]
    assert json.loads((out / "compare.json").read_text())["methods"] == ["egak"]


@pytest.mark.parametrize(
    ("edit", "args", "message"),
    [
        (("[[material]]", "[[material]]\nfoo = 1"), (), "material[0].foo: unknown key"),
        (('name = "gas"\neos', 'name = "gas"\neos'), ("--methods", "sp,euler"), "--methods"),
        (("particles = { per_cell = 1 }", ""), ("--methods", "egak", "--set", "run.method=sp"),
         "error: --set run.method=sp: compare sets each run's method: choose them with "
         "--methods\n"),
        (("particles = { per_cell = 1 }", ""), ("--set", 'run={ method = "pic" }'),
         "error: --set run={ method = \"pic\" }: compare sets each run's method"),
        (("particles = { per_cell = 1 }", ""), (), 'run.method = "sp": needs particles'),
        (("particles = { per_cell = 1 }", ""), (), "the methods (sp, pic, egak): sp and pic "
         "need particles, which no material of the deck has: compare the grid method alone "
         "with --methods egak"),
        (('history_max = ["kinetic_energy"]', 'history_max = ["nope"]'), (),
         'compare.history_max[0] = "nope": no such history.csv column'),
        (('radial = { center = [0.5, 0.0] }', 'radial = { field = "rho" }'), (),
         'compare.plot.radial.field = "rho": no such cell field'),
        (("normal = [-1.0, 0.0]", "normal = [0.0, -1.0]"), (),
         'compare.exact.kind = "riemann": needs a half_plane region'),
    ],
)  # fmt: skip
def test_bad_input_exits_2_and_writes_nothing(tmp_path, edit, args, message):
    deck = write_deck(tmp_path, TUBE.replace(*edit))
    out = tmp_path / "cmp"
    result = invoke("compare", deck, "--out", out, *args)
    assert result.exit_code == 2
    assert message in result.output
    assert not out.exists()
