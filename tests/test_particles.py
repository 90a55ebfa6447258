"""Particle pipelines (sp, pic): the paper's invariants, checked every cycle.

Per cell and carried material, the particles' volume, mass and energy equal
the material's (eqs. 8, 16), under sp the materials fill every cell, and each
material's mass is conserved (inflow and outflow aside); on test 1, test 2
(inflow) and test 4 (three materials, vacuum, rz).  These are the conservation
laws the particles' bookkeeping must keep; scripts/particles_paper.py
measures the methods against the paper's tests.
"""

import csv
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from simulate import CONFIGS, load, run
from typer.testing import CliRunner

from spsim.cli import app
from spsim.compare.exact.translation import translated_fractions
from spsim.invariants import particle_invariants
from spsim.particles.remap import fill_cell, raise_to_cold_curve, share_material_state
from spsim.run import OutputSchedule, history_row, prepare, time_steps
from spsim.setup import material_boxes


def stray_fragments(sim):
    """Cells where a carried material is a fragment (0 < beta < fraction_cutoff) beside a
    face neighbour that could have taken it in (beta >= cutoff): the cleanup missed it."""
    cutoff = sim.deck.hydro.fraction_cutoff
    stray = []
    for k in np.flatnonzero(sim.solver.carried):
        beta = sim.state.fraction[k][sim.mesh.interior]
        padded = np.pad(beta, 1)  # outside the grid takes nothing
        neighbours = np.stack([padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2],
                               padded[1:-1, 2:]])  # fmt: skip
        fragment = (beta > 0.0) & (beta < cutoff) & (neighbours.max(axis=0) >= cutoff)
        stray += [(k, *cell) for cell in np.argwhere(fragment)]
    return stray


@pytest.mark.parametrize("method", ["sp", "pic"])
@pytest.mark.parametrize(
    ("deck", "overrides"),
    [
        ("paper/test1_cruciform.toml", ["mesh.cells=[30,30]", "run.t_end=2.0"]),
        ("paper/test2_steady_shock.toml", ["mesh.cells=[50,2]", "mesh.y=[0.0,2.0]"]),
        ("paper/test4_converging_shell.toml", ["mesh.cells=[22,22]", "run.t_end=0.2"]),
    ],
)
def test_particles_match_their_cells_every_cycle(method, deck, overrides):
    deck = load(CONFIGS / deck, [*overrides, f"run.method={method}"])
    sim = prepare(deck, CONFIGS / "deck.toml")
    assert particle_invariants(sim.solver)[0] < 1e-14
    start = history_row(sim)
    for _ in time_steps(sim, OutputSchedule(deck.output, deck.run.t_end)):
        assert particle_invariants(sim.solver)[0] < 1e-12
        # Split pieces carry exactly the flux, so the materials fill every cell; whole
        # particles (pic) can leave a cell empty, the classical method's defect.
        if method == "sp":
            fractions = sim.state.fraction[(slice(None), *sim.mesh.interior)]
            assert np.abs(fractions.sum(axis=0) - 1.0).max() < 1e-9
            assert not stray_fragments(sim)
        store, nj = sim.solver.store, sim.mesh.shape[1]
        # A particle's box is a part of its cell (extrapolating the flow beyond the cell
        # once grew a box without bound, to NaN, in test 4's expanding shell); pic's
        # particles are points.
        m = sim.mesh
        if method == "sp":
            assert store.extent_x.max() <= m.dx * (1 + 1e-12)
            assert store.extent_y.max() <= m.dy * (1 + 1e-12)
        for k in np.flatnonzero(sim.solver.carried):  # max_per_cell bounds every cell's count
            mine = store.material == k
            per_cell = np.bincount(store.cell_i[mine] * nj + store.cell_j[mine])
            assert per_cell.max(initial=0) <= sim.solver.max_per_cell[k]
    if "mass_cross" in start:  # test 1 keeps the cross inside the box
        assert history_row(sim)["mass_cross"] == pytest.approx(start["mass_cross"], rel=1e-12)


