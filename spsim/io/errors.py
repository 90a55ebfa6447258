"""Output faults (disk full, read-only or vanished folder, a failed HDF5 write) as one
message naming the file and the OS's reason."""

from __future__ import annotations

import contextlib
import errno
import os
import re
from collections.abc import Iterator
from pathlib import Path

# HDF5 reports the OS error inside a longer message: "..., error message = 'No space left
# on device', ...".
_HDF5_OS_ERROR = re.compile(r"error message = '([^']*)'")


class OutputError(OSError):
    """A file of the output folder could not be written."""

    def __init__(self, path: Path, error: OSError):
        self.path = Path(path)
        found = _HDF5_OS_ERROR.search(str(error))
        self.reason = error.strerror or (found[1] if found else str(error))
        super().__init__(f"cannot write {self.path}: {self.reason}")


# Room asked for HDF5's own records beside the data of one write.
HDF5_OVERHEAD = 256 * 1024


def check_room(path: Path, data_bytes: int) -> None:
    """Raise an ``OutputError`` (no space left) unless the disk of ``path`` has room for an
    HDF5 write of ``data_bytes``: a full disk is met here, and not inside HDF5, which out
    of space corrupts its file and may crash the process.  (Allocating the room in the
    file beforehand would be exact, but a file longer than HDF5's own end of data makes
    a process killed in an HDF5 write more likely to leave it unreadable.)"""
    with writing(path):
        disk = os.statvfs(Path(path).parent)
    if disk.f_bavail * disk.f_frsize < 2 * data_bytes + HDF5_OVERHEAD:
        raise OutputError(path, OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))


@contextlib.contextmanager
def writing(path: Path) -> Iterator[None]:
    """Turn an OSError raised while writing ``path`` into an ``OutputError``."""
    try:
        yield
    except OutputError:
        raise
    except OSError as error:
        raise OutputError(path, error) from error
