"""Equations of state: pressure and sound speed kernels (DESIGN.md, "EOS").

Ideal gas: ``P = (gamma - 1) rho e``, ``c^2 = gamma P / rho``.

Mie-Grueneisen (paper test 4): a cold curve plus a thermal part,

    P   = P_c(rho) + (gamma - 1) rho (e - e_c(rho))
    P_c = rho0 c0^2 / n (eta^n - 1),                      eta = rho / rho0
    e_c = int_{rho0}^{rho} P_c / rho'^2 drho'
        = c0^2 / n ((eta^(n-1) - 1) / (n - 1) + 1 / eta - 1)
    c^2 = (dP/drho)_e + P / rho^2 (dP/de)_rho
        = c0^2 eta^(n-1) + gamma (gamma - 1) (e - e_c)

Without ``tension`` the cold terms are zero for ``rho < rho0``.  A negative
``c^2`` (thermal energy below the cold curve) is reported as ``c = 0``; a
material absent from a cell (rho = 0) has P = c = 0.

Vacuum: P = c = 0.
"""

from typing import NamedTuple

import numba
import numpy as np


@numba.njit(cache=True, parallel=True, error_model="numpy")
def ideal_gas(density, energy, gamma, pressure, soundspeed):
    """Pressure and sound speed of an ideal gas, element by element."""
    flat_rho = density.ravel()
    flat_e = energy.ravel()
    flat_p = pressure.ravel()
    flat_c = soundspeed.ravel()
    for k in numba.prange(flat_rho.size):
        p = (gamma - 1.0) * flat_rho[k] * flat_e[k]
        flat_p[k] = p
        flat_c[k] = np.sqrt(gamma * p / flat_rho[k]) if flat_rho[k] > 0.0 and p > 0.0 else 0.0


@numba.njit(cache=True)
def mie_gruneisen_cold(rho, rho0, c0, n, tension):
    """Cold-curve pressure P_c, energy e_c and their compression factor eta^(n-1)."""
    eta = rho / rho0
    if eta < 1.0 and not tension:
        return 0.0, 0.0, 0.0
    eta_n1 = eta ** (n - 1.0)
    p_cold = rho0 * c0 * c0 / n * (eta_n1 * eta - 1.0)
    e_cold = c0 * c0 / n * ((eta_n1 - 1.0) / (n - 1.0) + 1.0 / eta - 1.0)
    return p_cold, e_cold, eta_n1


@numba.njit(cache=True, parallel=True, error_model="numpy")
def mie_gruneisen_cold_energy(density, rho0, c0, n, tension, cold):
    """The cold-curve energy e_c of each density, element by element."""
    for k in numba.prange(density.size):
        cold[k] = mie_gruneisen_cold(density[k], rho0, c0, n, tension)[1]


@numba.njit(cache=True, parallel=True, error_model="numpy")
def mie_gruneisen(density, energy, rho0, c0, n, gamma, tension, pressure, soundspeed):
    """Pressure and sound speed of the Mie-Grueneisen EOS, element by element."""
    flat_rho = density.ravel()
    flat_e = energy.ravel()
    flat_p = pressure.ravel()
    flat_c = soundspeed.ravel()
    for k in numba.prange(flat_rho.size):
        rho = flat_rho[k]
        if rho <= 0.0:  # the material is absent from this cell
            flat_p[k] = 0.0
            flat_c[k] = 0.0
            continue
        p_cold, e_cold, eta_n1 = mie_gruneisen_cold(rho, rho0, c0, n, tension)
        thermal = flat_e[k] - e_cold
        flat_p[k] = p_cold + (gamma - 1.0) * rho * thermal
        c2 = c0 * c0 * eta_n1 + gamma * (gamma - 1.0) * thermal
        flat_c[k] = np.sqrt(c2) if c2 > 0.0 else 0.0


class IdealGas:
    """Ideal gas ``P = (gamma - 1) rho e``."""

    def __init__(self, gamma: float):
        self.gamma = float(gamma)

    def update(self, density, energy, pressure, soundspeed) -> None:
        """Fill ``pressure`` and ``soundspeed`` from ``density`` and ``energy``."""
        ideal_gas(density, energy, self.gamma, pressure, soundspeed)

    def energy_from_pressure(self, rho: float, p: float) -> float:
        """Specific internal energy of the state (rho, p)."""
        return p / ((self.gamma - 1.0) * rho)

    def cold_energy(self, density):
        """The cold curve's energy at each density: zero for a gas."""
        return np.zeros_like(density)


