"""The time loop of one simulation: dt, output cadence, progress, history, stop conditions.

``prepare`` turns a validated deck into a ready ``Simulation`` without touching
the file system (bad input raises ``DeckError``); ``execute`` runs it and
writes the output folder.

The module is callable: ``spsim.run(deck, out=..., set=..., progress=...)`` is
``spsim.api.run``, what ``spsim run`` does, returning the run's ``spsim.Result``.
"""

import contextlib
import copy
import math
import os
import socket
import sys
import time
import types
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numba

import spsim
from spsim import precompile
from spsim import stop as stops
from spsim.checkpoint import Checkpoint, CheckpointWriter, OutputState, read_checkpoint, restore
from spsim.deck import Deck, DeckError
from spsim.eos import eos_from_deck, point_state
from spsim.hydro.boundary import Boundaries
from spsim.invariants import RunChecks
from spsim.io.errors import OutputError
from spsim.io.fields import FieldWriter
from spsim.io.folder import free_spare_room
from spsim.io.history import HistoryWriter
from spsim.io.layouts import SERIAL, cut_other_layouts, is_new, layout_file
from spsim.io.particles import ParticleWriter
from spsim.io.runinfo import write_run_json
from spsim.mesh import GHOSTS, Mesh, build_mesh
from spsim.methods import GridHydro, ParticleHydro, StateIntact, StepFailure
from spsim.progress import RunProgress
from spsim.setup import BadPainting, initial_state, material_boxes
from spsim.totals import conserved_totals, material_volumes

if TYPE_CHECKING:
    from spsim.mpi.block import Block

HISTORY_COLUMNS = [
    "time", "dt", "cycle", "mass", "momentum_x", "momentum_y",
    "internal_energy", "kinetic_energy", "total_energy", "fraction_sum_error",
]  # fmt: skip


class SimulationError(RuntimeError):
    """The run started but could not reach t_end."""


@dataclass
class Simulation:
    deck: Deck
    deck_path: Path
    mesh: Mesh
    solver: GridHydro
    checks: RunChecks | None = None  # run.check
    block: "Block | None" = None  # of an MPI run's grid (spsim.mpi), None in serial

    @property
    def state(self):
        return self.solver.state


def prepare(deck: Deck, deck_path: Path, block: "Block | None" = None) -> Simulation:
    """Build mesh, EOS, boundaries, initial state and solver of a deck (no I/O); with
    ``block``, those of this MPI rank's block of the grid (``spsim.mpi``).  A serial
    run's first starts compiling its kernels in parallel (``spsim.precompile``)."""
    if block is None:
        precompile.start(deck.run.method)
    names = [material.name for material in deck.material]
    eos_list = [eos_from_deck(material.eos) for material in deck.material]
    mesh = build_mesh(
        deck.mesh.geometry, deck.mesh.x, deck.mesh.y, deck.mesh.cells,
        block=block.cells if block is not None else None,
    )  # fmt: skip

    def inflow_state(side):
        index = names.index(side.material)
        eos = eos_list[index]
        rho = side.rho
        e = side.e if side.e is not None else eos.energy_from_pressure(rho, side.p)
        p, c = point_state(eos, rho, e)
        return index, rho, e, p, c

    boundaries = Boundaries(deck.boundary, len(names), inflow_state)
    try:
        if block is not None:
            state = block.initial_state(deck, mesh, names, eos_list)
        else:
            state = initial_state(mesh, deck.region, names, eos_list)
    except BadPainting as error:
        raise error.deck_error(deck_path) from None
    grid = (mesh, state, eos_list, boundaries, deck.hydro, deck.run)
    if deck.run.method == "egak":
        solver = GridHydro(*grid) if block is None else block.solver(*grid)
    else:
        particles = {
            "materials": deck.material, "split": deck.run.method == "sp",
            "pieces": material_boxes(mesh, deck.region, names) if deck.run.method == "sp" else None,
        }  # fmt: skip
        make = ParticleHydro if block is None else block.particle_solver
        solver = make(*grid, **particles)
    try:
        solver.check_first_step(OutputSchedule(deck.output, deck.run.t_end).next_time())
    except StepFailure as failure:
        reason = f"the first cycle cannot be taken: {failure}; the limit is 1e-12 run.t_end"
        raise DeckError([f"{deck_path.name}: run.t_end = {deck.run.t_end}: {reason}"]) from None
    checks = RunChecks(deck, solver) if deck.run.check else None
    return Simulation(
        deck=deck, deck_path=deck_path, mesh=mesh, solver=solver, checks=checks, block=block
    )


