"""Noh's implosion of a cold ideal gas (Noh 1987, J. Comput. Phys. 72, 78).

Gas of density rho0 at zero pressure moves towards the origin (the plane x = 0 for
j = 1, the axis for j = 2, the centre for j = 3) at speed u0.  A shock leaves the
origin at t = 0 at constant speed D and brings the gas to rest.

Ahead of the shock (r > D t) the gas coasts: each shell keeps u = -u0, so the shell
now at r started at r + u0 t and mass conservation in j dimensions gives
rho1 = rho0 (1 + u0 t / r)^(j-1), p = 0.  Behind it u = 0 and, from the jump
conditions in the frame of the shock (upstream speed u0 + D, downstream D):

* mass      rho1 (u0 + D) = rho2 D,
* momentum  rho1 (u0 + D) u0 = p2,
* energy    e2 = u0^2 / 2 (the inflow kinetic energy becomes internal energy),

so rho2 / rho1 = (gamma + 1) / (gamma - 1), the strong-shock ratio, whence
D = (gamma - 1) u0 / 2, rho1 = rho0 ((gamma+1)/(gamma-1))^(j-1) at the shock and

    rho2 = rho0 ((gamma + 1) / (gamma - 1))^j,   p2 = rho2 D u0 = rho2 u0^2 (gamma - 1) / 2.

For gamma = 5/3, u0 = 1: D = 1/3 and rho2 = 4, 16, 64 for j = 1, 2, 3.
"""

import numpy as np


def noh_shock_speed(u0: float, gamma: float) -> float:
    """D = (gamma - 1) u0 / 2."""
    return 0.5 * (gamma - 1.0) * u0


def noh_solution(r, t: float, rho0: float, u0: float, gamma: float, j: int):
    """Density, velocity (positive outward), pressure at radii r >= 0 and time t >= 0.

    r <= D t is behind the shock (r = D t gives the post-shock state).
    """
    if j not in (1, 2, 3):
        raise ValueError(f"geometry j must be 1, 2 or 3, got {j}")
    r = np.asarray(r, dtype=float)
    shock = noh_shock_speed(u0, gamma) * t
    behind = r <= shock
    compression = (gamma + 1.0) / (gamma - 1.0)
    rho2 = rho0 * compression**j
    # Ahead of the shock r > D t >= 0, so the division is safe there.
    convergence = np.divide(r + u0 * t, r, out=np.ones_like(r), where=~behind)
    rho = np.where(behind, rho2, rho0 * convergence ** (j - 1))
    u = np.where(behind, 0.0, -u0)
    p = np.where(behind, 0.5 * rho2 * u0**2 * (gamma - 1.0), 0.0)
    return rho, u, p
