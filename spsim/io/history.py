"""`history.csv`: one row of scalars per cycle, readable while the run goes on."""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path

import numpy as np


def _format(value: float) -> str:
    """Integers as integers, everything else as a round-trip float (`repr`)."""
    if isinstance(value, int | np.integer):
        return str(int(value))
    return repr(float(value))


class HistoryWriter:
    """CSV with a header line; every row is flushed so `tail -f` shows progress."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        if not columns:
            raise ValueError("history needs at least one column")
        if len(set(columns)) != len(columns):
            raise ValueError(f"duplicate history columns in {columns}")
        self.columns = list(columns)
        self._file = open(path, "w", newline="", encoding="utf-8")  # noqa: SIM115 (closed in close())
        self._csv = csv.writer(self._file)
        self._csv.writerow(self.columns)
        self._file.flush()

    def append(self, row: Mapping[str, float]) -> None:
        """Write one row; it must have exactly the writer's columns."""
        missing = [c for c in self.columns if c not in row]
        extra = [k for k in row if k not in self.columns]
        if missing or extra:
            raise ValueError(f"history row: missing columns {missing}, unknown columns {extra}")
        self._csv.writerow([_format(row[c]) for c in self.columns])
        self._file.flush()

    def close(self) -> None:
        """Close the file (idempotent)."""
        self._file.close()