def carries_particles(deck: Deck) -> bool:
    """Whether the deck's method moves matter with particles (pic, sp)."""
    return deck.run.method != "egak"


def history_columns(deck: Deck) -> list[str]:
    """Columns of history.csv: totals, the energy the cold-curve floors added, the
    particle count (pic, sp), each material's totals, then the deck's diagnostics."""
    columns = list(HISTORY_COLUMNS) + ["floor_energy"]
    columns += ["particles"] if carries_particles(deck) else []
    for material in deck.material:
        columns += [f"mass_{material.name}", f"internal_energy_{material.name}"]
    return columns + [d.name for d in deck.diagnostic]


def history_row(sim: Simulation) -> dict[str, float]:
    """The conserved totals and diagnostics of the current state, one row of history.csv."""
    m, s, deck = sim.mesh, sim.state, sim.deck
    px, py, kinetic, per_material = conserved_totals(
        GHOSTS, m.nx, m.ny, m.volume, s.fraction, s.mat_density0, s.mat_energy0, s.xvel0, s.yvel0
    )
    if sim.block is not None:  # the blocks' sums, added in rank order
        px, py, kinetic, per_material = sim.block.sum_in_rank_order(px, py, kinetic, per_material)
    mass, internal = per_material.sum(axis=0)
    row = {
        "time": s.time, "dt": s.dt, "cycle": s.cycle, "mass": mass,
        "momentum_x": px, "momentum_y": py, "internal_energy": internal,
        "kinetic_energy": kinetic, "total_energy": internal + kinetic,
        "fraction_sum_error": sim.solver.fraction_sum_error,
    }  # fmt: skip
    particles = [len(sim.solver.store)] if carries_particles(deck) else []
    counts = [sim.solver.floor_energy, *particles]
    if sim.block is not None:  # one reduction for both
        counts = sim.block.sum_in_rank_order(*counts)
    row["floor_energy"] = counts[0]
    if carries_particles(deck):
        row["particles"] = counts[1]
    for k, material in enumerate(deck.material):
        row[f"mass_{material.name}"] = per_material[k, 0]
        row[f"internal_energy_{material.name}"] = per_material[k, 1]
    if deck.diagnostic:
        volumes = material_volumes(GHOSTS, m.nx, m.ny, m.volume, s.fraction)
        if sim.block is not None:
            (volumes,) = sim.block.sum_in_rank_order(volumes)
        names = [material.name for material in deck.material]
        for diagnostic in deck.diagnostic:
            k = names.index(diagnostic.material)
            row[diagnostic.name] = diagnostic_value(diagnostic.kind, per_material[k], volumes[k])
    return row


def diagnostic_value(kind: str, mass_and_energy, volume: float) -> float:
    """A material reduction: its mean density (mass / volume), mass or volume."""
    mass = mass_and_energy[0]
    if kind == "mean_density":
        return mass / volume if volume > 0 else 0.0
    if kind == "mass":
        return mass
    return volume


