"""`history.csv`: one row of scalars per cycle, readable while the run goes on."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from spsim.io.errors import writing


def _format(value: float) -> str:
    """Integers as integers, everything else as a round-trip float (`repr`)."""
    if isinstance(value, int | np.integer):
        return str(int(value))
    return repr(float(value))


def _csv_line(values: list[str]) -> bytes:
    line = io.StringIO()
    csv.writer(line).writerow(values)
    return line.getvalue().encode("utf-8")


class HistoryWriter:
    """CSV with a header line; every row goes to the file at once (`tail -f` shows
    progress), whole or not at all: a write that fails (a full disk) is cut back to the
    rows before it.  ``size`` is the length of the complete rows, what a checkpoint keeps;
    ``resume_size`` continues a file cut back to it."""

    def __init__(self, path: Path, columns: list[str], resume_size: int | None = None) -> None:
        if not columns:
            raise ValueError("history needs at least one column")
        if len(set(columns)) != len(columns):
            raise ValueError(f"duplicate history columns in {columns}")
        self.path = Path(path)
        self.columns = list(columns)
        flags = os.O_WRONLY | os.O_CREAT | (0 if resume_size is not None else os.O_TRUNC)
        with writing(self.path):
            self._fd = os.open(self.path, flags, 0o666)
        self.size = 0
        if resume_size is None:
            self._write(_csv_line(self.columns))
            return
        if os.fstat(self._fd).st_size < resume_size:
            os.close(self._fd)
            raise ValueError(f"{self.path} is shorter than the checkpoint's {resume_size} bytes")
        with writing(self.path):
            os.ftruncate(self._fd, resume_size)
        self.size = resume_size

    def _write(self, data: bytes) -> None:
        with writing(self.path):
            try:
                written = os.pwrite(self._fd, data, self.size)
                while written < len(data):
                    written += os.pwrite(self._fd, data[written:], self.size + written)
            except OSError:
                os.ftruncate(self._fd, self.size)
                raise
        self.size += len(data)

    def append(self, row: Mapping[str, float]) -> None:
        """Write one row; it must have exactly the writer's columns."""
        missing = [c for c in self.columns if c not in row]
        extra = [k for k in row if k not in self.columns]
        if missing or extra:
            raise ValueError(f"history row: missing columns {missing}, unknown columns {extra}")
        self._write(_csv_line([_format(row[c]) for c in self.columns]))

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
