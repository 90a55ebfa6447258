"""Checkpoints and --restart: runs killed (SIGKILL) or stopped (SIGTERM) at random points
and restarted end bit for bit as one uninterrupted run; one writer per output folder."""

import dataclasses
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from simulate import CONFIGS
from typer.testing import CliRunner

from spsim.checkpoint import ALIGN, MAGIC, read_checkpoint, restore
from spsim.cli import app
from spsim.deck import load_deck
from spsim.io.h5file import recover_abandoned
from spsim.mesh import GHOSTS
from spsim.methods import GridHydro, StepFailure
from spsim.run import prepare

TINY_SOD = ["--set", "mesh.cells=[50,2]", "--set", "mesh.y=[0.0,0.04]"]
TINY_BLAST = [  # paper test 3 (rz) on 8 x 8 cells
    "--set", "mesh.cells=[8,8]", "--set", "mesh.x=[0,2]", "--set", "mesh.y=[0,2]",
    "--set", "run.t_end=2",
]  # fmt: skip
EVERY_CYCLE = ["--set", "output.every_cycles=1", "--set", "output.checkpoint_every={cycles=2}"]
# (name, deck, overrides, SIGKILLs): planar and rz for each method, 21 kills in all.
CASES = [
    ("egak-planar", "sod.toml", TINY_SOD, 5),
    ("egak-rz", "paper/test3_point_explosion.toml", TINY_BLAST, 4),
    ("sp-planar", "sod.toml", [*TINY_SOD, "--set", "run.method=sp"], 3),
    ("sp-rz", "paper/test3_point_explosion.toml", [*TINY_BLAST, "--set", "run.method=sp"], 3),
    ("pic-planar", "sod.toml", [*TINY_SOD, "--set", "run.method=pic"], 3),
    ("pic-rz", "paper/test3_point_explosion.toml", [*TINY_BLAST, "--set", "run.method=pic"], 3),
]


def spsim_command(*args) -> list[str]:
    return [sys.executable, "-m", "spsim", *map(str, args)]


def spsim(*args):
    return subprocess.run(spsim_command(*args), capture_output=True, text=True, check=False)


def run_here(*args) -> None:
    """An uninterrupted run in this process (no start-up cost): the reference."""
    result = CliRunner().invoke(app, [str(arg) for arg in ("run", *args)])
    assert result.exit_code == 0, result.output


def datasets(path: Path) -> dict:
    """Every dataset of an HDF5 file, and every group's attributes."""
    found = {}
    with h5py.File(path) as h5:

        def visit(name, item):
            if isinstance(item, h5py.Dataset):
                found[name] = item[()]
            else:
                found[name + "@"] = dict(item.attrs)

        h5.visititems(visit)
    return found


def assert_same_output(reference: Path, restarted: Path) -> None:
    """Bit for bit: every HDF5 dataset and group attribute, history.csv, the .xdmf files."""
    for name in ("fields.h5", "particles.h5"):
        assert (reference / name).exists() == (restarted / name).exists(), name
        if (reference / name).exists():
            a, b = datasets(reference / name), datasets(restarted / name)
            assert sorted(a) == sorted(b), f"{name}: {sorted(set(a) ^ set(b))}"
            for key in a:
                if key.endswith("@"):
                    assert a[key] == b[key], f"{name}: {key}"
                else:
                    assert a[key].dtype == b[key].dtype, f"{name}: {key}"
                    np.testing.assert_array_equal(a[key], b[key], err_msg=f"{name}: {key}")
    for name in ("history.csv", "fields.xdmf", "particles.xdmf"):
        assert (reference / name).exists() == (restarted / name).exists(), name
        if (reference / name).exists():
            assert (reference / name).read_bytes() == (restarted / name).read_bytes(), name


