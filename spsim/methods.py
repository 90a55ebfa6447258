"""Solver pipelines: one time step as an ordered list of named kernel steps.

``GridHydro`` is the ``egak`` pipeline (grid-only transport): a Lagrangian
predictor-corrector step followed by a directionally split remap back to the
fixed grid, the sweep order alternating every cycle (x-then-y, y-then-x).
"""

import numpy as np

from spsim.hydro.boundary import Boundaries
from spsim.hydro.lagrange import accelerate, pdv
from spsim.hydro.timestep import stable_timestep
from spsim.hydro.viscosity import artificial_viscosity
from spsim.mesh import GHOSTS, Mesh
from spsim.remap.advection import (
    advect_cells,
    advect_momentum,
    deposit_kinetic_loss,
    node_mass,
)
from spsim.remap.fluxes import sweep_volumes, volume_fluxes
from spsim.state import RemapWork, State


class StepFailure(RuntimeError):
    """The step cannot be taken (tangled cell, collapsed dt, non-finite state)."""


class GridHydro:
    """Single-material staggered-grid Lagrange + remap hydrodynamics."""

    def __init__(self, mesh: Mesh, state: State, eos, boundaries: Boundaries, hydro, run):
        self.mesh = mesh
        self.state = state
        self.eos = eos
        self.boundaries = boundaries
        self.c_quadratic = hydro.viscosity_quadratic
        self.c_linear = hydro.viscosity_linear
        self.volume_change_limit = hydro.volume_change_limit
        self.order = hydro.remap_order
        self.conserve_total_energy = hydro.conserve_total_energy
        self.cfl = run.cfl
        self.dt_initial = run.dt_initial
        self.dt_max = run.dt_max if run.dt_max is not None else np.inf
        self.dt_growth = run.dt_growth
        self.dt_min = 1e-12 * run.t_end
        self.work = RemapWork(mesh.shape)
        self.limiting_cell = (0, 0)

    def _fill(self, *pairs) -> None:
        for name, field in pairs:
            self.boundaries.fill(name, field, self.mesh.nx, self.mesh.ny)

    def update_thermodynamics(self) -> None:
        """Pressure and sound speed of the start-of-step state, ghosts included."""
        s = self.state
        self._fill(("density", s.density0), ("energy", s.energy0))
        self.eos.update(s.density0, s.energy0, s.pressure, s.soundspeed)
        self._fill(("pressure", s.pressure), ("soundspeed", s.soundspeed))

    def _choose_dt(self, dt_limit: float) -> float:
        m, s = self.mesh, self.state
        dt, where = stable_timestep(
            GHOSTS, m.nx, m.ny, m.dx, m.dy, self.cfl, self.volume_change_limit,
            m.xarea, m.yarea, m.volume, s.density0, s.soundspeed, s.viscosity, s.xvel0, s.yvel0,
        )  # fmt: skip
        if where >= 0:
            self.limiting_cell = divmod(where, m.shape[1])
        if s.cycle == 0:
            dt = min(dt, self.dt_initial) if self.dt_initial is not None else 0.1 * dt
        else:
            dt = min(dt, self.dt_growth * s.dt)
        dt = min(dt, self.dt_max, dt_limit)
        if not (dt >= self.dt_min or dt == dt_limit):
            raise StepFailure(f"time step collapsed to {dt:.3g} (limit {self.dt_min:.3g})")
        return dt

    def step(self, dt_limit: float) -> float:
        """Advance one cycle, taking at most ``dt_limit``; returns the dt taken."""
        m, s, w = self.mesh, self.state, self.work
        g, nx, ny = GHOSTS, m.nx, m.ny
        self._fill(("xvel", s.xvel0), ("yvel", s.yvel0))
        self.update_thermodynamics()
        artificial_viscosity(
            g, nx, ny, m.dx, m.dy, self.c_quadratic, self.c_linear,
            s.xvel0, s.yvel0, s.density0, s.soundspeed, s.viscosity,
        )  # fmt: skip
        self._fill(("viscosity", s.viscosity))
        dt = self._choose_dt(dt_limit)

        # Lagrangian predictor: half-step pressure from the old velocities.
        pdv(
            g, nx, ny, 0.5 * dt, m.xarea, m.yarea, m.volume, s.density0, s.energy0,
            s.pressure, s.viscosity, s.xvel0, s.yvel0, s.xvel0, s.yvel0, s.density1, s.energy1,
        )  # fmt: skip
        self._fill(("density", s.density1), ("energy", s.energy1))
        self.eos.update(s.density1, s.energy1, s.pressure, s.soundspeed)
        self._fill(("pressure", s.pressure))
        accelerate(
            g, nx, ny, dt, m.xarea, m.yarea, m.volume, s.density0, s.pressure, s.viscosity,
            s.xvel0, s.yvel0, s.xvel1, s.yvel1,
        )  # fmt: skip
        self._fill(("xvel", s.xvel1), ("yvel", s.yvel1))
        # Lagrangian corrector: full step with the time-centred face velocities.
        min_ratio = pdv(
            g, nx, ny, dt, m.xarea, m.yarea, m.volume, s.density0, s.energy0,
            s.pressure, s.viscosity, s.xvel0, s.yvel0, s.xvel1, s.yvel1, s.density1, s.energy1,
        )  # fmt: skip
        if not min_ratio > 0.0:
            raise StepFailure(f"a cell's volume became non-positive (ratio {min_ratio:.3g})")
        self._fill(("density", s.density1), ("energy", s.energy1))

        # Remap back to the grid, one direction at a time.
        volume_fluxes(
            dt, m.xarea, m.yarea, s.xvel0, s.yvel0, s.xvel1, s.yvel1,
            w.volume_flux_x, w.volume_flux_y,
        )  # fmt: skip
        directions = ((1, 0), (0, 1)) if s.cycle % 2 == 0 else ((0, 1), (1, 0))
        for sweep, (di, dj) in enumerate(directions):
            self._sweep(di, dj, sweep == 0)

        s.end_step()
        s.dt = dt
        s.cycle += 1
        return dt

    def _sweep(self, di: int, dj: int, first_sweep: bool) -> None:
        """Advect cell quantities, then momentum, through the faces normal to (di, dj)."""
        m, s, w = self.mesh, self.state, self.work
        g, nx, ny = GHOSTS, m.nx, m.ny
        volume_flux = w.volume_flux_x if di == 1 else w.volume_flux_y
        sweep_volumes(
            di, dj, first_sweep, m.volume, w.volume_flux_x, w.volume_flux_y, w.pre_vol, w.post_vol
        )
        node_mass(s.density1, w.pre_vol, w.node_mass_pre)
        advect_cells(
            g, nx, ny, di, dj, self.order, volume_flux, w.pre_vol, w.post_vol,
            s.density1, s.energy1, w.mass_flux, w.energy_flux,
        )  # fmt: skip
        self._fill(("density", s.density1), ("energy", s.energy1))
        advect_momentum(
            g, nx, ny, di, dj, self.order, w.mass_flux, w.node_mass_pre, s.xvel1, s.yvel1,
            w.node_flux, w.momentum_flux_x, w.momentum_flux_y, w.kinetic_flux, w.kinetic_loss,
        )  # fmt: skip
        self._fill(("xvel", s.xvel1), ("yvel", s.yvel1))
        if self.conserve_total_energy:
            deposit_kinetic_loss(g, nx, ny, w.kinetic_loss, s.energy1)
