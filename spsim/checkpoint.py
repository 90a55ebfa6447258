"""Checkpoints: the complete state of a run in one HDF5 file, to continue it bit for bit.

A checkpoint holds every array of the grid ``State``, every array attribute of the
solver (for pic and sp its bands, sums and scales) and every field of the particle
store, the counters (time, cycle, the last dt and the unclipped dt the next step grows
from) and what the output needs to go on appending: each snapshot series' .xdmf and
times, the length of history.csv, the diagnostics' running values and the wall time so
far.  It is built in memory and written as bytes (a full disk is then an ordinary write
error, never one inside HDF5) to a temporary file, fsynced and renamed, so a checkpoint
that exists is complete; ``DIR/checkpoints/`` keeps the last ``KEEP``.  Reading one
checks every array against the checksum stored with it: a corrupt or truncated file is
passed over for the one before.
"""

from __future__ import annotations

import io
import json
import os
import sys
import zlib
from dataclasses import dataclass, fields
from pathlib import Path

import h5py
import numpy as np

from spsim import __version__
from spsim.deck import DeckError
from spsim.io.errors import writing
from spsim.io.folder import FolderError, check_contents, empty_folder
from spsim.io.xdmf import SeriesState
from spsim.state import State

FOLDER = "checkpoints"
KEEP = 2
FORMAT = 1


@dataclass
class OutputState:
    """Where the output stood at a checkpoint."""

    fields: SeriesState
    particles: SeriesState | None
    history_size: int
    diagnostics: dict
    last_snapshot: float
    wall_seconds: float


@dataclass
class Checkpoint:
    """A checkpoint read back: the run's deck (resolved, as JSON) and arrays."""

    path: Path
    deck: dict
    time: float
    cycle: int
    state: dict[str, np.ndarray]
    counters: dict
    solver: dict[str, np.ndarray]
    particles: dict[str, np.ndarray] | None
    particle_counters: dict
    output: OutputState


def _state_arrays(state: State) -> dict[str, np.ndarray]:
    return {f.name: getattr(state, f.name) for f in fields(state) if f.type is np.ndarray}


def _solver_arrays(solver) -> dict[str, np.ndarray]:
    """Every array attribute of the solver (lists of arrays as ``name/k``)."""
    arrays = {}
    for name, value in vars(solver).items():
        if isinstance(value, np.ndarray):
            arrays[name] = value
        elif isinstance(value, list) and value and all(isinstance(v, np.ndarray) for v in value):
            arrays |= {f"{name}/{k}": v for k, v in enumerate(value)}
    return arrays


def _checksum(array: np.ndarray) -> int:
    return zlib.adler32(np.ascontiguousarray(array).view(np.uint8))


def _put(group: h5py.Group, arrays: dict[str, np.ndarray]) -> None:
    for name, array in arrays.items():
        group[name] = array
        group[name].attrs["adler32"] = _checksum(array)


def _get(group: h5py.Group) -> dict[str, np.ndarray]:
    """The arrays of a group (nested one level for lists), each checked."""
    arrays = {}
    for name, item in group.items():
        items = item.items() if isinstance(item, h5py.Group) else [("", item)]
        for sub, dataset in items:
            array = dataset[()]
            if _checksum(array) != dataset.attrs["adler32"]:
                raise ValueError(f"array {dataset.name} does not match its checksum")
            arrays[f"{name}/{sub}" if sub else name] = array
    return arrays


def _series_attrs(group: h5py.Group, series: SeriesState) -> None:
    group.attrs["xdmf"] = series.xdmf
    group["times"] = np.array(series.times, dtype=np.float64)


def _series_state(group: h5py.Group) -> SeriesState:
    return SeriesState(str(group.attrs["xdmf"]), [float(t) for t in group["times"][()]])


