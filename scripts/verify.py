#!/usr/bin/env python
"""Verification figures of the grid hydro, as quoted in issue notes.

    python scripts/verify.py

Prints: Sod's L1 density error against the exact solution at 100/200/400
cells with observed orders; the paper's steady shock (test 2) position,
plateau and overshoot at t = 10; mass and total-energy drift of a blast in a
closed box over 500 cycles.
"""

from pathlib import Path

import numpy as np

from spsim.compare.exact.riemann import GasState, cell_average, riemann_solution
from spsim.compare.metrics import crossing_position, l1_error, observed_orders
from spsim.deck import load_deck
from spsim.run import history_row, run_in_memory

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def density(sim):
    return sim.state.density0[sim.mesh.interior][:, 0]


def sod() -> None:
    left, right = GasState(1.0, 0.0, 1.0, 1.4), GasState(0.125, 0.0, 0.1, 1.4)
    cells, errors = [100, 200, 400], []
    for n in cells:
        deck = load_deck(CONFIGS / "sod.toml", [f"mesh.cells=[{n},4]", f"mesh.y=[0.0,{4 / n}]"])
        sim = run_in_memory(deck, Path("sod.toml"))
        edges = sim.mesh.x_nodes
        exact = cell_average(lambda x, t: riemann_solution(left, right, x, t, 0.5), edges, 0.2)
        errors.append(l1_error(density(sim), exact[0], np.diff(edges)))
    orders = observed_orders(cells, errors)
    print("Sod, t = 0.2, L1 density error:")
    for n, e in zip(cells, errors, strict=True):
        print(f"  {n:4d} cells: {e:.5f}")
    print(f"  observed orders: {', '.join(f'{o:.2f}' for o in orders)}")


def steady_shock() -> None:
    path = CONFIGS / "paper" / "test2_steady_shock.toml"
    sim = run_in_memory(load_deck(path), path)
    x = 0.5 * (sim.mesh.x_nodes[1:] + sim.mesh.x_nodes[:-1])
    rho = density(sim)
    plateau = rho[(x >= 24.0) & (x <= 38.0)]
    startup = rho[(x >= 14.0) & (x <= 26.0)]
    print("Paper test 2 (egak), t = 10:")
    print(f"  shock at x = {crossing_position(x, rho, 1.5):.3f} (exact 40, dx = {sim.mesh.dx})")
    print(f"  plateau 24 <= x <= 38: mean {plateau.mean():.4f}, std {plateau.std():.2e}, "
          f"max |rho/2 - 1| {np.abs(plateau / 2 - 1).max():.2e}")  # fmt: skip
    print(f"  max overshoot {100 * (rho.max() / 2 - 1):.2f} %; start-up dip at x = 20 "
          f"(carried with the flow): min {startup.min():.4f}")  # fmt: skip


def closed_box() -> None:
    path = CONFIGS / "verification" / "blast_box.toml"
    deck = load_deck(path, ["run.t_end=100.0"])
    start = history_row(run_in_memory(deck, path, cycles=1))
    end = history_row(run_in_memory(deck, path, cycles=500))
    print(f"Closed box blast, {deck.mesh.cells[0]}x{deck.mesh.cells[1]}, 500 cycles "
          f"(t = {end['time']:.3f}):")  # fmt: skip
    for name in ("mass", "total_energy"):
        print(f"  {name}: relative drift {(end[name] - start[name]) / start[name]:.2e}")


if __name__ == "__main__":
    sod()
    steady_shock()
    closed_box()
