"""Checkpoints: the complete state of a run in one file, to continue it bit for bit.

A checkpoint holds every array of the grid ``State``, every array attribute of the
solver (for pic and sp its bands, sums and scales) and every field of the particle
store, the counters (time, cycle, the last dt and the unclipped dt the next step grows
from) and what the output needs to go on appending: each snapshot series' .xdmf and
times, the length of history.csv, the diagnostics' running values and the wall time so
far.

The file is a JSON header (``MAGIC``, its length, the metadata and each array's name,
dtype, shape, offset and checksum) followed by the arrays' bytes, written straight from
the arrays: a full disk is an ordinary write error, and writing one costs little more
than the copy into the page cache.  It goes to a temporary file; a thread then fsyncs
it (and history.csv and the .h5 files it counts on) and renames it, while the run goes
on, so a checkpoint that exists is complete.  ``DIR/checkpoints/`` keeps the last
``KEEP``.  Reading one checks every array against its checksum: a corrupt or truncated
file is passed over for the one before.

As it holds the whole grid, any run of the deck goes on from it: serial, or on MPI ranks
in any layout (``restore`` cuts each rank's block out), whichever wrote it.
"""

from __future__ import annotations

import json
import os
import sys
import threading
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from spsim.deck import DeckError
from spsim.io.errors import OutputError, writing
from spsim.io.folder import FolderError, check_contents, empty_folder
from spsim.io.layouts import SERIAL
from spsim.io.xdmf import SeriesState
from spsim.state import State

FOLDER = "checkpoints"
KEEP = 2
MAGIC = b"spsim-checkpoint-1\n"
ALIGN = 64  # each array's bytes start at a multiple of this


@dataclass
class OutputState:
    """Where the output stood at a checkpoint."""

    fields: SeriesState
    particles: SeriesState | None
    history_size: int
    diagnostics: dict
    last_snapshot: float
    wall_seconds: float
    # [px, py] of the run that began the output, [1, 1] a serial one (its files have the
    # plain names: ``spsim.io.layouts``)
    layout: list[int]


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
    ranks: list[int]  # [px, py] of the run that wrote it, [1, 1] a serial one
    # its blocks' columns and rows of cells, (first, count) each, where a balance moved
    # them from the even split (``spsim.mpi.balance``), else None
    blocks: list | None = None


# Grid arrays earlier versions' checkpoints hold that this one does not (the mixture's
# post-remap density and energy, recomputed from the materials): passed over on restore.
NO_LONGER_HELD = ("density1", "energy1")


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
    """The sum of the array's bytes as 64-bit words (wrapping), and of its tail bytes:
    catches zeroed or truncated blocks at the speed of memory."""
    raw = np.ascontiguousarray(array).reshape(-1).view(np.uint8)
    whole = raw.size // 8 * 8
    return int(raw[:whole].view(np.uint64).sum(dtype=np.uint64)) + int(raw[whole:].sum())