class Snapshots:
    """The run's snapshot files: fields.xdmf/h5, and particles.xdmf/h5 for pic and sp
    (unless ``output.particles`` is false); ``resume`` continues them from a checkpoint,
    of this serial run's or of an MPI run's (``spsim.io.layouts``: fields.h5 is new if
    the output began on MPI ranks; the other layouts' files are cut back to it)."""

    def __init__(self, sim: Simulation, out_dir: Path, resume: OutputState | None = None):
        first = resume.layout if resume else SERIAL
        self.fields = FieldWriter(
            out_dir, sim.mesh.x_nodes, sim.mesh.y_nodes, resume=resume and resume.fields,
            new_file=is_new(out_dir, "fields.h5", layout_file("fields", 0, first, first)),
        )  # fmt: skip
        self.particles = None
        if carries_particles(sim.deck) and sim.deck.output.particles:
            self.particles = ParticleWriter(
                out_dir, resume=resume and resume.particles,
                new_file=is_new(out_dir, "particles.h5", layout_file("particles", 0, first, first)),
            )  # fmt: skip
        if resume is not None:
            cut_other_layouts(out_dir, "fields", {"fields.h5"}, len(resume.fields.times))
        if self.particles is not None and resume and resume.particles:
            kept = len(resume.particles.times)
            cut_other_layouts(out_dir, "particles", {"particles.h5"}, kept)

    def write(self, sim: Simulation) -> None:
        write_fields(sim, self.fields)
        if self.particles is not None:
            self.particles.write(sim.state.time, sim.state.cycle, sim.solver.store)

    def close(self) -> None:
        self.fields.close()
        if self.particles is not None:
            self.particles.close()


def write_fields(sim: Simulation, writer: FieldWriter) -> None:
    """Write the current grid state."""
    s, cells, nodes = sim.state, sim.mesh.interior, sim.mesh.nodes
    cell_fields = {
        "density": s.density0[cells],
        "pressure": s.pressure[cells],
        "specific_internal_energy": s.energy0[cells],
        "sound_speed": s.soundspeed[cells],
    }
    if len(sim.deck.material) > 1:
        present = (s.fraction[(slice(None), *cells)] > 0.0).sum(axis=0)
        cell_fields["mixed"] = (present > 1).astype(float)
        for k, material in enumerate(sim.deck.material):
            cell_fields[f"volume_fraction_{material.name}"] = s.fraction[k][cells]
            cell_fields[f"density_{material.name}"] = s.mat_density0[k][cells]
            cell_fields[f"specific_internal_energy_{material.name}"] = s.mat_energy0[k][cells]
    writer.write(
        s.time,
        s.cycle,
        cell_fields=cell_fields,
        node_fields={"velocity_x": s.xvel0[nodes], "velocity_y": s.yvel0[nodes]},
    )


class OutputSchedule:
    """Snapshot times (every ``every`` of simulation time, and the listed ``times``) and
    cycles (every ``every_cycles``)."""

    def __init__(self, output, t_end: float):
        self.every = output.every
        self.every_cycles = output.every_cycles
        self.times = list(output.times)
        self.t_end = t_end
        self.next_index = 1  # of every
        self.next_listed = 0  # of times

    def next_time(self) -> float:
        upcoming = [self.t_end]
        if self.every is not None:
            upcoming.append(self.next_index * self.every)
        if self.next_listed < len(self.times):
            upcoming.append(self.times[self.next_listed])
        return min(upcoming)

    def due(self, t: float, cycle: int) -> bool:
        """Whether a snapshot is due now (advances past the time reached)."""
        due_by_cycle = self.every_cycles is not None and cycle % self.every_cycles == 0
        due_by_time = t >= self.next_time()
        self.advance_past(t)
        return due_by_cycle or due_by_time

    def advance_past(self, t: float) -> None:
        """Skip the snapshot times up to ``t`` (also how a restart finds its place)."""
        every = self.every
        while every is not None and t >= self.next_index * every < self.t_end:
            self.next_index += 1
        while self.next_listed < len(self.times) and self.times[self.next_listed] <= t:
            self.next_listed += 1


