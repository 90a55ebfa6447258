"""Sedov and Noh exact solutions against published values, an independent ODE solve
and the conservation laws."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spsim.compare.exact.noh import noh_shock_speed, noh_solution
from spsim.compare.exact.sedov import sedov_alpha, sedov_solution, shock_radius

GAMMAS = [1.2, 1.4, 5.0 / 3.0, 1.7]
GEOMETRIES = [1, 2, 3]
MEASURE = {1: 2.0, 2: 2.0 * np.pi, 3: 4.0 * np.pi}  # dV = MEASURE[j] r^(j-1) dr, j=1 both sides

# Kamm & Timmes (2007), LA-UR-07-2849, Table 4 (gamma = 1.4), as transcribed in the
# tests of lanl/ExactPack (exactpack/tests/test_sedov_doebling.py): the kinetic and
# thermal energy integrals J1, J2 and alpha.  Their planar alpha counts one side of the
# plane only, i.e. half of sedov_alpha(1.4, 1).
KAMM_TIMMES_TABLE4 = {
    1: ("0.197928", "0.175834", "0.538548"),
    2: ("0.0654053", "0.0495650", "0.984041"),
    3: ("0.0296269", "0.0211647", "0.851060"),
}
# Kinetic energy = KINETIC_FACTOR[j] * J1 * rho0 R^(j+2) / t^2 (from their alpha formulas:
# planar J1/2 per side, otherwise (j-1) pi J1), with our two-sided planar convention.
KINETIC_FACTOR = {1: 1.0, 2: np.pi, 3: 2.0 * np.pi}

# Kamm & Timmes (2007) Tables 1-3 (gamma = 1.4), same transcription: lambda = r/R and
# the scaled profiles u/u2, rho/rho2, p/p2 behind the shock, four rows per geometry.
KAMM_TIMMES_PROFILES = {
    1: [
        (0.9797, 0.9699, 0.8620, 0.9159),
        (0.7419, 0.6677, 0.2201, 0.4905),
        (0.4912, 0.4244, 0.0641, 0.4037),
        (0.1040, 0.0891, 0.0013, 0.3900),
    ],
    2: [
        (0.9802, 0.9645, 0.7651, 0.8658),
        (0.7629, 0.6720, 0.0974, 0.4241),
        (0.5180, 0.4448, 0.0123, 0.3760),
        (0.1000, 0.0857, 0.0000, 0.3729),
    ],
    3: [
        (0.9913, 0.9814, 0.8388, 0.9116),
        (0.7950, 0.6952, 0.0620, 0.4021),
        (0.4560, 0.3909, 0.0009, 0.3656),
        (0.1040, 0.0891, 0.0000, 0.3655),
    ],
}


def _half_last_digit(printed: str) -> float:
    """Half a unit in the last printed decimal place: the rounding of the table."""
    return 0.5 * 10.0 ** -len(printed.split(".")[1])


def _simpson(y, h):
    """Composite Simpson's rule on an odd number of equally spaced samples."""
    return h / 3.0 * (y[0] + y[-1] + 4.0 * y[1:-1:2].sum() + 2.0 * y[2:-1:2].sum())


def _integrate_blast(density, radius, points=4000):
    """int_0^R density(r) dV with Simpson's rule, and an error bound.

    The bound is the change on halving the step, not divided by 15: it assumes only
    that the error shrinks on refinement, not the h^4 rate (the profiles carry
    non-integer powers of r at the centre).
    """
    r = np.linspace(0.0, radius, 2 * points + 1)
    h = radius / (2 * points)
    y = density(r)
    fine = _simpson(y, h)
    coarse = _simpson(y[::2], 2 * h)
    return fine, abs(fine - coarse)


# --- an independent solve of the similarity equations (scipy) -------------------------


