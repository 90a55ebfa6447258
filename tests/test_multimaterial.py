"""Multi-material grid hydro (egak): exact solutions and conservation laws with
several materials, mixed cells, vacuum and rz geometry."""

from pathlib import Path

import numpy as np
import pytest
from simulate import CONFIGS, cell_centres_x, cell_field, load, run

from spsim.compare.exact.riemann import GasState, star_state
from spsim.compare.exact.sedov import shock_radius
from spsim.compare.metrics import front_radius, l1_error, observed_orders, shell_statistics
from spsim.hydro.mixture import fraction_weighted_sum, mix_state
from spsim.mesh import GHOSTS, build_mesh
from spsim.remap.cleanup import clean_fragments
from spsim.run import history_row, prepare
from spsim.setup import SUBSAMPLES, region_fractions
from spsim.shapes import Annulus
from spsim.totals import conserved_totals


def material(sim, name, k):
    """Interior cells of material k's field ``name`` (fraction, mat_density0, ...)."""
    return getattr(sim.state, name)[k][sim.mesh.interior].copy()


def test_two_gamma_tube():
    """Contact within 1.5 cells of exact, pressure plateau within 1 %, masses to round-off.

    Measured (scripts/verify_multimaterial.py): contact 0.68009 (exact 0.68028,
    0.04 cells), one mixed cell, plateau within 0.035 %, masses to 5e-15.
    """
    deck = CONFIGS / "two_gamma_tube.toml"
    start = history_row(run(deck, cycles=1))
    sim = run(deck)
    p_star, u_star = star_state(GasState(1.0, 0.0, 1.0, 1.4), GasState(0.125, 0.0, 0.1, 5 / 3))
    # The contact is where the left material ends: its total volume over the tube's height.
    contact = material(sim, "fraction", 0)[:, 0].sum() * sim.mesh.dx
    assert abs(contact - (0.5 + u_star * 0.2)) <= 1.5 * sim.mesh.dx
    x = cell_centres_x(sim)
    pressure = cell_field(sim, "pressure")[:, 0]
    plateau = pressure[(x > contact - 0.1) & (x < contact + 0.05)]
    assert np.all(np.abs(plateau / p_star - 1.0) <= 0.01)
    end = history_row(sim)
    for name in ("mass_left", "mass_right", "total_energy"):
        assert end[name] == pytest.approx(start[name], rel=1e-12)


def cross_fraction(x_nodes, y_nodes, shift):
    """Exact fraction of each cell inside test 1's cross moved by (shift, shift).

    The cross is the union of two bars; their overlap is the central square.
    """
    x0, y0 = np.meshgrid(x_nodes[:-1], y_nodes[:-1], indexing="ij")
    x1, y1 = np.meshgrid(x_nodes[1:], y_nodes[1:], indexing="ij")

    def overlap(bx, by):
        w = np.clip(np.minimum(x1, bx[1] + shift) - np.maximum(x0, bx[0] + shift), 0, None)
        h = np.clip(np.minimum(y1, by[1] + shift) - np.maximum(y0, by[0] + shift), 0, None)
        return w * h

    area = overlap((0.72, 4.72), (2.12, 3.32)) + overlap((2.12, 3.32), (0.72, 4.72))
    area -= overlap((2.12, 3.32), (2.12, 3.32))
    return area / ((x1 - x0) * (y1 - y0))


def test_translation_of_the_cross():
    """Paper test 1 (egak): fractions in [0, 1], density in [1, 10], L1 error decreasing.

    Measured (scripts/verify_multimaterial.py) L1 (fraction x area): 1.811,
    0.628, 0.311 at 30^2, 60^2, 120^2 (orders 1.53, 1.01); the test runs the
    first two and asks for order 0.9.
    """
    errors = []
    for n in (30, 60):
        sim = run(CONFIGS / "paper" / "test1_cruciform.toml", [f"mesh.cells=[{n},{n}]"])
        beta = material(sim, "fraction", 1)
        assert beta.min() >= 0.0 and beta.max() <= 1.0 + 1e-12
        # Cleaning a fragment (fraction < hydro.fraction_cutoff = 1e-9) changes its
        # neighbours' densities by at most that fraction.
        rho = cell_field(sim)
        assert rho.min() >= 1.0 - 1e-9 and rho.max() <= 10.0 * (1 + 1e-9)
        exact = cross_fraction(sim.mesh.x_nodes, sim.mesh.y_nodes, 7.08)
        errors.append(np.sum(np.abs(beta - exact)) * sim.mesh.dx * sim.mesh.dy)
    assert observed_orders([30, 60], errors)[0] >= 0.9, errors


