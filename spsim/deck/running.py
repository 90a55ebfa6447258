"""Checks of a valid deck that need more than its models: whether it can run at all.

A deck that passes these builds and takes its first cycle: its arrays fit in the
machine's memory (estimated from the mesh, the materials and the particles, compared
with the physical memory or the process's memory limit, whichever is smaller), its
mesh resolves at float precision, every region has some of the mesh to paint, and
every region's and inflow's state has a finite pressure, sound speed and energy under
its material's EOS.
"""

import math
import os
from pathlib import Path

import numpy as np

from spsim.deck.models import Deck, Inflow, Location
from spsim.eos import eos_from_deck, point_state
from spsim.mesh import GHOSTS
from spsim.particles.store import FIELDS
from spsim.shapes import shape_from_deck

# Float arrays of the mesh's index space, the set-up's and the first cycles' temporaries
# included: an upper bound of 36 + 22 per material (the peak memory tracemalloc sees in
# 600^2 egak runs with one and two materials is 147 and 167 MB, the bound's 171 and
# 236); particle methods add 1 + 3.25 per material (sums, bands, scale).
GRID_ARRAYS, MATERIAL_ARRAYS = 36, 22
PARTICLE_GRID_ARRAYS, PARTICLE_MATERIAL_ARRAYS = 1, 3.25
# A particle: its fields (ParticleStore.FIELDS, 149 bytes) three times, for the sort's
# spare arrays and the store's growth in the first cycle, when the particles seeded (4 a
# cell) are not yet combined (bench.py --method sp at 512^2: the run's peak resident
# memory less that of a 32^2 run, 527 MB, is 376 bytes a particle and the grid's 62.25
# arrays of 8 bytes a cell).
PARTICLE_BYTES = 3 * sum(np.dtype(kind).itemsize for kind in FIELDS.values())


def memory_needed(deck: Deck) -> int:
    """An estimate of the bytes a run of ``deck`` holds (the arrays, not Python)."""
    nx, ny = deck.mesh.cells
    points = (nx + 2 * GHOSTS + 1) * (ny + 2 * GHOSTS + 1)
    nmat = len(deck.material)
    arrays = GRID_ARRAYS + MATERIAL_ARRAYS * nmat
    particles = 0
    if deck.run.method != "egak":
        arrays += PARTICLE_GRID_ARRAYS + PARTICLE_MATERIAL_ARRAYS * nmat
        per_cell = sum(m.particles.per_cell for m in deck.material if m.particles is not None)
        particles = nx * ny * per_cell
    return int(8 * arrays * points) + PARTICLE_BYTES * particles


def machine_memory() -> int:
    """Physical memory, or the process's cgroup memory limit if smaller (bytes)."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    for limit_file in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(limit_file).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            total = min(total, int(text))
    return total


def _bytes(count: float) -> str:
    for unit in ("bytes", "KB", "MB", "GB", "TB", "PB"):
        if count < 1000 or unit == "PB":
            return f"{count:.3g} {unit}"
        count /= 1000
    raise AssertionError  # unreachable: the loop returns at PB


def running_problems(deck: Deck) -> list[tuple[Location, object, str]]:
    """(key, value, reason) of every reason the deck cannot run (value None: none to
    show)."""
    needed, available = memory_needed(deck), machine_memory()
    if needed > available:
        reason = (
            f"the run needs about {_bytes(needed)} of memory (estimated from the cells, "
            f"materials and particles), more than this machine's {_bytes(available)}"
        )
        return [(("mesh", "cells"), list(deck.mesh.cells), reason)]
    problems = _mesh_problems(deck) + _outside_problems(deck)
    eos_of = {m.name: (k, m.eos) for k, m in enumerate(deck.material)}
    states = [(("region", i), region) for i, region in enumerate(deck.region)]
    for side in ("xmin", "xmax", "ymin", "ymax"):
        condition = getattr(deck.boundary, side)
        if isinstance(condition, Inflow):
            states.append((("boundary", side), condition))
    for loc, state in states:
        k, model = eos_of[state.material]
        if model.kind == "vacuum":
            continue
        reason = _state_problem(eos_from_deck(model), state)
        if reason is not None:
            key = "p" if state.e is None else "e"
            value = state.p if state.e is None else state.e
            problems.append(
                ((*loc, key), value, f"{reason} (material[{k}].eos, rho = {state.rho})")
            )
    return problems


def _mesh_problems(deck: Deck) -> list[tuple[Location, object, str]]:
    problems = []
    for axis, (low, high), n in zip("xy", (deck.mesh.x, deck.mesh.y), deck.mesh.cells, strict=True):
        width = (high - low) / n
        if not (math.isfinite(high - low) and low + width > low and high - width < high):
            reason = f"{n} cells of width {width:.3g} cannot be told apart at float precision"
            problems.append((("mesh", axis), [low, high], reason))
    return problems


def _outside_problems(deck: Deck) -> list[tuple[Location, object, str]]:
    """The regions that lie wholly outside the mesh: a mistake (a unit, a sign or an
    axis), as they would paint nothing."""
    x, y = deck.mesh.x, deck.mesh.y
    reason = f"lies wholly outside the mesh (x = {list(x)}, y = {list(y)}): it would paint no cell"
    return [
        (("region", i), None, reason)
        for i, region in enumerate(deck.region)
        if not shape_from_deck(region.shape).meets(x, y)
    ]


def _state_problem(eos, state) -> str | None:
    """Why a region's or inflow's (rho, e or p, u) state is unusable, or None."""
    with np.errstate(all="ignore"):
        e = state.e if state.e is not None else eos.energy_from_pressure(state.rho, state.p)
        p, c = point_state(eos, state.rho, e)
        velocity = np.array([*state.u, getattr(state, "u_radial", None) or 0.0])
        energy = float(state.rho * (e + 0.5 * velocity @ velocity))
    if not math.isfinite(e):
        return f"its specific internal energy is not finite ({e})"
    if not (math.isfinite(p) and math.isfinite(c)):
        return f"its pressure ({p}) or sound speed ({c}) is not finite"
    if not math.isfinite(energy):
        return f"its energy per volume rho (e + u^2 / 2) is not finite ({energy})"
    return None
