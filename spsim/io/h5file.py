"""An HDF5 file changed so that a process killed at any moment leaves it readable.

HDF5 adds a snapshot by writing the new group's data and records past the file's end
and then rewriting records the file already holds (the superblock's end of data, the
root group's name heap and B-tree nodes), in an order of its own: killed in between
(SIGKILL, a node failure) the file can name a group whose records are not written, or
hold a heap whose free list and names disagree, and h5py cannot open the snapshots the
.xdmf lists (killing a writer before each of its writes of snapshots 2 to 10 did so
19 times in 160 before this module; ``tests/test_faults.py`` kills one before each of
its last writes).

``changing(path)`` opens the file through h5py's file-object driver with ``Ordered``
in between: what HDF5 writes past the file's end as it was goes to the file at once
(nothing the file's present content points to), and what it writes over the present
content is held until the file closes.  Then the held bytes (a few KiB: the records
named above) go first to a journal, ``<file>.journal``, complete before it gets that
name, and then into the file, and the journal is removed.  A process killed before
the journal is named leaves the file as it was (and bytes past its end of data, cut
off when it is next changed); one killed after it leaves a journal that
``recover`` writes into the file again, making it whole: the next change of the file
does, and so do ``spsim.open`` and ``spsim status`` once no run holds the folder.
Only a reader that opens the file with h5py itself after such a kill, and before
anything recovers it, can meet a half-changed file, and only if the kill fell while
the held bytes were being written (microseconds).
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Iterator
from pathlib import Path

import h5py


class Ordered(io.RawIOBase):
    """A file whose new bytes are written at once and whose overwritten bytes are held
    until ``close``, then written in the order of their offsets."""

    def __init__(self, path: Path):
        super().__init__()
        self.path = Path(path)
        recover(self.path)  # a change a killed writer left in its journal, first
        self._fd = os.open(path, os.O_RDWR)
        size = os.fstat(self._fd).st_size
        # The present content, held when rewritten: up to HDF5's end of data.  Beyond it
        # is what a killed writer wrote that nothing points to: cut off, since HDF5 will
        # place new records there.
        self._end = min(size, _end_of_data(self._fd) or size)
        if self._end < size:
            os.ftruncate(self._fd, self._end)
        self._size = self._end  # the file's size as its user sees it
        self._pos = 0
        self._held: dict[int, bytearray] = {}  # offset -> bytes, non-overlapping
        self._truncate: int | None = None  # a cut below the present end, for ``close``

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        base = {os.SEEK_SET: 0, os.SEEK_CUR: self._pos, os.SEEK_END: self._size}[whence]
        self._pos = base + offset
        return self._pos

    def tell(self) -> int:
        return self._pos

    def readinto(self, buffer) -> int:
        view = memoryview(buffer).cast("B")
        count = max(0, min(len(view), self._size - self._pos))
        data = os.pread(self._fd, count, self._pos)
        view[: len(data)] = data
        view[len(data) : count] = bytes(count - len(data))
        for offset, held in self._held.items():  # what is held reads as written
            lo, hi = max(offset, self._pos), min(offset + len(held), self._pos + count)
            if lo < hi:
                view[lo - self._pos : hi - self._pos] = held[lo - offset : hi - offset]
        self._pos += count
        return count

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        size, offset = len(view), self._pos
        below = max(0, min(size, self._end - offset))
        if below:
            self._hold(offset, view[:below])
        written = below
        while written < size:
            written += os.pwrite(self._fd, view[written:], offset + written)
        self._pos += size
        self._size = max(self._size, self._pos)
        return size

    def _hold(self, offset: int, data: memoryview) -> None:
        """Keep ``data`` for ``offset`` until ``close``, merged with what is held."""
        start, block = offset, bytearray(data)
        for other in sorted(self._held):
            held = self._held[other]
            if other + len(held) < start or other > start + len(block):
                continue  # neither overlapping nor adjacent
            del self._held[other]
            merged_start = min(other, start)
            merged = bytearray(max(other + len(held), start + len(block)) - merged_start)
            merged[other - merged_start : other - merged_start + len(held)] = held
            merged[start - merged_start : start - merged_start + len(block)] = block
            start, block = merged_start, merged
        self._held[start] = block

    def truncate(self, size: int | None = None) -> int:
        size = self._pos if size is None else size
        if size < self._end:
            self._truncate = size  # cutting the present content waits for ``close``
        else:
            os.ftruncate(self._fd, size)
        self._size = size
        return size

    def discard(self) -> None:
        """Forget the held bytes and cut off the new ones: the file as it was."""
        self._held.clear()
        self._truncate = self._end

    def flush(self) -> None:
        """Nothing: the held bytes wait for ``close``."""

    def close(self) -> None:
        """Write the held bytes (journalled first), then close."""
        if self.closed:
            return
        try:
            if self._held:
                journal = _journal(self.path)
                _write_journal(journal, self._held, self._truncate)
                _apply(self._fd, self._held, self._truncate)
                journal.unlink()
            elif self._truncate is not None:
                os.ftruncate(self._fd, self._truncate)
        finally:
            os.close(self._fd)
            super().close()


SIGNATURE = b"\x89HDF\r\n\x1a\n"
JOURNAL_MAGIC = b"spsim-h5-journal-1\n"
_NONE = 2**64 - 1  # no cut, in a journal


def _journal(path: Path) -> Path:
    return path.with_name(path.name + ".journal")


def _write_journal(journal: Path, held: dict[int, bytearray], cut: int | None) -> None:
    """The held bytes and the cut as a journal: offset, length and bytes of each, then
    the cut and the journal's length; written under a temporary name, then renamed."""
    parts = [JOURNAL_MAGIC]
    for offset, data in sorted(held.items()):
        parts += [offset.to_bytes(8, "little"), len(data).to_bytes(8, "little"), bytes(data)]
    parts.append((_NONE if cut is None else cut).to_bytes(8, "little"))
    size = sum(len(part) for part in parts) + 8
    parts.append(size.to_bytes(8, "little"))
    tmp = journal.with_name(journal.name + ".tmp")
    try:
        with open(tmp, "wb") as file:
            file.write(b"".join(parts))
        os.replace(tmp, journal)
    finally:
        tmp.unlink(missing_ok=True)


