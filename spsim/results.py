"""An output folder read back: ``spsim.open(DIR)`` and what ``spsim.run`` returns.

Lazy: opening reads nothing but a look at the folder; snapshot times are read (from
the HDF5 groups' attributes, not their data) when first asked for, and an array when
it is indexed.  Arrays come back in the solver's [i, j] order: cell fields (nx, ny),
node fields (nx + 1, ny + 1), x along the first index; the files store them
transposed, (ny, nx) with x fastest, for ParaView.
"""

from __future__ import annotations

import csv
import functools
import json
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import h5py
import numpy as np

from spsim.io.h5file import recover_abandoned
from spsim.io.layouts import layout_files
from spsim.io.runinfo import read_run_json

if TYPE_CHECKING:
    from spsim.deck import Deck


# The relative tolerance of a time asked for beyond the first or last snapshot.
TIME_SLACK = 1e-9


class ResultError(ValueError):
    """A folder that is not an spsim output folder, or a time or name it does not hold."""


def open_result(folder: str | os.PathLike) -> Result:
    """The ``Result`` of the run whose output folder is ``folder`` (finished, failed or
    still running); ``ResultError`` if it is missing or not an spsim output folder."""
    return Result(Path(folder), check=True)


open = open_result  # spsim.open


def _step_index(name: str) -> int:
    return int(name.removeprefix("step_"))


class _Series:
    """The snapshot groups of one HDF5 file (fields.h5 or particles.h5), in order."""

    def __init__(self, path: Path):
        self.path = path

    @functools.cached_property
    def steps(self) -> list[str]:
        with self._file() as h5:
            return sorted((name for name in h5 if name.startswith("step_")), key=_step_index)

    @functools.cached_property
    def times(self) -> np.ndarray:
        with self._file() as h5:
            return np.array([h5[step].attrs["time"] for step in self.steps], dtype=float)

    def _file(self, path: Path | None = None) -> h5py.File:
        """The series' file (or one of its files, ``path``) open to read."""
        path = self.path if path is None else path
        if path.with_name(path.name + ".journal").exists():
            recover_abandoned(path.parent)  # what a run killed in a write left
        try:
            return h5py.File(path, "r")
        except OSError as error:
            raise ResultError(f"{path}: cannot read ({error})") from None

    def files(self, step: str) -> list[Path]:
        """The files holding snapshot ``step``."""
        return [self.path]

    def step_at(self, time: float | None, what: str, index: int | None = None) -> str:
        """The snapshot ``index`` if given, else the one nearest ``time`` (None: the
        last); ``ResultError`` if the run has none or ``time`` is outside its first and
        last."""
        times = self.times
        if times.size == 0:
            raise ResultError(f"{self.path.parent}: no {what} snapshot written")
        if index is not None:
            if not -len(self.steps) <= index < len(self.steps):
                raise ResultError(f"snapshot {index}: the run has {len(self.steps)} {what} ones")
            return self.steps[index]
        if time is None:
            return self.steps[-1]
        slack = TIME_SLACK * max(abs(times[0]), abs(times[-1]), 1e-300)
        if not (times[0] - slack <= time <= times[-1] + slack):
            raise ResultError(
                f"time {time!r}: outside the run's {what} snapshots, "
                f"t = {float(times[0])!r} to {float(times[-1])!r}"
            )
        return self.steps[int(np.argmin(np.abs(times - time)))]


class _BlockParticleSeries(_Series):
    """The particles of an MPI run (``spsim.mpi.output``): each snapshot in the files of
    the layout that wrote it (``spsim.io.layouts``), particles[.PXxPY].rRRRR.h5, one per
    rank, or a serial restart's particles.h5."""

    def __init__(self, folder: Path):
        self.paths = layout_files(folder, "particles")
        self.path = self.paths[0]

    @functools.cached_property
    def _holding(self) -> dict[str, tuple[float, list[Path]]]:
        """Each snapshot's time and files, in rank order (the layouts' files are named
        alike), from one look into every file."""
        held: dict[str, tuple[float, list[Path]]] = {}
        for path in self.paths:
            with self._file(path) as h5:
                for name in h5:
                    if name.startswith("step_"):
                        held.setdefault(name, (float(h5[name].attrs["time"]), []))[1].append(path)
        return held

    @functools.cached_property
    def steps(self) -> list[str]:
        return sorted(self._holding, key=_step_index)

    @functools.cached_property
    def times(self) -> np.ndarray:
        return np.array([self._holding[step][0] for step in self.steps], dtype=float)

    def files(self, step: str) -> list[Path]:
        return self._holding[step][1]


