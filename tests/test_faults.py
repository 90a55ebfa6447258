"""I/O faults: a full disk at each kind of write, a read-only folder, --out below a
regular file; bugs recorded as "failed"."""

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
from simulate import CONFIGS
from test_restart import TINY_SOD, assert_same_output
from typer.testing import CliRunner

import spsim
import spsim.checkpoint
import spsim.io.h5file
import spsim.io.history
import spsim.io.xdmf
import spsim.run
from spsim.cli import app

ARGS = [
    str(CONFIGS / "sod.toml"), *TINY_SOD, "--quiet", "--set", "output.every_cycles=2",
    "--set", "output.checkpoint_every={cycles=3}",
]  # fmt: skip


def invoke(*args):
    return CliRunner().invoke(app, [str(arg) for arg in args])


@contextlib.contextmanager
def mounted(folder: Path, *options: str):
    """A small tmpfs at ``folder`` (skip the test if it cannot be mounted: not root)."""
    folder.mkdir()
    mount = ["mount", "-t", "tmpfs", "-o", ",".join(options), "tmpfs", str(folder)]
    result = subprocess.run(mount, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs ({result.stderr.strip()}): needs root")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


@pytest.fixture
def small_disk(tmp_path):
    with mounted(tmp_path / "disk", "size=4m") as disk:
        yield disk


def fill(disk: Path) -> Path:
    """Fill the disk to the last byte; returns the filler file."""
    filler = disk / "filler"
    with open(filler, "ab", buffering=0) as f:
        for chunk in (1 << 16, 1 << 12, 1):
            with contextlib.suppress(OSError):
                while True:
                    f.write(bytes(chunk))
    return filler


def history_needs_a_page(writer, row) -> bool:
    """Whether this row starts a new page of history.csv (else it fits in the last one,
    whose bytes a full disk still has)."""
    line = spsim.io.history._csv_line([spsim.io.history._format(row[c]) for c in writer.columns])
    return writer.size % 4096 + len(line) > 4096


# Where the disk fills: the class and method (or module function) whose n-th call (and
# the first one after it that ``when`` allows) meets a full disk.
WRITES = {
    "fields.h5": (spsim.io.xdmf.TemporalSeries, "write_group", 4, None),
    "history.csv": (spsim.io.history.HistoryWriter, "append", 8, history_needs_a_page),
    "fields.xdmf": (spsim.io.xdmf.TemporalSeries, "save", 3, None),
    "run.json": (spsim.run, "write_run_json", 4, None),
    "checkpoints": (spsim.checkpoint.CheckpointWriter, "write", 2, None),
}


def xdmf_points_into_h5(out: Path) -> None:
    """Every dataset the .xdmf names exists in the .h5."""
    text = (out / "fields.xdmf").read_text()
    with h5py.File(out / "fields.h5") as h5:
        for path in re.findall(r"fields\.h5:(/\S+?)<", text):
            assert path in h5, path


@pytest.mark.parametrize("target", list(WRITES))
def test_a_full_disk_fails_cleanly_and_restarts(tmp_path, small_disk, monkeypatch, target):
    reference = tmp_path / "reference"
    assert invoke("run", *ARGS, "--out", reference).exit_code == 0
    owner, name, at, when = WRITES[target]
    original = getattr(owner, name)
    calls = []

    def full_disk_at_the_nth_call(*args, **kwargs):
        calls.append(name)
        if len(calls) >= at and (when is None or when(*args)) and "filled" not in calls:
            fill(small_disk)
            calls.append("filled")
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, name, full_disk_at_the_nth_call)
    out = small_disk / "o"
    result = invoke("run", *ARGS, "--out", out)
    monkeypatch.undo()
    assert result.exit_code == 1
    (line,) = result.stderr.splitlines()
    assert re.fullmatch(rf"error: cannot write {out}/{target}\S*: No space left on device", line)
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed" and info["message"] == line.removeprefix("error: ")
    assert (out / "history.csv").read_bytes().endswith(b"\r\n")  # no half row
    xdmf_points_into_h5(out)
    assert not (out / "crash.txt").exists()
    (small_disk / "filler").unlink()
    restarted = invoke("run", *ARGS, "--restart", out)
    assert restarted.exit_code == 0, restarted.output
    assert_same_output(reference, out)