def _read_journal(journal: Path) -> tuple[dict[int, bytes], int | None]:
    data = journal.read_bytes()
    if not data.startswith(JOURNAL_MAGIC) or len(data) < len(JOURNAL_MAGIC) + 16:
        raise ValueError(f"{journal}: not a journal")
    if int.from_bytes(data[-8:], "little") != len(data):
        raise ValueError(f"{journal}: incomplete")
    held, at, end = {}, len(JOURNAL_MAGIC), len(data) - 16
    while at < end:
        offset = int.from_bytes(data[at : at + 8], "little")
        size = int.from_bytes(data[at + 8 : at + 16], "little")
        held[offset] = data[at + 16 : at + 16 + size]
        at += 16 + size
    if at != end:
        raise ValueError(f"{journal}: damaged")
    cut = int.from_bytes(data[end : end + 8], "little")
    return held, None if cut == _NONE else cut


def _apply(fd: int, held, cut: int | None) -> None:
    for offset in sorted(held):
        data, written = held[offset], 0
        while written < len(data):
            written += os.pwrite(fd, data[written:], offset + written)
    if cut is not None:
        os.ftruncate(fd, cut)


def recover(path: Path) -> bool:
    """Finish the change of the HDF5 file at ``path`` that a killed writer left in its
    journal (the caller is its only writer); whether there was one."""
    path = Path(path)
    journal = _journal(path)
    journal.with_name(journal.name + ".tmp").unlink(missing_ok=True)  # never applied
    if not journal.exists():
        return False
    try:
        held, cut = _read_journal(journal)
    except ValueError:  # named only when complete: damaged since, by the disk
        journal.unlink()
        return False
    fd = os.open(path, os.O_RDWR)
    try:
        _apply(fd, held, cut)
    finally:
        os.close(fd)
    journal.unlink()
    return True


def recover_abandoned(folder: Path) -> None:
    """``recover`` the .h5 files of an output folder whose run is dead (no process holds
    its lock); nothing if it is alive, or the files cannot be changed."""
    from spsim.io.folder import live_holder

    folder = Path(folder)
    journals = list(folder.glob("*.h5.journal"))
    if not journals or live_holder(folder) is not None:
        return
    for journal in journals:
        with contextlib.suppress(OSError, ValueError):
            recover(journal.with_suffix(""))


def _end_of_data(fd: int) -> int | None:
    """The end-of-file address an HDF5 superblock at the file's start records (the file
    format's versions 0-3, 8-byte addresses), or None."""
    head = os.pread(fd, 36, 0)
    if len(head) < 36 or not head.startswith(SIGNATURE):
        return None
    version = head[8]
    size, at = (head[13], {0: 24, 1: 28}[version]) if version < 2 else (head[9], 12)
    if version > 3 or size != 8:
        return None
    base = int.from_bytes(os.pread(fd, 8, at), "little")
    end = int.from_bytes(os.pread(fd, 8, at + 16), "little")
    return base + end if base == 0 else None


@contextlib.contextmanager
def changing(path: Path) -> Iterator[h5py.File]:
    """The existing HDF5 file at ``path``, open to change (``Ordered``).  If the change
    fails (an exception), the file is left as it was."""
    raw = Ordered(Path(path))
    try:
        with h5py.File(raw, "r+") as h5:
            yield h5
    except BaseException:
        raw.discard()
        raise
    finally:
        raw.close()


def create_empty(path: Path) -> None:
    """A new empty HDF5 file at ``path``, made under a temporary name and renamed."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        h5py.File(tmp, "w").close()
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