def _similarity_ode(gamma, j, lam_min=1e-10):
    """Integrate the Sedov similarity ODEs inward from the shock with scipy.

    With lambda = r/R, R ~ t^delta, delta = 2/(j+2), D = dR/dt and u = D U, rho = rho0 G,
    p = rho0 D^2 P, the Euler equations (continuity, momentum, entropy) become, with
    w = U - lambda, kappa = (delta-1)/delta = -j/2 and c^2 = gamma P / G,

        U' = (c^2 ((j-1) U/lambda + 2 kappa/gamma) - kappa U w) / (w^2 - c^2),
        (ln G)' = -(U' + (j-1) U/lambda) / w,   (ln P)' = gamma (ln G)' - 2 kappa / w,

    from the strong-shock state G = (gamma+1)/(gamma-1), U = P = 2/(gamma+1) at
    lambda = 1.  Integrated in x = ln lambda, with the energy integral
    int (G U^2/2 + P/(gamma-1)) lambda^(j-1) d lambda alongside.  Returns the
    solution (dense output in x) and alpha = measure * delta^2 * energy integral.
    """
    kappa = -0.5 * j

    def rhs(x, y):
        lam = np.exp(x)
        u, ln_g, ln_p, _ = y
        w = u - lam
        c2 = gamma * np.exp(ln_p - ln_g)
        du = (c2 * ((j - 1) * u / lam + 2 * kappa / gamma) - kappa * u * w) / (w * w - c2)
        dln_g = -(du + (j - 1) * u / lam) / w
        dln_p = gamma * dln_g - 2 * kappa / w
        energy = (0.5 * np.exp(ln_g) * u * u + np.exp(ln_p) / (gamma - 1)) * lam**j
        return [lam * du, lam * dln_g, lam * dln_p, -energy]

    y0 = [2 / (gamma + 1), np.log((gamma + 1) / (gamma - 1)), np.log(2 / (gamma + 1)), 0.0]
    sol = solve_ivp(
        rhs, [0.0, np.log(lam_min)], y0, method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True
    )
    assert sol.success
    # The centre lambda < lam_min holds energy < P(0)/(gamma-1) lam_min^j/j (G U^2 -> 0
    # there, P <= 2/(gamma+1)): below 2e-10 of alpha for j = 1 and far less otherwise.
    delta = 2.0 / (j + 2)
    return sol, MEASURE[j] * delta**2 * sol.y[3, -1]


@pytest.mark.parametrize("j", GEOMETRIES)
@pytest.mark.parametrize("gamma", GAMMAS)
def test_alpha_matches_independent_ode_solve(gamma, j):
    _, alpha = _similarity_ode(gamma, j)
    # ODE at rtol 1e-12 over 23 e-folds of lambda, plus the < 2e-10 centre left out
    # (observed: 7e-11 for j = 1, 1e-13 otherwise).
    assert sedov_alpha(gamma, j) == pytest.approx(alpha, rel=1e-8)


@pytest.mark.parametrize("j", GEOMETRIES)
@pytest.mark.parametrize("gamma", [1.2, 1.7])
def test_profiles_match_independent_ode_solve(gamma, j):
    sol, _ = _similarity_ode(gamma, j)
    lam = np.array([1.0, 0.999, 0.99, 0.95, 0.9, 0.8, 0.6, 0.4, 0.2, 0.05])
    u_ode, ln_g, ln_p, _ = sol.sol(np.log(lam))
    t, energy, rho0 = 0.7, 2.5, 1.3
    big_r = shock_radius(energy, rho0, t, gamma, j)
    speed = 2.0 * big_r / ((j + 2) * t)
    rho, u, p = sedov_solution(lam * big_r, t, energy, rho0, gamma, j)
    # The ODE's global error (local error control at rtol 1e-12) reaches 3e-9 in ln G
    # where G falls by ~40 e-folds (j = 3, gamma = 1.2) and 1e-10 in U; our side is
    # bisected to double precision.  ln rho is compared absolutely because rho spans
    # many decades near the centre.
    np.testing.assert_allclose(np.log(rho / rho0), ln_g, rtol=0, atol=1e-8)
    np.testing.assert_allclose(u / speed, u_ode, rtol=1e-8)
    np.testing.assert_allclose(p / (rho0 * speed**2), np.exp(ln_p), rtol=1e-8)


# --- published values ----------------------------------------------------------------


@pytest.mark.parametrize("j", GEOMETRIES)
def test_energy_split_matches_kamm_timmes_table4(j):
    gamma, t, rho0, energy = 1.4, 1.0, 1.0, 1.0
    big_r = shock_radius(energy, rho0, t, gamma, j)

    def kinetic(r):
        rho, u, _ = sedov_solution(r, t, energy, rho0, gamma, j)
        return 0.5 * rho * u * u * MEASURE[j] * r ** (j - 1)

    def thermal(r):
        _, _, p = sedov_solution(r, t, energy, rho0, gamma, j)
        return p / (gamma - 1) * MEASURE[j] * r ** (j - 1)

    unit = rho0 * big_r ** (j + 2) / t**2
    kinetic_total, kinetic_error = _integrate_blast(kinetic, big_r)
    thermal_total, _ = _integrate_blast(thermal, big_r)
    j1_printed, j2_printed, alpha_printed = KAMM_TIMMES_TABLE4[j]
    j1 = kinetic_total / (unit * KINETIC_FACTOR[j])
    assert abs(j1 - float(j1_printed)) <= _half_last_digit(j1_printed) + kinetic_error
    # Their J2, whose integrand in their variable V has an integrable singularity at the
    # centre, is presumably under-resolved there: it is low by 4.4e-4, 4.1e-5, 1.8e-5 of
    # itself (j = 1, 2, 3) against the value on which our quadrature and the independent
    # ODE solve agree to 1e-8.  So J2 and alpha are held to 5e-4 only (and J2 must be
    # the low one); the often quoted 0.5385, 0.9840, 0.8510 are their alphas rounded,
    # while ours round to 0.5387, 0.9841, 0.8511.
    j2 = thermal_total * (gamma - 1) / (unit * 2 * KINETIC_FACTOR[j])
    assert 0 < j2 - float(j2_printed) < 5e-4 * j2
    alpha = sedov_alpha(gamma, j) / (2.0 if j == 1 else 1.0)  # theirs is one-sided for j = 1
    assert alpha == pytest.approx(float(alpha_printed), rel=5e-4)


