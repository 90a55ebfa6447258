#!/usr/bin/env python
"""The paper's tests under egak, sp and pic, the figures issue 4 asks for.

    python scripts/particles_paper.py                 # tests 1-4 (a few minutes)
    python scripts/particles_paper.py test1 test4     # some of them
    python scripts/particles_paper.py test4_convergence test4_variants
                                 # test 4 on 55^2/110^2/220^2; near-interface, planar
    python scripts/particles_paper.py test2_options test4_spray
                                 # sp's test 2 at other particle options; test 4's spray

Test 1: L1 of the cross's fraction against the exact translation, mixed
cells, density bounds. Test 2: shock position, plateau std and overshoot.
Test 3: Sedov front and the symmetry spread in radius shells. Test 4: the
largest mean gas density and its time, particle counts.
"""

import sys
from pathlib import Path

import numpy as np

from spsim.compare.exact.sedov import shock_radius
from spsim.compare.metrics import crossing_position

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "scripts"))
from test_multimaterial import cross_fraction  # noqa: E402
from verify_multimaterial import blast_front, run  # noqa: E402


def simulate(deck: str, overrides):
    path = ROOT / "configs" / "paper" / deck
    return run(path, overrides)


def test1() -> None:
    for method in METHODS:
        sim, _ = simulate("test1_cruciform.toml", [f"run.method={method}"])
        m = sim.mesh
        beta = sim.state.fraction[1][m.interior]
        rho = sim.state.density0[m.interior]
        exact = cross_fraction(m.x_nodes, m.y_nodes, sim.state.time)
        error = np.abs(beta - exact).sum() * m.dx * m.dy
        mixed = np.count_nonzero((beta > 1e-9) & (beta < 1 - 1e-9))
        print(f"test 1 {method:4s}: L1 {error:.4g}, mixed cells {mixed} (exact "
              f"{np.count_nonzero((exact > 1e-9) & (exact < 1 - 1e-9))}), density in "
              f"[{rho.min():.6g}, {rho.max():.6g}], particles {count(sim)}")  # fmt: skip


def test2_figures(label: str, overrides) -> None:
    sim, _ = simulate("test2_steady_shock.toml", overrides)
    rho = sim.state.density0[sim.mesh.interior]
    x = 0.5 * (sim.mesh.x_nodes[1:] + sim.mesh.x_nodes[:-1])
    plateau = rho[(x >= 24.0) & (x <= 38.0)]
    try:
        shock = f"{crossing_position(x, rho.mean(axis=1), 1.5):.3f}"
    except ValueError:
        shock = "none"
    print(f"test 2 {label}: shock at x = {shock} (exact 40), plateau std "
          f"{plateau.std():.2e}, overshoot {100 * (rho.max() / 2 - 1):.2f} %, "
          f"density in [{rho.min():.5g}, {rho.max():.5g}], particles {count(sim)}")  # fmt: skip


def test2() -> None:
    for method in METHODS:
        test2_figures(f"{method:4s}", [f"run.method={method}"])


def test2_options() -> None:
    """sp at particle options across their ranges (section 9's one state per cell)."""
    for options in ("merge_distance=0.5", "merge_distance=0.05", "merge_distance=0",
                    "merge_distance=0;small_volume=0", "merge_distance=0;per_cell=1",
                    "merge_distance=0;per_cell=9;max_per_cell=64"):  # fmt: skip
        settings = [f"material[0].particles.{o}" for o in options.split(";")]
        test2_figures(f"sp {options}", ["run.method=sp", *settings])


def test3() -> None:
    exact = shock_radius(4.0 / 3.0 * np.pi * 0.1**3, 1.0, 100.0, 1.4, 3)
    for method in METHODS:
        sim, _ = simulate("test3_point_explosion.toml", [f"run.method={method}"])
        front, stats, centres, rho = blast_front(sim)
        behind = (stats[:, 0] > 0) & (centres > 0.3 * exact) & (centres < 0.85 * exact)
        spread = stats[behind, 3] - stats[behind, 2]
        print(f"test 3 {method:4s}: front {front:.3f} (Sedov {exact:.3f}), peak density "
              f"{rho.max():.3f}, shells of dx/2 in [0.3 R, 0.85 R]: max (max - min) "
              f"{spread.max():.3f}, max std {np.nanmax(stats[behind, 4]):.3f}")  # fmt: skip


