"""One writer per output folder: an OS lock held for a run's life.

A run holds an exclusive ``flock`` on ``DIR/.spsim.lock`` (with its pid and host written
in it) from before it looks at the folder until it ends; the kernel releases the lock
when the process dies, however it dies.  So a second run, or an ``--overwrite``, of a
folder whose run is alive is refused, and a killed run's folder (status "running",
lock free) is told from a live one.  The lock file is never removed: removing it would
let two runs lock two different files.  While the run goes the lock file also keeps
``SPARE_ROOM`` bytes of the disk allocated, freed (``free_spare_room``) when the disk is
full so that run.json can still say why the run failed.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import socket
import time
from pathlib import Path

LOCK_NAME = ".spsim.lock"
# Room the lock file keeps allocated for a run's last words (run.json) on a full disk.
SPARE_ROOM = 64 * 1024
# A reader (`spsim status`) holds the lock shared for a moment: wait that long.
LOCK_PATIENCE = 0.5
# The file that marks a folder as spsim's (run.json, export.json, ...), or its names.
Marker = str | tuple[str, ...]


class FolderError(Exception):
    """The output folder cannot be used (bad input: exit 2)."""


class FolderLock:
    """The exclusive lock of a run on its output folder."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._fd = -1
        self._created: list[Path] = []  # what acquire made: the folder, or the lock file

    @classmethod
    def acquired(cls, folder: Path) -> FolderLock:
        """A lock on ``folder``, acquired."""
        lock = cls(folder)
        lock.acquire()
        return lock

    def acquire(self) -> None:
        """Create the folder if need be and lock it; ``FolderError`` if it cannot be
        created or another live run holds it."""
        try:
            before = _contents(self.folder) if self.folder.is_dir() else set()
            top = self.folder
            while not top.parent.exists():
                top = top.parent
            try:
                self.folder.mkdir(parents=True)
                self._created.append(top)
            except FileExistsError:  # there already, or made by a run started with this one
                pass
            if not self._created and not self.path.exists():
                self._created.append(self.path)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as error:
            reason = f"cannot create output folder {self.folder}: {error.strerror}"
            raise FolderError(reason) from None
        deadline = time.monotonic() + LOCK_PATIENCE
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    os.close(fd)
                    raise FolderError(
                        f"output folder {self.folder} is in use by a running spsim"
                        f"{holder_text(self.folder)}: wait for it to end, or choose "
                        "another with --out DIR"
                    ) from None
                time.sleep(0.02)
        self._fd = fd
        if _contents(self.folder) != before:
            # Another run held the lock between our first look and now and wrote here:
            # what we made is no longer only ours to remove.
            self._created = []
        try:
            os.ftruncate(fd, 0)
            text = json.dumps({"pid": os.getpid(), "host": socket.gethostname()}) + "\n"
            os.pwrite(fd, text.encode(), 0)
            os.posix_fallocate(fd, 0, SPARE_ROOM)
        except OSError as error:  # a full disk: leave nothing of ours behind
            self.abandon()
            raise FolderError(
                f"cannot write in output folder {self.folder}: {error.strerror}"
            ) from None

    def abandon(self) -> None:
        """Release the lock and remove what ``acquire`` made: the folder is as before."""
        self.release()
        for made in self._created:
            if made.is_dir():
                shutil.rmtree(made)
            else:
                made.unlink(missing_ok=True)

    def release(self) -> None:
        if self._fd >= 0:
            free_spare_room(self.folder)
            os.close(self._fd)  # closing the descriptor releases the lock
            self._fd = -1


def _contents(folder: Path) -> set[str]:
    """The names in ``folder`` but its lock file."""
    return {entry.name for entry in folder.iterdir()} - {LOCK_NAME}


def free_spare_room(folder: Path) -> None:
    """Give the spare room of the lock file of ``folder``, which this process holds, back
    to the disk (the file keeps its pid line)."""
    with contextlib.suppress(FileNotFoundError), open(Path(folder) / LOCK_NAME, "r+b") as lock:
        lock.truncate(len(lock.readline()))


def live_holder(folder: Path) -> dict | None:
    """The pid and host of the live run holding ``folder``, or None if none does."""
    path = Path(folder) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                return json.loads(os.pread(fd, 4096, 0).split(b"\n", 1)[0] or b"{}")
            except ValueError:
                return {}
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def holder_text(folder: Path) -> str:
    """`` (pid N on HOST)`` of the live run holding ``folder``, or ''."""
    holder = live_holder(folder) or {}
    if "pid" not in holder:
        return ""
    return f" (pid {holder['pid']} on {holder.get('host', '?')})"


def check_folder(folder: Path, overwrite: bool, marker: Marker = "run.json") -> None:
    """Raise ``FolderError`` unless ``folder`` may be written: absent, empty (but for the
    lock), or a folder of spsim's (one holding ``marker``, or one of its names) to
    overwrite whose run is not alive."""
    folder = Path(folder)
    if not folder.exists():
        if any(parent.exists() and not parent.is_dir() for parent in folder.parents):
            raise FolderError(f"cannot create output folder {folder}: a parent is not a folder")
        return
    if not folder.is_dir():
        raise FolderError(f"output folder {folder} exists and is not a folder")
    holder = live_holder(folder)
    if holder is not None:
        raise FolderError(
            f"output folder {folder} is in use by a running spsim{holder_text(folder)}: "
            "not touching it; wait for it to end, or choose another with --out DIR"
        )
    check_contents(folder, overwrite, marker)


def check_contents(folder: Path, overwrite: bool, marker: Marker = "run.json") -> None:
    """A folder holding more than the lock may only be overwritten, and only if spsim's
    (its ``marker``, or only what a run that died before writing it leaves)."""
    if not _contents(Path(folder)):
        return
    if not overwrite:
        raise FolderError(
            f"output folder {folder} already exists and is not empty: "
            "choose another with --out DIR, or replace it with --overwrite"
        )
    names = (marker,) if isinstance(marker, str) else marker
    # what a run that died before its run.json leaves: a crash report, the run.json being
    # written (a kill in its first moments), or both
    leftovers = {"crash.txt", *(f"{name}.tmp" for name in names)}
    if _contents(Path(folder)) <= leftovers:
        return
    if not any((Path(folder) / name).is_file() for name in names):
        raise FolderError(
            f"output folder {folder} does not look like an spsim output folder "
            f"(no {' or '.join(names)}): not overwriting it; choose another with --out DIR"
        )


def empty_folder(folder: Path) -> None:
    """Remove everything in ``folder`` but its lock (``check_folder`` allowed that)."""
    try:
        for entry in Path(folder).iterdir():
            if entry.name == LOCK_NAME:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
    except OSError as error:
        raise FolderError(f"cannot empty output folder {folder}: {error.strerror}") from None


def claim_folder(folder: Path, overwrite: bool, marker: Marker = "run.json") -> FolderLock:
    """Lock ``folder`` for this process, check it under the lock and empty it; the lock
    is held until ``release``."""
    lock = FolderLock(folder)
    lock.acquire()
    try:
        check_contents(folder, overwrite, marker)
        empty_folder(folder)
    except FolderError:
        lock.release()
        raise
    return lock