def test_spsim_run_writes_particle_dumps(tmp_path):
    """`spsim run` of an sp deck writes particles.xdmf/h5 and a particle count column."""
    out = tmp_path / "out"
    args = ["run", str(CONFIGS / "paper/test1_cruciform.toml"), "--out", str(out), "--quiet"]
    for setting in ("mesh.cells=[20,20]", "run.t_end=1.0", "output.every=0.5", "run.method=sp"):
        args += ["--set", setting]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    with open(out / "history.csv") as f:
        counts = [int(row["particles"]) for row in csv.DictReader(f)]
    with h5py.File(out / "fields.h5") as h5:
        touched = np.count_nonzero(h5["step_00000/volume_fraction_cross"][()] > 0.0)
    sim = prepare(load(CONFIGS / "paper/test1_cruciform.toml", args[6::2]), CONFIGS / "x.toml")
    corners = np.count_nonzero(
        material_boxes(sim.mesh, sim.deck.region, ["ambient", "cross"])[1][1, 1]
    )
    # per_cell = 1: a particle in each cell the cross touches, two where it leaves an L
    assert counts[0] == touched + corners and corners > 0
    with h5py.File(out / "particles.h5") as h5:
        steps = sorted(name for name in h5 if name.startswith("step_"))
        assert [h5[s].attrs["time"] for s in steps] == pytest.approx([0.0, 0.5, 1.0])
        assert h5[steps[-1]].attrs["count"] == counts[-1]
    assert (out / "particles.xdmf").exists()
    assert json.loads((out / "run.json").read_text())["status"] == "ok"


def shock_positions(sim, behind=2.0, ahead=1.0):
    """Per row of cells, where the density last crosses the mean of the shock's two
    states (interpolated between cell centres)."""
    rho = sim.state.density0[sim.mesh.interior]
    x = 0.5 * (sim.mesh.x_nodes[1:] + sim.mesh.x_nodes[:-1])
    middle = 0.5 * (behind + ahead)
    positions = []
    for row in rho.T:
        k = np.flatnonzero(row >= middle).max()
        positions.append(x[k] + (row[k] - middle) / (row[k] - row[k + 1]) * (x[k + 1] - x[k]))
    return np.array(positions)


def test_pic_steady_shock_at_its_place():
    """Test 2 (100x4, t = 10) under pic: the inflow's particles enter where the inflowing
    matter is, each a particle of its own, so every cell keeps particles and the shock
    is within a cell of x = 40 (exact: D t); the mass is the initial 1 x 50 x 4 plus
    the inflow's rho u t h = 2 x 2 x 10 x 4, to round-off (the shock has not reached the
    outflow).  Merged into their neighbours at the face, the inflow crossed each face
    as one clump: 60 cells empty, no shock."""
    deck = CONFIGS / "paper/test2_steady_shock.toml"
    sim = run(deck, ["run.method=pic", "run.check=true"])
    assert sim.state.time == pytest.approx(10.0)
    store, m = sim.solver.store, sim.mesh
    count = np.zeros(m.shape, dtype=int)
    np.add.at(count, (store.cell_i, store.cell_j), 1)
    assert count[m.interior].min() > 0
    assert np.abs(shock_positions(sim) - 40.0).max() < m.dx
    assert history_row(sim)["mass"] == pytest.approx(200.0 + 160.0, rel=1e-12)


def test_pic_runs_sods_tube():
    """Sod's tube (200x4, t = 0.2) under pic runs to the end, its invariants checked
    every cycle; walls all round: mass and total energy to round-off."""
    start = history_row(run(CONFIGS / "sod.toml", ["run.method=pic"], cycles=1))
    sim = run(CONFIGS / "sod.toml", ["run.method=pic", "run.check=true"])
    end = history_row(sim)
    assert end["time"] == pytest.approx(0.2)
    assert end["mass"] == pytest.approx(start["mass"], rel=1e-12)
    assert end["total_energy"] == pytest.approx(start["total_energy"], rel=1e-12)


