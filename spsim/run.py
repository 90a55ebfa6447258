"""The time loop of one simulation: dt, output cadence, progress, history, stop conditions.

``prepare`` turns a validated deck into a ready ``Simulation`` without touching
the file system (bad input raises ``DeckError``); ``execute`` runs it and
writes the output folder.
"""

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import spsim
from spsim import stop as stops
from spsim.deck import Deck, DeckError
from spsim.eos import eos_from_deck
from spsim.hydro.boundary import Boundaries
from spsim.io.fields import FieldWriter
from spsim.io.history import HistoryWriter
from spsim.io.particles import ParticleWriter
from spsim.io.runinfo import write_run_json
from spsim.mesh import GHOSTS, Mesh, build_mesh
from spsim.methods import GridHydro, ParticleHydro, StepFailure
from spsim.progress import RunProgress
from spsim.setup import UncoveredCells, initial_state, material_boxes
from spsim.totals import conserved_totals, material_volumes

HISTORY_COLUMNS = [
    "time", "dt", "cycle", "mass", "momentum_x", "momentum_y",
    "internal_energy", "kinetic_energy", "total_energy",
]  # fmt: skip


class SimulationError(RuntimeError):
    """The run started but could not reach t_end."""


@dataclass
class Simulation:
    deck: Deck
    deck_path: Path
    mesh: Mesh
    solver: GridHydro

    @property
    def state(self):
        return self.solver.state


def prepare(deck: Deck, deck_path: Path) -> Simulation:
    """Build mesh, EOS, boundaries, initial state and solver of a deck (no I/O)."""
    names = [material.name for material in deck.material]
    eos_list = [eos_from_deck(material.eos) for material in deck.material]
    mesh = build_mesh(deck.mesh.geometry, deck.mesh.x, deck.mesh.y, deck.mesh.cells)

    def inflow_state(side):
        index = names.index(side.material)
        eos = eos_list[index]
        rho = side.rho
        e = side.e if side.e is not None else eos.energy_from_pressure(rho, side.p)
        p, c = np.zeros(1), np.zeros(1)
        eos.update(np.array([rho]), np.array([e]), p, c)
        return index, rho, e, float(p[0]), float(c[0])

    boundaries = Boundaries(deck.boundary, len(names), inflow_state)
    try:
        state = initial_state(mesh, deck.region, names, eos_list)
    except UncoveredCells as error:
        raise DeckError([f"{deck_path.name}: {error}"]) from None
    if deck.run.method == "egak":
        solver = GridHydro(mesh, state, eos_list, boundaries, deck.hydro, deck.run)
    else:
        solver = ParticleHydro(
            mesh, state, eos_list, boundaries, deck.hydro, deck.run, deck.material,
            split=deck.run.method == "sp",
            pieces=material_boxes(mesh, deck.region, names) if deck.run.method == "sp" else None,
        )  # fmt: skip
    return Simulation(deck=deck, deck_path=deck_path, mesh=mesh, solver=solver)


def carries_particles(deck: Deck) -> bool:
    """Whether the deck's method moves matter with particles (pic, sp)."""
    return deck.run.method != "egak"


def history_columns(deck: Deck) -> list[str]:
    """Columns of history.csv: totals, the particle count (pic, sp), each material's
    totals, then the deck's diagnostics."""
    columns = list(HISTORY_COLUMNS) + (["particles"] if carries_particles(deck) else [])
    for material in deck.material:
        columns += [f"mass_{material.name}", f"internal_energy_{material.name}"]
    return columns + [d.name for d in deck.diagnostic]