def write_checkpoint(out_dir: Path, sim, output: OutputState) -> Path:
    """Write the state of ``sim`` and ``output`` as the newest checkpoint; returns its path."""
    folder = Path(out_dir) / FOLDER
    state, solver = sim.state, sim.solver
    path = folder / f"cycle_{state.cycle:09d}.h5"
    tmp = path.with_name(path.name + ".tmp")
    image = io.BytesIO()
    with h5py.File(image, "w") as h5:
        h5.attrs["format"] = FORMAT
        h5.attrs["spsim_version"] = __version__
        h5.attrs["deck"] = json.dumps(sim.deck.model_dump(mode="json"))
        h5.attrs["time"] = state.time
        h5.attrs["cycle"] = state.cycle
        h5.attrs["counters"] = json.dumps(
            {
                "dt": state.dt,
                "dt_unclipped": solver.dt_unclipped,
                "limiting_cell": [int(k) for k in solver.limiting_cell],
            }
        )
        _put(h5.create_group("state"), _state_arrays(state))
        _put(h5.create_group("solver"), _solver_arrays(solver))
        store = getattr(solver, "store", None)
        if store is not None:
            group = h5.create_group("particles")
            _put(group, store.fields())
            group.attrs["next_ident"] = store.next_ident
            group.attrs["capacity"] = store.capacity
        out = h5.create_group("output")
        _series_attrs(out.create_group("fields"), output.fields)
        if output.particles is not None:
            _series_attrs(out.create_group("particles"), output.particles)
        out.attrs["history_size"] = output.history_size
        out.attrs["diagnostics"] = json.dumps(output.diagnostics)
        out.attrs["last_snapshot"] = output.last_snapshot
        out.attrs["wall_seconds"] = output.wall_seconds
        h5.attrs["complete"] = True
    with writing(path):
        folder.mkdir(exist_ok=True)
        try:
            with open(tmp, "wb") as file:
                file.write(image.getbuffer())
                file.flush()
                os.fsync(file.fileno())
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        _sync_folder(folder)
    for old in checkpoints(out_dir)[KEEP:]:
        old.unlink(missing_ok=True)
    return path


def _sync_folder(folder: Path) -> None:
    """fsync a folder, so a rename in it survives a crash of the machine."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def checkpoints(out_dir: Path) -> list[Path]:
    """The checkpoint files of an output folder, newest first."""
    folder = Path(out_dir) / FOLDER
    if not folder.is_dir():
        return []
    return sorted(folder.glob("cycle_*.h5"), reverse=True)


def read_checkpoint(path: Path) -> Checkpoint:
    """Read and check one checkpoint; raises ``ValueError`` or ``OSError`` if it is bad."""
    with h5py.File(path, "r") as h5:
        if not h5.attrs.get("complete", False) or h5.attrs["format"] != FORMAT:
            raise ValueError("incomplete, or written by another version of spsim")
        out = h5["output"]
        output = OutputState(
            fields=_series_state(out["fields"]),
            particles=_series_state(out["particles"]) if "particles" in out else None,
            history_size=int(out.attrs["history_size"]),
            diagnostics=json.loads(out.attrs["diagnostics"]),
            last_snapshot=float(out.attrs["last_snapshot"]),
            wall_seconds=float(out.attrs["wall_seconds"]),
        )
        particles = h5.get("particles")
        return Checkpoint(
            path=Path(path),
            deck=json.loads(h5.attrs["deck"]),
            time=float(h5.attrs["time"]),
            cycle=int(h5.attrs["cycle"]),
            state=_get(h5["state"]),
            counters=json.loads(h5.attrs["counters"]),
            solver=_get(h5["solver"]),
            particles=_get(particles) if particles is not None else None,
            particle_counters=dict(particles.attrs) if particles is not None else {},
            output=output,
        )


def newest_checkpoint(out_dir: Path) -> tuple[Checkpoint | None, list[str]]:
    """The newest checkpoint of ``out_dir`` that reads back whole, and a warning for
    each newer one passed over."""
    warnings = []
    for path in checkpoints(out_dir):
        try:
            return read_checkpoint(path), warnings
        except (OSError, ValueError, KeyError) as error:
            warnings.append(f"checkpoint {path} is unreadable ({error}): using the one before")
    return None, warnings


def _assign(owner, name: str, saved: np.ndarray) -> None:
    """Put a saved array back: in place when it fits (other objects may hold the array)."""
    current = getattr(owner, name)
    if current.shape == saved.shape and current.dtype == saved.dtype:
        current[...] = saved
    else:
        setattr(owner, name, saved)


def restore(sim, checkpoint: Checkpoint) -> None:
    """Put a checkpoint's state into a freshly prepared simulation of the same deck."""
    state, solver = sim.state, sim.solver
    expected = _state_arrays(state)
    if set(checkpoint.state) != set(expected):
        raise ValueError("its grid arrays are not this version's")
    for name, saved in checkpoint.state.items():
        if saved.shape != expected[name].shape:
            raise ValueError(f"array {name} has shape {saved.shape}, the deck's mesh needs "
                             f"{expected[name].shape}")  # fmt: skip
        _assign(state, name, saved)
    state.time, state.cycle = checkpoint.time, checkpoint.cycle
    state.dt = checkpoint.counters["dt"]
    solver.dt_unclipped = checkpoint.counters["dt_unclipped"]
    solver.limiting_cell = tuple(checkpoint.counters["limiting_cell"])
    if set(checkpoint.solver) != set(_solver_arrays(solver)):
        raise ValueError("its solver arrays are not this method's")
    for key, saved in checkpoint.solver.items():
        name, _, index = key.partition("/")
        if index:
            getattr(solver, name)[int(index)][...] = saved
        else:
            _assign(solver, name, saved)
    store = getattr(solver, "store", None)
    if (store is None) != (checkpoint.particles is None):
        raise ValueError("its method does not match the deck's")
    if store is not None:
        counters = checkpoint.particle_counters
        store.restore(checkpoint.particles, int(counters["next_ident"]), int(counters["capacity"]))