class CheckpointSchedule:
    """When ``output.checkpoint_every`` asks for a checkpoint: after the cycle that reaches
    the next multiple of its ``time``, every ``cycles`` cycles, or ``minutes`` of wall
    time after the last one; never changes the time steps."""

    def __init__(self, every, t: float):
        self.every = every
        self.next_index = 1
        self.last_wall = time.perf_counter()
        if every is not None and every.time is not None:
            self.next_index = math.floor(t / every.time) + 1

    def due(self, t: float, cycle: int) -> bool:
        every = self.every
        if every is None:
            return False
        by_time = every.time is not None and t >= self.next_index * every.time
        if by_time:
            self.next_index = math.floor(t / every.time) + 1
        by_cycles = every.cycles is not None and cycle % every.cycles == 0
        by_wall = every.minutes is not None and (
            time.perf_counter() - self.last_wall >= 60.0 * every.minutes
        )
        return by_time or by_cycles or by_wall

    def written(self) -> None:
        self.last_wall = time.perf_counter()


class DiagnosticSummary:
    """Maximum, time of the maximum and last value of each [[diagnostic]] over a run."""

    def __init__(self, diagnostics, resume: dict | None = None):
        self.names = [d.name for d in diagnostics]
        self.summary: dict[str, dict[str, float]] = resume or {}

    def add(self, row: dict[str, float]) -> None:
        for name in self.names:
            value = float(row[name])
            entry = self.summary.setdefault(name, {"max": value, "time_of_max": row["time"]})
            if value > entry["max"]:
                entry.update(max=value, time_of_max=row["time"])
            entry["final"] = value


def time_steps(sim: Simulation, schedule: OutputSchedule):
    """Advance to t_end one cycle at a time, landing exactly on every snapshot time.

    Yields ``(dt, snapshot_due)`` after each cycle; raises ``StepFailure`` if
    a step cannot be taken, ``run.max_cycles`` is reached before t_end or a
    ``run.check`` invariant fails, and a
    recorded stop (``spsim.stop``) before the next cycle, once the caller has
    recorded the last one.
    """
    state, run = sim.state, sim.deck.run
    while state.time < run.t_end:
        # a Ctrl-C or SIGTERM the run's handler recorded (of an MPI run: on any rank)
        if sim.block is not None:
            sim.block.raise_if_stop_requested()
        else:
            stops.raise_if_requested()
        if run.max_cycles is not None and state.cycle >= run.max_cycles:
            raise StateIntact(f"run.max_cycles = {run.max_cycles} reached before t_end")
        stop = schedule.next_time()
        remaining = stop - state.time
        dt = sim.solver.step(remaining)
        state.time = stop if dt >= remaining else state.time + dt
        if sim.checks is not None:
            sim.checks.verify()
        yield dt, state.time >= run.t_end or schedule.due(state.time, state.cycle)


def replay(sim: Simulation, cycle: int, source: Path | None) -> Simulation:
    """A new simulation of ``sim``'s deck brought to ``cycle`` from the checkpoint at
    ``source`` (else from t = 0) with the time steps a run takes, writing nothing: a run
    is deterministic (a restart continues it bit for bit), so this is the run's state at
    that cycle.  A stop (Ctrl-C, SIGTERM) recorded meanwhile raises as in a run."""
    # an MPI rank's blocks as the run's were then, moving as they did: as they began, or
    # as the checkpoint has them (``restore``); a copy, the run's own stay as they are
    block = copy.copy(sim.block) if sim.block is not None else None
    if block is not None:
        block.recut(*block.even_sides())
    again = prepare(sim.deck, sim.deck_path, block)
    if source is not None:
        restore(again, read_checkpoint(source))
    schedule = OutputSchedule(sim.deck.output, sim.deck.run.t_end)
    schedule.advance_past(again.state.time)
    steps = time_steps(again, schedule)
    balance = balance_of(again)
    while again.state.cycle < cycle:
        next(steps)
        if balance is not None and again.state.cycle < cycle:  # as the run did after
            balance.moved(again)  # recording each cycle (but the last: its row is before)
    return again


