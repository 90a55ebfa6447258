"""Solver pipelines: one time step as an ordered list of named kernel steps.

``GridHydro`` is the ``egak`` pipeline (grid-only transport): a Lagrangian
predictor-corrector step with the paper's mixed-cell closure, followed by a
directionally split remap back to the fixed grid (sweep order alternating
every cycle, x-then-y, y-then-x) in which Youngs' PLIC splits each face's
volume flux among the donor's materials.
"""

import numba
import numpy as np

from spsim.deck.models import SMALLEST_DT
from spsim.eos import MieGruneisen, energy_floors
from spsim.hydro.boundary import Boundaries
from spsim.hydro.lagrange import accelerate, extend_velocity_into_void, pdv
from spsim.hydro.mixture import fraction_weighted_sum, mix_state
from spsim.hydro.timestep import stable_timestep
from spsim.hydro.viscosity import artificial_viscosity
from spsim.mesh import GHOSTS, Mesh
from spsim.particles.band import interface_band, leave_band, mark_holding
from spsim.particles.combine import combine_particles
from spsim.particles.fragments import absorb_fragments
from spsim.particles.lagrange import keep_in_cells, move_particles
from spsim.particles.remap import (
    gain_energy,
    particles_to_cells,
    raise_to_cold_curve,
    scale_particle_volumes,
    share_material_state,
)
from spsim.particles.seeding import seed_particles
from spsim.particles.store import REMOVED, ParticleStore, cell_sums
from spsim.particles.transport import Sweep, grid_faces, line_bands, transport_faces
from spsim.remap.advection import (
    advect_materials,
    advect_momentum,
    deposit_kinetic_loss,
    node_mass,
)
from spsim.remap.cleanup import clean_fragments
from spsim.remap.fluxes import sweep_volumes, volume_fluxes
from spsim.remap.interfaces import material_volume_fluxes, reconstruct_interfaces
from spsim.state import RemapWork, State


class StepFailure(RuntimeError):
    """The step cannot be taken (tangled cell, collapsed dt, non-finite state)."""


class StateIntact(StepFailure):
    """A failure raised before the step changed the state (a collapsed dt, the cycle
    limit): the state is still the last cycle's, good for a checkpoint."""