# What a restart may change: the run's length and the output.
RESTART_MAY_CHANGE = (("run", "t_end"), ("run", "max_cycles"), ("output",), ("compare",))


def deck_changes(before, after, keys: tuple = ()) -> list[str]:
    """The keys (``material[0].eos.gamma``) whose values differ between two resolved
    decks (as JSON), but for ``RESTART_MAY_CHANGE``."""
    if any(keys[: len(allowed)] == allowed for allowed in RESTART_MAY_CHANGE):
        return []
    if isinstance(before, dict) and isinstance(after, dict):
        return [
            change
            for key in dict.fromkeys([*before, *after])
            for change in deck_changes(before.get(key), after.get(key), (*keys, key))
        ]
    if isinstance(before, list) and isinstance(after, list) and len(before) == len(after):
        return [
            change
            for k, (b, a) in enumerate(zip(before, after, strict=True))
            for change in deck_changes(b, a, (*keys, k))
        ]
    if before == after:
        return []
    text = "".join(f"[{key}]" if isinstance(key, int) else f".{key}" for key in keys)
    return [text.removeprefix(".") or "the deck"]


def resume_checkpoint(out_dir: Path, sim) -> Checkpoint | None:
    """Restore the newest good checkpoint of ``out_dir`` (locked by this process) into
    ``sim``; with none, empty the folder (an spsim folder, or empty) for a start from
    t = 0.  Warnings go to stderr.  Raises ``DeckError`` if the deck differs from the
    checkpoint's in more than ``RESTART_MAY_CHANGE``, ``FolderError`` if the folder
    cannot be used."""
    checkpoint, warnings = newest_checkpoint(out_dir)
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if checkpoint is None:
        check_contents(out_dir, overwrite=True)
        print(f"warning: no checkpoint in {out_dir}: starting from t = 0", file=sys.stderr)
        empty_folder(out_dir)
        return None
    where = f"--restart {out_dir} ({checkpoint.path.name})"
    changes = deck_changes(checkpoint.deck, sim.deck.model_dump(mode="json"))
    if changes:
        raise DeckError([
            f"{where}: the deck differs from the checkpoint's at {', '.join(changes)}; "
            "a restart may change only run.t_end, run.max_cycles and output"
        ])  # fmt: skip
    if sim.deck.run.t_end < checkpoint.time:
        raise DeckError([
            f"{where}: run.t_end = {sim.deck.run.t_end}: the checkpoint is already at "
            f"t = {checkpoint.time!r}"
        ])  # fmt: skip
    try:
        restore(sim, checkpoint)
    except ValueError as error:
        raise FolderError(f"{where}: does not fit the deck: {error}") from None
    for newer in checkpoints(out_dir):  # the unreadable ones passed over
        if newer.name > checkpoint.path.name:
            newer.unlink()
    for tmp in Path(out_dir, FOLDER).glob("*.tmp"):
        tmp.unlink()
    return checkpoint
