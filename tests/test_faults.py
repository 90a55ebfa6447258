"""I/O faults: a full disk at each kind of write, a read-only folder, --out below a
regular file; bugs recorded as "failed"."""

import contextlib
import json
import re
import shutil
import subprocess
from pathlib import Path

import h5py
import pytest
from simulate import CONFIGS
from test_restart import TINY_SOD, assert_same_output
from typer.testing import CliRunner

import spsim.checkpoint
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