class GridHydro:
    """Multi-material staggered-grid Lagrange + remap hydrodynamics."""

    carries_particles = False  # the grid-only pipeline (egak)

    def __init__(self, mesh: Mesh, state: State, eos_list, boundaries: Boundaries, hydro, run):
        self.mesh = mesh
        self.state = state
        self.eos_list = eos_list
        self.boundaries = boundaries
        self.c_quadratic = hydro.viscosity_quadratic
        self.c_linear = hydro.viscosity_linear
        self.viscosity_limiter = hydro.viscosity_limiter
        self.volume_change_limit = hydro.volume_change_limit
        self.order = hydro.remap_order
        self.conserve_total_energy = hydro.conserve_total_energy
        self.fraction_cutoff = hydro.fraction_cutoff
        self.cfl = run.cfl
        self.dt_initial = run.dt_initial
        self.dt_max = run.dt_max if run.dt_max is not None else np.inf
        self.dt_growth = run.dt_growth
        self.dt_min = SMALLEST_DT * run.t_end
        self.work = RemapWork(len(eos_list), mesh.shape, self.carries_particles)
        self.carried = np.zeros(len(eos_list), dtype=np.bool_)  # materials particles carry
        # where they hold them: nowhere (set per sweep by the particle pipelines)
        self.holds = np.zeros((len(eos_list), *mesh.shape), dtype=np.bool_)
        self.energy_floor = energy_floors(eos_list)
        self.floor_energy = 0.0  # added by the cold-curve floors (history.csv's floor_energy)
        self.limiting_cell = (0, 0)
        self.dt_unclipped = 0.0
        # The largest |sum(beta) - 1| the fragment cleanups renormalised away this cycle.
        self.fraction_sum_error = 0.0
        self.fills_cells = True  # the materials fill every cell (not pic's: fill_cell)
        self.update_thermodynamics()

    def _fill(self, *pairs) -> None:
        for name, field in pairs:
            self.boundaries.fill(name, field, self.mesh.nx, self.mesh.ny)

    def _material_eos(self, density, energy) -> None:
        s = self.state
        for m, eos in enumerate(self.eos_list):
            eos.update(density[m], energy[m], s.mat_pressure[m], s.mat_soundspeed[m])

    def update_thermodynamics(self) -> None:
        """Material EOS and mixture quantities of the current state, ghosts included.

        Run at construction and at the end of every step, so between steps
        the mixture fields, pressures and sound speeds match the materials.
        """
        s = self.state
        self._fill(
            ("fraction", s.fraction), ("mat_density", s.mat_density0),
            ("mat_energy", s.mat_energy0),
        )  # fmt: skip
        self._material_eos(s.mat_density0, s.mat_energy0)
        mix_state(
            s.fraction, s.mat_density0, s.mat_energy0, s.mat_pressure, s.mat_soundspeed,
            s.density0, s.energy0, s.pressure, s.soundspeed,
        )  # fmt: skip
        self._fill(("pressure", s.pressure), ("soundspeed", s.soundspeed))

    def _stable_dt(self) -> float:
        """The largest dt every cell allows; ``limiting_cell`` the first cell allowing no more."""
        m, s = self.mesh, self.state
        dt, where = stable_timestep(
            m.nx, m.ny, m.dx, m.dy, self.cfl, self.volume_change_limit,
            m.xarea, m.yarea, m.volume, s.density0, s.soundspeed, s.viscosity, s.xvel0, s.yvel0,
            s.fraction,
        )  # fmt: skip
        if where >= 0:
            self.limiting_cell = divmod(where, m.shape[1])
        return dt

    def _limiting_position(self) -> tuple[float, float]:
        """The centre of ``limiting_cell``."""
        m, (i, j) = self.mesh, self.limiting_cell
        return 0.5 * (m.x_all[i] + m.x_all[i + 1]), 0.5 * (m.y_all[j] + m.y_all[j + 1])

    def _choose_dt(self, dt_limit: float) -> float:
        s = self.state
        dt = self._stable_dt()
        if s.cycle == 0:
            dt = min(dt, self.dt_initial) if self.dt_initial is not None else 0.1 * dt
        else:
            dt = min(dt, self.dt_growth * self.dt_unclipped)
        dt = min(dt, self.dt_max)
        # Growth is limited from the last dt the scheme chose, not from one clipped
        # to land on an output time; and no round-off sliver is left before one.
        unclipped = dt
        if dt_limit <= dt * (1.0 + 1e-6):
            dt = dt_limit
        if not (dt >= self.dt_min or dt == dt_limit):
            x, y = self._limiting_position()
            raise StateIntact(
                f"time step collapsed to {dt:.3g} (limit {self.dt_min:.3g}), set by the cell at "
                f"x = {x:.6g}, y = {y:.6g}"
            )
        self.dt_unclipped = unclipped
        return dt

    def _pdv(self, dt, xvel_end, yvel_end) -> float:
        m, s = self.mesh, self.state
        return pdv(
            m.nx, m.ny, dt, m.xarea, m.yarea, m.volume, s.density0, s.viscosity,
            s.xvel0, s.yvel0, xvel_end, yvel_end, s.fraction, s.mat_density0, s.mat_energy0,
            s.mat_pressure, s.mat_density1, s.mat_energy1,
        )  # fmt: skip

    def _viscosity_and_dt(self, dt_limit: float) -> float:
        """The start of a step: the artificial viscosity and the time step."""
        m, s = self.mesh, self.state
        self._fill(("xvel", s.xvel0), ("yvel", s.yvel0))
        artificial_viscosity(
            m.nx, m.ny, m.dx, m.dy, self.c_quadratic, self.c_linear,
            self.viscosity_limiter, m.xarea, m.yarea, m.volume, s.xvel0, s.yvel0, s.density0,
            s.soundspeed, s.viscosity,
        )  # fmt: skip
        self._fill(("viscosity", s.viscosity))
        return self._choose_dt(dt_limit)

    def check_first_step(self, dt_limit: float) -> None:
        """Raise ``StateIntact`` if the first cycle's time step collapses; nothing of the
        state is advanced (the step recomputes the viscosity it leaves)."""
        self._viscosity_and_dt(dt_limit)
        self.dt_unclipped = 0.0

    def step(self, dt_limit: float) -> float:
        """Advance one cycle, taking at most ``dt_limit``; returns the dt taken."""
        m, s, w = self.mesh, self.state, self.work
        nx, ny = m.nx, m.ny
        dt = self._viscosity_and_dt(dt_limit)
        self.fraction_sum_error = 0.0

        # Lagrangian predictor: half-step pressure from the old velocities.
        self._pdv(0.5 * dt, s.xvel0, s.yvel0)
        self._fill(("mat_density", s.mat_density1), ("mat_energy", s.mat_energy1))
        self._material_eos(s.mat_density1, s.mat_energy1)
        fraction_weighted_sum(s.fraction, s.mat_pressure, s.pressure)
        self._fill(("pressure", s.pressure))
        accelerate(
            nx, ny, dt, m.xarea, m.yarea, m.volume, s.density0, s.pressure, s.viscosity,
            s.xvel0, s.yvel0, s.xvel1, s.yvel1,
        )  # fmt: skip
        self._extend_into_void(s.xvel1, s.yvel1)
        self._fill(("xvel", s.xvel1), ("yvel", s.yvel1))
        # Lagrangian corrector: full step with the time-centred face velocities.
        min_ratio = self._pdv(dt, s.xvel1, s.yvel1)
        if not min_ratio > 0.0:
            raise StepFailure(f"a cell's volume became non-positive (ratio {min_ratio:.3g})")
        self._fill(("mat_density", s.mat_density1), ("mat_energy", s.mat_energy1))
        self.after_lagrange(dt)

        # Remap back to the grid, one direction at a time.
        volume_fluxes(
            dt, m.xarea, m.yarea, s.xvel0, s.yvel0, s.xvel1, s.yvel1,
            w.volume_flux_x, w.volume_flux_y,
        )  # fmt: skip
        directions = ((1, 0), (0, 1)) if s.cycle % 2 == 0 else ((0, 1), (1, 0))
        for sweep, (di, dj) in enumerate(directions):
            self._sweep(di, dj, sweep == 0)
        self.after_remap()

        s.end_step()
        s.dt = dt
        s.cycle += 1
        self.update_thermodynamics()
        extend_velocity_into_void(nx, ny, s.density0, s.xvel0, s.yvel0)
        return dt

    def _sweep(self, di: int, dj: int, first_sweep: bool) -> None:
        """Advect materials, then momentum, through the faces normal to (di, dj)."""
        m, s, w = self.mesh, self.state, self.work
        nx, ny = m.nx, m.ny
        volume_flux = w.volume_flux_x if di == 1 else w.volume_flux_y
        sweep_volumes(
            di, dj, first_sweep, m.volume, w.volume_flux_x, w.volume_flux_y, w.pre_vol, w.post_vol
        )
        fraction_weighted_sum(s.fraction, s.mat_density1, s.density0)  # State: the sweep's
        node_mass(s.density0, w.pre_vol, w.node_mass_pre)
        multi_material = len(self.eos_list) > 1
        if multi_material:
            reconstruct_interfaces(
                m.x_all, m.y_all, *m.spacing, m.rz, *m.y_sides, s.fraction, w.pure_material,
                w.normal_x, w.normal_y, w.line_d,
            )  # fmt: skip
            material_volume_fluxes(
                di, dj, m.rz, *m.y_sides, m.x_all, m.y_all, m.volume, w.pre_vol, volume_flux,
                s.fraction, w.pure_material, w.normal_x, w.normal_y, w.line_d, w.mat_volume_flux,
            )  # fmt: skip
            mat_volume_flux = w.mat_volume_flux
        else:
            mat_volume_flux = volume_flux[np.newaxis]
        mat_volume_flux = self.particle_fluxes(di, dj, volume_flux, mat_volume_flux)
        advect_materials(
            nx, ny, di, dj, self.order, w.pre_vol, w.post_vol, s.fraction, mat_volume_flux,
            s.mat_density1, s.mat_energy1, w.mat_mass_flux, w.mat_energy_flux, w.mass_flux,
            w.particle_face, w.particle_mass_flux, w.particle_energy_flux,
        )  # fmt: skip
        # The momentum sweep needs the mass fluxes outside the domain too; as images of the
        # interior's they match the ghost cells' masses the boundaries fill (with particles
        # the interior fluxes are the particles', not the grid formula the ghosts get).
        self._fill_flux(w.mass_flux, di)
        advect_momentum(
            nx, ny, di, dj, self.order, w.mass_flux, w.node_mass_pre, s.xvel1, s.yvel1,
            w.node_flux, w.momentum_flux_x, w.momentum_flux_y, w.kinetic_flux, w.kinetic_loss,
            self._emptied_givers(di),
        )  # fmt: skip
        self._fill(("xvel", s.xvel1), ("yvel", s.yvel1))
        if self.conserve_total_energy:
            self.floor_energy += deposit_kinetic_loss(
                nx, ny, w.kinetic_loss, w.post_vol, s.fraction, s.mat_density1, s.mat_energy1,
                self.energy_floor, self.carried, self.holds,
            )  # fmt: skip
            self.particles_gain_energy()
        if multi_material:
            # cells hold post_vol, not V, after the first sweep; the carried materials'
            # fragments are cleaned once a cycle, with their particles
            sum_error = self._clean_fragments_of(w.post_vol, ~self.carried)
            self.fraction_sum_error = max(self.fraction_sum_error, sum_error)
            self.fragments_cleaned()
        self._fill(
            ("fraction", s.fraction), ("mat_density", s.mat_density1),
            ("mat_energy", s.mat_energy1),
        )  # fmt: skip

    def _extend_into_void(self, xvel, yvel) -> None:
        m = self.mesh
        extend_velocity_into_void(m.nx, m.ny, self.state.density0, xvel, yvel)

    def _emptied_givers(self, di: int) -> tuple[int, int]:
        """The first and last node along a sweep whose energy, if the sweep empties it,
        the nodes beside it take (``advect_momentum``): the grid's."""
        return GHOSTS, GHOSTS + (self.mesh.nx if di == 1 else self.mesh.ny)

    def _fill_flux(self, flux, di: int) -> None:
        self.boundaries.fill_flux(flux, self.mesh.nx, self.mesh.ny, di)

    def _clean_fragments_of(self, volume, clean) -> float:
        """``clean_fragments`` of the materials ``clean`` in cells of ``volume``."""
        m, s, w = self.mesh, self.state, self.work
        return clean_fragments(
            m.nx, m.ny, self._grid_cells(), self.fraction_cutoff, volume, s.fraction,
            s.mat_density1, s.mat_energy1, s.xvel1, s.yvel1, clean, self.fills_cells,
            (w.fragment_direction, w.mat_mass_flux, w.mat_energy_flux),
            (w.received_mass, w.received_energy, w.gone, w.fragment_scale), self._share,
        )  # fmt: skip

    def _grid_cells(self) -> tuple[int, int, int, int]:
        """The grid's cells in the index space, (i_lo, i_hi, j_lo, j_hi): the interior."""
        m = self.mesh
        return GHOSTS, GHOSTS + m.nx, GHOSTS, GHOSTS + m.ny

    def _share(self, *pairs) -> None:
        """The ghosts of the named fields that are cells of the grid (none in serial)."""

    # Hooks of the particle pipelines; the grid-only pipeline has no particles.
    def after_lagrange(self, dt: float) -> None:
        """Particles' own Lagrangian step (paper section 3)."""

    def particle_fluxes(self, di: int, dj: int, volume_flux, mat_volume_flux):
        """Particle transport of a sweep; returns the material volume fluxes to remap."""
        return mat_volume_flux

    def particles_gain_energy(self) -> None:
        """The remap's returned kinetic energy, given to the particles too."""

    def fragments_cleaned(self) -> None:
        """A sweep's cleanup gave grid-material fragments' volume to the other materials of
        their cells (``work.fragment_scale``)."""

    def after_remap(self) -> None:
        """Combination and particle -> cell remap (paper sections 8, 9)."""