def assert_xdmf_names_only_h5_datasets(out: Path) -> None:
    """What a killed run leaves: every dataset its .xdmf files name is in the .h5 (as
    spsim's readers see it: after a kill in the microseconds an HDF5 write's journal
    was being applied, they finish it first)."""
    recover_abandoned(out)
    for series in ("fields", "particles"):
        if (out / f"{series}.xdmf").exists():
            named = re.findall(rf"{series}\.h5:(/\S+?)<", (out / f"{series}.xdmf").read_text())
            with h5py.File(out / f"{series}.h5") as h5:
                missing = [path for path in named if path not in h5]
            assert not missing, f"{series}.xdmf names {missing[:3]}, not in {series}.h5"


def status(out: Path) -> str | None:
    try:
        return json.loads((out / "run.json").read_text())["status"]
    except (OSError, ValueError, KeyError):
        return None


def wait_for_loop(out: Path, proc: subprocess.Popen, timeout: float = 120.0) -> bool:
    """Wait until ``proc`` has written run.json (its time loop starts); False if it ended."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if json.loads((out / "run.json").read_text()).get("pid") == proc.pid:
                return True
        except (OSError, ValueError):
            pass
        time.sleep(0.01)
    return False


def wait_for_cycle(out: Path, proc: subprocess.Popen, cycle: int) -> bool:
    """Wait until ``proc``'s history.csv holds the row of ``cycle``; False if it ended."""
    while proc.poll() is None:
        try:
            if (out / "history.csv").read_bytes().count(b"\n") - 2 >= cycle:
                return True
        except OSError:
            pass
        time.sleep(0.001)
    return False


@pytest.mark.parametrize(("name", "deck", "overrides", "kills"), CASES, ids=[c[0] for c in CASES])
def test_killed_runs_restart_bit_identically(tmp_path, name, deck, overrides, kills):
    """SIGKILL at random cycles (and random moments within them: in the step, the
    snapshot or the checkpoint), --restart after each, the output compared with an
    uninterrupted run's."""
    reference = tmp_path / "reference"
    args = [CONFIGS / deck, *overrides, "--quiet", *EVERY_CYCLE]
    run_here(*args, "--out", reference)
    cycles = json.loads((reference / "run.json").read_text())["cycles"]
    rng = random.Random(name)
    targets = sorted(rng.sample(range(1, cycles), kills))
    out = tmp_path / "killed"
    command, landed = ["run", *args, "--out", out], []
    while True:
        with subprocess.Popen(spsim_command(*command), stderr=subprocess.PIPE) as proc:
            target = targets[len(landed)] if len(landed) < kills else None
            if (
                target is not None
                and wait_for_loop(out, proc)
                and wait_for_cycle(out, proc, target)
            ):
                time.sleep(rng.uniform(0.0, 0.02))
                proc.send_signal(signal.SIGKILL)
            stderr = proc.communicate()[1].decode()
        if proc.returncode == 0:
            break
        assert proc.returncode == -signal.SIGKILL, stderr
        assert_xdmf_names_only_h5_datasets(out)
        landed.append(target)
        if status(out) == "running":  # what a killed run leaves (unless killed as it ended)
            assert "killed" in spsim("status", out).stdout
        command = ["run", *args, "--restart", out]
    assert landed == targets
    assert status(out) == "ok"
    assert_same_output(reference, out)