def history_row(sim: Simulation) -> dict[str, float]:
    """The conserved totals and diagnostics of the current state, one row of history.csv."""
    m, s, deck = sim.mesh, sim.state, sim.deck
    px, py, kinetic, per_material = conserved_totals(
        GHOSTS, m.nx, m.ny, m.volume, s.fraction, s.mat_density0, s.mat_energy0, s.xvel0, s.yvel0
    )
    mass, internal = per_material.sum(axis=0)
    row = {
        "time": s.time, "dt": s.dt, "cycle": s.cycle, "mass": mass,
        "momentum_x": px, "momentum_y": py, "internal_energy": internal,
        "kinetic_energy": kinetic, "total_energy": internal + kinetic,
    }  # fmt: skip
    if carries_particles(deck):
        row["particles"] = len(sim.solver.store)
    for k, material in enumerate(deck.material):
        row[f"mass_{material.name}"] = per_material[k, 0]
        row[f"internal_energy_{material.name}"] = per_material[k, 1]
    if deck.diagnostic:
        volumes = material_volumes(GHOSTS, m.nx, m.ny, m.volume, s.fraction)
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
    (unless ``output.particles`` is false)."""

    def __init__(self, sim: Simulation, out_dir: Path):
        self.fields = FieldWriter(out_dir, sim.mesh.x_nodes, sim.mesh.y_nodes)
        wanted = carries_particles(sim.deck) and sim.deck.output.particles
        self.particles = ParticleWriter(out_dir) if wanted else None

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
    """Snapshot times (every ``every`` of simulation time) and cycles (every ``every_cycles``)."""

    def __init__(self, output, t_end: float):
        self.every = output.every
        self.every_cycles = output.every_cycles
        self.t_end = t_end
        self.next_index = 1

    def next_time(self) -> float:
        if self.every is None:
            return self.t_end
        return min(self.next_index * self.every, self.t_end)

    def due(self, t: float, cycle: int) -> bool:
        """Whether a snapshot is due now (advances past the time reached)."""
        due_by_cycle = self.every_cycles is not None and cycle % self.every_cycles == 0
        due_by_time = self.every is not None and t >= self.next_time()
        while self.every is not None and self.next_time() <= t and self.next_time() < self.t_end:
            self.next_index += 1
        return due_by_cycle or due_by_time


class DiagnosticSummary:
    """Maximum, time of the maximum and last value of each [[diagnostic]] over a run."""

    def __init__(self, diagnostics):
        self.names = [d.name for d in diagnostics]
        self.summary: dict[str, dict[str, float]] = {}

    def add(self, row: dict[str, float]) -> None:
        for name in self.names:
            value = row[name]
            entry = self.summary.setdefault(name, {"max": value, "time_of_max": row["time"]})
            if value > entry["max"]:
                entry.update(max=value, time_of_max=row["time"])
            entry["final"] = value


def time_steps(sim: Simulation, schedule: OutputSchedule):
    """Advance to t_end one cycle at a time, landing exactly on every snapshot time.

    Yields ``(dt, snapshot_due)`` after each cycle; raises ``StepFailure`` if
    a step cannot be taken or ``run.max_cycles`` is reached before t_end, and a
    recorded stop (``spsim.stop``) after the cycle it came in.
    """
    state, run = sim.state, sim.deck.run
    while state.time < run.t_end:
        if run.max_cycles is not None and state.cycle >= run.max_cycles:
            raise StepFailure(f"run.max_cycles = {run.max_cycles} reached before t_end")
        stop = schedule.next_time()
        remaining = stop - state.time
        dt = sim.solver.step(remaining)
        state.time = stop if dt >= remaining else state.time + dt
        stops.raise_if_requested()  # a Ctrl-C or SIGTERM the run's handler recorded
        yield dt, state.time >= run.t_end or schedule.due(state.time, state.cycle)


def run_in_memory(deck: Deck, deck_path: Path, cycles: int | None = None) -> Simulation:
    """Prepare and run a deck to t_end (or for ``cycles`` cycles) without writing anything."""
    sim = prepare(deck, deck_path)
    steps = time_steps(sim, OutputSchedule(deck.output, deck.run.t_end))
    for count, _ in enumerate(steps, start=1):
        if cycles is not None and count >= cycles:
            break
    return sim


def execute(sim: Simulation, out_dir: Path, progress: str = "auto") -> dict:
    """Run to t_end writing fields.xdmf/h5 (and particles.xdmf/h5), history.csv and
    run.json into ``out_dir``.

    A failed run keeps what it wrote, adds a last snapshot of the state it
    failed in, records the failure in run.json and raises ``SimulationError``.
    """
    deck, state = sim.deck, sim.state
    t_end = deck.run.t_end
    out_dir.mkdir(parents=True, exist_ok=True)
    info = {
        "spsim_version": spsim.__version__,
        "deck": str(sim.deck_path),
        "resolved_deck": deck.model_dump(mode="json"),
        "status": "running",
    }
    write_run_json(out_dir / "run.json", info)
    snapshots = Snapshots(sim, out_dir)
    history = HistoryWriter(out_dir / "history.csv", history_columns(deck))
    schedule = OutputSchedule(deck.output, t_end)
    reporter = RunProgress(progress, t_end, deck.output.progress_every)
    started = time.perf_counter()
    status, message = "interrupted", "interrupted"
    diagnostics = DiagnosticSummary(deck.diagnostic)
    try:
        snapshots.write(sim)
        row = history_row(sim)
        history.append(row)
        diagnostics.add(row)
        last_snapshot = state.time
        for dt, snapshot_due in time_steps(sim, schedule):
            row = history_row(sim)
            if not all(math.isfinite(v) for v in row.values()):
                raise StepFailure("the state became non-finite (NaN or infinity)")
            history.append(row)
            diagnostics.add(row)
            if snapshot_due:
                snapshots.write(sim)
                last_snapshot = state.time
            reporter.update(state.time, state.cycle, dt)
        status, message = "ok", ""
    except (StepFailure, ArithmeticError) as failure:
        reason = str(failure) if isinstance(failure, StepFailure) else repr(failure)
        status, message = "failed", f"cycle {state.cycle}, t = {state.time:.6g}: {reason}"
        if state.time > last_snapshot:
            snapshots.write(sim)
    finally:
        reporter.close()
        snapshots.close()
        history.close()
        wall = time.perf_counter() - started
        cells = sim.mesh.nx * sim.mesh.ny
        info.update(
            status=status,
            message=message,
            cycles=state.cycle,
            t_final=state.time,
            wall_seconds=wall,
            cell_updates_per_second=cells * state.cycle / wall if wall > 0 else None,
            diagnostics=diagnostics.summary,
        )
        write_run_json(out_dir / "run.json", info)
    if status != "ok":
        raise SimulationError(message)
    reporter.finish(
        f"spsim: {deck.run.title or sim.deck_path.name}: t = {state.time:.6g} in "
        f"{state.cycle} cycles, {wall:.2f} s wall; output in {out_dir}"
    )
    return info
