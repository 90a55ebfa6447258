"""Run metadata (`run.json`), read and written, and atomic text-file replacement."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from spsim.io.errors import writing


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


def _to_json(value: Any) -> Any:
    """Convert numpy scalars/arrays, mappings and paths, which `json` cannot encode itself."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"run info value of type {type(value).__name__} is not JSON serialisable")


def read_run_json(path: Path) -> dict[str, Any]:
    """The run information at ``path``; ``OSError`` if unreadable, ``ValueError`` if it
    is not JSON or not a JSON object."""
    info = json.loads(Path(path).read_text())
    if not isinstance(info, dict):
        raise ValueError(f"not a JSON object but a {type(info).__name__}")
    return info


def write_run_json(path: Path, info: Mapping) -> None:
    """Write `info` as JSON (indent 2) to `path`, atomically."""
    write_text_atomic(path, json.dumps(dict(info), indent=2, default=_to_json) + "\n")
