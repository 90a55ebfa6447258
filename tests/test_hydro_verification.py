"""Grid hydro against exact solutions and conservation laws (DESIGN.md, "What
'correct' means here"): Sod's tube, the paper's steady shock, a closed box,
and a uniform stream."""

from pathlib import Path

import numpy as np
import pytest
from simulate import CONFIGS, cell_centres_x, cell_field, load, run

from spsim.compare.exact.riemann import GasState, cell_average, riemann_solution
from spsim.compare.metrics import crossing_position, l1_error, observed_orders
from spsim.run import OutputSchedule, history_row, prepare, time_steps

SOD = CONFIGS / "sod.toml"
SOD_LEFT = GasState(1.0, 0.0, 1.0, 1.4)
SOD_RIGHT = GasState(0.125, 0.0, 0.1, 1.4)


def sod_l1_density_error(cells: int) -> float:
    """L1 error of the density at t = 0.2 against the cell-averaged exact solution."""
    sim = run(SOD, [f"mesh.cells=[{cells},4]", f"mesh.y=[0.0,{4.0 / cells}]"])
    rho = cell_field(sim)
    assert np.ptp(rho, axis=1).max() < 1e-12  # the four rows stay identical
    edges = sim.mesh.x_nodes
    exact = cell_average(
        lambda x, t: riemann_solution(SOD_LEFT, SOD_RIGHT, x, t, x0=0.5), edges, 0.2
    )[0]
    return l1_error(rho[:, 0], exact, np.diff(edges))


def test_sod_converges_to_the_exact_solution():
    """Observed order >= 0.8 between 100/200/400 cells; < 0.006 at the shipped 200.

    Measured (scripts/verify.py): 0.00393, 0.00222, 0.00112 -> orders 0.83, 0.98.
    Discontinuities limit any scheme to order 1 in L1; the contact, smeared
    without compression, pulls it below that.
    """
    cells = [100, 200, 400]
    errors = [sod_l1_density_error(n) for n in cells]
    orders = observed_orders(cells, errors)
    assert errors[1] < 0.006
    assert np.all(orders >= 0.8), (errors, orders)


def test_first_order_remap_is_less_accurate():
    """The remap_order option reaches the kernels: donor cell smears more."""
    second = sod_l1_density_error(100)
    sim = run(SOD, ["mesh.cells=[100,4]", "mesh.y=[0.0,0.04]", "hydro.remap_order=1"])
    edges = sim.mesh.x_nodes
    exact = cell_average(
        lambda x, t: riemann_solution(SOD_LEFT, SOD_RIGHT, x, t, x0=0.5), edges, 0.2
    )[0]
    first = l1_error(cell_field(sim)[:, 0], exact, np.diff(edges))
    assert first > 1.3 * second


def test_paper_steady_shock():
    """Paper test 2 at t = 10: shock at x = 40 (exact), plateau rho = 2."""
    sim = run(CONFIGS / "paper" / "test2_steady_shock.toml")
    rho = cell_field(sim)
    x = cell_centres_x(sim)
    assert np.ptp(rho, axis=1).max() < 1e-12
    profile = rho[:, 0]
    # Shock position: where the profile crosses the mid density 1.5.
    assert abs(crossing_position(x, profile, 1.5) - 40.0) <= sim.mesh.dx
    # The plateau between the start-up error (carried with the flow to x = u t = 20)
    # and the shock's own profile.
    plateau = profile[(x >= 24.0) & (x <= 38.0)]
    assert np.all(np.abs(plateau - 2.0) <= 0.01 * 2.0)
    assert profile.max() < 2.0 * 1.01  # overshoot (measured: 0.19 %)
    assert np.all(profile[x > 42.0] == pytest.approx(1.0, abs=1e-12))  # nothing ahead


def test_closed_box_conserves_mass_and_energy():
    """Blast in an all-wall box, 500 cycles: mass and total energy to round-off."""
    deck = CONFIGS / "verification" / "blast_box.toml"
    sim = run(deck, ["mesh.cells=[32,32]", "run.t_end=100.0"], cycles=1)
    start = history_row(sim)
    sim = run(deck, ["mesh.cells=[32,32]", "run.t_end=100.0"], cycles=500)
    end = history_row(sim)
    assert end["cycle"] == 500
    assert end["mass"] == pytest.approx(start["mass"], rel=1e-12)
    assert end["total_energy"] == pytest.approx(start["total_energy"], rel=1e-12)
    assert end["kinetic_energy"] > 0.01 * end["total_energy"]  # something did move


def test_energy_fix_is_what_conserves_energy():
    """Without the remap's kinetic-energy fix the same box loses energy (CloverLeaf's scheme)."""
    deck = CONFIGS / "verification" / "blast_box.toml"
    overrides = ["mesh.cells=[32,32]", "run.t_end=100.0", "hydro.conserve_total_energy=false"]
    start = history_row(run(deck, overrides, cycles=1))
    end = history_row(run(deck, overrides, cycles=200))
    assert end["total_energy"] < start["total_energy"] * (1.0 - 1e-4)