def test_a_vanished_folder_fails_cleanly(tmp_path, monkeypatch):
    out = tmp_path / "o"
    original = spsim.io.xdmf.TemporalSeries.write_group
    calls = []

    def vanish(*args, **kwargs):  # the folder is removed before the second snapshot
        calls.append(args)
        if len(calls) == 2:
            shutil.rmtree(out)
        return original(*args, **kwargs)

    monkeypatch.setattr(spsim.io.xdmf.TemporalSeries, "write_group", vanish)
    result = invoke("run", *ARGS, "--out", out)
    assert result.exit_code == 1
    (line,) = result.stderr.splitlines()
    assert line == f"error: cannot write {out}/fields.h5: No such file or directory"


def test_a_read_only_folder_is_bad_input(tmp_path):
    with mounted(tmp_path / "ro", "size=1m", "ro") as read_only:
        for out in (read_only, read_only / "sub"):  # an existing empty folder, a new one
            result = invoke("run", *ARGS, "--out", out)
            assert result.exit_code == 2
            (line,) = result.stderr.splitlines()
            assert line == f"error: cannot create output folder {out}: Read-only file system"


def test_a_full_disk_at_the_start_is_bad_input_and_leaves_nothing(small_disk):
    """A disk already full when the run locks its folder: exit 2, one line, and neither
    the folder the run would have made nor its lock file left behind."""
    existing = small_disk / "empty"
    existing.mkdir()
    fill(small_disk)
    for out in (existing, small_disk / "new"):
        result = invoke("run", *ARGS, "--out", out)
        assert result.exit_code == 2, result.output
        (line,) = result.stderr.splitlines()
        assert line == f"error: cannot write in output folder {out}: No space left on device"
    assert sorted(p.name for p in small_disk.iterdir()) == ["empty", "filler"]
    assert list(existing.iterdir()) == []


def test_out_below_a_regular_file_is_bad_input(tmp_path):
    (tmp_path / "file").write_text("")
    result = invoke("run", *ARGS, "--out", tmp_path / "file" / "o")
    assert result.exit_code == 2
    assert result.stderr == (
        f"error: cannot create output folder {tmp_path}/file/o: a parent is not a folder\n"
    )


def test_a_bug_is_recorded_as_failed(tmp_path, monkeypatch):
    def broken(sim):
        raise TypeError("a bug")

    monkeypatch.setattr(spsim.run, "history_row", broken)
    out = tmp_path / "o"
    result = invoke("run", *ARGS, "--out", out)
    assert result.exit_code == 1
    assert result.stderr.startswith("error: internal error (TypeError: a bug)")
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed"
    assert info["message"] == "internal error (TypeError: a bug)"
    assert "TypeError" in (out / "crash.txt").read_text()


# Writes ``count`` snapshots of the fields or particles series into a folder (after
# those series.json says it holds): cell field f0 and the particles' x are the
# snapshot's index.  (The particle writer is given the store's arrays as a plain
# object: importing the store would load numba, a second per process.)
SERIES_WRITER = """\
import json, sys, types
from pathlib import Path
import numpy as np

sys.modules["spsim.particles"] = types.ModuleType("spsim.particles")
sys.modules["spsim.particles.store"] = types.SimpleNamespace(ParticleStore=object)
from spsim.io.fields import FieldWriter
from spsim.io.particles import POINT_ARRAYS, ParticleWriter
from spsim.io.xdmf import SeriesState


class Store(types.SimpleNamespace):
    def __len__(self):
        return self.x.size


series, out, count = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3])
saved = out / "series.json"
resume = SeriesState(**json.loads(saved.read_text())) if saved.exists() else None
if series == "fields":
    writer = FieldWriter(out, np.linspace(0, 1, 21), np.linspace(0, 1, 11), resume=resume)
else:
    writer = ParticleWriter(out, resume=resume)
start = len(resume.times) if resume else 0
for k in range(start, start + count):
    if series == "fields":
        cells = {f"f{j}": np.full((20, 10), k + j, float) for j in range(3)}
        writer.write(0.1 * (k + 1), k, cells, {"vx": np.full((21, 11), k, float)})
    else:
        names = ["x", "y", "energy", "u", "v", "mother", "ident"] + [
            name for name in POINT_ARRAYS if name.isidentifier()
        ]
        store = Store(**{name: np.full(5 + k, float(k)) for name in names})
        store.density = store.volume = np.ones(5 + k)
        writer.write(0.1 * (k + 1), k, store)
    saved.write_text(json.dumps(writer.state().__dict__))
"""


def write_series(*args, strace: list[str] = ()) -> subprocess.CompletedProcess:
    command = [*strace, sys.executable, "-c", SERIES_WRITER, *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, check=False)


def strace_kills(when: int) -> list[str]:
    """strace, killing its command (SIGKILL) before its ``when``-th pwrite64: a write of
    HDF5's (numpy, h5py and Python's start-up make none)."""
    inject = f"inject=pwrite64:signal=KILL:when={when}"
    return ["strace", "-f", "-qq", "-o", os.devnull, "-e", inject]