TWO_MATERIAL_BOX = {
    "run": {"t_end": 100.0},
    "mesh": {"x": [0.0, 1.0], "y": [0.0, 1.0], "cells": [32, 32]},
    "material": [
        {"name": "light", "eos": {"kind": "ideal_gas", "gamma": 1.4}},
        {"name": "heavy", "eos": {"kind": "ideal_gas", "gamma": 5.0 / 3.0}},
    ],
    "region": [
        {"material": "light", "shape": {"kind": "everywhere"}, "rho": 1.0, "p": 0.1},
        {"material": "light", "shape": {"kind": "circle", "center": [0.3, 0.3], "radius": 0.1},
         "rho": 1.0, "p": 10.0},
        {"material": "heavy", "shape": {"kind": "circle", "center": [0.65, 0.6], "radius": 0.2},
         "rho": 10.0, "p": 0.1},
    ],
}  # fmt: skip


@pytest.mark.parametrize("geometry", ["planar", "rz"])
def test_two_material_box_conserves_masses_and_energy(geometry):
    """A blast hitting a heavy disc in a closed box: each material's mass and the
    total energy to round-off over 400 cycles (rz: a sphere on the axis)."""
    deck = {**TWO_MATERIAL_BOX, "mesh": {**TWO_MATERIAL_BOX["mesh"], "geometry": geometry}}
    start = history_row(run(deck, cycles=1))
    sim = run(deck, cycles=400)
    end = history_row(sim)
    for name in ("mass_light", "mass_heavy", "total_energy"):
        assert end[name] == pytest.approx(start[name], rel=1e-12)
    assert end["kinetic_energy"] > 0.01 * end["total_energy"]
    mixed = (sim.state.fraction[(slice(None), *sim.mesh.interior)] > 0).sum(axis=0) > 1
    assert mixed.sum() > 10  # the interface moved through the grid


def test_rz_equilibrium_at_rest():
    """Uniform pressure in rz is in equilibrium: no force, even next to the axis."""
    deck = {
        "run": {"t_end": 0.5},
        "mesh": {"geometry": "rz", "x": [0.0, 1.0], "y": [0.0, 1.0], "cells": [10, 10]},
        "material": [
            {"name": "a", "eos": {"kind": "ideal_gas", "gamma": 1.4}},
            {"name": "b", "eos": {"kind": "ideal_gas", "gamma": 5.0 / 3.0}},
        ],
        "region": [
            {"material": "a", "shape": {"kind": "everywhere"}, "rho": 1.0, "p": 1.0},
            {"material": "b", "shape": {"kind": "circle", "radius": 0.45}, "rho": 3.0, "p": 1.0},
        ],
    }
    sim = run(deck)
    # Mixed cells sum their pressures, sum(beta_m) p = p up to round-off: forces ~1e-16.
    assert np.abs(sim.state.xvel0).max() < 1e-13 and np.abs(sim.state.yvel0).max() < 1e-13
    np.testing.assert_allclose(cell_field(sim, "pressure"), 1.0, rtol=1e-13)