class MieGruneisen:
    """Mie-Grueneisen EOS with constants rho0, c0, n, gamma (module docstring)."""

    def __init__(self, rho0: float, c0: float, n: float, gamma: float, tension: bool):
        self.rho0, self.c0, self.n, self.gamma = float(rho0), float(c0), float(n), float(gamma)
        self.tension = bool(tension)

    def update(self, density, energy, pressure, soundspeed) -> None:
        """Fill ``pressure`` and ``soundspeed`` from ``density`` and ``energy``."""
        mie_gruneisen(
            density, energy, self.rho0, self.c0, self.n, self.gamma, self.tension,
            pressure, soundspeed,
        )  # fmt: skip

    def energy_from_pressure(self, rho: float, p: float) -> float:
        """Specific internal energy of the state (rho, p): e = e_c + (P - P_c) / ((gamma-1) rho)."""
        p_cold, e_cold, _ = mie_gruneisen_cold(rho, self.rho0, self.c0, self.n, self.tension)
        return e_cold + (p - p_cold) / ((self.gamma - 1.0) * rho)

    def cold_energy(self, density):
        """The cold curve's energy e_c at each density (module docstring)."""
        cold = np.empty_like(density)
        mie_gruneisen_cold_energy(density, self.rho0, self.c0, self.n, self.tension, cold)
        return cold


class Vacuum:
    """No matter: zero pressure and sound speed."""

    def update(self, density, energy, pressure, soundspeed) -> None:
        pressure[...] = 0.0
        soundspeed[...] = 0.0

    def energy_from_pressure(self, rho: float, p: float) -> float:
        return 0.0


class EnergyFloor(NamedTuple):
    """Each material's cold curve, the lowest specific energy a heat gain may leave it
    at (``floored``): zero for a gas, e_c(rho) where ``cold`` (Mie-Grueneisen, of
    constants ``rho0``, ``c0``, ``n``, ``tension``)."""

    cold: np.ndarray
    rho0: np.ndarray
    c0: np.ndarray
    n: np.ndarray
    tension: np.ndarray


def energy_floors(eos_list) -> EnergyFloor:
    """The `EnergyFloor` of the materials of ``eos_list``, in order."""

    def constant(name, default):
        """Each material's Mie-Grueneisen constant ``name``, ``default`` for the others."""
        return np.array([getattr(eos, name, default) for eos in eos_list])

    cold = np.array([isinstance(eos, MieGruneisen) for eos in eos_list], dtype=np.bool_)
    return EnergyFloor(
        cold, constant("rho0", 1.0), constant("c0", 0.0), constant("n", 2.0),
        constant("tension", False).astype(np.bool_),
    )  # fmt: skip


@numba.njit(cache=True, inline="always")
def floored(floor, m, rho, energy, gain):
    """Material m's specific energy ``energy`` (at density ``rho``) after a heat ``gain``
    (< 0 where the momentum remap made kinetic energy), kept at or above its cold curve,
    or where it is already below, not lowered further: a gas's energy never turns
    negative, nor a solid's thermal part."""
    cold = 0.0
    if floor.cold[m]:
        cold = mie_gruneisen_cold(rho, floor.rho0[m], floor.c0[m], floor.n[m], floor.tension[m])[1]
    return max(energy + gain, min(energy, cold))


def point_state(eos, rho: float, e: float) -> tuple[float, float]:
    """Pressure and sound speed of one state (rho, e), by the EOS's grid kernel on 1 x 1
    arrays: the signature the grid's own calls compile, so nothing compiles twice."""
    pressure, soundspeed = np.zeros((1, 1)), np.zeros((1, 1))
    eos.update(np.full((1, 1), float(rho)), np.full((1, 1), float(e)), pressure, soundspeed)
    return float(pressure[0, 0]), float(soundspeed[0, 0])


def eos_from_deck(model):
    """The EOS object of a deck's ``material.eos`` table."""
    if model.kind == "vacuum":
        return Vacuum()
    if model.kind == "ideal_gas":
        return IdealGas(model.gamma)
    if model.kind == "mie_gruneisen":
        return MieGruneisen(model.rho0, model.c0, model.n, model.gamma, model.tension)
    raise ValueError(f"EOS kind {model.kind!r} has no pressure kernel")