@pytest.mark.parametrize(
    ("deck", "overrides"),
    [
        ("sod.toml", TINY_SOD),
        ("paper/test3_point_explosion.toml", [*TINY_BLAST, "--set", "run.method=sp"]),
        ("sod.toml", [*TINY_SOD, "--set", "run.method=pic"]),
    ],
    ids=["egak-planar", "sp-rz", "pic-planar"],
)
def test_sigterm_then_restart(tmp_path, deck, overrides):
    """SIGTERM writes a checkpoint and marks the run interrupted; --restart goes on
    (run.json: interrupted -> running -> ok) to the uninterrupted run's output."""
    args = [CONFIGS / deck, *overrides, "--quiet", "--set", "output.every_cycles=1"]
    reference = tmp_path / "reference"
    run_here(*args, "--out", reference)
    out = tmp_path / "o"
    command = spsim_command("run", *args, "--out", out)
    with subprocess.Popen(command, stderr=subprocess.PIPE) as proc:
        assert wait_for_loop(out, proc) and wait_for_cycle(out, proc, 3)
        proc.send_signal(signal.SIGTERM)
        stderr = proc.communicate()[1].decode()
    assert proc.returncode == 143, stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "interrupted" and info["last_checkpoint"]["cycle"] > 0
    seen = ["interrupted"]
    with subprocess.Popen(spsim_command("run", *args, "--restart", out)) as proc:
        while proc.poll() is None:
            if status(out) != seen[-1]:
                seen.append(status(out))
            time.sleep(0.002)
    assert proc.returncode == 0
    seen += [status(out)] if status(out) != seen[-1] else []
    assert seen == ["interrupted", "running", "ok"]
    assert_same_output(reference, out)


FAILING_CYCLE = 9  # the cycle whose step fails: the last good state is cycle 9's


def fail_a_step(monkeypatch, how: str) -> None:
    """Make the step from cycle ``FAILING_CYCLE`` fail after changing the state: with a
    NaN in it that the history row finds (``non-finite``), or raising in mid-step as a
    tangled cell does (``mid-step``)."""
    step = GridHydro.step

    def failing(self, dt_limit):
        if self.state.cycle != FAILING_CYCLE:
            return step(self, dt_limit)
        if how == "non-finite":
            dt = step(self, dt_limit)
            self.state.mat_density0[0, GHOSTS + 7, GHOSTS] = np.nan
            return dt
        self.state.xvel1[...] = 1e30  # half a step taken
        raise StepFailure("a cell's volume became non-positive (ratio -3)")

    monkeypatch.setattr(GridHydro, "step", failing)


@pytest.mark.parametrize(
    ("method", "how", "every"),
    [
        ("egak", "non-finite", ["--set", "output.checkpoint_every={cycles=4}"]),
        ("egak", "mid-step", ["--set", "output.checkpoint_every={cycles=4}"]),
        ("egak", "mid-step", []),
        ("sp", "non-finite", ["--set", "output.checkpoint_every={cycles=4}"]),
        ("pic", "mid-step", []),
    ],
    ids=["egak-non-finite", "egak-mid-step", "egak-mid-step-from-t0", "sp-non-finite",
         "pic-mid-step-from-t0"],
)  # fmt: skip
def test_a_failed_step_leaves_a_checkpoint_of_the_last_good_state(
    tmp_path, monkeypatch, method, how, every
):
    """A step that fails after changing the state: the run exits 1 with a checkpoint of
    the cycle before (recomputed from the newest checkpoint, or from t = 0 without one),
    and --restart from it (the step no longer failing) ends as the uninterrupted run."""
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--set", f"run.method={method}", "--quiet",
            "--set", "output.every_cycles=2", *every]  # fmt: skip
    reference = tmp_path / "reference"
    run_here(*args, "--out", reference)
    out = tmp_path / "o"
    fail_a_step(monkeypatch, how)
    failed = CliRunner().invoke(app, [str(arg) for arg in ("run", *args, "--out", out)])
    monkeypatch.undo()
    assert failed.exit_code == 1, failed.output
    assert failed.output.startswith(f"error: cycle {FAILING_CYCLE + (how == 'non-finite')}, ")
    assert "no checkpoint" not in failed.output
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed" and info["last_checkpoint"]["cycle"] == FAILING_CYCLE
    newest = max((out / "checkpoints").iterdir())
    assert read_checkpoint(newest).cycle == FAILING_CYCLE
    restarted = CliRunner().invoke(app, [str(arg) for arg in ("run", *args, "--restart", out)])
    assert restarted.exit_code == 0 and "warning" not in restarted.output, restarted.output
    assert json.loads((out / "run.json").read_text())["restarted_from"] == str(newest)
    assert_same_output(reference, out)


