"""Output faults (disk full, read-only or vanished folder, a failed HDF5 write) as one
message naming the file and the OS's reason."""

from __future__ import annotations

import contextlib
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


@contextlib.contextmanager
def writing(path: Path) -> Iterator[None]:
    """Turn an OSError raised while writing ``path`` into an ``OutputError``."""
    try:
        yield
    except OutputError:
        raise
    except OSError as error:
        raise OutputError(path, error) from error