def test4_figures(label: str, overrides) -> None:
    """Test 4's largest mean gas density, its time, and the particle counts: at
    t = 0, their largest (and when) and at the peak."""
    _, rows = simulate("test4_converging_shell.toml", overrides)
    mean = np.array([r["gas_mean_density"] for r in rows])
    times = np.array([r["time"] for r in rows])
    counts = np.array([r.get("particles", 0) for r in rows])
    k, most = int(np.argmax(mean)), int(np.argmax(counts))
    print(f"test 4 {label}: largest mean gas density {mean[k]:.3f} at t = {times[k]:.4f}; "
          f"particles {counts[0]} -> {counts[most]} at t = {times[most]:.4f} -> "
          f"{counts[k]} at the peak")  # fmt: skip


def test4() -> None:
    for method in METHODS:
        test4_figures(f"{method:4s}", [f"run.method={method}"])


def test4_spray() -> None:
    """Test 4 after the bounce (t = 0.5): cells holding a shell fraction in (0, 0.01),
    the outermost cell with shell above 1e-6, mixed cells, the largest speed."""
    for method in ("egak", "sp"):
        sim, rows = simulate("test4_converging_shell.toml", [f"run.method={method}"])
        m = sim.mesh
        shell = sim.state.fraction[1][m.interior]
        x = 0.5 * (m.x_nodes[1:] + m.x_nodes[:-1])
        y = 0.5 * (m.y_nodes[1:] + m.y_nodes[:-1])
        radius = np.hypot(*np.meshgrid(x, y, indexing="ij"))
        speed = np.hypot(sim.state.xvel0, sim.state.yvel0).max()
        mean = max(r["gas_mean_density"] for r in rows)
        print(f"test 4 {method:4s} t = {sim.state.time:.3f}: shell fraction in (0, 0.01) in "
              f"{np.count_nonzero((shell > 0) & (shell < 0.01))} cells, outermost shell cell "
              f"at r = {radius[shell > 1e-6].max():.4f}, mixed cells "
              f"{np.count_nonzero((shell > 1e-9) & (shell < 1 - 1e-9))}, largest speed "
              f"{speed:.2f}, peak mean gas density {mean:.3f}")  # fmt: skip


def test4_convergence() -> None:
    """55^2, 110^2, 220^2 (sp on 220^2 takes a few minutes)."""
    for cells in (55, 110, 220):
        for method in ("egak", "sp"):
            grid = f"mesh.cells=[{cells},{cells}]"
            test4_figures(f"{method:4s} {cells}^2", [f"run.method={method}", grid])


def test4_variants() -> None:
    """Gas and shell near-interface (section 7); the planar (cylindrical) shell."""
    band = [f'material[{k}].particles.band="interface"' for k in (0, 1)]
    test4_figures("sp, near-interface", ["run.method=sp", *band])
    planar = ['mesh.geometry="planar"', "run.t_end=0.6"]  # the cylinder's peak is later
    for method in ("egak", "sp"):
        test4_figures(f"{method}, planar", [f"run.method={method}", *planar])


def count(sim) -> int:
    store = getattr(sim.solver, "store", None)
    return len(store) if store is not None else 0


METHODS = ("egak", "sp", "pic")
SECTIONS = {"test1": test1, "test2": test2, "test2_options": test2_options, "test3": test3,
            "test4": test4, "test4_spray": test4_spray, "test4_convergence": test4_convergence,
            "test4_variants": test4_variants}  # fmt: skip
DEFAULT = ("test1", "test2", "test3", "test4")

if __name__ == "__main__":
    for section in sys.argv[1:] or DEFAULT:
        SECTIONS[section]()
