"""Sedov-Taylor point blast in a cold uniform ideal gas (Sedov 1959; Kamm & Timmes 2007).

Energy E released at the origin at t = 0 into gas of density rho0 at zero pressure
drives a strong shock to R(t) = (E t^2 / (alpha rho0))^(1/(j+2)).  Behind it the flow is
self-similar in r/R; the profiles are the closed form of Kamm (2000, LA-UR-00-6055) and
Kamm & Timmes (2007, LA-UR-07-2849) with uniform ambient density (their omega = 0).

Geometry j and the meaning of E (E is always the energy of the whole blast):

* j = 1, planar: energy per unit area of the whole slab, both sides of the plane x = 0
  together (r = |x|).  Kamm & Timmes count one side only, so their planar alpha is half
  of ``sedov_alpha(gamma, 1)``.
* j = 2, cylindrical: energy per unit length of the line source.  A planar (x, y)
  run of a "circular" blast is this case.
* j = 3, spherical: total energy.  An axisymmetric (r, z) run of a sphere centred on
  the axis is this case, with E the total energy of the sphere.

Covered: the standard case, for 1 < gamma < 2 and j = 1, 2, 3.  (With uniform ambient
density the singular and vacuum cases arise only for j = 3, gamma >= 7; gamma = 2 has
its own closed form, Kamm's omega3 case, not implemented.)  Checked in the tests for
1.2 <= gamma <= 1.7.
"""

import numpy as np

# dV = _MEASURE[j] r^(j-1) dr; for j = 1 both sides of the plane.
_MEASURE = {1: 2.0, 2: 2.0 * np.pi, 3: 4.0 * np.pi}


def _check(gamma, j):
    if j not in _MEASURE:
        raise ValueError(f"geometry j must be 1, 2 or 3, got {j}")
    if not 1.0 < gamma < 2.0:
        raise ValueError(f"only 1 < gamma < 2 is covered, got {gamma}")


def _profiles(s, gamma, j):
    """Sedov functions at parameter s in [0, 1] (s = 0 the centre, s = 1 the shock).

    Kamm & Timmes write lambda = r/R, u/u2 = f, rho/rho2 = g, p/p2 = h in terms of
    the similarity velocity V = u t / r through x1..x4.  Near the centre V - V0 is
    proportional to x2 ~ lambda^(-1/a2) (lambda^9.5 for j = 3, gamma = 1.4), which V
    itself cannot resolve in double precision; so the parameter is s = x2^(-a2), in
    which lambda = k(s) s with k smooth and bounded.  Returns lambda, d lambda / ds,
    f, g, h.
    """
    n = 2 + j * (gamma - 1)
    a = (j + 2) * (gamma + 1) / 4
    b = (gamma + 1) / (gamma - 1)
    c = (j + 2) * gamma / 2
    d = (j + 2) * (gamma + 1) / ((j + 2) * (gamma + 1) - 2 * n)
    e = n / 2
    a0 = 2 / (j + 2)
    a2 = -(gamma - 1) / (2 * (gamma - 1) + j)
    a1 = (j + 2) * gamma / n * (2 * j * (2 - gamma) / (gamma * (j + 2) ** 2) - a2)
    a3 = j / (2 * (gamma - 1) + j)
    a4 = (j + 2) * a1 / (2 - gamma)
    a5 = -2 / (2 - gamma)

    x2 = s ** (-1 / a2)
    v = (1 + x2 / b) / c
    x1 = a * v
    x3 = d * (1 - e * v)
    x4 = b * (1 - c * v / gamma)
    k = x1**-a0 * x3**-a1
    lam = k * s
    # s d(ln k)/ds, from d(ln k)/dV and dV/ds = x2 / (b c (-a2) s)
    s_dlnk = (-a0 * a / x1 + a1 * d * e / x3) * x2 / (b * c * -a2)
    dlam = k * (1 + s_dlnk)
    f = x1 * lam
    g = s ** (-a3 / a2) * x3**a4 * x4**a5
    h = x1 ** (a0 * j) * x3 ** (a4 - 2 * a1) * x4 ** (1 + a5)
    return lam, dlam, f, g, h


def _simpson(func, a, b, rtol=1e-13):
    """Composite Simpson's rule, doubling the panels until two estimates agree to rtol."""
    previous = None
    panels = 16
    while panels <= 2**20:
        y = func(np.linspace(a, b, 2 * panels + 1))
        estimate = (b - a) / (6 * panels) * (y[0] + y[-1] + 4 * y[1::2].sum() + 2 * y[2:-1:2].sum())
        if previous is not None and abs(estimate - previous) <= rtol * abs(estimate):
            return estimate
        previous = estimate
        panels *= 2
    raise RuntimeError("Simpson quadrature did not converge")


def sedov_alpha(gamma: float, j: int) -> float:
    """alpha in E = alpha rho0 R^(j+2) / t^2, from the energy integral of the profiles.

    E = measure * int_0^R (p/(gamma-1) + rho u^2/2) r^(j-1) dr with the post-shock
    state (Rankine-Hugoniot, strong shock) as scale:
    alpha = 8 measure / ((j+2)^2 (gamma^2-1)) * int_0^1 (g f^2 + h) lambda^(j-1) d lambda.
    """
    _check(gamma, j)

    def integrand(s):
        lam, dlam, f, g, h = _profiles(s, gamma, j)
        return (g * f * f + h) * lam ** (j - 1) * dlam

    scale = 8 * _MEASURE[j] / ((j + 2) ** 2 * (gamma**2 - 1))
    return float(scale * _simpson(integrand, 0.0, 1.0))


def shock_radius(E: float, rho0: float, t: float, gamma: float, j: int) -> float:
    """R(t) = (E t^2 / (alpha rho0))^(1/(j+2))."""
    return float((E * t * t / (sedov_alpha(gamma, j) * rho0)) ** (1.0 / (j + 2)))


def sedov_solution(r, t: float, E: float, rho0: float, gamma: float, j: int):
    """Density, velocity, pressure (arrays shaped like r) at radii r >= 0, time t > 0.

    r <= R(t) is behind the shock (r = R gives the post-shock state); beyond it the gas
    is at rest at rho0 and zero pressure.  Each r/R is found by bisection on the
    increasing lambda(s) = k(s) s.
    """
    if t <= 0:
        raise ValueError("the Sedov solution needs t > 0")
    r = np.asarray(r, dtype=float)
    if np.any(r < 0):
        raise ValueError("radii must be >= 0")
    big_r = shock_radius(E, rho0, t, gamma, j)
    xi = np.minimum(r / big_r, 1.0)
    # k = x1^-a0 x3^-a1 is a product of monotone functions of V, so it lies between
    # products of their centre values and 1: within [0.76, 1.22] for 1 < gamma < 2 and
    # j <= 3.  Hence lambda(s) = xi has its root in [xi/2, 2 xi]; 64 halvings shrink
    # that bracket (relative width 1.5) below double precision.
    lo = 0.5 * xi
    hi = np.minimum(2.0 * xi, 1.0)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        below = _profiles(mid, gamma, j)[0] < xi
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    _, _, f, g, h = _profiles(0.5 * (lo + hi), gamma, j)
    speed = 2.0 * big_r / ((j + 2) * t)  # D = dR/dt
    behind = r <= big_r
    rho = np.where(behind, rho0 * (gamma + 1) / (gamma - 1) * g, rho0)
    u = np.where(behind, 2.0 * speed / (gamma + 1) * f, 0.0)
    p = np.where(behind, 2.0 * rho0 * speed**2 / (gamma + 1) * h, 0.0)
    return rho, u, p