class _BlockSeries(_Series):
    """The fields of an MPI run (``spsim.mpi.output``): fields.xdmf's snapshots, each a
    spatial collection of the ranks' blocks, in the files of the layout that wrote it
    (``spsim.io.layouts``): fields[.PXxPY].rRRRR.h5, or a serial restart's fields.h5."""

    def __init__(self, folder: Path):
        self.path = folder / "fields.xdmf"
        self.folder = folder

    @functools.cached_property
    def _snapshots(self) -> list[tuple[str, float, list[str]]]:
        """(step, time, the blocks' files) of each snapshot, from fields.xdmf."""
        if any(self.folder.glob("fields.*.h5.journal")):
            recover_abandoned(self.folder)  # what a run killed in a write left
        try:
            root = ET.parse(self.path).getroot()
            series = root.find("Domain/Grid")
            snapshots = []
            for grid in series.findall("Grid"):
                blocks = grid.findall("Grid") or [grid]  # a serial snapshot: one block
                files = [block.find("Geometry/DataItem").text.split(":")[0] for block in blocks]
                snapshots.append((grid.get("Name"), float(grid.find("Time").get("Value")), files))
        except (OSError, ET.ParseError, AttributeError, ValueError) as error:
            raise ResultError(f"{self.path}: cannot read ({error})") from None
        return snapshots

    @functools.cached_property
    def steps(self) -> list[str]:
        return [step for step, _, _ in self._snapshots]

    @functools.cached_property
    def times(self) -> np.ndarray:
        return np.array([t for _, t, _ in self._snapshots], dtype=float)

    def files(self, step: str) -> list[str]:
        return next(files for name, _, files in self._snapshots if name == step)

    @functools.cache  # noqa: B019 (one per Result, as its cached properties)
    def block_nodes(self, file: str) -> tuple[np.ndarray, np.ndarray]:
        """A block file's node coordinates x, y."""
        with self.block(file) as h5:
            return h5["x"][()], h5["y"][()]

    def block(self, file: str) -> h5py.File:
        try:
            return h5py.File(self.folder / file, "r")
        except OSError as error:
            raise ResultError(f"{self.folder / file}: cannot read ({error})") from None

    def nodes(self, step: str) -> tuple[np.ndarray, np.ndarray]:
        """The whole grid's node coordinates at ``step``: its blocks' together (the
        blocks' coordinates are the whole grid's, so the shared ones are equal)."""
        xs, ys = zip(*(self.block_nodes(file) for file in self.files(step)), strict=True)
        return np.unique(np.concatenate(xs)), np.unique(np.concatenate(ys))


_S = TypeVar("_S", bound="Snapshot")


class Snapshot(Mapping[str, np.ndarray]):
    """One snapshot's arrays by name, read from the file when first indexed."""

    def __init__(self, path: Path, step: str, names: list[str], time: float, cycle: int):
        self.path, self.step, self.time, self.cycle = path, step, time, cycle
        self._names = names
        self._read: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._names:
            known = ", ".join(self._names)
            raise KeyError(f"{name!r}: no such array at t = {self.time!r} (arrays: {known})")
        if name not in self._read:
            with h5py.File(self.path, "r") as h5:
                self._read[name] = self._from_file(h5[self.step][name][()])
        return self._read[name]

    def _from_file(self, data: np.ndarray) -> np.ndarray:
        return data

    def load(self: _S) -> _S:
        """Read every array now, in one opening of the file; returns self."""
        with h5py.File(self.path, "r") as h5:
            group = h5[self.step]
            for name in self._names:
                if name not in self._read:
                    self._read[name] = self._from_file(group[name][()])
        return self

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} t = {self.time!r}, cycle {self.cycle}: {self._names}>"


class Fields(Snapshot):
    """The grid fields of one snapshot, each in [i, j] order: cell fields (nx, ny), node
    fields (nx + 1, ny + 1).  ``x``, ``y``: the node coordinates; ``xc``, ``yc``: the cell
    centres; ``cell`` and ``node``: the names of each kind."""

    def __init__(
        self, path: Path, step: str, names: list[str], time: float, cycle: int,
        x: np.ndarray, y: np.ndarray, cell: list[str], node: list[str],
    ) -> None:  # fmt: skip
        super().__init__(path, step, names, time, cycle)
        self.x, self.y = x, y
        self.cell: list[str] = cell
        self.node: list[str] = node

    @property
    def xc(self) -> np.ndarray:
        return 0.5 * (self.x[1:] + self.x[:-1])

    @property
    def yc(self) -> np.ndarray:
        return 0.5 * (self.y[1:] + self.y[:-1])

    @property
    def shape(self) -> tuple[int, int]:
        """The cells (nx, ny)."""
        return self.x.size - 1, self.y.size - 1

    def _from_file(self, data: np.ndarray) -> np.ndarray:
        return data.T  # the file's (ny, nx), x fastest -> [i, j]