def test_pic_runs_the_converging_shell():
    """Test 4 (30^2, one particle per cell) under pic to t = 0.5, its invariants checked
    every cycle: mass to round-off, no particle below its material's cold curve, the
    floor's energy a small part of the total, and the total energy less the floor's to
    round-off (nodes the particles leave empty give their kinetic energy to the nodes
    their mass went to: without that it drifted by 5.7e-5 of it).  Scaling the matter of
    a cell that two shell particles overfill to fill it (P_c at twice rho0) stopped it
    at t = 0.22 with e down to -1e120."""
    deck = CONFIGS / "paper/test4_converging_shell.toml"
    overrides = ["mesh.cells=[30,30]", "run.method=pic"]
    start = history_row(run(deck, overrides, cycles=1))
    sim = run(deck, [*overrides, "run.check=true"])
    end = history_row(sim)
    assert end["time"] == pytest.approx(0.5)
    assert end["mass"] == pytest.approx(start["mass"], rel=1e-12)
    assert 0.0 <= end["floor_energy"] < 0.01 * start["total_energy"]
    assert end["total_energy"] - end["floor_energy"] == pytest.approx(
        start["total_energy"] - start["floor_energy"], rel=1e-12
    )
    store = sim.solver.store
    for k in np.flatnonzero(sim.solver.carried):
        mine = store.material == k
        cold = sim.solver.eos_list[k].cold_energy(store.density[mine])
        assert (store.energy[mine] >= cold).all()


NEAR_VACUUM = {
    "run": {"method": "pic", "t_end": 0.05},
    "mesh": {"x": [0.0, 1.0], "y": [0.0, 1.0], "cells": [8, 8]},  # walls all round
    "material": [
        {"name": "gas", "eos": {"kind": "ideal_gas", "gamma": 1.4}, "particles": {"per_cell": 4}},
        {"name": "thin", "eos": {"kind": "ideal_gas", "gamma": 1.4},
         "particles": {"per_cell": 4}},
    ],
    "region": [
        {"material": "thin", "shape": {"kind": "everywhere"}, "rho": 1e-6, "p": 1e-6},
        {"material": "gas", "shape": {"kind": "circle", "center": [0.5, 0.5], "radius": 0.2},
         "rho": 1.0, "p": 1000.0},
    ],
}  # fmt: skip


def test_pic_particles_stay_in_the_box_expanding_into_near_vacuum():
    """A gas disc expanding into a near-vacuum in a closed box, pic: every particle
    stays in its cell, the box's walls included, and finite.  Particles that left their
    cell through a face that did not take them read their velocities extrapolated
    beyond it: 32 sat behind a wall at cycle 14, 72 had NaN positions at cycle 93.
    Total energy less the cold-curve floor's additions is conserved."""
    sim = run(NEAR_VACUUM, cycles=1)
    start = history_row(sim)
    sim = run(NEAR_VACUUM)
    store, m = sim.solver.store, sim.mesh
    x, y, i, j = store.x, store.y, store.cell_i, store.cell_j
    assert np.isfinite(store.u).all() and np.isfinite(store.v).all()
    assert ((m.x_all[i] <= x) & (x <= m.x_all[i + 1])).all()
    assert ((m.y_all[j] <= y) & (y <= m.y_all[j + 1])).all()
    end = history_row(sim)
    assert end["total_energy"] - end["floor_energy"] == pytest.approx(
        start["total_energy"] - start["floor_energy"], rel=1e-13
    )


