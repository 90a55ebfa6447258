"""Run metadata (`run.json`) and atomic text-file replacement."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from spsim.io.errors import OutputError, writing


def write_text_atomic(path: Path, text: str) -> None:
    """Replace `path` with `text` so that readers see either the old or the new file."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with writing(path):
        try:
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)


def write_text_in_place(path: Path, text: str) -> None:
    """Rewrite `path` in place: not atomic, but on a full disk the old file's blocks,
    freed by the truncation, hold the new text where a temporary copy finds no room."""
    with writing(path), open(path, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def _to_json(value: Any) -> Any:
    """Convert numpy scalars/arrays, mappings and paths, which `json` cannot encode itself."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"run info value of type {type(value).__name__} is not JSON serialisable")


def write_run_json(path: Path, info: Mapping, *, in_place_if_full: bool = False) -> None:
    """Write `info` as JSON (indent 2) to `path`, atomically; with `in_place_if_full`
    (the last word of a run that failed on a full disk) in place if that fails."""
    text = json.dumps(dict(info), indent=2, default=_to_json) + "\n"
    try:
        write_text_atomic(path, text)
    except OutputError:
        if not in_place_if_full:
            raise
        write_text_in_place(path, text)