def test_a_stop_while_the_last_good_state_is_recomputed_skips_it(tmp_path, monkeypatch):
    """Ctrl-C (or SIGTERM) while the last good state is recomputed: the run still ends
    as failed, exit 1, its newest periodic checkpoint kept, and says it has no other."""
    import spsim.run

    def stopped(*args):
        raise KeyboardInterrupt

    every = ["--set", "output.checkpoint_every={cycles=4}"]
    args = [CONFIGS / "sod.toml", *TINY_SOD, *every, "--out", tmp_path / "o"]
    fail_a_step(monkeypatch, "mid-step")
    monkeypatch.setattr(spsim.run, "replay", stopped)
    failed = CliRunner().invoke(app, [str(arg) for arg in ("run", *args)])
    assert failed.exit_code == 1, failed.output
    note = "spsim: recomputing cycle 9 from checkpoint cycle_000000008.ckpt for a checkpoint"
    assert note in failed.output
    assert "no checkpoint of the last good state (stopped while recomputing it)" in failed.output
    info = json.loads((tmp_path / "o" / "run.json").read_text())
    assert info["status"] == "failed" and info["last_checkpoint"]["cycle"] == 8


def test_restart_refuses_a_changed_deck(tmp_path):
    out = tmp_path / "o"
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--quiet"]
    assert spsim("run", *args, "--set", "run.max_cycles=5", "--out", out).returncode == 1
    changed = spsim("run", *args, "--set", "run.cfl=0.4", "--restart", out)
    assert changed.returncode == 2
    assert "differs from the checkpoint's at run.cfl" in changed.stderr
    longer = spsim("run", *args, "--set", "run.max_cycles=8", "--restart", out)
    assert longer.returncode == 1 and "max_cycles = 8" in longer.stderr


def folder_contents(folder: Path) -> dict:
    """Every file's bytes, but the lock's (each run takes it)."""
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file() and p.stem != ".spsim"}


def test_a_restart_that_cannot_go_on_touches_nothing(tmp_path):
    """Bad input, exit 2, the folder as it was: a run.max_cycles the checkpoint already
    reached; a history.csv shorter than the checkpoint's (or gone)."""
    out = tmp_path / "o"
    args = [
        CONFIGS / "sod.toml",
        *TINY_SOD,
        "--quiet",
        "--set",
        "output.checkpoint_every={cycles=2}",
    ]
    assert spsim("run", *args, "--set", "run.max_cycles=5", "--out", out).returncode == 1
    before = folder_contents(out)
    again = spsim("run", *args, "--set", "run.max_cycles=5", "--restart", out)
    assert again.returncode == 2, again.stderr
    assert "run.max_cycles = 5: the checkpoint is already at cycle 5" in again.stderr
    assert folder_contents(out) == before
    (out / "history.csv").unlink()
    before = folder_contents(out)
    missing = spsim("run", *args, "--restart", out)
    assert missing.returncode == 2, missing.stderr
    assert "history.csv is missing" in missing.stderr and "Traceback" not in missing.stderr
    assert folder_contents(out) == before


def test_a_restart_with_no_checkpoint_starts_over_only_the_run_the_folder_holds(tmp_path):
    """No checkpoint (none asked for): --restart starts over only for the run the folder
    holds, unfinished; a finished run, or another deck's, would be replaced: exit 2,
    the folder as it was.  The same unfinished run starts from t = 0."""
    out = tmp_path / "o"
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--quiet"]
    assert spsim("run", *args, "--set", "run.t_end=0.01", "--out", out).returncode == 0
    before = folder_contents(out)
    for change, wanted in (
        (["--set", "run.cfl=0.2"], "differs from the run the folder holds at run.cfl"),
        (["--set", "run.t_end=0.02"], "finished (status ok) and left no checkpoint"),
    ):
        refused = spsim("run", *args, "--set", "run.t_end=0.01", *change, "--restart", out)
        assert refused.returncode == 2, refused.stderr
        assert wanted in refused.stderr
        assert folder_contents(out) == before
    stopped = tmp_path / "stopped"
    assert spsim("run", *args, "--set", "run.max_cycles=3", "--out", stopped).returncode == 1
    for checkpoint in (stopped / "checkpoints").iterdir():  # as if killed before any
        checkpoint.unlink()
    over = spsim("run", *args, "--restart", stopped)
    assert over.returncode == 0, over.stderr
    assert "no checkpoint" in over.stderr and "starting from t = 0" in over.stderr