def _aligned(size: int) -> int:
    return -(-size // ALIGN) * ALIGN


def _layout(groups: dict[str, dict[str, np.ndarray]]) -> tuple[list[dict], list[np.ndarray]]:
    """Each array's entry of the header (offset from the start of the data) and the
    arrays in that order."""
    entries, arrays, offset = [], [], 0
    for group, members in groups.items():
        for name, array in members.items():
            array = np.ascontiguousarray(array)
            entries.append({
                "group": group, "name": name, "dtype": array.dtype.str,
                "shape": list(array.shape), "offset": offset, "checksum": _checksum(array),
            })  # fmt: skip
            arrays.append(array)
            offset += _aligned(array.nbytes)
    return entries, arrays


class CheckpointWriter:
    """Writes a run's checkpoints; the fsync and rename of each finish in a thread while
    the run goes on (``wait`` for it: the next checkpoint and the end of the run do)."""

    def __init__(self, out_dir: Path, durable: list[Path]):
        self.folder = Path(out_dir) / FOLDER
        self.durable = durable  # files a checkpoint counts on: fsynced before its rename
        self.completed: dict | None = None  # path, time and cycle of the newest written
        self._thread: threading.Thread | None = None
        self._error: OutputError | None = None

    def write(self, sim, output: OutputState, ranks=SERIAL, blocks=None) -> None:
        """Write the state of ``sim`` and ``output`` as the newest checkpoint (finished
        in the background); ``ranks``: the [px, py] blocks of the run whose whole grid
        ``sim`` holds (of an MPI run: ``spsim.mpi.checkpoint``), ``blocks`` their
        columns and rows of cells where a balance moved them (``spsim.mpi.balance``)."""
        self.wait()
        state, solver = sim.state, sim.solver
        store = getattr(solver, "store", None)
        groups = {"state": _state_arrays(state), "solver": _solver_arrays(solver)}
        meta = {
            "deck": sim.deck.model_dump(mode="json"),
            "time": state.time,
            "cycle": state.cycle,
            "counters": {
                "dt": state.dt,
                "dt_unclipped": solver.dt_unclipped,
                "limiting_cell": [int(k) for k in solver.limiting_cell],
                "floor_energy": solver.floor_energy,
            },
            "output": asdict(output),
            "ranks": list(ranks),
        }
        if blocks is not None:
            meta["blocks"] = [[list(r) for r in ranges] for ranges in blocks]
        if hasattr(solver, "floor_energy_blocks"):  # an MPI run's: each block's part
            meta["counters"]["floor_energy_blocks"] = solver.floor_energy_blocks
        if store is not None:
            groups["particles"] = store.fields()
            meta["particles"] = {"next_ident": store.next_ident, "capacity": store.capacity}
        entries, arrays = _layout(groups)
        header = json.dumps({"meta": meta, "arrays": entries}).encode()
        start = len(MAGIC) + 8 + len(header)
        path = self.folder / f"cycle_{state.cycle:09d}.ckpt"
        tmp = path.with_name(path.name + ".tmp")
        with writing(path):
            self.folder.mkdir(exist_ok=True)
            file = open(tmp, "wb")  # noqa: SIM115 (closed by _finish)
            try:
                file.write(MAGIC + len(header).to_bytes(8, "little") + header)
                file.write(bytes(_aligned(start) - start))
                for array in arrays:
                    file.write(array.data)
                    file.write(bytes(_aligned(array.nbytes) - array.nbytes))
                file.flush()
            except OSError:
                file.close()
                tmp.unlink(missing_ok=True)
                raise
        done = {"path": str(path), "time": state.time, "cycle": state.cycle}
        self._thread = threading.Thread(target=self._finish, args=(file, tmp, path, done))
        self._thread.start()

    def _finish(self, file, tmp: Path, path: Path, done: dict) -> None:
        """fsync the checkpoint and the files it counts on, rename it, drop old ones."""
        try:
            with writing(path):
                try:
                    os.fsync(file.fileno())
                    for other in self.durable:
                        if other.exists():
                            _sync(other)
                    os.replace(tmp, path)
                finally:
                    file.close()
                    tmp.unlink(missing_ok=True)
                _sync(self.folder)
            for old in checkpoints(self.folder.parent)[KEEP:]:
                old.unlink(missing_ok=True)
            self.completed = done
        except OutputError as error:
            self._error = error

    def wait(self) -> None:
        """Let the checkpoint being finished finish; raise its ``OutputError``, if any."""
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        error, self._error = self._error, None
        if error is not None:
            raise error


def _sync(path: Path) -> None:
    """fsync a file or folder (a folder: so a rename in it survives a crash)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def checkpoints(out_dir: Path) -> list[Path]:
    """The checkpoint files of an output folder, newest first."""
    folder = Path(out_dir) / FOLDER
    if not folder.is_dir():
        return []
    return sorted(folder.glob("cycle_*.ckpt"), reverse=True)


def read_checkpoint(path: Path) -> Checkpoint:
    """Read and check one checkpoint; raises ``ValueError`` or ``OSError`` if it is bad."""
    data = Path(path).read_bytes()
    if not data.startswith(MAGIC):
        raise ValueError("not a checkpoint of this version of spsim")
    size = int.from_bytes(data[len(MAGIC) : len(MAGIC) + 8], "little")
    start = len(MAGIC) + 8 + size
    header = json.loads(data[len(MAGIC) + 8 : start])
    base = _aligned(start)
    groups: dict[str, dict[str, np.ndarray]] = {"state": {}, "solver": {}}
    for entry in header["arrays"]:
        dtype, shape = np.dtype(entry["dtype"]), tuple(entry["shape"])
        count = int(np.prod(shape))
        offset = base + entry["offset"]
        if offset + count * dtype.itemsize > len(data):
            raise ValueError(f"truncated: array {entry['group']}/{entry['name']} is cut short")
        array = np.frombuffer(data, dtype, count, offset).reshape(shape).copy()
        if _checksum(array) != entry["checksum"]:
            raise ValueError(f"array {entry['group']}/{entry['name']} does not match its checksum")
        groups.setdefault(entry["group"], {})[entry["name"]] = array
    meta = header["meta"]
    output = meta["output"]
    particles = output["particles"]
    return Checkpoint(
        path=Path(path),
        deck=meta["deck"],
        time=meta["time"],
        cycle=meta["cycle"],
        state=groups["state"],
        counters=meta["counters"],
        solver=groups["solver"],
        particles=groups.get("particles"),
        particle_counters=meta.get("particles", {}),
        output=OutputState(
            fields=SeriesState(**output["fields"]),
            particles=SeriesState(**particles) if particles is not None else None,
            history_size=output["history_size"],
            diagnostics=output["diagnostics"],
            last_snapshot=output["last_snapshot"],
            wall_seconds=output["wall_seconds"],
            layout=output.get("layout", meta.get("ranks")) or list(SERIAL),
        ),
        ranks=meta.get("ranks") or list(SERIAL),  # None: an earlier version's serial one
        blocks=meta.get("blocks"),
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
    block = getattr(sim, "block", None)  # an MPI rank's: the checkpoint holds the whole grid
    if block is not None:  # the blocks the run went on in, as a balance left them
        sides = block.even_sides()
        if checkpoint.blocks is not None and checkpoint.ranks == list(block.layout):
            sides = tuple([tuple(r) for r in ranges] for ranges in checkpoint.blocks)
        if sides != (block.x_ranges, block.y_ranges):
            from spsim.mpi.balance import resize

            resize(sim, *sides)
            state, solver = sim.state, sim.solver
    expected = _state_arrays(state)
    held = {k: v for k, v in checkpoint.state.items() if k not in NO_LONGER_HELD}
    if set(held) != set(expected):
        raise ValueError("its grid arrays are not this version's")
    for name, saved in held.items():
        shape = expected[name].shape if block is None else block.whole_shape(expected[name])
        if saved.shape != shape:
            raise ValueError(f"array {name} has shape {saved.shape}, the deck's mesh needs "
                             f"{shape}")  # fmt: skip
        _assign(state, name, saved if block is None else block.cut(saved))
    state.time, state.cycle = checkpoint.time, checkpoint.cycle
    state.dt = checkpoint.counters["dt"]
    solver.dt_unclipped = checkpoint.counters["dt_unclipped"]
    solver.limiting_cell = tuple(checkpoint.counters["limiting_cell"])
    solver.floor_energy = checkpoint.counters["floor_energy"]
    if block is not None and checkpoint.ranks == list(block.layout):
        solver.floor_energy = checkpoint.counters["floor_energy_blocks"][block.rank]
    elif block is not None:  # other blocks than the checkpoint's: rank 0 has the sum
        solver.floor_energy = solver.floor_energy if block.rank == 0 else 0.0
    if block is not None:
        block.first_layout = tuple(checkpoint.output.layout)
    if set(checkpoint.solver) != set(_solver_arrays(solver)):
        raise ValueError("its solver arrays are not this method's")
    for key, saved in checkpoint.solver.items():
        name, _, index = key.partition("/")
        current = getattr(solver, name)[int(index)] if index else getattr(solver, name)
        if block is not None and current.shape[-2:] == sim.mesh.shape:  # a grid array
            saved = block.cut(saved)
        if index:
            current[...] = saved
        else:
            _assign(solver, name, saved)
    store = getattr(solver, "store", None)
    if (store is None) != (checkpoint.particles is None):
        raise ValueError("its method does not match the deck's")
    if store is not None:
        counters = checkpoint.particle_counters
        particles = checkpoint.particles
        if block is not None:
            particles = block.own_particles(particles)
        store.restore(particles, int(counters["next_ident"]), int(counters["capacity"]))


# What a restart may change: the run's length, its threads, its blocks (serial or any
# layout of MPI ranks: the checkpoint holds the whole grid) and the output.
RESTART_MAY_CHANGE = (
    ("run", "t_end"), ("run", "max_cycles"), ("run", "threads"), ("run", "ranks"),
    ("run", "balance_every"), ("output",),
    ("compare",),
)  # fmt: skip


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


class AlreadyFinished(Exception):
    """The run to continue has already reached its t_end: nothing to do."""


def _finished(out_dir: Path, deck: dict) -> bool:
    """Whether run.json of ``out_dir`` records this deck's run as finished."""
    try:
        info = json.loads((Path(out_dir) / "run.json").read_text())
        done = info["status"] == "ok" and info["t_final"] >= deck["run"]["t_end"]
        return done and not deck_changes(info["resolved_deck"], deck)
    except (OSError, ValueError, KeyError, TypeError):
        return False


def _may_start_over(out_dir: Path, deck: dict) -> None:
    """A ``--restart`` that finds no checkpoint starts over (a batch job requeued before
    its first checkpoint) only for the run the folder holds: ``DeckError`` if run.json
    records another deck, ``FolderError`` if it records that run finished (its results
    would be lost; with a longer run.t_end there is nothing to go on from)."""
    try:
        info = json.loads((Path(out_dir) / "run.json").read_text())
        recorded, status = info["resolved_deck"], info["status"]
    except (OSError, ValueError, KeyError, TypeError):
        return  # no run recorded (it stopped before run.json was written)
    where = f"--restart {out_dir}"
    changes = deck_changes(recorded, deck)
    if changes:
        raise DeckError([
            f"{where}: no checkpoint, and the deck differs from the run the folder holds at "
            f"{', '.join(changes)}: starting over would replace that run (use --overwrite "
            "without --restart to do so)"
        ])  # fmt: skip
    if status == "ok":
        raise FolderError(
            f"{where}: the run the folder holds finished (status ok) and left no checkpoint "
            "to go on from (output.checkpoint_every); starting over would replace it (use "
            "--overwrite without --restart to do so)"
        )


def resume_checkpoint(out_dir: Path, sim) -> Checkpoint | None:
    """Restore the newest good checkpoint of ``out_dir`` (locked by this process) into
    ``sim``; with none, empty the folder (an spsim folder, or empty) for a start from
    t = 0.  Warnings go to stderr.  Raises ``DeckError`` if the deck differs from the
    checkpoint's in more than ``RESTART_MAY_CHANGE``, ``FolderError`` if the folder
    cannot be used, ``AlreadyFinished`` if the run reached its t_end (a requeued batch
    job: nothing is touched)."""
    if _finished(out_dir, sim.deck.model_dump(mode="json")):
        raise AlreadyFinished(f"{out_dir}: the run already reached t_end; nothing to do")
    checkpoint, warnings = newest_checkpoint(out_dir)
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if checkpoint is None:
        check_contents(out_dir, overwrite=True)
        _may_start_over(out_dir, sim.deck.model_dump(mode="json"))
        print(f"warning: no checkpoint in {out_dir}: starting from t = 0", file=sys.stderr)
        empty_folder(out_dir)
        return None
    where = f"--restart {out_dir} ({checkpoint.path.name})"
    changes = deck_changes(checkpoint.deck, sim.deck.model_dump(mode="json"))
    if changes:
        raise DeckError([
            f"{where}: the deck differs from the checkpoint's at {', '.join(changes)}; "
            "a restart may change only run.t_end, run.max_cycles, run.threads, run.ranks, "
            "run.balance_every and output"
        ])  # fmt: skip
    if sim.deck.run.t_end < checkpoint.time:
        raise DeckError([
            f"{where}: run.t_end = {sim.deck.run.t_end}: the checkpoint is already at "
            f"t = {checkpoint.time!r}"
        ])  # fmt: skip
    max_cycles = sim.deck.run.max_cycles
    if max_cycles is not None and max_cycles <= checkpoint.cycle:
        raise DeckError([
            f"{where}: run.max_cycles = {max_cycles}: the checkpoint is already at cycle "
            f"{checkpoint.cycle}"
        ])  # fmt: skip
    history = Path(out_dir) / "history.csv"
    held = history.stat().st_size if history.is_file() else None
    if held is None or held < checkpoint.output.history_size:
        found = "is missing" if held is None else f"holds {held} bytes"
        raise FolderError(
            f"{where}: {history} {found}, the checkpoint's {checkpoint.output.history_size}: "
            "the output cannot go on from it (start over without --restart, with --overwrite)"
        )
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
