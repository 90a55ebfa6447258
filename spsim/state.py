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
    included).  The unprefixed cell fields are those of the mixture.
    """

    fraction: np.ndarray
    mat_density0: np.ndarray
    mat_density1: np.ndarray
    mat_energy0: np.ndarray
    mat_energy1: np.ndarray
    mat_pressure: np.ndarray
    mat_soundspeed: np.ndarray
    density0: np.ndarray
    density1: np.ndarray
    energy0: np.ndarray
    energy1: np.ndarray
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
        self.density0, self.density1 = self.density1, self.density0
        self.energy0, self.energy1 = self.energy1, self.energy0
        self.xvel0, self.xvel1 = self.xvel1, self.xvel0
        self.yvel0, self.yvel1 = self.yvel1, self.yvel0


@dataclass
class RemapWork:
    """Face fluxes, sweep volumes and interfaces of the remap (scratch, refilled every step)."""

    nmat: int
    shape: tuple[int, int]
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
    energy_gain: np.ndarray = field(init=False)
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
    first_ident: np.ndarray = field(init=False)  # the particle transport's, per face

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name.startswith(
                ("mat_", "normal_", "line_", "particle_mass", "particle_energy", "received_")
            ):
                setattr(self, f.name, np.zeros((self.nmat, *self.shape)))
            elif f.name in ("pure_material", "first_ident"):
                setattr(self, f.name, np.zeros(self.shape, dtype=np.int64))
            elif f.name == "gone":
                self.gone = np.zeros((self.nmat, *self.shape), dtype=np.bool_)
            elif f.name == "particle_face":
                self.particle_face = np.zeros((self.nmat, *self.shape), dtype=np.bool_)
            elif f.name not in ("nmat", "shape"):
                setattr(self, f.name, np.zeros(self.shape))