def test_a_corrupt_checkpoint_falls_back_to_the_one_before(tmp_path):
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--quiet", "--set", "output.every_cycles=1"]
    reference = tmp_path / "reference"
    run_here(*args, "--out", reference)
    out = tmp_path / "o"
    every = ["--set", "output.checkpoint_every={cycles=4}"]
    assert spsim("run", *args, *every, "--set", "run.max_cycles=10", "--out", out).returncode == 1
    newest, older = sorted((out / "checkpoints").iterdir(), reverse=True)
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 2])  # as a disk that lost its tail would
    restarted = spsim("run", *args, *every, "--restart", out)
    assert restarted.returncode == 0, restarted.stderr
    assert f"checkpoint {newest} is unreadable" in restarted.stderr
    assert_same_output(reference, out)


def test_a_changed_byte_fails_the_checksum(tmp_path):
    out = tmp_path / "o"
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--quiet", "--set", "run.max_cycles=5"]
    assert spsim("run", *args, "--out", out).returncode == 1
    (path,) = (out / "checkpoints").iterdir()
    assert read_checkpoint(path).cycle == 5
    data = bytearray(path.read_bytes())
    size = int.from_bytes(data[len(MAGIC) : len(MAGIC) + 8], "little")
    header = json.loads(data[len(MAGIC) + 8 : len(MAGIC) + 8 + size])
    base = -(-(len(MAGIC) + 8 + size) // ALIGN) * ALIGN
    (entry,) = [a for a in header["arrays"] if a["name"] == "density0"]
    data[base + entry["offset"] + 100] ^= 0x10  # one bit of one density
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="array state/density0 does not match its checksum"):
        read_checkpoint(path)


def test_a_checkpoint_holding_arrays_this_version_dropped_restores(tmp_path):
    """Earlier versions' checkpoints hold the mixture's post-remap density and energy,
    which this one recomputes: they are passed over, the rest restored as written; any
    other difference in the grid arrays is refused."""
    out = tmp_path / "o"
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--quiet", "--set", "run.max_cycles=5"]
    assert spsim("run", *args, "--out", out).returncode == 1
    (path,) = (out / "checkpoints").iterdir()
    checkpoint = read_checkpoint(path)
    sim = prepare(load_deck(CONFIGS / "sod.toml", TINY_SOD[1::2]), CONFIGS / "sod.toml")
    older = dataclasses.replace(
        checkpoint, state={**checkpoint.state, "density1": checkpoint.state["density0"] + 1.0,
                           "energy1": checkpoint.state["energy0"]},
    )  # fmt: skip
    restore(sim, older)
    assert sim.state.cycle == 5
    assert np.array_equal(sim.state.density0, checkpoint.state["density0"])
    other = dataclasses.replace(checkpoint, state={**checkpoint.state, "energy2": 0})
    with pytest.raises(ValueError, match="grid arrays are not this version's"):
        restore(sim, other)