COLD_STREAM = {
    "run": {"t_end": 0.015},
    "mesh": {"x": [0.0, 1.0], "y": [0.0, 0.1], "cells": [20, 2]},  # walls all round
    "material": [{"name": "gas", "eos": {"kind": "ideal_gas", "gamma": 1.4},
                  "particles": {"per_cell": 4}}],
    "region": [{"material": "gas", "shape": {"kind": "everywhere"}, "rho": 1.0, "p": 1e-3,
                "u": [10.0, 0.0]}],
}  # fmt: skip


@pytest.mark.parametrize("method", ["egak", "sp"])
def test_a_cold_gas_leaving_a_wall_keeps_its_energy_positive(method):
    """A cold gas (Mach 370) pulling away from a wall: where the second-order momentum
    remap makes kinetic energy, the energy fix took it from the heat, down to e = -3.5
    (P = -0.24) from 0.0025.  The heat now stops at the cold curve (zero): e >= 0 in
    every cell and cycle, and total energy less what that floor added is conserved."""
    deck = load({**COLD_STREAM, "run": {**COLD_STREAM["run"], "method": method}})
    sim = prepare(deck, Path("test.toml"))
    start = history_row(sim)
    lowest = np.inf
    for _ in time_steps(sim, OutputSchedule(deck.output, deck.run.t_end)):
        lowest = min(lowest, sim.state.mat_energy0[(0, *sim.mesh.interior)].min())
    end = history_row(sim)
    assert lowest >= 0.0
    assert end["floor_energy"] > 1e-3 * start["total_energy"]  # the floor did act
    assert end["total_energy"] - end["floor_energy"] == pytest.approx(
        start["total_energy"], rel=1e-13
    )


UNIFORM_STREAM = {
    "run": {"t_end": 2.0},  # the stream crosses the box twice
    "mesh": {"x": [0.0, 1.0], "y": [0.0, 1.0], "cells": [16, 12]},
    "boundary": {
        "xmin": {"kind": "inflow", "material": "gas", "rho": 1.3, "p": 0.7, "u": [1.0, 0.5]},
        "ymin": {"kind": "inflow", "material": "gas", "rho": 1.3, "p": 0.7, "u": [1.0, 0.5]},
        "xmax": {"kind": "outflow"},
        "ymax": {"kind": "outflow"},
    },
    "material": [{"name": "gas", "eos": {"kind": "ideal_gas", "gamma": 1.4}}],
    "region": [
        {"material": "gas", "shape": {"kind": "everywhere"}, "rho": 1.3, "p": 0.7, "u": [1.0, 0.5]}
    ],
}


def test_uniform_stream_stays_uniform():
    """A uniform state flowing diagonally through inflow/outflow sides is a steady solution."""
    sim = run(UNIFORM_STREAM)
    assert sim.state.time == 2.0
    np.testing.assert_allclose(cell_field(sim, "density0"), 1.3, rtol=1e-13)
    np.testing.assert_allclose(cell_field(sim, "energy0"), 0.7 / (0.4 * 1.3), rtol=1e-13)
    nodes = sim.mesh.nodes
    np.testing.assert_allclose(sim.state.xvel0[nodes], 1.0, rtol=1e-13)
    np.testing.assert_allclose(sim.state.yvel0[nodes], 0.5, rtol=1e-13)


def gas_column(cells: int, p_out: float) -> dict:
    """Gas at rest (rho = 1, p = 1) between a wall at x = 0 and a pressure side at x = 1."""
    return {
        "run": {"t_end": 0.2},
        "mesh": {"x": [0.0, 1.0], "y": [0.0, 4.0 / cells], "cells": [cells, 4]},
        "boundary": {"xmax": {"kind": "pressure", "p": p_out}},
        "material": [{"name": "gas", "eos": {"kind": "ideal_gas", "gamma": 1.4}}],
        "region": [{"material": "gas", "shape": {"kind": "everywhere"}, "rho": 1.0, "p": 1.0}],
    }


def test_pressure_boundary_at_the_gas_pressure_is_an_equilibrium():
    sim = run(gas_column(50, 1.0))
    np.testing.assert_array_equal(cell_field(sim), 1.0)
    assert np.all(sim.state.xvel0 == 0.0)


def test_pressure_boundary_at_zero_is_a_free_surface():
    """Expansion into p = 0: the exact centred rarefaction into vacuum, sonic at x = 1.

    Measured L1 density errors over x <= 0.95: 0.00224, 0.00119, 0.00059 at
    50/100/200 cells (orders 0.91, 1.01).  The cells next to the boundary are
    excluded: their error (a few cells wide) does not converge smoothly.
    """
    gamma, c0 = 1.4, np.sqrt(1.4)

    def vacuum_fan(x, t):
        s = (x - 1.0) / t
        c = 2.0 / (gamma + 1.0) * (c0 - 0.5 * (gamma - 1.0) * s)
        return np.where(s < -c0, 1.0, (c / c0) ** (2.0 / (gamma - 1.0)))

    cells, errors = [50, 100, 200], []
    for n in cells:
        sim = run(gas_column(n, 0.0))
        x = cell_centres_x(sim)
        rho = cell_field(sim)[:, 0]
        assert np.all((rho > 0.0) & (rho <= 1.0))
        keep = x <= 0.95
        widths = np.diff(sim.mesh.x_nodes)[keep]
        errors.append(l1_error(rho[keep], vacuum_fan(x[keep], 0.2), widths))
    assert np.all(observed_orders(cells, errors) >= 0.85), errors
