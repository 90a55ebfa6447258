"""`spsim run` end to end: outputs, history, run.json, progress, failures, reproducibility."""

import csv
import json
import subprocess
import sys

import h5py
import numpy as np
import pytest
from simulate import CONFIGS

SMALL_SOD = ["--set", "mesh.cells=[50,2]", "--set", "mesh.y=[0.0,0.04]"]


def spsim(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "spsim", *map(str, args)],
        capture_output=True, text=True, cwd=cwd, check=False,
    )  # fmt: skip


@pytest.fixture(scope="module")
def sod_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "sod"
    result = spsim("run", CONFIGS / "sod.toml", *SMALL_SOD, "--out", out, "--quiet")
    return out, result


def test_run_writes_every_output(sod_run):
    out, result = sod_run
    assert result.returncode == 0, result.stderr
    assert result.stdout == "" and result.stderr == ""  # --quiet
    assert {p.name for p in out.iterdir()} == {
        ".spsim.lock",
        "fields.xdmf",
        "fields.h5",
        "history.csv",
        "run.json",
    }
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "ok" and info["t_final"] == 0.2
    assert info["resolved_deck"]["mesh"]["cells"] == [50, 2]
    with open(out / "history.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == info["cycles"] + 1
    assert [int(r["cycle"]) for r in rows] == list(range(info["cycles"] + 1))
    assert float(rows[-1]["time"]) == 0.2
    mass = np.array([float(r["mass"]) for r in rows])
    np.testing.assert_allclose(mass, mass[0], rtol=1e-13)


def test_snapshots_land_on_the_output_times(sod_run):
    out, _ = sod_run
    with h5py.File(out / "fields.h5") as h5:
        times = [h5[name].attrs["time"] for name in sorted(h5) if name.startswith("step_")]
    np.testing.assert_allclose(times, np.arange(11) * 0.02, rtol=1e-12, atol=0)


def test_runs_are_reproducible(sod_run, tmp_path):
    out, _ = sod_run
    again = tmp_path / "again"
    assert spsim("run", CONFIGS / "sod.toml", *SMALL_SOD, "--out", again, "--quiet").returncode == 0
    with h5py.File(out / "fields.h5") as a, h5py.File(again / "fields.h5") as b:
        assert sorted(a) == sorted(b)
        for step in (name for name in a if name.startswith("step_")):
            for field in a[step]:
                np.testing.assert_array_equal(a[step][field][()], b[step][field][()])


def test_existing_output_folder_is_refused_then_overwritten(sod_run):
    out, _ = sod_run
    refused = spsim("run", CONFIGS / "sod.toml", *SMALL_SOD, "--out", out, "--quiet")
    assert refused.returncode == 2 and str(out) in refused.stderr
    replaced = spsim(
        "run", CONFIGS / "sod.toml", *SMALL_SOD, "--out", out, "--quiet", "--overwrite"
    )
    assert replaced.returncode == 0, replaced.stderr


def test_failed_run_exits_1_and_says_why(tmp_path):
    out = tmp_path / "failed"
    result = spsim(
        "run", CONFIGS / "sod.toml", *SMALL_SOD, "--set", "run.max_cycles=3", "--out", out
    )
    assert result.returncode == 1
    assert "max_cycles = 3" in result.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed" and info["cycles"] == 3 and "max_cycles" in info["message"]


def test_progress_lines_when_not_a_terminal(tmp_path):
    result = spsim(
        "run", CONFIGS / "sod.toml", *SMALL_SOD, "--set", "output.progress_every=1e-9",
        "--out", tmp_path / "p",
    )  # fmt: skip
    assert result.returncode == 0
    lines = result.stderr.splitlines()
    assert any(line.startswith("spsim: t=") and "cycle" in line and "eta" in line for line in lines)
    assert "output in" in lines[-1]


def test_snapshots_every_n_cycles_and_the_final_state(tmp_path):
    out = tmp_path / "cycles"
    result = spsim(
        "run", CONFIGS / "sod.toml", *SMALL_SOD, "--set", "output.every_cycles=10",
        "--set", "output.every=1.0", "--out", out, "--quiet",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    info = json.loads((out / "run.json").read_text())
    with h5py.File(out / "fields.h5") as h5:
        cycles = [int(h5[name].attrs["cycle"]) for name in sorted(h5) if name.startswith("step_")]
    expected = list(range(0, info["cycles"], 10))
    if expected[-1] != info["cycles"]:
        expected.append(info["cycles"])
    assert cycles == expected


def test_diagnostics_reach_history_and_run_json(tmp_path):
    deck = tmp_path / "two.toml"
    text = (CONFIGS / "two_gamma_tube.toml").read_text()
    text += (
        '\n[[diagnostic]]\nname = "right_mean_density"\nkind = "mean_density"\nmaterial = "right"\n'
    )
    deck.write_text(text)
    out = tmp_path / "d"
    result = spsim("run", deck, "--set", "mesh.cells=[50,2]", "--set", "mesh.y=[0.0,0.04]",
                   "--out", out, "--quiet")  # fmt: skip
    assert result.returncode == 0, result.stderr
    with open(out / "history.csv") as f:
        rows = list(csv.DictReader(f))
    assert {"mass_left", "mass_right", "right_mean_density"} <= set(rows[0])
    values = np.array([float(r["right_mean_density"]) for r in rows])
    assert values[0] == pytest.approx(0.125, rel=1e-12)
    summary = json.loads((out / "run.json").read_text())["diagnostics"]["right_mean_density"]
    k = int(np.argmax(values))
    assert summary["max"] == values[k] and summary["time_of_max"] == float(rows[k]["time"])
    assert summary["final"] == values[-1] and summary["max"] > 0.125  # the right gas is shocked


def test_internal_error_exits_1_with_a_traceback_file(tmp_path, monkeypatch):
    """A bug (not bad input, not a failed run) is reported in one line, exit 1,
    with the traceback kept in the output folder for a bug report."""
    from typer.testing import CliRunner

    import spsim.run
    from spsim.cli import app

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(spsim.run, "execute", broken)
    out = tmp_path / "o"
    result = CliRunner().invoke(app, ["run", str(CONFIGS / "sod.toml"), "--out", str(out)])
    assert result.exit_code == 1
    assert "internal error (ZeroDivisionError: a bug)" in result.output
    assert "ZeroDivisionError" in (out / "crash.txt").read_text()


def test_vacuum_regions_have_no_mass(tmp_path):
    deck = tmp_path / "v.toml"
    text = (CONFIGS / "paper" / "test4_converging_shell.toml").read_text()
    deck.write_text(text.replace("\nrho = 0.0\n", "\nrho = 1.0\n", 1))
    result = spsim("validate", deck)
    assert result.returncode == 2 and "region[0].rho = 1.0: must be 0 for a vacuum" in result.stderr


def test_a_first_cycle_that_cannot_be_taken_is_bad_input(tmp_path):
    out = tmp_path / "collapse"
    # a t_end so long that the stable dt is under 1e-12 of it: the first step collapses
    # (a dt bound under that is the deck check's: tests/test_deck.py)
    result = spsim("run", CONFIGS / "sod.toml", *SMALL_SOD, "--set", "run.t_end=1e12",
                   "--out", out, "--quiet")  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.startswith(
        "error: sod.toml: run.t_end = 1000000000000.0: the first cycle cannot "
    ), result.stderr
    assert "time step collapsed" in result.stderr and "set by the cell at x = " in result.stderr
    assert not out.exists()


def test_collapsed_time_step_names_the_cell():
    """A dt that collapses during a run is a failure naming where the limiting cell is
    (one that would collapse on the first cycle is bad input: tests/test_deck.py)."""
    from simulate import run

    from spsim.methods import StepFailure

    sim = run(CONFIGS / "sod.toml", ["mesh.cells=[50,2]", "mesh.y=[0.0,0.04]"], cycles=3)
    sim.solver.dt_min = 1.0  # far above any dt of Sod's tube
    with pytest.raises(StepFailure, match="time step collapsed to .* set by the cell at x = "):
        sim.solver.step(0.1)


def test_snapshots_at_listed_times(tmp_path):
    out = tmp_path / "times"
    result = spsim(
        "run", CONFIGS / "sod.toml", *SMALL_SOD, "--set", "output.every=0.1",
        "--set", "output.times=[0.05, 0.123, 0.2]", "--out", out, "--quiet",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    with h5py.File(out / "fields.h5") as h5:
        times = [h5[name].attrs["time"] for name in sorted(h5) if name.startswith("step_")]
    assert times == [0.0, 0.05, 0.1, 0.123, 0.2]


def test_output_times_must_increase(tmp_path):
    result = spsim("validate", CONFIGS / "sod.toml", "--set", "output.times=[0.1, 0.1]")
    assert result.returncode == 2
    assert "output.times[1] = 0.1: must be greater than the time before it (0.1)" in result.stderr


def test_output_times_after_t_end_are_bad_input(tmp_path):
    """A snapshot time the run never reaches (it was accepted and silently not written)."""
    result = spsim("validate", CONFIGS / "sod.toml", "--set", "output.times=[0.1, 5.0]")
    assert result.returncode == 2
    assert "output.times[1] = 5.0: is after run.t_end = 0.2: the run never reaches it" in (
        result.stderr
    )
    assert spsim("validate", CONFIGS / "sod.toml", "--set", "output.times=[0.2]").returncode == 0


def test_checkpoints_by_simulation_time_and_wall_clock(tmp_path):
    """checkpoint_every.time: after the first cycle past each multiple; .minutes: by the
    wall clock (here at every cycle); the last two kept."""
    from spsim.checkpoint import checkpoints, read_checkpoint

    out = tmp_path / "by-time"
    every = "output.checkpoint_every={time=0.05}"
    assert spsim("run", CONFIGS / "sod.toml", *SMALL_SOD, "--set", every, "--out", out,
                 "--quiet").returncode == 0  # fmt: skip
    with open(out / "history.csv") as f:
        times = [float(row["time"]) for row in csv.DictReader(f)]
    kept = [read_checkpoint(path) for path in checkpoints(out)]
    assert [c.time for c in kept] == [0.2, min(t for t in times if t >= 0.15)]
    out = tmp_path / "by-wall"
    every = "output.checkpoint_every={minutes=1e-9}"
    assert spsim("run", CONFIGS / "sod.toml", *SMALL_SOD, "--set", every, "--out", out,
                 "--quiet").returncode == 0  # fmt: skip
    cycles = json.loads((out / "run.json").read_text())["cycles"]
    assert [read_checkpoint(path).cycle for path in checkpoints(out)] == [cycles, cycles - 1]


def test_the_eta_leaves_out_the_first_cycle(monkeypatch, tmp_path):
    """The first cycle may compile the kernels (10 s here): the ETA comes from the cycles
    after it, (11 - 10) s for t 0.1 -> 0.2, so 8 s for the remaining 0.8, not the 44 s
    that 11 s for 0.2 extrapolates to.  With no cached kernel the run says it compiles."""
    import io

    import spsim.kernel_cache
    import spsim.progress

    clock = iter([0.0, 10.0, 11.0])
    monkeypatch.setattr(spsim.progress.time, "perf_counter", lambda: next(clock))
    stream = io.StringIO()
    reporter = spsim.progress.RunProgress("auto", 1.0, log_every=0.0, stream=stream)
    reporter.update(0.1, 1, 0.1)
    reporter.update(0.2, 2, 0.1)
    first, second = stream.getvalue().splitlines()
    assert first.endswith("wall 10.0s eta ?") and second.endswith("wall 11.0s eta 8.0s")
    monkeypatch.setattr(spsim.kernel_cache, "CACHED_AT_IMPORT", False)
    reporter.compiling()
    assert stream.getvalue().splitlines()[-1] == (
        "spsim: compiling kernels, first run only (numba caches them)"
    )
    monkeypatch.setattr(spsim.kernel_cache, "CACHED_AT_IMPORT", True)
    reporter.compiling()
    assert len(stream.getvalue().splitlines()) == 3
    # the grid's kernels cached, not the particle methods': a first sp or pic run says so
    monkeypatch.setattr(spsim.kernel_cache, "PARTICLES_CACHED_AT_IMPORT", False)
    reporter.compiling(particles=False)
    assert len(stream.getvalue().splitlines()) == 3
    reporter.compiling(particles=True)
    assert len(stream.getvalue().splitlines()) == 4
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not spsim.kernel_cache.kernels_cached()
    (tmp_path / "kernel.nbi").touch()
    assert spsim.kernel_cache.kernels_cached()
    assert not spsim.kernel_cache.kernels_cached(spsim.kernel_cache.PARTICLE_KERNELS)
    (tmp_path / "transport.transport_faces-688.py311.nbi").touch()
    assert spsim.kernel_cache.kernels_cached(spsim.kernel_cache.PARTICLE_KERNELS)