def balance_of(sim: Simulation):
    """What moves the blocks of an MPI run with particles as the work moves
    (``spsim.mpi.balance``), None for other runs or ``run.balance_every = 0``."""
    every = sim.deck.run.balance_every
    if sim.block is None or not carries_particles(sim.deck) or every == 0:
        return None
    return sim.block.balance(every)


def run_in_memory(deck: Deck, deck_path: Path, cycles: int | None = None) -> Simulation:
    """Prepare and run a deck to t_end (or for ``cycles`` cycles) without writing anything."""
    sim = prepare(deck, deck_path)
    steps = time_steps(sim, OutputSchedule(deck.output, deck.run.t_end))
    for count, _ in enumerate(steps, start=1):
        if cycles is not None and count >= cycles:
            break
    return sim


class RunOutput:
    """What a run writes as it goes (snapshots, history.csv, the diagnostics' summary)
    and where it stands, which a checkpoint keeps; ``resume`` continues from one."""

    def __init__(self, sim: Simulation, out_dir: Path, resume: OutputState | None):
        deck = sim.deck
        self.sim = sim
        if sim.block is None:
            self.snapshots = Snapshots(sim, out_dir, resume)
        else:  # each rank its block's, rank 0 the fields.xdmf (particles.xdmf) of them all
            self.snapshots = sim.block.snapshots(sim, out_dir, resume)
        if sim.block is None or sim.block.rank == 0:
            self.history = HistoryWriter(
                out_dir / "history.csv", history_columns(deck), resume and resume.history_size
            )
        else:
            self.history = _NoHistory()
        self.schedule = OutputSchedule(deck.output, deck.run.t_end)
        self.schedule.advance_past(sim.state.time)
        self.diagnostics = DiagnosticSummary(deck.diagnostic, resume and resume.diagnostics)
        # the [px, py] of the run that began the output (its files have the plain names)
        layout = sim.block.layout if sim.block is not None else SERIAL
        self.first_layout = list(resume.layout if resume else layout)
        self.last_snapshot = resume.last_snapshot if resume else -math.inf
        self.wall_before = resume.wall_seconds if resume else 0.0
        # The cycle of the newest state recorded whole (its history row written), and
        # that row: the last good state, should the next cycle fail.
        self.good_cycle = sim.state.cycle if resume else None
        self.good_row: dict[str, float] | None = None

    def record(self, snapshot_due: bool) -> None:
        """The history row of the current state, and its snapshot if one is due."""
        row = history_row(self.sim)
        if not all(math.isfinite(v) for v in row.values()):
            raise StepFailure("the state became non-finite (NaN or infinity)")
        self.history.append(row)
        self.diagnostics.add(row)
        self.good_cycle, self.good_row = self.sim.state.cycle, row
        if snapshot_due:
            self.snapshot()

    def snapshot(self) -> None:
        self.snapshots.write(self.sim)
        self.last_snapshot = self.sim.state.time

    def state(self, wall_seconds: float) -> OutputState:
        """Where the output stands, for a checkpoint."""
        particles = self.snapshots.particles
        return OutputState(
            fields=self.snapshots.fields.state(),
            particles=particles.state() if particles is not None else None,
            history_size=self.history.size,
            diagnostics=self.diagnostics.summary,
            last_snapshot=self.last_snapshot,
            wall_seconds=wall_seconds,
            layout=self.first_layout,
        )

    def close(self) -> None:
        self.snapshots.close()
        self.history.close()


class _NoHistory:
    """The history.csv of an MPI run's ranks but rank 0, which writes it."""

    size = 0

    def append(self, row) -> None:
        pass

    def close(self) -> None:
        pass


