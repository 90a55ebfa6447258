"""The arrays of a simulation: grid fields and the remap's work arrays, nothing else.

Every array has the mesh's full index space (see ``spsim.mesh``).  Suffix 0:
state at the start of the step; suffix 1: after the Lagrangian step, then
after the remap.
"""

from dataclasses import dataclass, field, fields

import numpy as np


@dataclass
class State:
    """Cell-centred thermodynamics and node-centred velocity of one material."""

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
    def zeros(cls, shape: tuple[int, int]) -> "State":
        arrays = {f.name: np.zeros(shape) for f in fields(cls) if f.type is np.ndarray}
        return cls(**arrays)

    def end_step(self) -> None:
        """The remapped state becomes the start of the next step."""
        self.density0, self.density1 = self.density1, self.density0
        self.energy0, self.energy1 = self.energy1, self.energy0
        self.xvel0, self.xvel1 = self.xvel1, self.xvel0
        self.yvel0, self.yvel1 = self.yvel1, self.yvel0


@dataclass
class RemapWork:
    """Face fluxes and sweep volumes of the remap (scratch, refilled every step)."""

    shape: tuple[int, int]
    volume_flux_x: np.ndarray = field(init=False)
    volume_flux_y: np.ndarray = field(init=False)
    mass_flux: np.ndarray = field(init=False)
    energy_flux: np.ndarray = field(init=False)
    pre_vol: np.ndarray = field(init=False)
    post_vol: np.ndarray = field(init=False)
    node_mass_pre: np.ndarray = field(init=False)
    node_flux: np.ndarray = field(init=False)
    momentum_flux_x: np.ndarray = field(init=False)
    momentum_flux_y: np.ndarray = field(init=False)
    kinetic_flux: np.ndarray = field(init=False)
    kinetic_loss: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name != "shape":
                setattr(self, f.name, np.zeros(self.shape))