OUTFLOW_CORNER = {
    "run": {"t_end": 0.5, "method": "sp"},
    "mesh": {"x": [0.0, 1.0], "y": [0.0, 1.0], "cells": [20, 20]},
    "boundary": {
        "xmin": {"kind": "inflow", "material": "a", "rho": 2.0, "p": 1.0, "u": [1.5, 1.5]},
        "ymin": {"kind": "inflow", "material": "b", "rho": 0.5, "p": 1.0, "u": [1.5, 1.5]},
        "xmax": {"kind": "outflow"}, "ymax": {"kind": "outflow"},
    },
    "material": [
        {"name": "amb", "eos": {"kind": "ideal_gas", "gamma": 1.4}, "particles": {"per_cell": 4}},
        {"name": "a", "eos": {"kind": "ideal_gas", "gamma": 1.4}, "particles": {"per_cell": 1}},
        {"name": "b", "eos": {"kind": "ideal_gas", "gamma": 1.4},
         "particles": {"per_cell": 9, "max_per_cell": 9}},
    ],
    "region": [
        {"material": "amb", "shape": {"kind": "everywhere"}, "rho": 1.0, "p": 1.0,
         "u": [1.5, 1.5]},
        {"material": "a", "shape": {"kind": "box", "x": [0.8, 1.0], "y": [0.8, 1.0]},
         "rho": 3.0, "p": 1.0, "u": [1.5, 1.5]},
    ],
    "output": {"every": 0.25},
}  # fmt: skip


def test_split_particles_leave_through_an_outflow_corner():
    """Three particle materials flowing out through the corner x = y = 1: after every
    cycle each particle's box touches its logical cell, and the particles hold their
    cells' material (eqs. 8, 16), so what left the grid took its mass with it.  A
    fragment's point particle of 8e-19, its material's PLIC share none at every face,
    stayed in the corner cell while the Lagrangian step took it on: 0.56 beyond the
    grid by t = 0.5, in its cell for ever."""
    deck = load(OUTFLOW_CORNER)
    sim = prepare(deck, Path("corner.toml"))
    store, m = sim.solver.store, sim.mesh
    for _ in time_steps(sim, OutputSchedule(deck.output, deck.run.t_end)):
        i, j = store.cell_i, store.cell_j
        x_low, x_high = store.x - 0.5 * store.extent_x, store.x + 0.5 * store.extent_x
        y_low, y_high = store.y - 0.5 * store.extent_y, store.y + 0.5 * store.extent_y
        assert ((x_low <= m.x_all[i + 1]) & (x_high >= m.x_all[i])).all()
        assert ((y_low <= m.y_all[j + 1]) & (y_high >= m.y_all[j])).all()
        assert particle_invariants(sim.solver)[0] < 1e-12
    assert sim.state.time == 0.5


def test_pic_floor_raises_only_the_particles_below_the_cold_curve():
    """raise_to_cold_curve: a particle below its cold energy goes onto it, one above
    keeps its energy; the energy returned is the particles' mass times what they
    gained."""
    cold = np.array([1.0, 2.0, 0.0])
    density = np.array([2.0, 3.0, 1.0])
    volume = np.array([0.5, 2.0, 1.0])
    energy = np.array([0.25, 5.0, -0.5])
    added = raise_to_cold_curve(cold, density, volume, energy)
    assert energy.tolist() == [1.0, 5.0, 0.0]
    assert added == pytest.approx(1.0 * 0.75 + 1.0 * 0.5, rel=1e-15)


@pytest.mark.parametrize(
    ("carried", "solid", "beta", "rho", "filled", "scale"),
    [
        # particles 0.7 and a grid material 0.5: the grid material yields, to 0.3
        ((True, False), (False, False), (0.7, 0.5), (1.0, 1.0), (0.7, 0.3), 1.0),
        # particles 0.4 and 0.3 of grid material: it takes the room left, 0.6
        ((True, False), (False, False), (0.4, 0.3), (1.0, 1.0), (0.4, 0.6), 1.0),
        # gas particles alone overfill, 1.5 beside 0.5 of grid material: both halved
        # (the classical PIC density)
        ((True, False), (False, False), (1.5, 0.5), (1.0, 1.0), (0.75, 0.25), 2.0),
        # two gases' particles, 0.8: they fill the cell, mass / V
        ((True, True), (False, False), (0.5, 0.3), (1.0, 2.0), (0.625, 0.375), 0.8),
        # a solid's particles 0.7 and a gas's 0.5: the gas fills the 0.3 left
        ((True, True), (True, False), (0.7, 0.5), (10.0, 1.0), (0.7, 0.3), 5.0 / 3.0),
        # a solid's particles alone overfill, 1.5: nothing is squeezed
        ((True, False), (True, False), (1.5, 0.0), (10.0, 0.0), (1.5, 0.0), 1.0),
        # a void cell stays void
        ((True, False), (False, False), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 1.0),
    ],
)
def test_pic_closure_fits_the_gases_around_the_solids(carried, solid, beta, rho, filled, scale):
    """PIC's closure of a cell (fill_cell): grid materials fit in the room the particles
    leave; where there is none, the gases' particles fill what the solids' (which keep
    their volumes) and the grid materials leave; each material's mass beta rho is kept
    and the factor for the gases' particle volumes is returned."""
    fraction = np.array(beta, dtype=float).reshape(2, 1, 1)
    density = np.array(rho, dtype=float).reshape(2, 1, 1)
    mass = fraction * density
    got = fill_cell(0, 0, np.array(carried), np.array(solid), fraction, density)
    assert got == pytest.approx(scale, rel=1e-15)
    assert fraction.ravel() == pytest.approx(filled, rel=1e-15)
    assert (fraction * density).ravel() == pytest.approx(mass.ravel(), rel=1e-15)


