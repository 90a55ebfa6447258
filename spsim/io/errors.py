"""Output faults (disk full, read-only or vanished folder, a failed HDF5 write) as one
message naming the file and the OS's reason."""

from __future__ import annotations

import contextlib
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


# Room reserved for HDF5's own records beside the data of one write.
HDF5_OVERHEAD = 256 * 1024


def reserve_space(path: Path, data_bytes: int) -> None:
    """Allocate room for an HDF5 write of ``data_bytes`` past the end of ``path``, so a
    full disk is met here, as an ``OutputError``, and not inside HDF5 (which, out of space,
    corrupts its file and may crash the process).  HDF5 truncates the file to its data
    when it closes it."""
    with writing(path):
        fd = os.open(path, os.O_WRONLY)
        try:
            os.posix_fallocate(fd, os.fstat(fd).st_size, 2 * data_bytes + HDF5_OVERHEAD)
        finally:
            os.close(fd)


@contextlib.contextmanager
def writing(path: Path) -> Iterator[None]:
    """Turn an OSError raised while writing ``path`` into an ``OutputError``."""
    try:
        yield
    except OutputError:
        raise
    except OSError as error:
        raise OutputError(path, error) from error
