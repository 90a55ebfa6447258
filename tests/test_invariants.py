"""`run.check`: the paper's invariants verified every cycle, on every shipped deck under
every method, and a corrupted particle stopping the run; history.csv's
fraction_sum_error."""

import csv
import json

import numpy as np
import pytest
from simulate import CONFIGS, load, run
from typer.testing import CliRunner

from spsim.cli import app
from spsim.deck import DeckError
from spsim.invariants import (
    ROUND_OFF,
    InvariantViolation,
    cleanup_excursion,
    closed_box,
    density_excursion,
    particle_mismatch,
    pure_translation,
)
from spsim.mesh import GHOSTS
from spsim.methods import GridHydro, ParticleHydro
from spsim.remap.cleanup import clean_fragments

DECKS = sorted(
    str(path.relative_to(CONFIGS))
    for pattern in ("*.toml", "paper/*.toml", "verification/*.toml")
    for path in CONFIGS.glob(pattern)
)


@pytest.mark.parametrize("method", ["egak", "sp", "pic"])
@pytest.mark.parametrize("deck", DECKS)
def test_invariants_hold_on_shipped_decks(deck, method):
    overrides = [f"run.method={method}", "run.check=true"]
    try:
        load(CONFIGS / deck, overrides)
    except DeckError as error:  # particle methods need a material with particles
        assert method != "egak" and "particles" in str(error)
        return
    sim = run(CONFIGS / deck, overrides, cycles=3)
    assert sim.checks is not None and sim.state.cycle == 3


@pytest.mark.parametrize(("cell_energy", "particle_energy", "fails"), [
    (6.4e-323, 7e-323, False),  # a cold gas's subnormal energies: no relative precision
    (1.0, 1.0 + 1e-10, True),
])  # fmt: skip
def test_particle_mismatch_is_relative_to_a_normal_scale(cell_energy, particle_energy, fails):
    """The mismatch of eq. 8's internal energy is relative to the cell's total, but no
    less than the smallest normal double (pic's test 3 on 40^2 stopped on 6.4e-323
    against 7e-323, a 'mismatch' of 3 %)."""
    shape = (1, 3, 3)
    fraction, density, energy = np.ones(shape), np.ones(shape), np.full(shape, cell_energy)
    sums = [np.ones(shape), np.ones(shape), np.full(shape, particle_energy)]
    worst, quantity, *_ = particle_mismatch(
        1, 1, 1, np.array([True]), np.array([False]), np.ones(shape[1:]), fraction, density,
        energy, *sums,
    )  # fmt: skip
    assert (worst > ROUND_OFF) is fails
    assert quantity == 2  # the internal energy's is the largest


def test_pure_translation_and_closed_box_are_read_from_the_deck():
    assert pure_translation(load(CONFIGS / "paper/test1_cruciform.toml"))
    assert not pure_translation(load(CONFIGS / "paper/test2_steady_shock.toml"))
    assert not pure_translation(load(CONFIGS / "sod.toml"))
    assert closed_box(load(CONFIGS / "sod.toml"))
    assert not closed_box(load(CONFIGS / "paper/test1_cruciform.toml"))


def test_a_corrupted_particle_stops_the_run(tmp_path, monkeypatch):
    """A particle's volume scaled after a cycle's remap breaks eq. 16 in its cell: the
    run fails (exit 1, run.json "failed") naming the check and the cell."""
    after_remap = ParticleHydro.after_remap

    def corrupt(solver):
        after_remap(solver)
        if solver.state.cycle == 1:  # the cycle being completed is the second
            solver.store.volume[0] *= 1.0 + 1e-6

    monkeypatch.setattr(ParticleHydro, "after_remap", corrupt)
    out = tmp_path / "out"
    args = ["run", str(CONFIGS / "paper/test1_cruciform.toml"), "--out", str(out), "--quiet"]
    for setting in ("mesh.cells=[20,20]", "run.t_end=1.0", "run.method=sp", "run.check=true"):
        args += ["--set", setting]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 1, result.output
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed"
    assert "eqs. 8, 16" in info["message"] and "material cross" in info["message"]
    assert "cell i = " in info["message"] and "(x = " in info["message"]
    assert "cell i = " in result.output


def test_a_density_outside_the_translation_bounds_stops_the_run(tmp_path, monkeypatch):
    """Test 1 is a pure translation: a cross density raised above 10 after a cycle fails
    the check under egak, naming the bounds and the cell; PIC, not monotone, is not
    held to them and runs."""
    after_remap = GridHydro.after_remap

    def corrupt(solver):
        after_remap(solver)
        if solver.state.cycle == 1:
            cross = solver.state.fraction[1]
            i, j = np.unravel_index(np.argmax(cross), cross.shape)
            # beyond what the cleanups may move it (cleanup_excursion: 1e-8 here)
            solver.state.mat_density1[1, i, j] *= 1.0 + 1e-6  # end_step makes it 0

    args = ["mesh.cells=[20,20]", "run.t_end=1.0", "run.check=true"]
    monkeypatch.setattr(GridHydro, "after_remap", corrupt)
    with pytest.raises(InvariantViolation, match=r"density bounds .* cell i = .*material cross"):
        run(CONFIGS / "paper/test1_cruciform.toml", args, cycles=3)
    monkeypatch.undo()
    sim = run(CONFIGS / "paper/test1_cruciform.toml", [*args, "run.method=pic"], cycles=3)
    assert sim.checks.density_bounds is None and sim.state.cycle == 3