def test_spherical_alpha_matches_other_sources():
    alpha = sedov_alpha(1.4, 3)
    # lanl/ExactPack (exactpack/solvers/sedov/__init__.py): E = 0.851072 puts the
    # gamma = 1.4 spherical shock at r = 1 at t = 1 for rho0 = 1, i.e. that is alpha.
    assert abs(alpha - 0.851072) <= _half_last_digit("0.851072")
    # Landau & Lifshitz, Fluid Mechanics, section 106: R = xi0 (E t^2/rho0)^(1/5) with
    # xi0 = 1.033 for gamma = 7/5, so alpha = xi0^-5; the rounding of xi0 moves alpha
    # by up to 5 alpha/xi0 * 5e-4.
    assert alpha == pytest.approx(1.033**-5, abs=5 * alpha / 1.033 * 5e-4)


@pytest.mark.parametrize("j", GEOMETRIES)
def test_profiles_match_kamm_timmes_tables(j):
    gamma, t, rho0, energy = 1.4, 1.0, 1.0, 1.0
    big_r = shock_radius(energy, rho0, t, gamma, j)
    speed = 2.0 * big_r / ((j + 2) * t)
    post = np.array([2 * speed / (gamma + 1), rho0 * (gamma + 1) / (gamma - 1)])
    post = np.append(post, 2 * rho0 * speed**2 / (gamma + 1))

    def scaled(lam):
        rho, u, p = sedov_solution(lam * big_r, t, energy, rho0, gamma, j)
        return np.array([u, rho, p]) / post[:, None]

    table = np.array(KAMM_TIMMES_PROFILES[j])
    lam, published = table[:, 0], table[:, 1:].T
    # Each printed entry is rounded to 4 decimals, and so is its lambda: allow half a
    # unit for the value plus the slope (central difference) times half a unit of lambda.
    slope = (scaled(lam + 1e-6) - scaled(lam - 1e-6)) / 2e-6
    assert np.all(np.abs(scaled(lam) - published) <= 5e-5 + 5e-5 * np.abs(slope))


# --- shock jump and conservation -------------------------------------------------------


@pytest.mark.parametrize("j", GEOMETRIES)
@pytest.mark.parametrize("gamma", GAMMAS)
def test_strong_shock_jump(gamma, j):
    t, energy, rho0 = 0.8, 3.0, 0.7
    big_r = shock_radius(energy, rho0, t, gamma, j)
    dt = 1e-4 * t
    speed = (
        shock_radius(energy, rho0, t + dt, gamma, j) - shock_radius(energy, rho0, t - dt, gamma, j)
    ) / (2 * dt)
    rho, u, p = sedov_solution([big_r, big_r * (1 + 1e-9)], t, energy, rho0, gamma, j)
    # The central difference errs by R''' dt^2 / 6 ~ 1e-9 D for R ~ t^(2/(j+2)) (and
    # rounding ~ 1e-12): 1e-8 on u and p.  rho just behind is b g(1) = b exactly but for
    # the bisection's last bit.
    assert rho[0] == pytest.approx(rho0 * (gamma + 1) / (gamma - 1), rel=1e-12)
    assert u[0] == pytest.approx(2 * speed / (gamma + 1), rel=1e-8)
    assert p[0] == pytest.approx(2 * rho0 * speed**2 / (gamma + 1), rel=1e-8)
    assert (rho[1], u[1], p[1]) == (rho0, 0.0, 0.0)


@pytest.mark.parametrize("j", GEOMETRIES)
@pytest.mark.parametrize("gamma", GAMMAS)
def test_energy_and_mass_conservation(gamma, j):
    t, energy, rho0 = 0.5, 2.0, 1.5
    big_r = shock_radius(energy, rho0, t, gamma, j)

    def energy_density(r):
        rho, u, p = sedov_solution(r, t, energy, rho0, gamma, j)
        return (p / (gamma - 1) + 0.5 * rho * u * u) * MEASURE[j] * r ** (j - 1)

    def mass_density(r):
        return sedov_solution(r, t, energy, rho0, gamma, j)[0] * MEASURE[j] * r ** (j - 1)

    total, error = _integrate_blast(energy_density, big_r)
    # sedov_alpha stops when two Simpson estimates agree to 1e-13: allow 1e-12 for it.
    assert abs(total - energy) <= error + 1e-12 * energy
    assert error < 1e-7 * energy  # the check is not vacuous
    mass, error = _integrate_blast(mass_density, big_r)
    swept = rho0 * MEASURE[j] * big_r**j / j
    assert abs(mass - swept) <= error
    assert error < 1e-7 * swept


