"""The output folder's lock: what a run that gives up removes, and what it leaves."""

import fcntl

import spsim.io.folder
from spsim.io.folder import LOCK_NAME, FolderLock, live_holder


def test_abandon_removes_only_what_it_made(tmp_path):
    out = tmp_path / "new" / "o"
    lock = FolderLock.acquired(out)
    assert live_holder(out)["pid"] > 0
    lock.abandon()
    assert not (tmp_path / "new").exists()
    out.mkdir(parents=True)
    (out / "notes.txt").write_text("keep me")
    lock = FolderLock.acquired(out)
    lock.abandon()
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert live_holder(out) is None


def test_abandon_keeps_the_output_of_a_run_that_came_between(tmp_path, monkeypatch):
    """A run that made the folder, then waited for the lock while another run wrote its
    output there, must not remove that output when it gives up."""
    out = tmp_path / "o"
    real_flock = fcntl.flock

    def another_run_first(fd, operation):
        (out / "run.json").write_text("{}")  # the other run, done before we lock
        return real_flock(fd, operation)

    monkeypatch.setattr(spsim.io.folder.fcntl, "flock", another_run_first)
    lock = FolderLock.acquired(out)
    monkeypatch.undo()
    lock.abandon()
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME, "run.json"]


def test_status_of_a_folder_without_a_run(tmp_path):
    from typer.testing import CliRunner

    from spsim.cli import app

    result = CliRunner().invoke(app, ["status", str(tmp_path)])
    assert result.exit_code == 2 and result.stderr.startswith(f"error: {tmp_path}: no readable")
    result = CliRunner().invoke(app, ["resume", str(tmp_path)])
    assert result.exit_code == 2 and "not the output folder of an spsim run" in result.stderr
