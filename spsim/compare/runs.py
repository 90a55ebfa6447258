"""Reading a finished run's output folder: run.json, history.csv, fields.h5 (an MPI run's
blocks: through ``spsim.results``), particles.h5 (an MPI run's blocks too).

Cell fields come back in solver order [i, j] (shape (nx, ny)), as the run wrote them.
"""

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np


@dataclass(frozen=True)
class RunOutput:
    """One run's output folder."""

    folder: Path

    @property
    def info(self) -> dict:
        """run.json (an empty dict when the run wrote none)."""
        path = self.folder / "run.json"
        return json.loads(path.read_text()) if path.is_file() else {}

    def history(self) -> dict[str, np.ndarray]:
        """history.csv as one float array per column (empty when there is none)."""
        path = self.folder / "history.csv"
        if not path.is_file():
            return {}
        with open(path, newline="", encoding="utf-8") as file:
            rows = list(csv.reader(file))
        if not rows:
            return {}
        values = np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
        return {name: values[:, k] for k, name in enumerate(rows[0])}

    def _blocks(self):
        """An MPI run's output read back (``spsim.results``: its blocks put together), or
        None for a serial run's fields.h5."""
        if (self.folder / "fields.h5").exists():
            return None
        from spsim.results import Result

        return Result(self.folder)

    def nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """Node coordinates x (nx + 1,) and y (ny + 1,)."""
        if (blocks := self._blocks()) is not None:
            return blocks.nodes
        with h5py.File(self.folder / "fields.h5", "r") as h5:
            return h5["x"][()], h5["y"][()]

    def fields(self, names, time: float | None = None) -> tuple[float, dict[str, np.ndarray]]:
        """The snapshot nearest ``time`` (absent: the last): its time and the named cell
        fields in [i, j] order."""
        if (blocks := self._blocks()) is not None:
            times = blocks.times
            index = len(times) - 1 if time is None else int(np.argmin(np.abs(times - time)))
            snapshot = blocks.fields(index=index)
            return snapshot.time, {name: snapshot[name] for name in names}
        path = self.folder / "fields.h5"
        with h5py.File(path, "r") as h5:
            step = _nearest_step(h5, time)
            group = h5[step]
            return float(group.attrs["time"]), {name: group[name][()].T for name in names}

    def particles(self, time: float | None = None) -> tuple[float, np.ndarray] | None:
        """Positions (n, 2) of the particles in the snapshot nearest ``time`` (absent: the
        last), with its time; None when the run wrote no particles."""
        if (blocks := self._blocks()) is not None:
            times = blocks.particle_times
            if times.size == 0:
                return None
            index = len(times) - 1 if time is None else int(np.argmin(np.abs(times - time)))
            snapshot = blocks.particles(index=index)
            return snapshot.time, snapshot.positions
        path = self.folder / "particles.h5"
        if not path.is_file():
            return None
        with h5py.File(path, "r") as h5:
            step = _nearest_step(h5, time)
            return float(h5[step].attrs["time"]), h5[step]["geometry"][()].reshape(-1, 2)


def _steps(h5) -> list[str]:
    return sorted(name for name in h5 if name.startswith("step_"))


def _nearest_step(h5, time: float | None) -> str:
    """Name of the snapshot nearest ``time``, or of the last one."""
    steps = _steps(h5)
    if time is None:
        return steps[-1]
    times = np.array([h5[step].attrs["time"] for step in steps])
    return steps[int(np.argmin(np.abs(times - time)))]
