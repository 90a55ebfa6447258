#!/usr/bin/env python
"""Translated shapes at any orientation: test 1's cross rotated, a disc, an L.

    python scripts/shapes_translation.py                       # every shape, 60^2 and 120^2
    python scripts/shapes_translation.py --cells 60 --methods sp,egak --shapes cross30,disc

Each shape (density 10 in an ambient of 1, P = 0) moves at u = (1, 1) for
t = 7.08 on test 1's 12 x 12 box.  Printed per method: the L1 of the shape's
fraction against its exact translation (sum |beta - exact| dx dy, exact by
Green's theorem on the polygon; the disc as a 4096-gon), the mixed cells
(fraction in (1e-9, 1 - 1e-9)) against the exact solution's, the cells mixed
where the exact solution is pure (smearing) and pure where it is mixed (lost
features), the density's range over the whole run, and the particles at the end.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from spsim.compare.exact.translation import polygon_fractions
from spsim.deck import Deck
from spsim.deck.load import _read_toml
from spsim.run import OutputSchedule, prepare, time_steps

ROOT = Path(__file__).resolve().parent.parent
CENTRE = np.array([2.72, 2.72])
CROSS = np.array(
    [[2.12, 0.72], [3.32, 0.72], [3.32, 2.12], [4.72, 2.12], [4.72, 3.32], [3.32, 3.32],
     [3.32, 4.72], [2.12, 4.72], [2.12, 3.32], [0.72, 3.32], [0.72, 2.12], [2.12, 2.12]]
)  # fmt: skip
# An L of arms 3.0 x 1.2 with its concave corner at the centre, rotated by 20 degrees.
ELL = np.array([[-0.6, -0.6], [2.4, -0.6], [2.4, 0.6], [0.6, 0.6], [0.6, 2.4], [-0.6, 2.4]])
DISC_RADIUS = 1.5
MIXED = 1e-9


def rotated(points, degrees):
    """``points`` rotated about CENTRE by ``degrees``."""
    a = np.radians(degrees)
    rotation = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return (points - CENTRE) @ rotation.T + CENTRE


def shape_polygon(name):
    """The deck shape of a named case and its exact polygon."""
    if name == "disc":
        angle = np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False)
        exact = CENTRE + DISC_RADIUS * np.column_stack([np.cos(angle), np.sin(angle)])
        return {"kind": "circle", "center": CENTRE.tolist(), "radius": DISC_RADIUS}, exact
    if name == "ell":
        points = rotated(ELL + CENTRE, 20.0)
    else:
        points = rotated(CROSS, float(name.removeprefix("cross")))
    return {"kind": "polygon", "points": points.tolist()}, points


def deck_of(name, method, cells):
    document = _read_toml(ROOT / "configs" / "paper" / "test1_cruciform.toml")
    shape, exact = shape_polygon(name)
    document["region"][1]["shape"] = shape
    document["run"]["method"] = method
    document["mesh"]["cells"] = [cells, cells]
    document.pop("compare", None)
    return Deck.model_validate(document), exact


def measure(name, method, cells):
    deck, exact_polygon = deck_of(name, method, cells)
    sim = prepare(deck, Path("deck.toml"))
    m = sim.mesh
    low, high = np.inf, -np.inf
    for _ in time_steps(sim, OutputSchedule(deck.output, deck.run.t_end)):
        rho = sim.state.density0[m.interior]
        low, high = min(low, rho.min()), max(high, rho.max())
    shift = sim.state.time
    exact = polygon_fractions(exact_polygon + shift, m.x_nodes, m.y_nodes)
    beta = sim.state.fraction[1][m.interior]
    error = np.abs(beta - exact).sum() * m.dx * m.dy
    mixed = (beta > MIXED) & (beta < 1 - MIXED)
    exact_mixed = (exact > MIXED) & (exact < 1 - MIXED)
    store = getattr(sim.solver, "store", None)
    particles = len(store) if store is not None else 0
    counts = [np.count_nonzero(c) for c in (mixed, exact_mixed, mixed & ~exact_mixed,
                                            exact_mixed & ~mixed)]  # fmt: skip
    return error, *counts, low, high, particles


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", default="60,120")
    parser.add_argument("--methods", default="egak,sp,pic")
    parser.add_argument(
        "--shapes", default="cross0,cross5,cross17,cross30,cross45,cross60,cross78,disc,ell"
    )
    args = parser.parse_args(argv)
    print("| shape | cells | method | L1 | mixed (exact) | mixed, exact pure | pure, exact mixed "
          "| density range | particles |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.shapes.split(","):
        for cells in (int(c) for c in args.cells.split(",")):
            for method in args.methods.split(","):
                error, mixed, exact_mixed, extra, missed, low, high, particles = measure(
                    name, method, cells
                )
                print(
                    f"| {name} | {cells}² | {method} | {error:.3g} | {mixed} ({exact_mixed}) | "
                    f"{extra} | {missed} | [{low:.6g}, {high:.6g}] | {particles} |",
                    flush=True,
                )


if __name__ == "__main__":
    sys.exit(main())