def strace_cannot_kill() -> str:
    """Why this machine cannot run ``strace_kills`` (empty if it can)."""
    if shutil.which("strace") is None:
        return "strace is not installed"
    command = [*strace_kills(1), sys.executable, "-c", "import os; os.pwrite(1, b'', 0)"]
    if subprocess.run(command, capture_output=True, check=False).returncode != -signal.SIGKILL:
        return "strace cannot inject a signal here (ptrace not permitted)"
    return ""


def pwrites(*args) -> int:
    """How many pwrite64 calls ``write_series(*args)`` makes."""
    with_strace = ["strace", "-f", "-qq", "-e", "trace=pwrite64", "-o", "/dev/stderr"]
    done = write_series(*args, strace=with_strace)
    assert done.returncode == 0, done.stderr
    return done.stderr.count("pwrite64(")


def listed_snapshots_read(out: Path, series: str) -> str:
    """What is wrong with the snapshots ``series.xdmf`` lists, read with h5py as any
    reader would (every dataset named, the values written): empty if nothing."""
    named = re.findall(rf"{series}\.h5:(/\S+?)<", (out / f"{series}.xdmf").read_text())
    steps = sorted({path.split("/")[1] for path in named if path.startswith("/step_")})
    try:
        with h5py.File(out / f"{series}.h5", "r") as h5:
            for path in named:
                h5[path][()]
            for k, step in enumerate(steps):
                values = h5[step]["f0" if series == "fields" else "geometry"][()]
                assert values.flat[0] == k and values.size == (
                    200 if series == "fields" else 10 + 2 * k
                )
    except (OSError, KeyError, RuntimeError, ValueError, AssertionError) as error:
        return f"{type(error).__name__}: {error}"
    return ""


KILLS = 16  # before each of a write's last 16 writes: its data's last, HDF5's own records


@pytest.mark.skipif(bool(strace_cannot_kill()), reason=strace_cannot_kill() or "-")
@pytest.mark.parametrize("series", ["fields", "particles"])
def test_a_kill_inside_an_hdf5_write_leaves_the_snapshots_readable(tmp_path, series):
    """A writer of 6 snapshots adds a 7th and is killed (SIGKILL) before each of the
    last ``KILLS`` writes it makes (the last of the data and all of HDF5's rewrites of
    its own records) in turn: every time, the snapshots the .xdmf lists read back whole
    with h5py; only a kill while the journalled records were being written in place
    needs their journal (``spsim status`` or ``spsim.open`` finishes the change)."""
    base = tmp_path / "base"
    base.mkdir()
    (base / "run.json").write_text(json.dumps({"status": "running"}))
    assert write_series(series, base, 6).returncode == 0
    shutil.copytree(base, tmp_path / "counted")
    total = pwrites(series, tmp_path / "counted", 1)
    journalled = 0
    for when in range(max(1, total - KILLS + 1), total + 1):
        out = tmp_path / f"killed-before-write-{when}"
        shutil.copytree(base, out)
        written = write_series(series, out, 1, strace=strace_kills(when))
        assert written.returncode == -signal.SIGKILL, written.stderr
        journal = (out / f"{series}.h5.journal").exists()
        if not journal:
            assert listed_snapshots_read(out, series) == "", f"killed before write {when}"
        journalled += journal
        if series == "fields":  # what finishes the change: a reader, or spsim status
            assert len(spsim.open(out).times) in (6, 7)
        else:
            assert invoke("status", out).exit_code == 0
        assert not (out / f"{series}.h5.journal").exists()
        assert listed_snapshots_read(out, series) == "", f"killed before write {when}"
        shutil.rmtree(out)
    assert 0 < journalled < KILLS / 2  # a few writes of HDF5's are in place
    assert listed_snapshots_read(tmp_path / "counted", series) == ""
    assert (tmp_path / "counted" / f"{series}.xdmf").read_text().count("<Time ") == 7


def test_a_damaged_journal_is_dropped(tmp_path):
    """A journal that does not read back (a disk that damaged it; a killed writer leaves
    only complete ones) is dropped, and the file written on."""
    assert write_series("fields", tmp_path, 2).returncode == 0
    journal = tmp_path / "fields.h5.journal"
    journal.write_bytes(spsim.io.h5file.JOURNAL_MAGIC + bytes(40))
    assert write_series("fields", tmp_path, 1).returncode == 0
    assert not journal.exists() and listed_snapshots_read(tmp_path, "fields") == ""
