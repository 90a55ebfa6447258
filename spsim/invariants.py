"""The paper's invariants, verified every cycle when ``run.check`` is on.

Per cell and carried material the particles hold the material's volume, mass and
internal energy (eqs. 8, 16); the fractions the remap leaves sum to one before the
cleanup renormalises them (egak, sp); on a pure translation every material's density stays
within its initial bounds (egak, sp: not PIC, whose cell densities are its whole
particles'), less what the fragment cleanups may move them (``cleanup_excursion``); in a
closed box every material's mass is kept.
"""

import numba
import numpy as np

from spsim.mesh import GHOSTS
from spsim.methods import StepFailure
from spsim.particles.store import REMOVED, cell_sums
from spsim.totals import conserved_totals

ROUND_OFF = 1e-12
SMALLEST_NORMAL = float(np.finfo(np.float64).tiny)
QUANTITIES = ("volume", "mass", "internal energy")


class InvariantViolation(StepFailure):
    """A ``run.check`` invariant failed: the run stops as failed."""


@numba.njit(cache=True)
def particle_mismatch(
    g, nx, ny, carried, near_interface, volume, fraction, mat_density, mat_energy,
    sum_volume, sum_mass, sum_energy,
):  # fmt: skip
    """Largest mismatch between a carried material's particles and its grid state in a
    cell: volume beta V, mass beta V rho and internal energy beta V rho e (eqs. 8, 16),
    relative to the cell's total of that quantity (a near-interface material, section 7,
    only where it has particles).  Returns (mismatch, quantity 0-2, material, i, j)."""
    nmat = fraction.shape[0]
    grid = np.empty((3, nmat))
    particles = np.empty((3, nmat))
    worst, where = 0.0, (-1, -1, -1, -1)
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            for m in range(nmat):
                grid[0, m] = fraction[m, i, j] * volume[i, j]
                grid[1, m] = grid[0, m] * mat_density[m, i, j]
                grid[2, m] = grid[1, m] * mat_energy[m, i, j]
                particles[0, m] = sum_volume[m, i, j]
                particles[1, m] = sum_mass[m, i, j]
                particles[2, m] = sum_energy[m, i, j]
            for q in range(3):
                # the cell's total, but no less than the smallest normal double: a cold
                # gas's energies can be subnormal (test 3's ambient under pic, 7e-323 a
                # particle), where sums keep no relative precision
                scale = SMALLEST_NORMAL
                for m in range(nmat):
                    scale += abs(grid[q, m]) + abs(particles[q, m])
                for m in range(nmat):
                    if not carried[m] or (near_interface[m] and particles[0, m] == 0.0):
                        continue
                    mismatch = abs(particles[q, m] - grid[q, m])
                    relative = mismatch / scale
                    if relative > worst:
                        worst, where = relative, (q, m, i, j)
    return worst, where[0], where[1], where[2], where[3]


def particle_invariants(solver):
    """``particle_mismatch`` of a particle pipeline's current state."""
    m, s, p = solver.mesh, solver.state, solver.store
    nmat = s.fraction.shape[0]
    sums = [np.zeros((nmat, *m.shape)) for _ in range(3)]
    ni, nj = m.shape
    placed = p.cell_i != REMOVED
    if np.any(placed & ((p.cell_i < 0) | (p.cell_i >= ni) | (p.cell_j < 0) | (p.cell_j >= nj))):
        raise ValueError("particle cell index out of range")
    # the particles by cell in a copy: the check leaves the store's order as it is
    cell = p.cell_i.astype(np.int64) * nj + p.cell_j
    order = np.argsort(cell, kind="stable")
    offsets = np.searchsorted(cell[order], np.arange(ni * nj + 1))
    fields = (p.cell_i, p.cell_j, p.material, p.density, p.volume, p.energy)
    cell_sums(offsets, *(field[order] for field in fields), nmat, *m.shape, *sums)
    return particle_mismatch(
        GHOSTS, m.nx, m.ny, solver.carried, solver.near_interface, m.volume, s.fraction,
        s.mat_density0, s.mat_energy0, *sums,
    )  # fmt: skip