def test_resume_reruns_the_checkpoints_deck(tmp_path):
    """``spsim resume DIR`` continues with the deck of run.json: here its cycle limit,
    which the checkpoint reached, so there is nothing it can do (bad input, the folder
    untouched); ``run --restart`` with a larger limit finishes the run."""
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--quiet", "--set", "output.every_cycles=1"]
    reference = tmp_path / "reference"
    run_here(*args, "--out", reference)
    out = tmp_path / "o"
    assert spsim("run", *args, "--set", "run.max_cycles=9", "--out", out).returncode == 1
    before = folder_contents(out)
    resumed = spsim("resume", out)
    assert resumed.returncode == 2, resumed.stderr
    assert "run.max_cycles = 9: the checkpoint is already at cycle 9" in resumed.stderr
    assert folder_contents(out) == before
    again = spsim("run", *args, "--set", "run.max_cycles=1000", "--restart", out)
    assert again.returncode == 0, again.stderr
    assert_same_output(reference, out)
    before = (out / "run.json").read_bytes()
    requeued = spsim("run", *args, "--set", "run.max_cycles=1000", "--restart", out)
    assert requeued.returncode == 0 and requeued.stderr == ""  # --quiet: nothing to do
    assert (out / "run.json").read_bytes() == before


def test_two_runs_into_one_folder(tmp_path):
    """Started together, 20 times: one exits 2 saying the folder is taken, the other
    finishes with its complete output."""
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--quiet"]
    for trial in range(20):
        out = tmp_path / f"o{trial}"
        procs = [
            subprocess.Popen(spsim_command("run", *args, "--out", out), stderr=subprocess.PIPE)
            for _ in range(2)
        ]
        results = sorted((proc.wait(), proc.stderr.read().decode()) for proc in procs)
        for proc in procs:
            proc.stderr.close()
        (ok, _), (refused, message) = results
        assert (ok, refused) == (0, 2), results
        assert message.startswith("error: output folder") and (
            "in use by a running spsim" in message or "already exists" in message
        ), message
        info = json.loads((out / "run.json").read_text())
        assert info["status"] == "ok"
        rows = (out / "history.csv").read_text().splitlines()
        assert len(rows) == info["cycles"] + 2  # the header and one row per cycle from 0
        with h5py.File(out / "fields.h5") as h5:
            steps = sorted(name for name in h5 if name.startswith("step_"))
        assert (out / "fields.xdmf").read_text().count("<Time ") == len(steps) == 11


def test_restart_of_a_run_that_died_before_its_run_json(tmp_path):
    """A folder holding only what a run that died in its first moments leaves (a crash
    report, the run.json it was writing) restarts from t = 0, and --out may name it
    another way (absolute, relative, through a link)."""
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--quiet", "--set", "run.t_end=0.01"]
    out = tmp_path / "o"
    out.mkdir()
    (out / "crash.txt").write_text("")
    (out / "run.json.tmp").write_text("{")
    (tmp_path / "link").symlink_to(out)
    result = subprocess.run(
        spsim_command("run", *args, "--restart", "o", "--out", tmp_path / "link"),
        capture_output=True, text=True, cwd=tmp_path, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "no checkpoint" in result.stderr and status(out) == "ok"
    assert not (out / "crash.txt").exists()
    other = spsim("run", *args, "--restart", out, "--out", tmp_path / "p")
    assert other.returncode == 2 and "give no --overwrite or other --out" in other.stderr


def test_overwrite_of_a_live_run_is_refused(tmp_path):
    args = [CONFIGS / "sod.toml", *TINY_SOD, "--quiet", "--set", "run.t_end=50"]
    out = tmp_path / "o"
    with subprocess.Popen(spsim_command("run", *args, "--out", out)) as proc:
        assert wait_for_loop(out, proc)
        refused = spsim("run", *args, "--out", out, "--overwrite")
        alive = spsim("status", out)
        proc.send_signal(signal.SIGTERM)
    assert refused.returncode == 2
    assert f"output folder {out} is in use by a running spsim (pid {proc.pid}" in refused.stderr
    assert "alive" in alive.stdout and alive.returncode == 0
    assert (out / "fields.h5").exists() and status(out) == "interrupted"
    assert os.path.exists(out / ".spsim.lock")