def execute(
    sim: Simulation, out_dir: Path, progress: str = "auto", resume: Checkpoint | None = None
) -> dict:
    """Run to t_end writing fields.xdmf/h5 (and particles.xdmf/h5), history.csv,
    run.json and the checkpoints ``output.checkpoint_every`` asks for into ``out_dir``;
    with ``resume`` (its state already restored into ``sim``), continue that output.

    A stop (Ctrl-C, SIGTERM) writes a checkpoint and marks run.json "interrupted". A
    failed run keeps what it wrote, with a checkpoint of its last good state (the last
    cycle's: as it is if the failure left it intact, else recomputed, ``last_good``),
    adds a last snapshot of the state it failed in, records the failure in run.json and
    raises ``SimulationError``; an output fault raises ``OutputError`` with run.json
    "failed"; a bug is recorded as "failed" too.
    """
    deck, state = sim.deck, sim.state
    run_json = out_dir / "run.json"
    info = {
        "spsim_version": spsim.__version__,
        "deck": str(sim.deck_path),
        "resolved_deck": deck.model_dump(mode="json"),
        "status": "running",
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "restarted_from": str(resume.path) if resume else None,
        "threads": numba.get_num_threads(),  # per rank; results do not depend on it
    }
    block = sim.block
    balance = balance_of(sim)
    if block is not None:
        info["ranks"] = list(block.layout)
    if balance is not None:  # the blocks' sides, and how often they moved in this run
        info.update(blocks=[block.x_ranges, block.y_ranges], block_moves=0)
    shared = block is None or block.rank == 0  # writes run.json

    def save_info() -> None:
        if shared:
            write_run_json(run_json, info)

    output = None
    checkpoints = CheckpointSchedule(deck.output.checkpoint_every, state.time)
    reporter = RunProgress(progress, deck.run.t_end, deck.output.progress_every)
    reporter.compiling(carries_particles(deck))
    precompile.finish()
    started, first_cycle = time.perf_counter(), state.cycle
    halo_since = block.sent() if block is not None else None
    status, message, output_fault = "failed", "internal error", False

    durable = [out_dir / name for name in ("history.csv", "fields.h5", "particles.h5")]
    if block is None:
        writer = CheckpointWriter(out_dir, durable)
    else:  # rank 0 writes the whole grid's (spsim.mpi.checkpoint)
        writer = block.checkpoint_writer(out_dir)
    if resume is not None:
        writer.completed = {"path": str(resume.path), "time": resume.time, "cycle": resume.cycle}

    def reached() -> None:
        info.update(t_reached=state.time, cycles=state.cycle, last_snapshot=output.last_snapshot)
        info["last_checkpoint"] = writer.completed
        save_info()

    def checkpoint(last: bool = False) -> None:
        """A checkpoint of now; the ``last`` of the run is waited for (of an MPI run:
        every rank's part, written by rank 0, ``spsim.mpi.checkpoint``)."""
        wall = output.wall_before + time.perf_counter() - started
        writer.write(sim, output.state(wall))
        checkpoints.written()
        if last:
            writer.wait()
        reached()

    def last_good() -> str:
        """After a failure that changed the state: a checkpoint of the state before the
        failing cycle, recomputed from the newest checkpoint (or from t = 0), so that
        --restart can continue from there (with other output, to look at the failure).
        Returns what to add to the failure's message when there can be none."""
        nonlocal output_fault
        cycle, row = output.good_cycle, output.good_row
        none = "; no checkpoint of the last good state"
        try:
            writer.wait()
            done = writer.completed
            if cycle is None or (done is not None and done["cycle"] == cycle):
                return ""  # none recorded (the initial state failed), or already written
            kept = output.state(output.wall_before + time.perf_counter() - started)
            source = Path(done["path"]) if done is not None else None
            if not reporter.quiet:
                reporter.close()  # the bar first
                where = f"checkpoint {source.name}" if source else "t = 0"
                note = f"recomputing cycle {cycle} from {where} for a checkpoint of the last good"
                print(f"spsim: {note} state (Ctrl-C skips it)", file=sys.stderr, flush=True)
            again = replay(sim, cycle, source)
            if row is not None and history_row(again) != row:
                return f"{none}: recomputing it did not give the run's cycle {cycle}"
            if balance is not None:  # the blocks moved after that row, as the run's did
                balance_of(again).moved(again)
            writer.write(again, kept)
            writer.wait()
        except KeyboardInterrupt:
            return f"{none} (stopped while recomputing it)"
        except OutputError as error:
            output_fault = True
            return f"{none}: {error}"
        except (MemoryError, StepFailure, ArithmeticError, OSError, ValueError) as error:
            return f"{none}: recomputing it failed ({type(error).__name__}: {error})"
        return ""

    try:
        save_info()
        output = RunOutput(sim, out_dir, resume and resume.output)
        if resume is None:
            output.record(snapshot_due=True)
        reached()
        for dt, snapshot_due in time_steps(sim, output.schedule):
            output.record(snapshot_due)
            if balance is not None and balance.moved(sim):  # on to the new blocks' files
                output.snapshots.moved()
                writer.count_on_blocks()
                info.update(blocks=[block.x_ranges, block.y_ranges], block_moves=balance.moves)
            if checkpoints.due(state.time, state.cycle):
                checkpoint()
            elif snapshot_due:
                reached()
            reporter.update(state.time, state.cycle, dt)
        if block is not None:  # every rank got here: what the halo exchange sent
            info["halo"] = block.halo_report(halo_since, state.cycle - first_cycle)
        writer.wait()
        status, message = "ok", ""
    except KeyboardInterrupt as stopped:
        terminated = isinstance(stopped, stops.Terminated)
        status = "interrupted"
        message = f"terminated ({stopped.signal_name})" if terminated else "interrupted"
        if output is not None:
            try:
                checkpoint(last=True)
            except OutputError as error:
                message += f"; no checkpoint: {error}"
        raise
    except (StepFailure, ArithmeticError) as failure:
        reason = str(failure) if isinstance(failure, StepFailure) else repr(failure)
        status, message = "failed", f"cycle {state.cycle}, t = {state.time:.6g}: {reason}"
        if isinstance(failure, StateIntact):
            checkpoint(last=True)
        else:
            message += last_good()
        if state.time > output.last_snapshot:
            output.snapshot()
    except OutputError as error:
        message, output_fault = str(error), True
        raise
    except Exception as bug:
        message = f"internal error ({type(bug).__name__}: {bug})"
        raise
    finally:
        with contextlib.suppress(OutputError):  # one failure told is enough
            writer.wait()
        reporter.close()
        if output is not None:
            output.close()
        wall = time.perf_counter() - started
        cells = block.global_cells if block is not None else sim.mesh.nx * sim.mesh.ny
        updates = cells * (state.cycle - first_cycle)
        info.update(
            status=status,
            message=message,
            cycles=state.cycle,
            t_final=state.time,
            wall_seconds=wall + (output.wall_before if output is not None else 0.0),
            cell_updates_per_second=updates / wall if wall > 0 else None,
            diagnostics=output.diagnostics.summary if output is not None else {},
        )
        if output is not None:
            info["last_snapshot"] = output.last_snapshot
        info["last_checkpoint"] = writer.completed
        if output_fault:
            free_spare_room(out_dir)  # room for the last words of a run on a full disk
        # After an output fault run.json may be as unwritable as the rest: that fault is
        # the one to report.
        with contextlib.suppress(OutputError) if output_fault else contextlib.nullcontext():
            save_info()
    if status != "ok":
        raise SimulationError(message)
    reporter.finish(
        f"spsim: {deck.run.title or sim.deck_path.name}: t = {state.time:.6g} in "
        f"{state.cycle} cycles, {info['wall_seconds']:.2f} s wall; output in {out_dir}"
    )
    return info


class _CallableModule(types.ModuleType):
    """This module, callable: ``spsim.run(deck, ...)`` is ``spsim.api.run`` (the package
    cannot hold both the module spsim.run and a function of that name)."""

    def __call__(self, *args, **kwargs):
        from spsim.api import run

        return run(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule


def __getattr__(name: str):
    if name == "__signature__":  # inspect.signature(spsim.run), for editors and notebooks
        import inspect

        from spsim.api import run

        return inspect.signature(run)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