class BlockFields(Fields):
    """``Fields`` of an MPI run: each array put together from the ranks' blocks (the
    whole grid's, as the serial run writes it)."""

    def __init__(self, series: _BlockSeries, step: str, names, time, cycle, x, y, cell, node):
        super().__init__(series.path, step, names, time, cycle, x, y, cell, node)
        self._blocks = series

    def _whole(self, names: list[str]) -> None:
        """Read ``names`` from every block into whole-grid arrays (file order)."""
        x, y, cell = self.x, self.y, set(self.cell)
        whole = {n: np.empty((y.size - (n in cell), x.size - (n in cell))) for n in names}
        for file in self._blocks.files(self.step):
            bx, by = self._blocks.block_nodes(file)
            i0, j0 = np.searchsorted(x, bx[0]), np.searchsorted(y, by[0])
            with self._blocks.block(file) as h5:
                group = h5[self.step]
                for name in names:
                    data = group[name][()]
                    whole[name][j0 : j0 + data.shape[0], i0 : i0 + data.shape[1]] = data
        for name, data in whole.items():
            self._read[name] = self._from_file(data)

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self._names and name not in self._read:
            self._whole([name])
        return super().__getitem__(name)

    def load(self) -> BlockFields:
        self._whole([name for name in self._names if name not in self._read])
        return self


