"""EOS kernels: pressure against the documented formulas, sound speed against
finite differences of the pressure, and the p -> e inversion."""

import numpy as np
import pytest

from spsim.eos import IdealGas, MieGruneisen, energy_floors, floored

# Paper test 4's shell (rho0 = 10, c0 = 4, n = 5, gamma = 2), with and without tension.
SHELL = {"rho0": 10.0, "c0": 4.0, "n": 5.0, "gamma": 2.0}


def evaluate(eos, rho, e):
    rho = np.atleast_1d(np.asarray(rho, dtype=float))
    e = np.broadcast_to(np.asarray(e, dtype=float), rho.shape).copy()
    p, c = np.zeros_like(rho), np.zeros_like(rho)
    eos.update(rho, e, p, c)
    return p, c


def isentropic_sound_speed2(eos, rho, e, h=1e-5):
    """c^2 = (dP/drho)_e + P / rho^2 (dP/de)_rho by central differences (relative step h)."""
    dr, de = h * rho, h * max(abs(e), 1.0)
    p = evaluate(eos, rho, e)[0][0]
    dp_drho = (evaluate(eos, rho + dr, e)[0][0] - evaluate(eos, rho - dr, e)[0][0]) / (2 * dr)
    dp_de = (evaluate(eos, rho, e + de)[0][0] - evaluate(eos, rho, e - de)[0][0]) / (2 * de)
    return dp_drho + p / rho**2 * dp_de


def test_ideal_gas_pressure_and_sound_speed():
    eos = IdealGas(1.4)
    p, c = evaluate(eos, [1.0, 0.125, 2.0], [2.5, 2.0, 0.0])
    np.testing.assert_allclose(p, [1.0, 0.1, 0.0], rtol=1e-15)
    np.testing.assert_allclose(c, [np.sqrt(1.4), np.sqrt(1.4 * 0.8), 0.0], rtol=1e-15)
    assert eos.energy_from_pressure(0.125, 0.1) == pytest.approx(2.0, rel=1e-15)


@pytest.mark.parametrize("tension", [False, True])
@pytest.mark.parametrize(("rho", "e"), [(10.0, 0.0), (14.0, 0.5), (25.0, 3.0), (8.0, 1.0)])
def test_mie_gruneisen_pressure_formula(tension, rho, e):
    eos = MieGruneisen(**SHELL, tension=tension)
    rho0, c0, n, gamma = SHELL["rho0"], SHELL["c0"], SHELL["n"], SHELL["gamma"]
    eta = rho / rho0
    cold = tension or eta >= 1.0
    p_cold = rho0 * c0**2 / n * (eta**n - 1) if cold else 0.0
    # e_c by quadrature of P_c / rho^2 from rho0 (the definition, not the closed form).
    r = np.linspace(rho0, rho, 200_001)
    integrand = rho0 * c0**2 / n * ((r / rho0) ** n - 1) / r**2
    e_cold = np.trapezoid(integrand, r) if cold else 0.0
    p, _ = evaluate(eos, rho, e)
    assert p[0] == pytest.approx(p_cold + (gamma - 1) * rho * (e - e_cold), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("tension", [False, True])
@pytest.mark.parametrize(("rho", "e"), [(10.5, 0.0), (14.0, 0.5), (25.0, 3.0), (8.0, 1.0)])
def test_mie_gruneisen_sound_speed_matches_finite_differences(tension, rho, e):
    eos = MieGruneisen(**SHELL, tension=tension)
    _, c = evaluate(eos, rho, e)
    # Central differences err by O(h^2) ~ 1e-10 relative; round-off by ~1e-16/h ~ 1e-11.
    assert c[0] ** 2 == pytest.approx(isentropic_sound_speed2(eos, rho, e), rel=1e-8)


@pytest.mark.parametrize("tension", [False, True])
def test_mie_gruneisen_energy_from_pressure_round_trips(tension):
    eos = MieGruneisen(**SHELL, tension=tension)
    for rho, p in [(10.0, 0.0), (12.0, 30.0), (9.0, 1.0)]:
        e = eos.energy_from_pressure(rho, p)
        assert evaluate(eos, rho, e)[0][0] == pytest.approx(p, rel=1e-13, abs=1e-12)


def test_mie_gruneisen_reference_state():
    """At rho0 with e = 0 the shell is at zero pressure with sound speed c0."""
    p, c = evaluate(MieGruneisen(**SHELL, tension=False), 10.0, 0.0)
    assert p[0] == 0.0 and c[0] == pytest.approx(4.0, rel=1e-15)


def test_cold_energy_is_the_isentrope_through_rho0():
    """MieGruneisen.cold_energy is e_c: zero at rho0, de_c/drho = P_c / rho^2 (the cold
    curve's pressure, the EOS's pressure at e = e_c), zero below rho0 without tension;
    a gas's cold curve is e = 0."""
    eos = MieGruneisen(rho0=10.0, c0=4.0, n=5.0, gamma=2.0, tension=False)
    rho = np.array([10.0, 12.0, 15.0, 20.0, 8.0])
    cold = eos.cold_energy(rho)
    p, c = np.empty(5), np.empty(5)
    eos.update(rho, cold, p, c)
    assert cold[0] == 0.0 and cold[4] == 0.0
    h = 1e-6
    slope = (eos.cold_energy(rho[1:4] + h) - eos.cold_energy(rho[1:4] - h)) / (2 * h)
    assert slope == pytest.approx(p[1:4] / rho[1:4] ** 2, rel=1e-7)
    assert (IdealGas(1.4).cold_energy(rho) == 0.0).all()


def test_a_heat_gain_stops_at_the_cold_curve():
    """``floored``: a gain (a loss where negative) is added whole while it leaves the
    energy at or above the cold curve (zero for a gas, e_c(rho) for Mie-Grueneisen);
    below, the energy stops there, and an energy already below is not lowered further."""
    metal = MieGruneisen(8.9, 4.0, 4.0, 2.0, False)
    floor = energy_floors([IdealGas(1.4), metal])
    assert floored(floor, 0, 1.0, 0.5, -0.2) == 0.5 + -0.2  # added whole, bit for bit
    assert floored(floor, 0, 1.0, 0.5, -0.7) == 0.0
    assert floored(floor, 0, 1.0, -0.1, -0.2) == -0.1  # already below: not lowered
    assert floored(floor, 0, 1.0, -0.1, 0.3) == -0.1 + 0.3  # a gain always counts
    rho = np.array([9.5])
    cold = metal.cold_energy(rho)[0]
    assert cold > 0.0
    assert floored(floor, 1, 9.5, cold + 0.1, -0.05) == cold + 0.1 + -0.05
    assert floored(floor, 1, 9.5, cold + 0.1, -0.5) == cold