def test_sedov_rejects_uncovered_cases():
    with pytest.raises(ValueError):
        sedov_alpha(2.0, 3)
    with pytest.raises(ValueError):
        sedov_alpha(1.4, 4)
    with pytest.raises(ValueError):
        sedov_solution([0.5], 0.0, 1.0, 1.0, 1.4, 3)


# --- Noh -------------------------------------------------------------------------------


@pytest.mark.parametrize(("j", "density"), [(1, 4.0), (2, 16.0), (3, 64.0)])
def test_noh_post_shock_state(j, density):
    t = 0.6
    shock = t / 3.0  # D = (5/3 - 1)/2 for u0 = 1
    rho, u, p = noh_solution([0.0, 0.5 * shock, shock * (1 - 1e-12)], t, 1.0, 1.0, 5 / 3, j)
    # Only floating-point rounding separates these from the exact numbers.
    np.testing.assert_allclose(rho, density, rtol=1e-14)
    np.testing.assert_array_equal(u, 0.0)
    np.testing.assert_allclose(p, density / 3.0, rtol=1e-14)
    rho, u, p = noh_solution([shock * (1 + 1e-12), 1.0], t, 1.0, 1.0, 5 / 3, j)
    # Just ahead: the 1e-12 offset moves (1 + t/r)^(j-1) by < 2e-12 of itself.
    np.testing.assert_allclose(rho, (1 + t / np.array([shock, 1.0])) ** (j - 1), rtol=1e-11)
    np.testing.assert_array_equal(u, -1.0)
    np.testing.assert_array_equal(p, 0.0)


@pytest.mark.parametrize("j", GEOMETRIES)
@pytest.mark.parametrize("gamma", GAMMAS)
def test_noh_rankine_hugoniot(gamma, j):
    t, rho0, u0 = 0.9, 1.7, 2.3
    speed = noh_shock_speed(u0, gamma)
    shock = speed * t
    rho, u, p = noh_solution([shock, np.nextafter(shock, np.inf)], t, rho0, u0, gamma, j)
    m = rho * (u - speed)  # mass flux through the shock, each side
    e = p / ((gamma - 1) * rho)
    # Fluxes of mass, momentum, energy in the shock frame are equal on both sides, to
    # rounding of quantities of order one.
    assert m[0] == pytest.approx(m[1], rel=1e-13)
    assert m[0] * (u[0] - speed) + p[0] == pytest.approx(m[1] * (u[1] - speed) + p[1], rel=1e-13)
    enthalpy = e + p / rho + 0.5 * (u - speed) ** 2
    assert enthalpy[0] == pytest.approx(enthalpy[1], rel=1e-13)


@pytest.mark.parametrize("j", GEOMETRIES)
def test_noh_mass_and_energy_balance(j):
    gamma, rho0, u0, t, r_out = 5 / 3, 1.0, 1.0, 0.6, 1.0
    shock = noh_shock_speed(u0, gamma) * t
    nodes, weights = np.polynomial.legendre.leggauss(8)

    def gauss(values, a, b):
        """8-point Gauss-Legendre rule over [a, b] of each row of values(x)."""
        return 0.5 * (b - a) * values(0.5 * (b - a) * nodes + 0.5 * (a + b)) @ weights

    def contents(r):
        rho, u, p = noh_solution(r, t, rho0, u0, gamma, j)
        dv = MEASURE[j] * r ** (j - 1)
        return np.array([rho * dv, (p / (gamma - 1) + 0.5 * rho * u * u) * dv])

    def inflow(times):
        states = [noh_solution(r_out, s, rho0, u0, gamma, j) for s in times]
        rho, u, _ = np.array(states).T
        flux = -rho * u * MEASURE[j] * r_out ** (j - 1)  # inward mass flux through r_out
        return np.array([flux, 0.5 * u * u * flux])  # p = 0 there: no pressure work

    # Gauss nodes never sit on the shock, and on each side of it rho r^(j-1) is a
    # polynomial of degree j - 1 <= 2 in r, as is rho(r_out, t) in t: the rule (exact to
    # degree 15) leaves only rounding.
    at_t = gauss(contents, 0.0, shock) + gauss(contents, shock, r_out)
    initial = np.array([rho0, 0.5 * rho0 * u0**2]) * MEASURE[j] * r_out**j / j
    np.testing.assert_allclose(at_t, initial + gauss(inflow, 0.0, t), rtol=1e-13)