def steady_shock_plateau(overrides):
    """Test 2 on 100 x 2 (the paper's cells, two rows): the plateau's std behind the
    shock and the overshoot of the post-shock density 2, as a part of it."""
    sim = run(CONFIGS / "paper/test2_steady_shock.toml", ["mesh.cells=[100,2]",
              "mesh.y=[0.0,2.0]", *overrides])  # fmt: skip
    rho = sim.state.density0[sim.mesh.interior]
    x = 0.5 * (sim.mesh.x_nodes[1:] + sim.mesh.x_nodes[:-1])
    return rho[(x >= 24.0) & (x <= 38.0)].std(), rho.max() / 2.0 - 1.0


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"merge_distance": 0.0},
        {"merge_distance": 0.05},
        {"merge_distance": 0.5},
        {"merge_distance": 4.0},
        {"merge_distance": 0.0, "small_volume": 0.0},
        {"merge_distance": 0.0, "small_volume": 0.5},
        {"merge_distance": 0.0, "per_cell": 1, "max_per_cell": 1},
        {"merge_distance": 0.0, "per_cell": 9, "max_per_cell": 64},
        {"merge_distance": 0.0, "max_per_cell": 4},
    ],
)
def test_steady_shock_is_monotone_whatever_the_particle_options(options):
    """Test 2 under sp: no overshoot beyond 0.5 % and a plateau as flat as egak's at any
    combination setting.  Each particle takes its material's cell state after the remap
    (``share_material_state``); without that, particles of a shock cell compressed alike
    (eqs. 5-7) overshot by 5 % (std 7e-3, egak's 1e-3) unless merge_distance >= 0.71
    merged every pure cell's particles."""
    settings = [f"material[0].particles.{key}={json.dumps(value)}" for key, value in
                options.items()]  # fmt: skip
    egak_std, _ = steady_shock_plateau(["run.method=egak"])
    sp_std, sp_over = steady_shock_plateau(["run.method=sp", *settings])
    assert sp_over <= 0.005 and sp_std <= egak_std


def test_split_particles_move_the_cross_exactly():
    """Test 1 (60^2, one particle per cell in the cross, t = 7.08): the split particles'
    boxes carry the cross without error, to round-off (measured 4.6e-13), and end with
    its edges on faces as the exact solution does (no mixed cell), where egak's PLIC
    smears it (L1 0.63, 100 mixed cells); density stays in [1, 10].  pic, noisy and not
    monotone, runs to the end and keeps the cross's mass, 10 x 8.16, to round-off."""
    figures = {}
    for method in ("egak", "sp", "pic"):
        sim = run(CONFIGS / "paper/test1_cruciform.toml", [f"run.method={method}"])
        deck, m = sim.deck, sim.mesh
        beta = sim.state.fraction[1][m.interior]
        exact = translated_fractions(deck.region[1].shape, (7.08, 7.08), m.x_nodes, m.y_nodes)
        rho = sim.state.density0[m.interior]
        mixed = np.count_nonzero((beta > 1e-9) & (beta < 1.0 - 1e-9))
        figures[method] = (np.abs(beta - exact).sum() * m.dx * m.dy, mixed, rho.min(), rho.max())
        assert sim.state.time == pytest.approx(7.08)
        assert history_row(sim)["mass_cross"] == pytest.approx(81.6, rel=1e-12)
    exact_mixed = np.count_nonzero((exact > 1e-9) & (exact < 1.0 - 1e-9))
    sp_error, sp_mixed, sp_low, sp_high = figures["sp"]
    assert sp_error < 1e-9 and sp_mixed == exact_mixed == 0
    assert sp_low > 1.0 - 1e-12 and sp_high < 10.0 * (1.0 + 1e-12)
    assert sp_error < figures["egak"][0] and sp_mixed <= figures["egak"][1]


