"""The arrays of a simulation: grid and material fields and the remap's work arrays.

Every array has the mesh's full index space (see ``spsim.mesh``).  Suffix 0:
state at the start of the step; suffix 1: after the Lagrangian step, then
after the remap.
"""

from dataclasses import dataclass, field, fields

import numpy as np


@dataclass
class State:
    """Cell-centred thermodynamics per material and of the mixture, node-centred velocity.

    ``mat_*`` arrays have a leading material axis ``(nmat, ...)``; ``fraction``
    is the volume fraction beta_m of each material (summing to one, vacuum
    included).  The unprefixed cell fields are those of the mixture, recomputed from
    the materials after every step (``GridHydro.update_thermodynamics``); the remap,
    which reads none of them, uses ``density0`` for the mixture density at the start of
    each sweep (the node masses).
    """

    fraction: np.ndarray
    mat_density0: np.ndarray
    mat_density1: np.ndarray
    mat_energy0: np.ndarray
    mat_energy1: np.ndarray
    mat_pressure: np.ndarray
    mat_soundspeed: np.ndarray
    density0: np.ndarray
    energy0: np.ndarray
    pressure: np.ndarray
    soundspeed: np.ndarray
    viscosity: np.ndarray
    xvel0: np.ndarray
    yvel0: np.ndarray
    xvel1: np.ndarray
    yvel1: np.ndarray
    time: float = 0.0
    cycle: int = 0
    dt: float = 0.0  # the last step's dt

    @classmethod
    def zeros(cls, nmat: int, shape: tuple[int, int]) -> "State":
        arrays = {
            f.name: np.zeros((nmat, *shape) if f.name.startswith(("mat_", "fraction")) else shape)
            for f in fields(cls)
            if f.type is np.ndarray
        }
        return cls(**arrays)

    def end_step(self) -> None:
        """The remapped state becomes the start of the next step."""
        self.mat_density0, self.mat_density1 = self.mat_density1, self.mat_density0
        self.mat_energy0, self.mat_energy1 = self.mat_energy1, self.mat_energy0
        self.xvel0, self.xvel1 = self.xvel1, self.xvel0
        self.yvel0, self.yvel1 = self.yvel1, self.yvel0


@dataclass
class RemapWork:
    """Face fluxes, sweep volumes and interfaces of the remap (scratch, refilled every step).

    What a pipeline never reads is allocated empty (no cells, the same number of axes and
    dtype, so every kernel keeps one signature): with one material there are no
    interfaces to reconstruct and no fragments to clean, and the grid-only pipeline has
    no particle fluxes; one material's mass flux is the cells' (``advect_materials``
    writes the same value to both); the fluxes that live inside one kernel share a
    store; and the fragment cleanup, after a sweep's advection or after the remap,
    records its fragments' masses and energies in the material mass and energy fluxes,
    free by then (``clean_fragments``' records).
    """

    nmat: int
    shape: tuple[int, int]
    particles: bool  # a particle pipeline (sp, pic)
    volume_flux_x: np.ndarray = field(init=False)
    volume_flux_y: np.ndarray = field(init=False)
    mass_flux: np.ndarray = field(init=False)
    pre_vol: np.ndarray = field(init=False)
    post_vol: np.ndarray = field(init=False)
    node_mass_pre: np.ndarray = field(init=False)
    node_flux: np.ndarray = field(init=False)
    momentum_flux_x: np.ndarray = field(init=False)
    momentum_flux_y: np.ndarray = field(init=False)
    kinetic_flux: np.ndarray = field(init=False)
    kinetic_loss: np.ndarray = field(init=False)
    particle_face: np.ndarray = field(init=False)
    particle_mass_flux: np.ndarray = field(init=False)
    particle_energy_flux: np.ndarray = field(init=False)
    mat_volume_flux: np.ndarray = field(init=False)
    mat_mass_flux: np.ndarray = field(init=False)
    mat_energy_flux: np.ndarray = field(init=False)
    normal_x: np.ndarray = field(init=False)
    normal_y: np.ndarray = field(init=False)
    line_d: np.ndarray = field(init=False)
    pure_material: np.ndarray = field(init=False)
    received_mass: np.ndarray = field(init=False)
    received_energy: np.ndarray = field(init=False)
    gone: np.ndarray = field(init=False)
    fragment_scale: np.ndarray = field(init=False)
    fragment_direction: np.ndarray = field(init=False)  # per (material, cell): -1 or 0-3
    first_ident: np.ndarray = field(init=False)  # the particle transport's, per face

    def __post_init__(self) -> None:
        interfaces = self.nmat > 1
        fragments = interfaces or self.particles
        needed = {
            "normal_x": interfaces, "normal_y": interfaces, "line_d": interfaces,
            "pure_material": interfaces, "mat_volume_flux": fragments,
            "received_mass": fragments, "received_energy": fragments, "gone": fragments,
            "fragment_scale": fragments, "fragment_direction": interfaces,
            "particle_mass_flux": self.particles, "particle_energy_flux": self.particles,
            "first_ident": self.particles,
        }  # fmt: skip
        # advect_materials' energy fluxes and advect_momentum's fluxes each live only
        # inside their kernel: they share one store
        shared = np.zeros((max(self.nmat, 4), *self.shape))
        self.node_flux, self.momentum_flux_x, self.momentum_flux_y, self.kinetic_flux = shared[:4]
        self.mat_energy_flux = shared[: self.nmat]
        set_up = {"nmat", "shape", "particles", "node_flux", "momentum_flux_x",
                  "momentum_flux_y", "kinetic_flux", "mat_energy_flux"}  # fmt: skip
        if not interfaces:  # one material's mass flux is the cells'
            set_up.add("mass_flux")
        per_material = ("mat_", "normal_", "line_", "particle_", "received_", "gone",
                        "fragment_direction")  # fmt: skip
        dtypes = {"pure_material": np.int64, "first_ident": np.int64, "gone": np.bool_,
                  "particle_face": np.bool_, "fragment_direction": np.int8}  # fmt: skip
        for f in fields(self):
            if f.name in set_up:
                continue
            cells = self.shape if needed.get(f.name, True) else (0, 0)
            shape = (self.nmat, *cells) if f.name.startswith(per_material) else cells
            setattr(self, f.name, np.zeros(shape, dtype=dtypes.get(f.name, np.float64)))
        if not interfaces:
            self.mass_flux = self.mat_mass_flux[0]