@numba.njit(cache=True)
def density_excursion(g, nx, ny, fraction, mat_density, low, high):
    """Largest departure of a material's density from its bounds [low[m], high[m]] in
    the cells holding it, weighted by its fraction beta: the mass the departure puts in
    the cell relative to the cell's volume at density high[m] (a tiny fraction's density
    carries the round-off of its cell's mass over beta).  Returns (excursion, m, i, j)."""
    worst, where = 0.0, (-1, -1, -1)
    for i in range(g, g + nx):
        for j in range(g, g + ny):
            for m in range(fraction.shape[0]):
                if high[m] <= 0.0:  # vacuum, or a material absent at t = 0
                    continue
                rho = mat_density[m, i, j]
                beta = fraction[m, i, j]
                excursion = beta * max(low[m] - rho, rho - high[m], 0.0) / high[m]
                if excursion > worst:
                    worst, where = excursion, (m, i, j)
    return worst, where[0], where[1], where[2]


def cleanup_excursion(deck, cleanups: int) -> float:
    """The largest ``density_excursion`` the fragment cleanups (``spsim.remap.cleanup``)
    of one cycle can make in a cell whose materials' densities are within their bounds.

    A cleanup keeps every mass but not every density.  In a fragment's cell the other
    materials fill its volume: their fractions divided by ``rest``, their densities
    multiplied by it, where 1 - rest, the fraction the cell's fragments (each below the
    cutoff of the part the earlier ones left) give away, is below (nmat - 1) cutoff: the
    departure is below that.  A receiver takes in the fragments of up to four face
    neighbours, each of volume below cutoff V_n, at densities within the bounds, into
    its own volume V: below 4 r cutoff, r the largest V_n / V of face neighbours (1 on a
    planar grid, up to 3 beside the rz axis).  A cell can be both; ``cleanups`` a cycle
    (one a sweep, and sp's of its carried materials) add up."""
    nmat = len(deck.material)
    if nmat == 1:
        return 0.0
    ratio = 1.0  # the grid is uniform: a planar one's cells are all alike
    if deck.mesh.geometry == "rz":
        ring = np.abs(np.diff(np.linspace(*deck.mesh.y, deck.mesh.cells[1] + 1) ** 2))
        ratio = float(np.max(np.maximum(ring[1:] / ring[:-1], ring[:-1] / ring[1:]), initial=1.0))
    return cleanups * (nmat - 1 + 4.0 * ratio) * deck.hydro.fraction_cutoff


def pure_translation(deck) -> bool:
    """Whether the deck is a pure translation: every region and inflow at one velocity
    and zero pressure, no boundary but inflow, outflow or a wall along the flow, and
    in rz no radial motion."""
    velocities = {tuple(r.u) for r in deck.region}
    if len(velocities) != 1 or any(r.u_radial is not None for r in deck.region):
        return False
    (u,) = velocities
    if deck.mesh.geometry == "rz" and u[1] != 0.0:
        return False
    states = [*deck.region]
    for side, normal in (("xmin", 0), ("xmax", 0), ("ymin", 1), ("ymax", 1)):
        boundary = getattr(deck.boundary, side)
        if boundary.kind == "inflow":
            states.append(boundary)
            if tuple(boundary.u) != u:
                return False
        elif boundary.kind == "pressure" or (boundary.kind == "wall" and u[normal] != 0.0):
            return False
    return all(state.e in (None, 0.0) and state.p in (None, 0.0) for state in states)


def closed_box(deck) -> bool:
    """Whether every side is a wall: no matter enters or leaves."""
    sides = (deck.boundary.xmin, deck.boundary.xmax, deck.boundary.ymin, deck.boundary.ymax)
    return all(side.kind == "wall" for side in sides)


