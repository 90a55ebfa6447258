"""Exact solution of the 1D Riemann problem for two ideal gases (Toro, ch. 4).

Each side has its own gamma (a two-material shock tube); the star pressure
solves f_L(p) + f_R(p) + (u_R - u_L) = 0 by Newton iteration, with the
two-rarefaction estimate as the starting point.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GasState:
    rho: float
    u: float
    p: float
    gamma: float

    @property
    def sound_speed(self) -> float:
        return float(np.sqrt(self.gamma * self.p / self.rho))


def _pressure_function(p, side: GasState):
    """Toro's f_K(p) and its derivative: velocity change across the K wave."""
    g, rho, pk, c = side.gamma, side.rho, side.p, side.sound_speed
    if p > pk:  # shock
        a = 2.0 / ((g + 1.0) * rho)
        b = (g - 1.0) / (g + 1.0) * pk
        root = np.sqrt(a / (p + b))
        return (p - pk) * root, root * (1.0 - 0.5 * (p - pk) / (p + b))
    ratio = p / pk  # rarefaction
    f = 2.0 * c / (g - 1.0) * (ratio ** ((g - 1.0) / (2.0 * g)) - 1.0)
    return f, ratio ** (-(g + 1.0) / (2.0 * g)) / (rho * c)


def star_state(left: GasState, right: GasState, tol: float = 1e-14) -> tuple[float, float]:
    """Pressure and velocity between the two waves."""
    du = right.u - left.u
    cl, cr = left.sound_speed, right.sound_speed
    z = (left.gamma - 1.0) / (2.0 * left.gamma)  # two-rarefaction guess (exact for equal gammas)
    guess = ((cl + cr - 0.5 * (left.gamma - 1.0) * du) / (cl / left.p**z + cr / right.p**z)) ** (
        1.0 / z
    )
    p = max(guess, 1e-12 * min(left.p, right.p))
    for _ in range(100):
        fl, dfl = _pressure_function(p, left)
        fr, dfr = _pressure_function(p, right)
        p_new = max(p - (fl + fr + du) / (dfl + dfr), 1e-14 * p)
        if abs(p_new - p) <= tol * 0.5 * (p_new + p):
            p = p_new
            break
        p = p_new
    else:
        raise RuntimeError("exact Riemann solver did not converge")
    fl, _ = _pressure_function(p, left)
    fr, _ = _pressure_function(p, right)
    return p, 0.5 * (left.u + right.u) + 0.5 * (fr - fl)


def _sample_side(s, side: GasState, p_star, u_star, sign):
    """State at similarity coordinates s = (x - x0)/t on one side of the contact.

    ``sign`` is -1 for the left state, +1 for the right; s is in the frame of
    that side (waves of the left move at speeds u - c, of the right u + c).
    """
    g, rho, u, p, c = side.gamma, side.rho, side.u, side.p, side.sound_speed
    rho_out = np.full_like(s, rho)
    u_out = np.full_like(s, u)
    p_out = np.full_like(s, p)
    if p_star > p:  # shock
        ratio = p_star / p
        rho_star = rho * (ratio + (g - 1) / (g + 1)) / ((g - 1) / (g + 1) * ratio + 1)
        speed = u + sign * c * np.sqrt((g + 1) / (2 * g) * ratio + (g - 1) / (2 * g))
        star = sign * (s - speed) < 0
        rho_out[star], u_out[star], p_out[star] = rho_star, u_star, p_star
        return rho_out, u_out, p_out
    rho_star = rho * (p_star / p) ** (1.0 / g)
    c_star = c * (p_star / p) ** ((g - 1) / (2 * g))
    head = u + sign * c
    tail = u_star + sign * c_star
    star = sign * (s - tail) < 0
    fan = (sign * (s - head) < 0) & ~star
    rho_out[star], u_out[star], p_out[star] = rho_star, u_star, p_star
    u_fan = 2.0 / (g + 1) * (-sign * c + 0.5 * (g - 1) * u + s[fan])
    c_fan = 2.0 / (g + 1) * (c - sign * 0.5 * (g - 1) * (u - s[fan]))
    rho_out[fan] = rho * (c_fan / c) ** (2.0 / (g - 1))
    u_out[fan] = u_fan
    p_out[fan] = p * (c_fan / c) ** (2.0 * g / (g - 1))
    return rho_out, u_out, p_out


def riemann_solution(left: GasState, right: GasState, x, t: float, x0: float = 0.0):
    """Density, velocity, pressure and specific internal energy at points x, time t > 0."""
    x = np.asarray(x, dtype=float)
    p_star, u_star = star_state(left, right)
    s = (x - x0) / t
    is_left = s < u_star
    rho = np.empty_like(s)
    u = np.empty_like(s)
    p = np.empty_like(s)
    gamma = np.where(is_left, left.gamma, right.gamma)
    for side, mask, sign in ((left, is_left, -1.0), (right, ~is_left, 1.0)):
        rho[mask], u[mask], p[mask] = _sample_side(s[mask], side, p_star, u_star, sign)
    return rho, u, p, p / ((gamma - 1.0) * rho)


def cell_average(solution, edges, t: float, samples: int = 64, **kwargs):
    """Cell averages of an exact 1D solution over cells with the given edges."""
    offsets = (np.arange(samples) + 0.5) / samples
    width = np.diff(edges)
    points = edges[:-1, None] + width[:, None] * offsets[None, :]
    fields = solution(points.ravel(), t, **kwargs)
    return [f.reshape(points.shape).mean(axis=1) for f in fields]
