#!/usr/bin/env python
"""Verification figures of the multi-material grid hydro (egak), as quoted in issue notes.

    python scripts/verify_multimaterial.py            # everything (a few minutes)
    python scripts/verify_multimaterial.py test4      # one section: tube, cross, vacuum,
                                                      # sedov, test3, noh, test4

Two-gamma tube; test 1's translated cross at 30^2/60^2/120^2; expansion into
vacuum; Sedov rz; test 3's symmetry (rz and planar); Noh rz; test 4's
largest mean gas density at 110^2 and 220^2.
"""

import sys
from pathlib import Path

import numpy as np

from spsim.compare.exact.riemann import GasState, star_state
from spsim.compare.exact.sedov import shock_radius
from spsim.compare.metrics import front_radius, l1_error, observed_orders, shell_statistics
from spsim.compare.problem import MIXED
from spsim.deck import Deck, load_deck
from spsim.run import OutputSchedule, history_row, prepare, time_steps

# Test 4's converged peak of the mean gas density, from a 1D spherical Lagrangian run
# (DESIGN.md, "EOS"; the paper's "about 25").
REFERENCE_1D = 25.1
ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
sys.path.insert(0, str(ROOT / "tests"))
from test_multimaterial import cross_fraction, vacuum_tube  # noqa: E402


def run(path_or_dict, overrides=()):
    """Run a deck in memory; returns the simulation and its history rows."""
    if isinstance(path_or_dict, dict):
        deck = Deck.model_validate(path_or_dict)
    else:
        deck = load_deck(path_or_dict, overrides)
    sim = prepare(deck, Path("deck.toml"))
    rows = [history_row(sim)]
    for _ in time_steps(sim, OutputSchedule(deck.output, deck.run.t_end)):
        rows.append(history_row(sim))
    return sim, rows


def interior(sim, array):
    return array[sim.mesh.interior]


def drift(rows, name):
    return (rows[-1][name] - rows[0][name]) / rows[0][name]


def tube() -> None:
    sim, rows = run(CONFIGS / "two_gamma_tube.toml")
    p_star, u_star = star_state(GasState(1.0, 0.0, 1.0, 1.4), GasState(0.125, 0.0, 0.1, 5 / 3))
    beta = interior(sim, sim.state.fraction[0])[:, 0]
    contact = beta.sum() * sim.mesh.dx
    x = 0.5 * (sim.mesh.x_nodes[1:] + sim.mesh.x_nodes[:-1])
    pressure = interior(sim, sim.state.pressure)[:, 0]
    plateau = pressure[(x > contact - 0.1) & (x < contact + 0.05)]
    mixed = np.count_nonzero((beta > 0) & (beta < 1))
    print("Two-gamma tube, 200 cells, t = 0.2:")
    exact = 0.5 + 0.2 * u_star
    off = abs(contact - exact) / sim.mesh.dx
    print(f"  contact {contact:.5f} (exact {exact:.5f}; {off:.2f} cells), mixed cells {mixed}")
    print(f"  pressure plateau within {100 * np.abs(plateau / p_star - 1).max():.3f} % of p*")
    for name in ("mass_left", "mass_right", "total_energy"):
        print(f"  {name} drift {drift(rows, name):.1e}")


def cross() -> None:
    print("Test 1 (egak), t = 7.08: L1 of the cross's fraction against the exact translation")
    cells, errors = [30, 60, 120], []
    for n in cells:
        sim, _ = run(CONFIGS / "paper" / "test1_cruciform.toml", [f"mesh.cells=[{n},{n}]"])
        beta = interior(sim, sim.state.fraction[1])
        rho = interior(sim, sim.state.density0)
        exact = cross_fraction(sim.mesh.x_nodes, sim.mesh.y_nodes, 7.08)
        errors.append(np.sum(np.abs(beta - exact)) * sim.mesh.dx * sim.mesh.dy)
        mixed = np.count_nonzero((beta > MIXED) & (beta < 1 - MIXED))
        exact_mixed = np.count_nonzero((exact > MIXED) & (exact < 1 - MIXED))
        print(f"  {n:3d}^2: L1 {errors[-1]:.4f}, mixed cells {mixed} (exact {exact_mixed}), "
              f"fraction in [{beta.min():.1e}, 1 + {beta.max() - 1:.1e}], "
              f"density in [1 - {1 - rho.min():.1e}, 10 + {rho.max() - 10:.1e}]")  # fmt: skip
    print(f"  observed orders {', '.join(f'{o:.2f}' for o in observed_orders(cells, errors))}")