class RunChecks:
    """The invariants ``run.check`` verifies after every cycle; ``verify`` raises
    ``InvariantViolation`` naming the check, the cell, the material and the figure.

    On several MPI ranks (``solver.block``) the bounds and masses are the whole grid's
    and every check is agreed by all ranks: the block with the worst figure tells it,
    every rank raises it (a ``StepFailure``: the run fails alike everywhere)."""

    def __init__(self, deck, solver):
        self.names = [material.name for material in deck.material]
        self.solver = solver
        self.block = getattr(solver, "block", None)
        m, s = solver.mesh, solver.state
        cells = (slice(None), *m.interior)
        self.density_bounds = None
        # Classical PIC's cell density is its whole particles' mass over the cell's
        # volume: not the exact translation's (the paper's fig. 7), so only the methods
        # whose materials fill their cells (sp, egak) are held to the bounds.
        if pure_translation(deck) and solver.fills_cells:
            held = s.fraction[cells] > 0.0
            rho = s.mat_density0[cells]
            low = np.where(held, rho, np.inf).min(axis=(1, 2))
            high = np.where(held, rho, -np.inf).max(axis=(1, 2))
            if self.block is not None:
                low = np.min(self.block.comm.allgather(low), axis=0)
                high = np.max(self.block.comm.allgather(high), axis=0)
            for side in (deck.boundary.xmin, deck.boundary.xmax, deck.boundary.ymin,
                         deck.boundary.ymax):  # fmt: skip
                if side.kind == "inflow":
                    k = self.names.index(side.material)
                    low[k], high[k] = min(low[k], side.rho), max(high[k], side.rho)
            self.density_bounds = (low, high)
            # one cleanup a sweep, and sp's of its carried materials after the remap
            self.density_tolerance = ROUND_OFF + cleanup_excursion(
                deck, 2 + getattr(solver, "split", False)
            )
        self.initial_mass = self._masses() if closed_box(deck) else None

    def _masses(self):
        m, s = self.solver.mesh, self.solver.state
        per_material = conserved_totals(
            GHOSTS, m.nx, m.ny, m.volume, s.fraction, s.mat_density0, s.mat_energy0,
            s.xvel0, s.yvel0,
        )[3]  # fmt: skip
        if self.block is not None:
            (per_material,) = self.block.sum_in_rank_order(per_material)
        return per_material[:, 0]

    def _message(self, check: str, material: int, figure: str, i: int = -1, j: int = -1):
        place = ""
        if i >= 0:
            mesh = self.solver.mesh
            x = 0.5 * (mesh.x_all[i] + mesh.x_all[i + 1])
            y = 0.5 * (mesh.y_all[j] + mesh.y_all[j + 1])
            i0, j0 = (self.block.i0, self.block.j0) if self.block is not None else (0, 0)
            place = (f" in cell i = {i - GHOSTS + i0}, j = {j - GHOSTS + j0} "
                     f"(x = {x:.6g}, y = {y:.6g})")  # fmt: skip
        return f"run.check: {check} violated{place}, material {self.names[material]}: {figure}"

    def _check(self, worst: float, message, tolerance: float = ROUND_OFF) -> None:
        """Raise ``InvariantViolation`` with ``message()`` (this block's words) where
        ``worst`` exceeds ``tolerance``: on several ranks, wherever the worst block's does."""
        if self.block is None:
            if worst > tolerance:
                raise InvariantViolation(message())
            return
        comm = self.block.comm
        found = comm.allgather(worst)
        rank = int(np.argmax(found))
        if found[rank] > tolerance:
            raise InvariantViolation(comm.bcast(message() if comm.rank == rank else None, rank))

    def verify(self) -> None:
        solver = self.solver
        m, s = solver.mesh, solver.state
        if solver.fills_cells:  # the largest over the blocks already
            self._check(solver.fraction_sum_error, lambda: (
                f"run.check: fractions sum to one violated: the cleanup renormalised "
                f"|sum(beta) - 1| = {solver.fraction_sum_error:.3g} > {ROUND_OFF:g}"
            ))  # fmt: skip
        if solver.carried.any():
            worst, q, k, i, j = particle_invariants(solver)
            figure = f"particles' {QUANTITIES[q]} differs from the cell's by {worst:.3g}"
            self._check(worst, lambda: self._message(
                "eqs. 8, 16 (particles hold their cell's material)", k, figure, i, j
            ))  # fmt: skip
        if self.density_bounds is not None:
            low, high = self.density_bounds
            worst, k, i, j = density_excursion(
                GHOSTS, m.nx, m.ny, s.fraction, s.mat_density0, low, high
            )

            def bounds_message():
                rho = s.mat_density0[k, i, j]
                figure = (
                    f"density {rho:.17g} outside [{low[k]:.17g}, {high[k]:.17g}] "
                    f"at fraction {s.fraction[k, i, j]:.3g} ({worst:.3g} of the cell, "
                    f"above the cleanup's {self.density_tolerance:.3g})"
                )
                return self._message("density bounds of a pure translation", k, figure, i, j)

            self._check(worst, bounds_message, self.density_tolerance)
        if self.initial_mass is not None:
            change = np.abs(self._masses() - self.initial_mass)
            scale = np.where(self.initial_mass > 0.0, self.initial_mass, self.initial_mass.sum())
            relative = change / scale
            k = int(np.argmax(relative))
            figure = f"mass changed by {relative[k]:.3g} of {self.initial_mass[k]:.17g}"
            self._check(relative[k], lambda: self._message(
                "mass conservation in a closed box", k, figure
            ))  # fmt: skip