def test_near_interface_particles_move_the_cross_exactly():
    """Test 1 with the cross near-interface (section 7): the band's particles carry the
    cross as exactly as particles everywhere do (measured L1 4.6e-13, no mixed cell).
    A sweep's round-off left in a cell whose particles had all crossed used to make the
    next particles grid matter, and a scrap's box took over its partner's (L1 0.46)."""
    band = 'material[1].particles.band="interface"'
    sim = run(CONFIGS / "paper/test1_cruciform.toml", ["run.method=sp", band])
    m = sim.mesh
    beta = sim.state.fraction[1][m.interior]
    exact = translated_fractions(sim.deck.region[1].shape, (7.08, 7.08), m.x_nodes, m.y_nodes)
    assert np.abs(beta - exact).sum() * m.dx * m.dy < 1e-9
    assert np.count_nonzero((beta > 1e-9) & (beta < 1.0 - 1e-9)) == 0


def test_the_band_leaves_the_particles_in_the_order_the_combination_left_them(monkeypatch):
    """After the combination a cell's particles need not be in ident order (a merge
    may keep the later ident): the band's step reads them by cell through the offsets
    of the sort before it, and sorts no more than a cycle without a band does (a sort
    there reordered them: the dumps' order and the sums' round-off changed).  Two sorts
    a cycle, before the Lagrangian move and the combination; the sweeps' transports read
    the particles in order without moving them (``cell_order``)."""
    from spsim.particles.store import ParticleStore

    calls = []

    def counting(method):
        real = getattr(ParticleStore, method)

        def counted(store, ni, nj):
            calls.append(method)
            return real(store, ni, nj)

        return counted

    for method in ("sort_by_cell", "cell_order"):
        monkeypatch.setattr(ParticleStore, method, counting(method))
    band = 'material[1].particles.band="interface"'
    for overrides in (["mesh.cells=[30,30]"], ["mesh.cells=[30,30]", band]):
        sim = run(CONFIGS / "paper/test1_cruciform.toml", ["run.method=sp", *overrides], 3)
        calls.clear()
        sim.solver.step(np.inf)
        assert calls.count("sort_by_cell") == 2, overrides
        assert calls.count("cell_order") == 2, overrides


CLOSED_BOX = """
[run]
method = "sp"
t_end = 100.0
[mesh]
x = [0.0, 1.0]
y = [0.0, 1.0]
cells = [24, 24]
[[material]]
name = "gas"
eos = { kind = "ideal_gas", gamma = 1.4 }
[[material]]
name = "hot"
eos = { kind = "ideal_gas", gamma = 1.67 }
particles = { per_cell = 4 }
[[region]]
material = "gas"
shape = { kind = "everywhere" }
rho = 1.0
p = 0.1
[[region]]
material = "hot"
shape = { kind = "circle", center = [0.4, 0.45], radius = 0.15 }
rho = 2.0
p = 10.0
"""