class Particles(Snapshot):
    """The particles of one snapshot: one array of length ``count`` per quantity
    (``material``, ``mass``, ``volume``, ``density``, ...); ``x``, ``y``: positions."""

    def __init__(
        self, path: Path, step: str, names: list[str], time: float, cycle: int, count: int
    ) -> None:
        super().__init__(path, step, names, time, cycle)
        self.count: int = count

    @functools.cached_property
    def positions(self) -> np.ndarray:
        """(count, 2): x, y of each particle."""
        with h5py.File(self.path, "r") as h5:
            return h5[self.step]["geometry"][()].reshape(-1, 2)

    @property
    def x(self) -> np.ndarray:
        return self.positions[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.positions[:, 1]


class BlockParticles(Particles):
    """``Particles`` of an MPI run: each array the blocks' (their particles.rRRRR.h5)
    one after the other, in rank order (the serial run's particles, in another order:
    the same idents)."""

    def __init__(self, paths: list[Path], step, names, time, cycle, count):
        super().__init__(paths[0], step, names, time, cycle, count)
        self.paths = paths

    def _joined(self, name: str) -> np.ndarray:
        parts = []
        for path in self.paths:
            with h5py.File(path, "r") as h5:
                parts.append(h5[self.step][name][()])
        return np.concatenate(parts)

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self._names and name not in self._read:
            self._read[name] = self._joined(name)
        return super().__getitem__(name)

    def load(self) -> BlockParticles:
        for name in self._names:
            self[name]
        return self

    @functools.cached_property
    def positions(self) -> np.ndarray:
        return self._joined("geometry").reshape(-1, 2)


class Result:
    """A run's output folder: ``times``, ``fields(t)``, ``particles(t)``, ``history``,
    ``info`` (run.json), ``deck``."""

    def __init__(self, folder: Path, check: bool = False):
        self.folder = Path(folder)
        if check:
            self._check()
        # a serial run's fields.h5, else (an MPI run wrote some) every layout's files, as
        # fields.xdmf names them
        self.blocks = any(path.name != "fields.h5" for path in layout_files(self.folder, "fields"))
        self._fields = (
            _BlockSeries(self.folder) if self.blocks else _Series(self.folder / "fields.h5")
        )
        # particles.h5, else every layout's
        self._particles = _Series(self.folder / "particles.h5")
        if self.blocks and layout_files(self.folder, "particles"):
            self._particles = _BlockParticleSeries(self.folder)

    def _check(self) -> None:
        folder = self.folder
        if not folder.exists():
            raise ResultError(f"{folder}: no such folder")
        if not folder.is_dir():
            raise ResultError(f"{folder}: not a folder")
        if not (folder / "run.json").is_file():
            raise ResultError(f"{folder}: not the output folder of an spsim run (no run.json)")
        blocks = (folder / "fields.r0000.h5").is_file() and (folder / "fields.xdmf").is_file()
        if not (folder / "fields.h5").is_file() and not blocks:
            raise ResultError(f"{folder}: the run wrote no fields.h5 (status {self.status!r})")

    def __repr__(self) -> str:
        return f"spsim.Result({str(self.folder)!r})"

    @property
    def info(self) -> dict[str, Any]:
        """run.json: the resolved deck, status, message, cycles, final time, wall time...
        (read again at every access: a running run rewrites it)."""
        try:
            return read_run_json(self.folder / "run.json")
        except (OSError, ValueError) as error:
            raise ResultError(f"{self.folder}: no readable run.json ({error})") from None

    @property
    def status(self) -> str:
        """``ok``, ``failed``, ``interrupted`` or ``running`` (run.json)."""
        return str(self.info.get("status", "?"))

    @property
    def deck(self) -> Deck:
        """The deck the run ran (after its overrides)."""
        from spsim.deck import Deck  # pydantic: loaded only when asked for

        return Deck.model_validate_json(json.dumps(self.info["resolved_deck"]), strict=True)

    @property
    def times(self) -> np.ndarray:
        """The snapshot times of fields.h5, increasing."""
        return self._fields.times

    @property
    def particle_times(self) -> np.ndarray:
        """The snapshot times of particles.h5 (empty when the run wrote no particles)."""
        if not self._particles.path.is_file():
            return np.zeros(0)
        return self._particles.times

    @functools.cached_property
    def nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """The node coordinates x (nx + 1,) and y (ny + 1,)."""
        if self.blocks:
            return self._fields.nodes(self._fields.step_at(None, "field"))
        with self._fields._file() as h5:
            return h5["x"][()], h5["y"][()]

    def fields(self, time: float | None = None, *, index: int | None = None) -> Fields:
        """The grid snapshot nearest ``time`` (default: the last), or number ``index``;
        ``ResultError`` for a time outside the run's first and last snapshots."""
        step = self._fields.step_at(time, "field", index)
        x, y = self.nodes
        if self.blocks:
            return self._block_fields(step, x, y)
        cell_shape, node_shape = (y.size - 1, x.size - 1), (y.size, x.size)
        with self._fields._file() as h5:
            group = h5[step]
            shapes = {name: group[name].shape for name in group}
            cycle = int(group.attrs["cycle"])
            t = float(group.attrs["time"])
        cell = [name for name, shape in shapes.items() if shape == cell_shape]
        node = [name for name, shape in shapes.items() if shape == node_shape and name not in cell]
        return Fields(self._fields.path, step, cell + node, t, cycle, x, y, cell, node)

    def _block_fields(self, step: str, x, y) -> BlockFields:
        """An MPI run's snapshot ``step``: its names, kinds, time and cycle from the first
        block's file."""
        series = self._fields
        first = series.files(step)[0]
        bx, by = series.block_nodes(first)
        cell_shape, node_shape = (by.size - 1, bx.size - 1), (by.size, bx.size)
        with series.block(first) as h5:
            group = h5[step]
            shapes = {name: group[name].shape for name in group}
            cycle, t = int(group.attrs["cycle"]), float(group.attrs["time"])
        cell = [name for name, shape in shapes.items() if shape == cell_shape]
        node = [name for name, shape in shapes.items() if shape == node_shape and name not in cell]
        return BlockFields(series, step, cell + node, t, cycle, x, y, cell, node)

    def particles(self, time: float | None = None, *, index: int | None = None) -> Particles:
        """The particle snapshot nearest ``time`` (default: the last), or number
        ``index``; ``ResultError`` if the run wrote none (egak, or output.particles =
        false) or for a time outside its snapshots."""
        if not self._particles.path.is_file():
            raise ResultError(f"{self.folder}: the run wrote no particles (no particles.h5)")
        step = self._particles.step_at(time, "particle", index)
        paths = self._particles.files(step)
        with self._particles._file(paths[0]) as h5:
            group = h5[step]
            names = [n for n in group if n not in ("geometry", "connectivity", "cycle")]
            attrs = float(group.attrs["time"]), int(group.attrs["cycle"])
        count = 0
        for path in paths:
            with self._particles._file(path) as h5:
                count += int(h5[step].attrs["count"])
        if len(paths) > 1:
            return BlockParticles(paths, step, names, *attrs, count)
        return Particles(paths[0], step, names, *attrs, count)

    @functools.cached_property
    def history(self) -> dict[str, np.ndarray]:
        """history.csv: one float array per column, one value per cycle."""
        path = self.folder / "history.csv"
        try:
            with path.open(encoding="utf-8") as file, warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # a header and no row yet
                columns = next(csv.reader([file.readline()]))
                values = np.loadtxt(file, delimiter=",", ndmin=2)
            if not columns or values.size % len(columns):
                raise ValueError(f"{values.size} values in rows of {len(columns)} columns")
        except (OSError, ValueError) as error:
            raise ResultError(f"{path}: cannot read ({error})") from None
        values = values.reshape(-1, len(columns))
        return {name: values[:, k] for k, name in enumerate(columns)}