def test_sedov_rz_shock_radius():
    """Spherical Sedov (rz) on 60^2 cells: the front within 2 cells of the exact radius.

    Measured on the shipped 120^2 deck: front at 1.011 for R = 1 (1.1 cells).
    """
    sim = run(CONFIGS / "verification" / "sedov_rz.toml", ["mesh.cells=[60,60]"])
    xc, yc = sim.mesh.cell_centres()
    radius = np.hypot(xc, yc)
    edges = np.arange(0.0, 1.2, sim.mesh.dx / 2)
    stats = shell_statistics(radius, cell_field(sim), edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    filled = stats[:, 0] > 0
    front = front_radius(centres[filled], stats[filled, 1], 1.0)
    exact = shock_radius(0.851072, 1.0, 1.0, 1.4, 3)
    assert abs(front - exact) <= 2 * sim.mesh.dx


def vacuum_tube(cells: int) -> dict:
    """Gas (rho = 1, p = 1) in x < 0.5, vacuum beyond, walls at both ends."""
    return {
        "run": {"t_end": 0.08},
        "mesh": {"x": [0.0, 1.0], "y": [0.0, 4.0 / cells], "cells": [cells, 4]},
        "material": [
            {"name": "gas", "eos": {"kind": "ideal_gas", "gamma": 1.4}},
            {"name": "void", "eos": {"kind": "vacuum"}},
        ],
        "region": [
            {"material": "gas", "shape": {"kind": "everywhere"}, "rho": 1.0, "p": 1.0},
            {"material": "void", "shape": {"kind": "box", "x": [0.5, 1.0], "y": [0.0, 1.0]},
             "rho": 0.0},
        ],
    }  # fmt: skip


def test_expansion_into_vacuum():
    """Gas released into vacuum: the exact centred fan, mass to round-off, no NaN.

    The fan runs from the head x = 0.5 - c t to the front x = 0.5 + 2 c t / (gamma - 1).
    Measured (scripts/verify_multimaterial.py) L1 density errors 0.00353,
    0.00180, 0.00090 at 100/200/400 cells: orders 0.97, 1.00.
    """
    gamma, c0, t = 1.4, np.sqrt(1.4), 0.08

    def exact(x):
        s = (x - 0.5) / t
        c = 2.0 / (gamma + 1.0) * (c0 - 0.5 * (gamma - 1.0) * s)
        fan = (np.clip(c, 0.0, None) / c0) ** (2.0 / (gamma - 1.0))
        return np.where(s < -c0, 1.0, np.where(s > 2 * c0 / (gamma - 1), 0.0, fan))

    cells, errors = [100, 200, 400], []
    for n in cells:
        start = history_row(run(vacuum_tube(n), cycles=1))
        sim = run(vacuum_tube(n))
        end = history_row(sim)
        assert end["mass_gas"] == pytest.approx(start["mass_gas"], rel=1e-12)
        rho = cell_field(sim)[:, 0]
        assert np.all(np.isfinite(rho)) and rho.min() >= 0.0 and rho.max() <= 1.0 + 1e-12
        errors.append(l1_error(rho, exact(cell_centres_x(sim)), np.diff(sim.mesh.x_nodes)))
    assert np.all(observed_orders(cells, errors) >= 0.9), errors


@pytest.mark.parametrize("geometry", ["planar", "rz"])
def test_painted_fractions_match_the_exact_volume(geometry):
    """A disc (a sphere in rz) painted on a coarse grid has its exact area (volume).

    Sub-sampling a cut cell on an S x S lattice misassigns at most the ~3 S
    sub-cells the boundary crosses: an error below 3 dx dy / S per cut cell.
    """
    mesh = build_mesh(geometry, (0.0, 1.0), (0.0, 1.0), (20, 20))
    radius = 0.63
    fractions = region_fractions(mesh, [Annulus((0.0, 0.0), 0.0, radius)])[0]
    volumes = mesh.volume[mesh.interior]
    painted = np.sum(fractions * volumes)
    # Planar: a quarter disc; rz (per radian): half a sphere, (2/3) r^3 / 2 per radian... i.e.
    # the volume of revolution of the quarter disc about the x axis divided by 2 pi.
    exact = np.pi * radius**2 / 4 if geometry == "planar" else radius**3 / 3
    cut = np.count_nonzero((fractions > 0) & (fractions < 1))
    assert abs(painted - exact) <= cut * 3 * volumes.max() / SUBSAMPLES
    assert abs(painted - exact) < 1e-3 * exact


def test_eight_materials_in_a_box():
    """Eight materials (stripes of different gammas and densities, a blast in one):
    every material's mass and the total energy to round-off, fractions summing to one."""
    names = [f"m{k}" for k in range(8)]
    deck = {
        "run": {"t_end": 100.0},
        "mesh": {"x": [0.0, 1.0], "y": [0.0, 1.0], "cells": [24, 24]},
        "material": [
            {"name": n, "eos": {"kind": "ideal_gas", "gamma": 1.2 + 0.07 * k}}
            for k, n in enumerate(names)
        ],
        "region": [
            {"material": n, "rho": 1.0 + k,  "p": 0.1,
             "shape": {"kind": "box", "x": [0.0, 1.0], "y": [k / 8, (k + 1) / 8]}}
            for k, n in enumerate(names)
        ] + [{"material": "m3", "shape": {"kind": "circle", "center": [0.5, 0.45], "radius": 0.1},
              "rho": 4.0, "p": 10.0}],
    }  # fmt: skip
    start = history_row(run(deck, cycles=1))
    sim = run(deck, cycles=200)
    end = history_row(sim)
    for name in [f"mass_{n}" for n in names] + ["total_energy"]:
        assert end[name] == pytest.approx(start[name], rel=1e-12)
    fractions = sim.state.fraction[(slice(None), *sim.mesh.interior)]
    np.testing.assert_allclose(fractions.sum(axis=0), 1.0, rtol=1e-13)
    assert fractions.min() >= 0.0


def test_painted_shell_volume_in_rz():
    """A spherical shell (annulus in rz) has its exact volume, to the sub-sampling bound."""
    mesh = build_mesh("rz", (0.0, 1.1), (0.0, 1.1), (22, 22))
    fractions = region_fractions(mesh, [Annulus((0.0, 0.0), 0.8, 1.0)])[0]
    volumes = mesh.volume[mesh.interior]
    exact = (1.0**3 - 0.8**3) / 3  # per radian, the quarter annulus revolved about the axis
    cut = np.count_nonzero((fractions > 0) & (fractions < 1))
    assert abs(np.sum(fractions * volumes) - exact) <= cut * 3 * volumes.max() / SUBSAMPLES


def moving_disc(geometry):
    """A tension-free Mie-Grueneisen disc at rho0, e = 0 (so P = 0) moving through vacuum."""
    return {
        "run": {"t_end": 0.25, "cfl": 0.5},
        "mesh": {"geometry": geometry, "x": [0.0, 1.0], "y": [0.0, 1.0], "cells": [20, 20]},
        "boundary": {side: {"kind": "outflow"} for side in ("xmin", "xmax", "ymax")}
        | {"ymin": {"kind": "wall"}},
        "material": [
            {"name": "metal", "eos": {"kind": "mie_gruneisen", "rho0": 10.0, "c0": 4.0,
                                      "n": 5.0, "gamma": 2.0}},
            {"name": "void", "eos": {"kind": "vacuum"}},
        ],
        "region": [
            {"material": "void", "shape": {"kind": "everywhere"}, "rho": 0.0},
            {"material": "metal", "shape": {"kind": "circle", "center": [0.35, 0.0],
                                            "radius": 0.25}, "rho": 10.0, "e": 0.0,
             "u": [1.0, 0.0]},
        ],
    }  # fmt: skip


@pytest.mark.parametrize("geometry", ["planar", "rz"])
def test_every_node_with_matter_starts_with_the_matters_velocity(geometry):
    """A node beside a region's edge carries a quarter of its cut cells' mass, so it
    starts with the region's velocity: the nodal momentum is the region's, to round-off.
    (Taking the region *at* the node left the disc's outer nodes at rest.)"""
    sim = prepare(load(moving_disc(geometry)), Path("disc.toml"))
    nodes, cells = sim.mesh.nodes, sim.mesh.interior
    quarter = 0.25 * np.pad(sim.state.density0[cells] * sim.mesh.volume[cells], 1)
    nodal_mass = quarter[:-1, :-1] + quarter[1:, :-1] + quarter[1:, 1:] + quarter[:-1, 1:]
    carried = nodal_mass > 0
    assert np.count_nonzero(carried) > np.count_nonzero(sim.state.density0[cells] >= 10.0)
    np.testing.assert_array_equal(sim.state.xvel0[nodes][carried], 1.0)
    np.testing.assert_array_equal(sim.state.yvel0[nodes][carried], 0.0)


@pytest.mark.parametrize("geometry", ["planar", "rz"])
def test_a_pressureless_disc_translates_through_vacuum_unchanged(geometry):
    """P = 0 and a uniform velocity: the exact solution is a translation.  The metal
    keeps rho0 in every cell it reaches and its mass and momentum to round-off; none
    of it is stretched below rho0 (a tension-free metal never recompresses)."""
    deck = moving_disc(geometry)
    start = history_row(prepare(load(deck), Path("disc.toml")))
    sim = run(deck)
    end = history_row(sim)
    assert sim.state.time == pytest.approx(0.25)
    metal = material(sim, "fraction", 0) > 0
    np.testing.assert_allclose(material(sim, "mat_density0", 0)[metal], 10.0, rtol=1e-12)
    assert end["mass_metal"] == pytest.approx(start["mass_metal"], rel=1e-12)
    moving = sim.state.xvel0[sim.mesh.nodes] != 0.0
    np.testing.assert_allclose(sim.state.xvel0[sim.mesh.nodes][moving], 1.0, rtol=1e-12)


@pytest.mark.parametrize("method", ["egak", "sp"])
def test_converging_shell_stays_compact(method):
    """Test 4 to t = 0.2 on 22^2: the tension-free shell converges as one piece.

    Its outer surface only moves inward (a 1D Lagrangian run has it at r = 0.87,
    and its least density about 8.1).  On 22^2 and 44^2 the shell's outermost cell
    moves in from r = 1.03 / 1.01 to 0.90 / 0.89, its least density 8.3 / 7.9 under
    both methods.  With the outer nodes of the cut cells left at rest, the surface
    spalled: shell out to r = 1.03-1.09 and densities down to 0.3.
    """
    overrides = ["mesh.cells=[22,22]", "run.t_end=0.2", f"run.method={method}"]
    deck = CONFIGS / "paper" / "test4_converging_shell.toml"
    states = [prepare(load(deck, overrides), Path("test4.toml")), run(deck, overrides)]
    outermost, least = [], []
    for sim in states:
        xc, yc = sim.mesh.cell_centres()
        shell = material(sim, "fraction", 1) > 0
        outermost.append(np.hypot(xc, yc)[shell].max())
        least.append(material(sim, "mat_density0", 1)[shell].min())
    assert states[1].state.time == pytest.approx(0.2)
    assert outermost[1] < outermost[0] - 0.1
    assert least[1] > 0.75 * 10.0


def test_round_off_of_a_material_takes_no_part_in_its_cell():
    """A sweep can leave 1e-15 of a material whose particles all left (its state the
    cancellation of near-equal masses: here rho = -0.0015, P = -2e5).  With vacuum
    beside it, the cell must neither push (P = 0) nor weigh (rho = 0): left in, that
    pressure drove a node carrying nothing else to |u| ~ 1e4 (test 4 near-interface,
    t = 0.499).  A material at 1e-12 of the cell still counts."""
    fraction = np.array([1e-15, 1.0 - 1e-15]).reshape(2, 1, 1)
    density = np.array([-0.0015, 0.0]).reshape(2, 1, 1)
    energy = np.array([-1.3e8, 0.0]).reshape(2, 1, 1)
    pressure = np.array([-2.0e5, 0.0]).reshape(2, 1, 1)
    sound = np.zeros((2, 1, 1))
    cell = [np.full((1, 1), np.nan) for _ in range(4)]
    mix_state(fraction, density, energy, pressure, sound, *cell)
    assert [c[0, 0] for c in cell] == [0.0, 0.0, 0.0, 0.0]
    summed = np.full((1, 1), np.nan)
    fraction_weighted_sum(fraction, pressure, summed)
    assert summed[0, 0] == 0.0
    fraction[:, 0, 0] = [1e-12, 1.0 - 1e-12]
    fraction_weighted_sum(fraction, pressure, summed)
    assert summed[0, 0] == pytest.approx(-2.0e-7)


def cleanup_work(nmat, shape):
    """``clean_fragments``' records and outputs for a grid of ``shape``."""
    cells = (nmat, *shape)
    records = (np.zeros(cells, np.int8), np.zeros(cells), np.zeros(cells))
    return records, (np.zeros(cells), np.zeros(cells), np.zeros(cells, np.bool_), np.zeros(shape))


def test_fragments_are_cleaned_from_the_state_before_the_cleanup():
    """clean_fragments on a hand-built 3 x 3 grid of materials A, B, C (cutoff 0.01, at
    rest, every material cleaned), cells named by (x, y), the ghosts all C:

        (0, 2) B      (1, 2) C            (2, 2) B .5, C .5
        (0, 1) L      (1, 1) T            (2, 1) R
        (0, 0) B .998, C .002  (1, 0) B   (2, 0) B

    L's and R's fragments of A (.005, .003) both join T (A .6); T is a donor too, of
    its C (.004) to (1, 2); R's second fragment, C .002 (.002 / .997 once its A has
    gone), joins (2, 2) and not T, whose C is a fragment itself; (0, 0)'s C has no
    neighbour holding C in the grid (the ghosts are not) and stays.  Every choice is
    made from the fractions before the cleanup, whatever order the cells take.
    """
    g, n = GHOSTS, 3
    shape = (n + 2 * g + 1, n + 2 * g + 1)
    A, B, C = range(3)
    fraction = np.zeros((3, *shape))
    fraction[C] = 1.0
    density = np.zeros((3, *shape))
    density[A], density[B], density[C] = 2.0, 1.0, 3.0
    energy = np.ones((3, *shape))

    def cell(x, y):
        return g + x, g + y

    def paint(at, a=0.0, c=0.0, e_a=1.0, e_c=1.0):
        fraction[:, at[0], at[1]] = a, 1.0 - a - c, c
        energy[A][at], energy[C][at] = e_a, e_c

    for at in [(x, y) for x in range(3) for y in range(3)]:
        paint(cell(*at))
    L, T, R, top, corner = cell(0, 1), cell(1, 1), cell(2, 1), cell(1, 2), cell(0, 0)
    paint(L, a=0.005, e_a=10.0)
    paint(R, a=0.003, c=0.002, e_a=20.0, e_c=6.0)
    paint(T, a=0.6, c=0.004, e_c=4.0)
    paint(top, c=1.0, e_c=2.0)
    paint(cell(2, 2), c=0.5, e_c=3.0)
    paint(corner, c=0.002)
    volume = np.ones(shape)
    interior = (slice(None), slice(g, g + n), slice(g, g + n))
    before = [(fraction * density)[interior].sum(axis=(1, 2)),
              (fraction * density * energy)[interior].sum(axis=(1, 2))]  # fmt: skip
    records, outputs = cleanup_work(3, shape)
    xvel = np.zeros(shape)
    clean_fragments(
        n, n, (g, g + n, g, g + n), 0.01, volume, fraction, density, energy, xvel, xvel,
        np.ones(3, np.bool_), True, records, outputs,
    )  # fmt: skip
    received_mass, received_energy, gone, scale = outputs
    after = [(fraction * density)[interior].sum(axis=(1, 2)),
             (fraction * density * energy)[interior].sum(axis=(1, 2))]  # fmt: skip
    assert after[0] == pytest.approx(before[0], rel=1e-15)
    assert after[1] == pytest.approx(before[1], rel=1e-15)
    # T: A takes 0.01 (energy 0.1) from L and 0.006 (0.12) from R into its 1.2
    assert received_mass[A][T] == pytest.approx(0.016, rel=1e-14)
    assert received_energy[A][T] == pytest.approx(0.22, rel=1e-14)
    assert energy[A][T] == pytest.approx(1.42 / 1.216, rel=1e-14)
    assert density[A][T] == pytest.approx(1.216 / (0.6 / 0.996), rel=1e-14)
    # ... and gives its C (0.012, energy 0.048) to the top cell, its A and B filling it
    assert gone[C][T] and fraction[C][T] == 0.0 and scale[T] == pytest.approx(0.996, rel=1e-15)
    assert fraction[A][T] == pytest.approx(0.6 / 0.996, rel=1e-15)
    assert fraction[B][T] == pytest.approx(0.396 / 0.996, rel=1e-14)
    assert density[B][T] == pytest.approx(0.996, rel=1e-15)
    assert received_mass[C][top] == pytest.approx(0.012, rel=1e-14)
    assert energy[C][top] == pytest.approx(6.048 / 3.012, rel=1e-14)
    assert density[C][top] == pytest.approx(3.012, rel=1e-14)
    # R: both fragments go, B fills it; its C joins (2, 2), not T
    assert gone[A][R] and gone[C][R] and not gone[B][R]
    assert fraction[B][R] == pytest.approx(1.0, rel=1e-15)
    assert scale[R] == pytest.approx(0.995, rel=1e-14)
    assert received_mass[C][cell(2, 2)] == pytest.approx(0.006, rel=1e-14)
    assert energy[C][cell(2, 2)] == pytest.approx(4.536 / 1.506, rel=1e-14)
    assert received_mass[C][T] == 0.0
    # the corner's fragment stays; nothing else moved
    assert (
        fraction[C][corner] == pytest.approx(0.002, rel=1e-12)
        and not gone[:, corner[0], corner[1]].any()
    )
    assert gone.sum() == 4 and np.count_nonzero(received_mass) == 3
    assert (scale[corner] == 1.0) and (scale[0] == 1.0).all()


def test_a_fragment_moved_between_moving_cells_keeps_the_total_energy():
    """clean_fragments on a hand-built 3 x 3 grid: a fragment (beta 1e-10, but dense, as a
    squeezed particle's can be) joins its neighbour, whose nodes move faster.  Its mass
    now carries their kinetic energy (conserved_totals: m/8 times the cell's four |u|^2),
    so it brings that much less internal energy: the total is unchanged to round-off,
    where keeping its internal energy would change it by 0.125 m (S_b - S_a)."""
    g, n = GHOSTS, 3
    shape = (n + 2 * g + 1, n + 2 * g + 1)
    volume = np.ones(shape)
    fraction = np.zeros((2, *shape))
    fraction[0] = 1.0
    a, b = (g + 1, g + 1), (g + 2, g + 1)  # the fragment's cell, its neighbour
    fraction[1][a], fraction[0][a] = 1e-10, 1.0 - 1e-10
    fraction[1][b], fraction[0][b] = 0.5, 0.5
    density = np.ones((2, *shape))
    density[1][a] = 1e8  # mass 0.01
    energy = np.full((2, *shape), 2.0)
    xvel = np.zeros(shape)
    xvel[g + 3 : g + 5, :] = 3.0  # the neighbour's far nodes move
    yvel = np.zeros(shape)
    before = conserved_totals(g, n, n, volume, fraction, density, energy, xvel, yvel)
    clean_fragments(
        n, n, (g, g + n, g, g + n), 1e-9, volume, fraction, density, energy, xvel, yvel,
        np.array([False, True]), True, *cleanup_work(2, shape),
    )  # fmt: skip
    after = conserved_totals(g, n, n, volume, fraction, density, energy, xvel, yvel)
    assert fraction[1][a] == 0.0
    mass = 1e-10 * 1e8
    kinetic_gain = 0.125 * mass * 2 * 3.0**2  # two of b's nodes at |u| = 3, none of a's
    assert after[2] - before[2] == pytest.approx(kinetic_gain, rel=1e-12)
    total = [t[2] + t[3][:, 1].sum() for t in (before, after)]
    assert abs(total[1] - total[0]) < 1e-15 * total[0]
    assert after[3][:, 0].sum() == pytest.approx(before[3][:, 0].sum(), rel=1e-15)