@pytest.mark.parametrize("carried", ["hot", "both"])
def test_sp_closed_box_conserves_mass_and_energy(tmp_path, carried):
    """Blast in an all-wall box under sp, 150 cycles: each material's mass and the total
    energy to round-off, with particles in one material or both.  (The ghosts' mass
    fluxes must be the boundary images of the particles' interior ones, or the momentum
    remap's kinetic-energy bookkeeping drifts: 3e-5 here before that was done.)"""
    text = CLOSED_BOX
    if carried == "both":
        text = text.replace("gamma = 1.4 }\n", "gamma = 1.4 }\nparticles = { per_cell = 1 }\n")
    path = tmp_path / "box.toml"
    path.write_text(text)
    start = history_row(run(path, cycles=1))
    end = history_row(run(path, cycles=150))
    for column in ("mass_gas", "mass_hot", "total_energy"):
        assert end[column] == pytest.approx(start[column], rel=1e-12), column
    assert end["kinetic_energy"] > 0.01 * end["total_energy"]  # something did move


@pytest.mark.parametrize("method", ["sp", "pic"])
def test_closed_tube_conserves_energy(method):
    """Sod's tube (walls all round, 100x2, particles in its one material) to t = 0.2:
    total energy to round-off (it drifted by 6e-5 under sp, 1.6e-3 under pic, while the
    ghost rows' mass fluxes came from the grid formula)."""
    overrides = ["mesh.cells=[100,2]", "mesh.y=[0.0,0.02]", f"run.method={method}"]
    start = history_row(run(CONFIGS / "sod.toml", overrides, cycles=1))
    end = history_row(run(CONFIGS / "sod.toml", overrides))
    assert end["time"] == pytest.approx(0.2)
    assert end["total_energy"] == pytest.approx(start["total_energy"], rel=1e-12)
    assert end["mass"] == pytest.approx(start["mass"], rel=1e-12)


def band_cells(fraction, k):
    """Cells (interior index) of material k's near-interface band: it is there and not pure
    in the 3x3 block around the cell (a mixed cell, or a pure one beside another)."""
    padded = np.pad(fraction[k], 1, mode="edge")
    blocks = np.lib.stride_tricks.sliding_window_view(padded, (3, 3))
    return (fraction[k] > 0.0) & (blocks.min(axis=(2, 3)) < 1.0 - 1e-12)


@pytest.mark.parametrize(
    ("deck", "overrides", "materials"),
    [
        ("paper/test1_cruciform.toml", ["mesh.cells=[30,30]", "run.t_end=2.0"], [1]),
        ("paper/test4_converging_shell.toml", ["mesh.cells=[22,22]", "run.t_end=0.2"], [0, 1]),
    ],
)
def test_near_interface_particles_follow_the_band(deck, overrides, materials):
    """Section 7 (band = "interface"), every cycle: eqs. 8 and 16 in the cells with
    particles, the particles exactly in the band's cells (mixed cells and one layer of
    pure cells each side), the fractions summing to one, and the cross's mass kept."""
    settings = [*overrides, "run.method=sp"]
    settings += [f'material[{k}].particles.band="interface"' for k in materials]
    deck = load(CONFIGS / deck, settings)
    sim = prepare(deck, CONFIGS / "deck.toml")
    start = history_row(sim)
    m = sim.mesh
    for _ in time_steps(sim, OutputSchedule(deck.output, deck.run.t_end)):
        assert particle_invariants(sim.solver)[0] < 1e-12
        store, fraction = sim.solver.store, sim.state.fraction[(slice(None), *m.interior)]
        assert np.abs(fraction.sum(axis=0) - 1.0).max() < 1e-9
        for k in materials:
            mine = store.material == k
            holding = np.zeros(m.shape, dtype=bool)
            holding[store.cell_i[mine], store.cell_j[mine]] = True
            np.testing.assert_array_equal(holding[m.interior], band_cells(fraction, k))
    if "mass_cross" in start:
        assert history_row(sim)["mass_cross"] == pytest.approx(start["mass_cross"], rel=1e-12)


ROTATED = {  # test 1's cross rotated about its centre, at 30^2
    "cross 17": 17.0,
    "cross 45": 45.0,
    "cross 70": 70.0,
}


