"""The exact Riemann solver against Toro's published star states and conservation laws."""

import numpy as np
import pytest

from spsim.compare.exact.riemann import GasState, riemann_solution, star_state

# Toro, "Riemann Solvers and Numerical Methods for Fluid Dynamics", table 4.3
# (gamma = 1.4): left (rho, u, p), right (rho, u, p), p*, u* as printed.  (Test 5
# is left out: its inputs are the rounded star states of tests 3 and 4.)
TORO_TESTS = [
    ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), "0.30313", "0.92745"),
    ((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), "0.00189", "0.00000"),
    ((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), "460.894", "19.5975"),
    ((1.0, 0.0, 0.01), (1.0, 0.0, 100.0), "46.0950", "-6.19633"),
]


def _half_last_digit(printed: str) -> float:
    """Half a unit in the last printed decimal place: the rounding of the table."""
    return 0.5 * 10.0 ** -len(printed.split(".")[1])


@pytest.mark.parametrize(("left", "right", "p_star", "u_star"), TORO_TESTS)
def test_star_state_matches_toro(left, right, p_star, u_star):
    p, u = star_state(GasState(*left, 1.4), GasState(*right, 1.4))
    assert abs(p - float(p_star)) <= _half_last_digit(p_star)
    assert abs(u - float(u_star)) <= _half_last_digit(u_star)


def _totals(left, right, t, points=400_000):
    """Mass, momentum, energy in [-2, 2] at time t (midpoint rule), and its error bound."""
    h = 4.0 / points
    x = -2.0 + h * (np.arange(points) + 0.5)
    rho, u, _, e = riemann_solution(left, right, x, t)
    densities = (rho, rho * u, rho * (e + 0.5 * u * u))
    totals = [np.sum(q) * h for q in densities]
    # The midpoint rule errs by at most |jump| h / 2 at each of <= 3 waves
    # (the fan is smooth: its O(h^2) error is far below that).
    bounds = [3 * np.ptp(q) * h / 2 for q in densities]
    return totals, bounds


@pytest.mark.parametrize("gammas", [(1.4, 1.4), (1.4, 5.0 / 3.0), (3.0, 1.2)])
def test_solution_conserves_mass_momentum_energy(gammas):
    """In [-2, 2] the totals at t equal the initial ones plus the boundary fluxes."""
    left = GasState(1.0, 0.3, 1.0, gammas[0])
    right = GasState(0.125, -0.2, 0.1, gammas[1])
    t = 0.4

    def conserved(s):
        energy = s.rho * (s.p / ((s.gamma - 1.0) * s.rho) + 0.5 * s.u**2)
        return np.array([s.rho, s.rho * s.u, energy])

    def flux(s):
        energy = s.rho * (s.p / ((s.gamma - 1.0) * s.rho) + 0.5 * s.u**2)
        return np.array([s.rho * s.u, s.rho * s.u**2 + s.p, s.u * (energy + s.p)])

    expected = 2.0 * (conserved(left) + conserved(right)) + t * (flux(left) - flux(right))
    totals, bounds = _totals(left, right, t)
    for total, want, bound in zip(totals, expected, bounds, strict=True):
        assert abs(total - want) <= bound


def test_sod_profile_features():
    """Sod at t = 0.2: plateau values and wave positions of the textbook solution."""
    left, right = GasState(1.0, 0.0, 1.0, 1.4), GasState(0.125, 0.0, 0.1, 1.4)
    x = np.array([0.1, 0.6, 0.75, 0.95])
    rho, u, p, _ = riemann_solution(left, right, x, 0.2, x0=0.5)
    assert rho[0] == 1.0 and rho[-1] == 0.125
    assert rho[1] == pytest.approx(0.42632, abs=5e-6)
    assert rho[2] == pytest.approx(0.26557, abs=5e-6)
    assert u[1] == u[2] == pytest.approx(0.92745, abs=5e-6)
    assert p[1] == p[2] == pytest.approx(0.30313, abs=5e-6)