def test_history_records_the_fraction_sum_error(tmp_path):
    """Every row has the cycle's largest |sum(beta) - 1| the cleanup renormalised: 0 at
    the start, round-off after (two materials), 0 with one material."""
    out = tmp_path / "out"
    args = ["run", str(CONFIGS / "paper/test1_cruciform.toml"), "--out", str(out), "--quiet"]
    for setting in ("mesh.cells=[20,20]", "run.t_end=1.0"):
        args += ["--set", setting]
    assert CliRunner().invoke(app, args).exit_code == 0
    with open(out / "history.csv") as f:
        errors = [float(row["fraction_sum_error"]) for row in csv.DictReader(f)]
    assert errors[0] == 0.0 and 0.0 < max(errors) < 1e-12
    single = run(CONFIGS / "sod.toml", [], cycles=3)
    assert single.solver.fraction_sum_error == 0.0


BLOB_TRANSLATION = """
[run]
t_end = 1.2
check = true
[mesh]
x = [0.0, 8.0]
y = [0.0, 8.0]
cells = [32, 32]
[boundary]
xmin = { kind = "inflow", material = "ambient", rho = 1.0, e = 0.0, u = [1.0, 0.5] }
ymin = { kind = "inflow", material = "ambient", rho = 1.0, e = 0.0, u = [1.0, 0.5] }
xmax = { kind = "outflow" }
ymax = { kind = "outflow" }
[[material]]
name = "ambient"
eos = { kind = "ideal_gas", gamma = 1.4 }
[[material]]
name = "blob"
eos = { kind = "ideal_gas", gamma = 1.4 }
particles = { per_cell = 1 }
[[region]]
material = "ambient"
shape = { kind = "everywhere" }
rho = 1.0
e = 0.0
u = [1.0, 0.5]
[[region]]
material = "blob"
shape = { kind = "polygon", points = [[2.0, 1.0], [4.0, 2.2], [3.4, 3.2], [1.4, 2.0]] }
rho = 10.0
e = 0.0
u = [1.0, 0.5]
[output]
every = 1.0
"""


@pytest.mark.parametrize("method", ["egak", "sp"])
def test_a_translation_whose_cleanup_moves_a_fragment_passes_the_check(tmp_path, method):
    """A slanted blob translated diagonally: at cycle 13 egak's cleanup moves a blob
    fragment of 3.4e-10 of its cell, and the ambient filling its volume drops to
    1 - 3.4e-10, a departure the cleanup makes by design (cleanup_excursion), not
    round-off; the check stopped the run on it."""
    deck = tmp_path / "blob.toml"
    deck.write_text(BLOB_TRANSLATION)
    sim = run(deck, [f"run.method={method}"])
    assert sim.state.time == 1.2 and sim.checks.density_bounds is not None


def test_one_cleanup_moves_densities_by_at_most_its_derived_bound():
    """The receiver's term of cleanup_excursion is reached: a cell holding blob 0.5 takes
    the blob fragments (f, below the cutoff) of its four face neighbours, their ambient
    filling their volume (1 - f at density 1 - f: a departure f each); its blob's
    density rises from 10 by 4 f 10 / 0.5, a departure 0.5 (80 f / 10) = 4 f of the
    cell, within the bound 4 + (nmat - 1) = 5 cutoffs of one cleanup."""
    g, n, cutoff = GHOSTS, 3, 1e-9
    f = 0.99 * cutoff
    shape = (n + 2 * g + 1, n + 2 * g + 1)
    ambient, blob = 0, 1
    fraction = np.zeros((2, *shape))
    fraction[ambient] = 1.0
    density = np.ones((2, *shape))
    density[blob] = 10.0
    energy = np.zeros((2, *shape))
    centre = (g + 1, g + 1)
    fraction[:, centre[0], centre[1]] = 0.5
    for a, b in ((g, g + 1), (g + 2, g + 1), (g + 1, g), (g + 1, g + 2)):
        fraction[:, a, b] = 1.0 - f, f
    volume = np.ones(shape)
    cells = (n, n, (g, g + n, g, g + n))
    records = (np.zeros((2, *shape), np.int8), np.zeros((2, *shape)), np.zeros((2, *shape)))
    outputs = (np.zeros((2, *shape)), np.zeros((2, *shape)), np.zeros((2, *shape), np.bool_),
               np.zeros(shape))  # fmt: skip
    clean_fragments(
        *cells, cutoff, volume, fraction, density, energy, np.zeros(shape), np.zeros(shape),
        np.ones(2, np.bool_), True, records, outputs,
    )  # fmt: skip
    low, high = np.array([1.0, 10.0]), np.array([1.0, 10.0])
    worst, k, i, j = density_excursion(g, n, n, fraction, density, low, high)
    assert (k, i, j) == (blob, *centre)
    assert worst == pytest.approx(4 * f, rel=1e-6)  # 10 + 8e-8 less 10: 1e-8 relative
    deck = load(CONFIGS / "paper/test1_cruciform.toml", [f"hydro.fraction_cutoff={cutoff}"])
    assert cleanup_excursion(deck, 1) == 5 * cutoff and worst < cleanup_excursion(deck, 1)