@pytest.mark.parametrize("degrees", ROTATED.values(), ids=ROTATED.keys())
def test_split_particles_move_a_slanted_cross_better_than_the_grid(degrees):
    """Test 1's cross rotated: the boxes cut by their material's line move it with a
    smaller L1 of the fraction than egak's PLIC remap (measured on 60^2 with
    scripts/shapes_translation.py: 1.7-13 times smaller; here 30^2), and the density
    stays within its initial bounds [1, 10] in every cycle (pure translation)."""
    import sys

    sys.path.insert(0, str(CONFIGS.parent / "scripts"))
    from shapes_translation import deck_of

    from spsim.compare.exact.translation import polygon_fractions

    errors = {}
    for method in ("egak", "sp"):
        deck, polygon = deck_of(f"cross{degrees:g}", method, 30)
        sim = prepare(deck, Path("deck.toml"))
        m = sim.mesh
        for _ in time_steps(sim, OutputSchedule(deck.output, deck.run.t_end)):
            rho = sim.state.density0[m.interior]
            assert rho.min() >= 1.0 - 1e-12 and rho.max() <= 10.0 + 1e-12
        exact = polygon_fractions(polygon + sim.state.time, m.x_nodes, m.y_nodes)
        errors[method] = np.abs(sim.state.fraction[1][m.interior] - exact).sum() * m.dx * m.dy
    assert errors["sp"] < errors["egak"]


def test_each_particle_takes_its_materials_cell_state():
    """``share_material_state``: two particles of one material in a cell, of densities 1
    and 3 and energies 2 and 1 (volumes 1 and 1), take the cell's state of eq. 19,
    density 2 and energy (2 * 1 + 1 * 3) / 4 = 1.25; mass and energy are kept."""
    cell_i, cell_j, material = np.array([1, 1, 0]), np.array([0, 0, 0]), np.array([0, 0, 1])
    density, energy, volume = np.array([1.0, 3.0, 5.0]), np.array([2.0, 1.0, 7.0]), np.ones(3)
    mat_density, mat_energy = np.zeros((2, 2, 1)), np.zeros((2, 2, 1))
    mat_density[0, 1, 0], mat_energy[0, 1, 0] = 2.0, 1.25
    mat_density[1, 0, 0], mat_energy[1, 0, 0] = 5.0, 7.0
    mass, internal = density @ volume, (density * energy) @ volume
    share_material_state(cell_i, cell_j, material, mat_density, mat_energy, density, energy)
    assert density.tolist() == [2.0, 2.0, 5.0] and energy.tolist() == [1.25, 1.25, 7.0]
    assert density @ volume == mass and (density * energy) @ volume == internal


def test_split_particles_keep_the_bounced_shell_as_compact_as_the_grid():
    """Test 4 on 55^2 at t = 0.5, after the bounce: sp's cells holding a shell fraction
    in (0, 0.01) are within twice egak's (measured 9 and 9, 69 before the pieces were
    refitted to their volumes, ``combine.fit_material``; on 110^2 21, 14 and 487), its
    mixed cells within 20 % (111 and 107), and the peak mean gas density within 2 %
    (15.57 and 15.47)."""
    figures = {}
    for method in ("egak", "sp"):
        deck = load(CONFIGS / "paper/test4_converging_shell.toml",
                    [f"run.method={method}", "mesh.cells=[55,55]"])  # fmt: skip
        sim = prepare(deck, CONFIGS / "deck.toml")
        steps = time_steps(sim, OutputSchedule(deck.output, deck.run.t_end))
        peak = max(history_row(sim)["gas_mean_density"] for _ in steps)
        shell = sim.state.fraction[1][sim.mesh.interior]
        spray = np.count_nonzero((shell > 0.0) & (shell < 0.01))
        mixed = np.count_nonzero((shell > 1e-9) & (shell < 1.0 - 1e-9))
        figures[method] = spray, mixed, peak
    (egak_spray, egak_mixed, egak_peak), (sp_spray, sp_mixed, sp_peak) = figures.values()
    assert sp_spray <= 2 * egak_spray and sp_mixed <= 1.2 * egak_mixed
    assert sp_peak == pytest.approx(egak_peak, rel=0.02)