def vacuum() -> None:
    gamma, c0, t = 1.4, np.sqrt(1.4), 0.08
    cells, errors = [100, 200, 400], []
    for n in cells:
        sim, rows = run(vacuum_tube(n))
        x = 0.5 * (sim.mesh.x_nodes[1:] + sim.mesh.x_nodes[:-1])
        s = (x - 0.5) / t
        c = np.clip(2.0 / (gamma + 1.0) * (c0 - 0.5 * (gamma - 1.0) * s), 0.0, None)
        exact = np.where(s < -c0, 1.0, (c / c0) ** (2.0 / (gamma - 1.0)))
        rho = interior(sim, sim.state.density0)[:, 0]
        errors.append(l1_error(rho, exact, np.diff(sim.mesh.x_nodes)))
        print(f"  vacuum {n}: L1 {errors[-1]:.5f}, gas mass drift {drift(rows, 'mass_gas'):.1e}")
    print(f"  observed orders {', '.join(f'{o:.2f}' for o in observed_orders(cells, errors))}")


def blast_front(sim, background=1.0):
    xc, yc = sim.mesh.cell_centres()
    radius = np.hypot(xc, yc)
    rho = interior(sim, sim.state.density0)
    edges = np.arange(0.0, radius.max(), sim.mesh.dx / 2)
    stats = shell_statistics(radius, rho, edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    filled = stats[:, 0] > 0
    return front_radius(centres[filled], stats[filled, 1], background), stats, centres, rho


def sedov() -> None:
    sim, rows = run(CONFIGS / "verification" / "sedov_rz.toml")
    front, _, _, rho = blast_front(sim)
    exact = shock_radius(0.851072, 1.0, 1.0, 1.4, 3)
    print(f"Sedov rz 120^2, t = 1: front {front:.4f} (exact {exact:.4f}; "
          f"{(front - exact) / sim.mesh.dx:.2f} cells), peak density {rho.max():.3f} (exact 6), "
          f"energy drift {drift(rows, 'total_energy'):.1e}")  # fmt: skip


def test3() -> None:
    for name, j, energy in (
        ("test3_point_explosion", 3, 4.0 / 3.0 * np.pi * 0.1**3),
        ("test3_point_explosion_planar", 2, np.pi * 0.1**2),
    ):
        sim, _ = run(CONFIGS / "paper" / f"{name}.toml")
        front, stats, centres, rho = blast_front(sim)
        exact = shock_radius(energy, 1.0, 100.0, 1.4, j)
        behind = (stats[:, 0] > 0) & (centres > 0.3 * exact) & (centres < 0.85 * exact)
        spread = stats[behind, 3] - stats[behind, 2]
        print(f"{name}: front {front:.3f} (Sedov {exact:.3f}; {(front - exact) / sim.mesh.dx:.2f} "
              f"cells), peak density {rho.max():.3f}; shells of width dx/2 in "
              f"[0.3 R, 0.85 R]: max (max - min) {spread.max():.3f}, "
              f"max std {np.nanmax(stats[behind, 4]):.3f}")  # fmt: skip


def noh() -> None:
    sim, _ = run(CONFIGS / "verification" / "noh_rz.toml")
    xc, yc = sim.mesh.cell_centres()
    radius = np.hypot(xc, yc)
    rho = interior(sim, sim.state.density0)
    behind = (radius > 0.05) & (radius < 0.18)
    print(f"Noh rz 100^2, t = 0.6: density for 0.05 < r < 0.18 mean {rho[behind].mean():.2f}, "
          f"min {rho[behind].min():.2f}, max {rho[behind].max():.2f} (exact 64); "
          f"near the centre (r < 0.05) {rho[radius < 0.05].mean():.2f}")  # fmt: skip


def test4() -> None:
    cells, peaks = [55, 110, 220], []
    for n in cells:
        sim, rows = run(CONFIGS / "paper" / "test4_converging_shell.toml",
                        [f"mesh.cells=[{n},{n}]"])  # fmt: skip
        mean = np.array([r["gas_mean_density"] for r in rows])
        times = np.array([r["time"] for r in rows])
        k = int(np.argmax(mean))
        peaks.append(mean[k])
        print(f"Test 4 (egak) {n}^2: max mean gas density {mean[k]:.3f} at t = {times[k]:.4f}; "
              f"gas mass drift {drift(rows, 'mass_gas'):.1e}, "
              f"shell mass drift {drift(rows, 'mass_shell'):.1e}, "
              f"energy drift {drift(rows, 'total_energy'):.1e}")  # fmt: skip
    errors = [REFERENCE_1D - peak for peak in peaks]
    print(
        f"  below the 1D reference {REFERENCE_1D}: {np.round(errors, 3)}; "
        f"orders {np.round(observed_orders(cells, errors), 2)}"
    )


SECTIONS = {"tube": tube, "cross": cross, "vacuum": vacuum, "sedov": sedov, "test3": test3,
            "noh": noh, "test4": test4}  # fmt: skip

if __name__ == "__main__":
    for section in sys.argv[1:] or SECTIONS:
        SECTIONS[section]()