class ParticleHydro(GridHydro):
    """The ``sp`` (split particles) and ``pic`` pipelines: the grid hydro, with the
    materials that have ``particles`` carried by them (paper sections 3-9)."""

    carries_particles = True

    def __init__(
        self, mesh, state, eos_list, boundaries, hydro, run, materials, split: bool, pieces=None
    ):
        super().__init__(mesh, state, eos_list, boundaries, hydro, run)
        self.split = split
        self.fills_cells = split
        options = [material.particles for material in materials]
        self.carried = np.array([o is not None for o in options], dtype=np.bool_)
        # Combination balances splitting (section 8); PIC splits nothing, so its particles
        # combine only above max_per_cell (and inflow particles join their neighbours).
        self.merge_distance = np.array([o.merge_distance if o and split else 0.0 for o in options])
        self.small_volume = np.array([o.small_volume if o and split else 0.0 for o in options])
        self.max_per_cell = np.array([o.max_per_cell if o else 0 for o in options], np.int64)
        self.near_interface = np.array([o is not None and o.band == "interface" for o in options])
        self.per_cell = {m: o.per_cell for m, o in enumerate(options) if o is not None}
        # pic: the solids' particles keep their volumes (fill_cell), the gases' are scaled
        self.keeps_volume = np.array([isinstance(e, MieGruneisen) for e in eos_list])
        self.volume_scale = np.ones(mesh.shape)
        self.store = ParticleStore()
        nmat = len(eos_list)
        self.in_band = np.zeros((nmat, *mesh.shape), dtype=np.bool_)
        self.moved = np.zeros(0, dtype=np.bool_)
        self.sums = [np.zeros((nmat, *mesh.shape)) for _ in range(3)]
        self._mark_bands(state.fraction)
        self._seed(
            self.per_cell, state.fraction, state.mat_density0, state.mat_energy0,
            state.xvel0, state.yvel0, pieces,
        )  # fmt: skip

    def _mark_bands(self, fraction) -> None:
        """``in_band`` of every near-interface material from the fractions (section 7)."""
        m = self.mesh
        for k in np.flatnonzero(self.near_interface):
            interface_band(GHOSTS, m.nx, m.ny, fraction, k, self.in_band[k])

    def _seed(self, materials, fraction, mat_density, mat_energy, xvel, yvel, pieces=None) -> slice:
        """Seed ``per_cell`` particles of the ``materials`` in every cell holding one
        without them: at t = 0 all its cells, or for a near-interface material its
        band's (``in_band``, section 7); later, the band cells that have just entered it.
        ``pieces``: the materials' boxes, their shares and lines at t = 0
        (``material_boxes``), else whole cells.  Returns the slice of the new particles."""
        m = self.mesh
        vacant = np.zeros_like(fraction)
        for k in materials:
            wanted = self.in_band[k] if self.near_interface[k] else fraction[k] > 0.0
            vacant[k] = np.where(wanted & (self.sums[0][k] == 0.0), fraction[k], 0.0)
        per_cell = {k: self.per_cell[k] for k in materials}
        boxes, shares, cuts = pieces if pieces is not None else (None, None, None)
        return seed_particles(
            m, vacant, mat_density, mat_energy, xvel, yvel, per_cell, self.store, boxes, shares,
            cuts,
        )  # fmt: skip

    def _offsets(self) -> np.ndarray:
        return self.store.sort_by_cell(*self.mesh.shape)

    def after_lagrange(self, dt: float) -> None:
        m, s, p = self.mesh, self.state, self.store
        move_particles(
            dt, m.x_all, m.y_all, *m.spacing, self._offsets(), m.shape[1], s.xvel0, s.yvel0,
            s.xvel1, s.yvel1, s.fraction, s.mat_density0, s.mat_density1, s.mat_energy0,
            s.mat_energy1, s.mat_pressure, p.x, p.y, p.u, p.v, p.extent_x, p.extent_y,
            p.material, p.density, p.energy, p.volume, p.peak_pressure,
        )  # fmt: skip

    def particle_fluxes(self, di: int, dj: int, volume_flux, mat_volume_flux):
        m, s, w, store = self.mesh, self.state, self.work, self.store
        if mat_volume_flux is not w.mat_volume_flux:  # one material: no PLIC split was made
            w.mat_volume_flux[0] = volume_flux
        self.before_transport(di)
        # the transport reads each cell's particles through the order, not moved into it:
        # a sort here would copy every field of every particle, as after_remap's does
        offsets, order = store.cell_order(*m.shape)
        n = len(store)
        faces, cells = self.transport_range(di)
        w.particle_face[...] = False
        mark_holding(
            store.cell_i, store.cell_j, store.material, ~self.near_interface, s.fraction,
            self.holds,
        )  # fmt: skip
        sweep = Sweep(
            di, dj, self.split, m.rz, m.x_all, m.y_all, w.pre_vol, volume_flux, s.fraction,
            s.mat_density1, s.mat_energy1, self.carried, self.holds, offsets, order, m.shape[1],
            w.mat_volume_flux, w.particle_mass_flux, w.particle_energy_flux, w.particle_face,
            w.first_ident,
        )  # fmt: skip
        first_lines, rooms = line_bands(sweep, faces, numba.get_num_threads(), len(self.eos_list))
        particles = store.reserve(int(rooms.sum()))
        if not store.capacity <= self.moved.size <= 2 * store.capacity:
            self.moved = np.zeros(store.capacity, dtype=np.bool_)
        first = store.next_ident
        n, next_ident = transport_faces(
            sweep, faces, cells, particles, self.moved, n, first, first_lines, rooms
        )
        store.set_count(n, next_ident)
        store.remove(store.cell_i == REMOVED)  # particles that left the grid
        self.after_transport(di, first)
        return w.mat_volume_flux

    def transport_range(self, di: int):
        """The faces the transport of a sweep along (di, 1 - di) takes, and the grid's
        cells (``transport_faces``)."""
        m = self.mesh
        return grid_faces(GHOSTS, m.nx, m.ny, di)

    def before_transport(self, di: int) -> None:
        """What a sweep's transport reads besides the block's particles (none in serial)."""

    def after_transport(self, di: int, first_ident: int) -> None:
        """A sweep's transport is done; it gave out the idents from ``first_ident`` on."""

    def fragments_cleaned(self) -> None:
        # The carried materials grew into the fragments' volume: so do their particles (eq. 16).
        p = self.store
        scale_particle_volumes(
            p.cell_i, p.cell_j, p.material, self.carried, self.work.fragment_scale, p.density,
            p.volume,
        )  # fmt: skip

    def particles_gain_energy(self) -> None:
        p = self.store
        self.floor_energy += gain_energy(
            p.cell_i, p.cell_j, p.material, p.density, p.volume, self.work.kinetic_loss,
            self.energy_floor, p.energy,
        )  # fmt: skip

    def after_remap(self) -> None:
        m, s, p = self.mesh, self.state, self.store
        if not self.split:
            keep_in_cells(m.x_all, m.y_all, p.cell_i, p.cell_j, p.x, p.y)
        offsets = self._offsets()
        combine_particles(
            self.split, m.rz, offsets, m.shape[1], m.x_all, m.y_all, m.volume.ravel(),
            s.fraction.reshape(len(self.eos_list), -1), min(m.dx, m.dy), self.merge_distance,
            self.small_volume, self.max_per_cell, p.x, p.y, p.u, p.v, p.extent_x, p.extent_y,
            p.cut_s, p.cut_t, p.cut_d, p.material, p.cell_i, p.density, p.energy, p.volume,
            p.mother, p.daughter, p.ident, p.x0, p.y0, p.peak_pressure,
        )  # fmt: skip
        if not self.split:  # pic's floors read every particle: the combined-away go first
            offsets = p.remove_grouped(p.cell_i == REMOVED, offsets)
            self._floor_energies()
        # Otherwise the combined-away particles (cell_i = REMOVED) stay out of the sums and
        # go with the cleanup's: one pass over the store, not two.
        nmat = len(self.eos_list)
        sum_volume, sum_mass, sum_energy = self.sums
        cell_sums(
            offsets, p.cell_i, p.cell_j, p.material, p.density, p.volume, p.energy, nmat,
            m.shape[0], m.shape[1], sum_volume, sum_mass, sum_energy,
        )  # fmt: skip
        particles_to_cells(
            GHOSTS, m.nx, m.ny, not self.split, self.carried, self.near_interface, m.volume,
            sum_volume, sum_mass, sum_energy, self.keeps_volume, s.fraction, s.mat_density1,
            s.mat_energy1, self.volume_scale,
        )  # fmt: skip
        if not self.split:  # pic's gas particles follow their cells' closure (fill_cell)
            scale_particle_volumes(
                p.cell_i, p.cell_j, p.material, ~self.keeps_volume, self.volume_scale,
                p.density, p.volume,
            )  # fmt: skip
        follow = self.near_interface.any()  # its band reads the particles by cell
        if len(self.eos_list) > 1:
            offsets = self._clean_fragments(offsets, follow)
        elif follow:
            offsets = p.remove_grouped(p.cell_i == REMOVED, offsets)
        else:
            p.remove(p.cell_i == REMOVED)  # the offsets' regrouping: 1.7 ms at 512^2
        if follow:
            self._follow_interface(offsets)
        if self.split:
            share_material_state(
                p.cell_i, p.cell_j, p.material, s.mat_density1, s.mat_energy1, p.density,
                p.energy,
            )  # fmt: skip
        p.trim()  # what this cycle needed: the memory a seeding or a burst of splits held
        # The ghosts are filled by update_thermodynamics at the end of the step.

    def _floor_energies(self) -> None:
        """PIC: every particle's energy at or above its material's cold curve
        (``raise_to_cold_curve``) before the cells take their state from the particles
        (eq. 19); the energy added is counted in ``floor_energy``."""
        p = self.store
        cold = np.zeros(len(p))
        for k in np.flatnonzero(self.carried):
            mine = p.material == k
            cold[mine] = self.eos_list[k].cold_energy(p.density[mine])
        self.floor_energy += raise_to_cold_curve(cold, p.density, p.volume, p.energy)

    def _clean_fragments(self, offsets, regroup: bool) -> np.ndarray | None:
        """The carried materials' fragments (beta below ``hydro.fraction_cutoff``, such as
        the round-off slivers a split leaves) join the neighbour holding most of their
        material, as the grid materials' do every sweep; their particles follow, and
        follow the renormalisation of the cells' fractions (``offsets``: the particles'
        cells, `sort_by_cell`; returns them once the absorbed are gone if ``regroup``)."""
        m, s, w, p = self.mesh, self.state, self.work, self.store
        # The cleanup renormalises the fractions to sum to one; split particles follow, or
        # their round-off would build up in the cells' volumes (eq. 16) cycle after cycle
        # (pic's cells need not be full: fill_cell).
        fill = s.fraction.sum(axis=0)
        sum_error = self._clean_fragments_of(m.volume, self.carried)
        self.fraction_sum_error = max(self.fraction_sum_error, sum_error)
        absorb_fragments(
            offsets, p.material, p.cell_i, p.cell_j, p.density, p.energy, p.volume,
            w.received_mass, w.received_energy, w.gone, REMOVED,
        )  # fmt: skip
        gone = p.cell_i == REMOVED  # absorbed, and combined away
        offsets = p.remove_grouped(gone, offsets) if regroup else p.remove(gone)
        if self.split:
            w.fragment_scale *= np.where(fill > 0.0, fill, 1.0)
        scale_particle_volumes(
            p.cell_i, p.cell_j, p.material, self.carried, w.fragment_scale, p.density, p.volume
        )
        return offsets

    def _follow_interface(self, offsets) -> None:
        """Section 7: the near-interface materials' particles leave the cells that left
        their band (the grid state there is theirs, eq. 8) and new ones are seeded in
        the cells that entered it, from the cell's state (``offsets``: the particles'
        cells)."""
        m, s, p = self.mesh, self.state, self.store
        self._fill(("fraction", s.fraction))
        self._mark_bands(s.fraction)
        leave_band(p.material, p.cell_i, p.cell_j, self.near_interface, self.in_band, REMOVED)
        offsets = p.remove_grouped(p.cell_i == REMOVED, offsets)
        cell_sums(
            offsets, p.cell_i, p.cell_j, p.material, p.density, p.volume, p.energy,
            len(self.eos_list), m.shape[0], m.shape[1], *self.sums,
        )  # fmt: skip
        near_interface = [int(k) for k in np.flatnonzero(self.near_interface)]
        self._seed(near_interface, s.fraction, s.mat_density1, s.mat_energy1, s.xvel1, s.yvel1)
