#!/usr/bin/env python
"""Paper test 1 under egak, sp and pic: L1 of the cross's fraction against the
exactly translated cross, mixed cells, density bounds and particle count.

    python scripts/particles_test1.py [--cells 60]

(`spsim run` still refuses sp and pic; this runs them through the Python API.)
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from spsim.deck import load_deck
from spsim.run import run_in_memory

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from test_multimaterial import cross_fraction  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=60)
    args = parser.parse_args()
    deck_path = ROOT / "configs" / "paper" / "test1_cruciform.toml"
    for method in ("egak", "sp", "pic"):
        overrides = [f"run.method={method}", f"mesh.cells=[{args.cells},{args.cells}]"]
        sim = run_in_memory(load_deck(deck_path, overrides), deck_path)
        m = sim.mesh
        beta = sim.state.fraction[1][m.interior]
        rho = sim.state.density0[m.interior]
        exact = cross_fraction(m.x_nodes, m.y_nodes, sim.state.time)
        error = np.abs(beta - exact).sum() * m.dx * m.dy
        mixed = np.count_nonzero((beta > 1e-9) & (beta < 1 - 1e-9))
        store = getattr(sim.solver, "store", None)
        count = len(store) if store is not None else 0
        print(f"{method:4s}: L1 {error:.4f}, mixed cells {mixed} (exact "
              f"{np.count_nonzero((exact > 0) & (exact < 1))}), density in "
              f"[{rho.min():.6g}, {rho.max():.6g}], particles {count}")  # fmt: skip


if __name__ == "__main__":
    main()
