"""MPI runs (``mpiexec -n N spsim run``, spsim.mpi): every field bit-identical to the serial
run's, one fields.xdmf stitching the ranks' blocks, bad input told once.

Skipped without mpi4py or an ``mpiexec`` (``pip install -e ".[mpi]"`` installs both).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numba
import numpy as np
import pytest

from spsim.mpi import mpiexec, wheel_mpiexec
from spsim.mpi.layout import choose_layout, layout_problem, split

ROOT = Path(__file__).resolve().parents[1]
SOD = ROOT / "configs" / "sod.toml"
CRUCIFORM = ROOT / "configs" / "paper" / "test1_cruciform.toml"
EXPLOSION = ROOT / "configs" / "paper" / "test3_point_explosion.toml"
SHELL = ROOT / "configs" / "paper" / "test4_converging_shell.toml"

SOD_SET = ["mesh.cells=[40,6]", "run.t_end=0.05", "output.every=0.01"]
CRUCIFORM_SET = ["mesh.cells=[30,30]", "run.t_end=2.0", "output.every=0.5"]
EXPLOSION_SET = ["mesh.cells=[24,24]", "mesh.x=[0.0,3.0]", "mesh.y=[0.0,3.0]", "run.t_end=5.0",
                 "output.every=2.5"]  # fmt: skip
SHELL_SET = ["mesh.cells=[30,30]", "run.t_end=0.1", "output.every=0.05"]


# The mpich wheel's mpiexec (the MPI mpi4py uses), wherever pip put it; not the first on
# the PATH, which may be a system MPI's (Open MPI's /usr/bin/mpiexec on Debian).
MPIEXEC = mpiexec()
HAVE_MPI = importlib.util.find_spec("mpi4py") is not None and MPIEXEC is not None
# CI (.ci/run) sets SPSIM_REQUIRE_MPI=1: the MPI tests must run there, with the wheel's
# mpiexec, not skip.
if os.environ.get("SPSIM_REQUIRE_MPI") == "1" and (not HAVE_MPI or wheel_mpiexec() != MPIEXEC):
    raise RuntimeError(
        f"SPSIM_REQUIRE_MPI=1 but mpi4py or the mpich wheel's mpiexec is missing (found "
        f'{MPIEXEC}, the wheel\'s {wheel_mpiexec()}): pip install -e ".[mpi]"'
    )
needs_mpi = pytest.mark.skipif(
    not HAVE_MPI, reason='needs mpi4py and mpiexec: pip install -e ".[mpi]"'
)


def _env() -> dict:
    return {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "MPI_"))}


def spsim_run(deck: Path, sets, out: Path, ranks: int = 1, extra=()) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "spsim", "run", str(deck), "--out", str(out), "--quiet",
               *extra]  # fmt: skip
    for value in sets:
        command += ["--set", value]
    if ranks > 1:
        command = [MPIEXEC, "-n", str(ranks), *command]
    return subprocess.run(command, capture_output=True, text=True, env=_env(), timeout=600)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The serial runs of the three decks (one each for the whole module)."""
    base = tmp_path_factory.mktemp("serial")
    runs = {}
    for name, deck, sets in (
        ("sod", SOD, SOD_SET), ("cruciform", CRUCIFORM, CRUCIFORM_SET),
        ("explosion", EXPLOSION, EXPLOSION_SET), ("shell", SHELL, SHELL_SET),
    ):  # fmt: skip
        done = spsim_run(deck, sets, base / name)
        assert done.returncode == 0, done.stderr
        runs[name] = base / name
    return runs


def stitched(folder: Path):
    """Every snapshot of an MPI run's fields.xdmf, its blocks joined into whole-grid
    arrays in the serial fields.h5 layout ((ny, nx), x fastest): [(time, {name: array})].
    Checks that the blocks tile the grid (every cell once; nodes on block sides equal)."""
    root = ET.parse(folder / "fields.xdmf").getroot()
    snapshots = []
    for step in root.find("Domain/Grid").findall("Grid"):
        assert step.get("CollectionType") == "Spatial"
        blocks = []
        for grid in step.findall("Grid"):
            (fx, x), (fy, y) = (d.text.split(":") for d in grid.find("Geometry"))
            with h5py.File(folder / fx) as h5:
                xs, ys = h5[x][()], h5[y][()]
            arrays = {}
            for attribute in grid.findall("Attribute"):
                name, (file, path) = attribute.get("Name"), attribute[0].text.split(":")
                with h5py.File(folder / file) as h5:
                    arrays[name] = (attribute.get("Center"), h5[path][()])
            blocks.append((xs, ys, arrays))
        x_all = np.unique(np.concatenate([b[0] for b in blocks]))
        y_all = np.unique(np.concatenate([b[1] for b in blocks]))
        whole = {}
        for xs, ys, arrays in blocks:
            i0, j0 = np.searchsorted(x_all, xs[0]), np.searchsorted(y_all, ys[0])
            for name, (center, data) in arrays.items():
                if center == "Grid":
                    whole[name] = data
                    continue
                node = center == "Node"
                shape = (len(y_all) - 1 + node, len(x_all) - 1 + node)
                target = whole.setdefault(name, np.full(shape, np.nan))
                part = target[j0 : j0 + data.shape[0], i0 : i0 + data.shape[1]]
                if center == "Cell":
                    assert np.isnan(part).all(), f"{name}: blocks overlap"
                else:
                    assert (np.isnan(part) | (part == data)).all(), f"{name}: side nodes differ"
                part[...] = data
        for name, array in whole.items():
            assert not np.isnan(array).any(), f"{name}: the blocks leave cells out"
        snapshots.append((float(step.find("Time").get("Value")), whole, len(blocks)))
    return snapshots


def assert_bit_identical(serial_dir: Path, mpi_dir: Path, blocks: int) -> None:
    with h5py.File(serial_dir / "fields.h5") as h5:
        steps = sorted(name for name in h5 if name.startswith("step_"))
        snapshots = stitched(mpi_dir)
        assert len(snapshots) == len(steps) > 1
        for name, (t, whole, count) in zip(steps, snapshots, strict=True):
            assert count == blocks
            assert t == h5[name].attrs["time"]
            assert sorted(whole) == sorted(h5[name])
            for field, array in whole.items():
                expected = h5[name][field][()]
                assert array.shape == expected.shape
                # bit-identical: the same float64 values (NaN-free, so array_equal is exact)
                assert np.array_equal(array, expected), f"{name}/{field} differs"


def assert_reads_as_serial(serial_dir: Path, mpi_dir: Path, tmp_path: Path) -> None:
    """``spsim.open``, ``spsim export`` and ``spsim plot`` give an MPI run's folder the
    serial run's data: the same arrays at the same times, the same exported files, the
    same map."""
    import spsim

    serial, mpi = spsim.open(serial_dir), spsim.open(mpi_dir)
    assert np.array_equal(serial.times, mpi.times) and len(mpi.times) > 1
    assert all(np.array_equal(a, b) for a, b in zip(serial.nodes, mpi.nodes, strict=True))
    for k in range(len(serial.times)):
        a, b = serial.fields(index=k).load(), mpi.fields(index=k)
        assert (a.time, a.cycle, a.cell, a.node) == (b.time, b.cycle, b.cell, b.node)
        for name in a:
            assert np.array_equal(a[name], b[name]), f"snapshot {k}: {name}"
    assert mpi.fields(serial.times[1]).time == serial.times[1]
    files = {}
    for name, folder in (("serial", serial_dir), ("mpi", mpi_dir)):
        for command in (["export", "--format", "vtu"], ["plot", "--field", "density"]):
            out = tmp_path / f"{command[0]}-{name}"
            done = subprocess.run(
                [sys.executable, "-m", "spsim", *command[:1], str(folder), *command[1:],
                 "--out", str(out)], capture_output=True, text=True, env=_env(), timeout=600,
            )  # fmt: skip
            assert done.returncode == 0, done.stderr
        exported = sorted((tmp_path / f"export-{name}").glob("fields*"))
        files[name] = {p.name: p.read_bytes() for p in exported}
        files[name] |= {p.name: p.read_bytes() for p in (tmp_path / f"plot-{name}").glob("den*")}
    assert len(files["serial"]) == len(serial.times) + 2  # the .vtu files, .pvd, the map
    assert files["mpi"] == files["serial"]


def assert_halo_as_planned(deck_path: Path, sets, info: dict, ranks: int, layout=None) -> None:
    """What each rank's halo exchange sent per cycle (run.json's counters) is what the
    weak-scaling table's bookkeeping (spsim.mpi.halo, without MPI) says it sends."""
    from spsim.deck import load_deck
    from spsim.mpi.halo import exchange_log, planned

    deck = load_deck(deck_path, sets)
    log, _ = exchange_log(deck)
    expected = planned(log, deck.mesh.cells, ranks, layout)
    measured = zip(info["halo"]["messages_per_cycle"], info["halo"]["bytes_per_cycle"],
                   strict=True)  # fmt: skip
    assert [(m, b) for m, b in measured] == [(float(m), float(b)) for m, b in expected]
    assert min(m for m, _ in expected) > 0


def test_layout_minimises_the_halo():
    assert choose_layout(1, (10, 10)) == (1, 1)
    assert choose_layout(4, (40, 6)) == (4, 1)  # 6 rows: split along x only
    assert choose_layout(4, (30, 30)) == (2, 2)
    assert choose_layout(2, (30, 60)) == (1, 2)
    assert choose_layout(2, (30, 30)) == (2, 1)  # a tie: whole rows (j fastest) are swapped
    assert choose_layout(8, (40, 40)) == (4, 2)
    assert choose_layout(2, (4, 4)) is None  # blocks of 2 cells: fewer than the ghosts
    assert layout_problem(4, (30, 30), (2, 2)) is None
    assert "4 blocks for 2 MPI ranks" in layout_problem(2, (30, 30), (2, 2))
    assert "at least 3 x 3" in layout_problem(2, (5, 30), (2, 1))
    assert split(10, 3) == [(0, 4), (4, 3), (7, 3)]


@pytest.mark.parametrize(
    "sides", [None, ([(0, 3), (3, 12), (15, 5)], [(0, 10), (10, 3)])], ids=["even", "moved"]
)
def test_the_blocks_parts_tile_the_whole_grid_for_a_checkpoint(sides):
    """A checkpoint gathers each block's own part (its cells, nodes up to the next
    block's, the ghost layers beyond the grid's sides): every index of the whole grid's
    arrays exactly once; a restart cuts each block back out, ghosts included.  So do the
    blocks a balance moved (``spsim.mpi.balance.regrid`` sends those parts)."""
    import types

    from spsim.mesh import GHOSTS
    from spsim.mpi.block import Block

    cells, layout = (20, 13), (3, 2)
    deck = types.SimpleNamespace(mesh=types.SimpleNamespace(cells=cells),
                                 run=types.SimpleNamespace(ranks=layout))  # fmt: skip
    pad = 2 * GHOSTS + 1
    covered = np.zeros((cells[0] + pad, cells[1] + pad), int)
    whole = np.arange(covered.size, dtype=float).reshape(covered.shape)
    for rank in range(6):
        block = Block(types.SimpleNamespace(rank=rank, size=6), deck)
        if sides is not None:
            block.recut(*sides)
        x, y = block.owned(rank)
        i0, j0, nx, ny = block.cells
        covered[i0 + x.start : i0 + x.stop, j0 + y.start : j0 + y.stop] += 1
        part = block.cut(whole)
        assert part.shape == (nx + pad, ny + pad)
        assert part[GHOSTS, GHOSTS] == whole[i0 + GHOSTS, j0 + GHOSTS]  # its first cell
        assert block.whole_shape(np.zeros((2, *part.shape))) == (2, *covered.shape)
    assert (covered == 1).all()


@pytest.mark.parametrize("geometry", ["planar", "rz"])
def test_a_block_mesh_is_the_whole_grid_there(geometry):
    """A block's coordinates, volumes and areas, ghosts included, are the whole grid's
    (mirrored only at the grid's sides), and its stencil spacing is the grid's."""
    from spsim.mesh import GHOSTS, build_mesh

    whole = build_mesh(geometry, (0.0, 3.0), (0.0, 2.0), (30, 20))
    block = build_mesh(geometry, (0.0, 3.0), (0.0, 2.0), (30, 20), block=(10, 7, 11, 13))
    g = GHOSTS
    assert (block.nx, block.ny) == (11, 13) and block.shape == (11 + 2 * g + 1, 13 + 2 * g + 1)
    rows, columns = slice(10, 10 + block.shape[0]), slice(7, 7 + block.shape[1])
    assert np.array_equal(block.x_all, whole.x_all[rows])
    assert np.array_equal(block.y_all, whole.y_all[columns])
    for name in ("volume", "xarea", "yarea"):
        assert np.array_equal(getattr(block, name), getattr(whole, name)[rows, columns]), name
    assert np.array_equal(block.x_nodes, whole.x_nodes[10:22])
    assert (
        block.spacing
        == whole.spacing
        == (whole.x_all[1] - whole.x_all[0], whole.y_all[1] - whole.y_all[0])
    )
    assert block.y_sides == whole.y_sides == (whole.y_nodes[0], whole.y_nodes[-1])


def test_a_serial_run_does_not_import_mpi(tmp_path):
    code = (
        "import sys, spsim\n"
        f"spsim.run({str(SOD)!r}, out={str(tmp_path / 'run')!r}, "
        "set={'mesh.cells': [20, 4], 'run.t_end': 0.01})\n"
        "assert 'mpi4py' not in sys.modules and 'spsim.mpi.block' not in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(), timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 4])
def test_sod_bit_identical(serial, tmp_path, ranks):
    done = spsim_run(SOD, SOD_SET, tmp_path / "run", ranks)
    assert done.returncode == 0, done.stderr
    assert_bit_identical(serial["sod"], tmp_path / "run", ranks)
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["status"] == "ok" and info["ranks"] == [ranks, 1]
    # without run.threads the ranks share the machine's cores
    assert info["threads"] == max(1, numba.config.NUMBA_NUM_THREADS // ranks)
    assert_halo_as_planned(SOD, SOD_SET, info, ranks)
    assert sorted(p.name for p in (tmp_path / "run").glob("fields.r*.h5")) == [
        f"fields.r{r:04d}.h5" for r in range(ranks)
    ]
    # history.csv once, as many rows as the serial run's (its totals: the blocks' sums in
    # rank order, not bit-identical to the serial sums)
    rows = (tmp_path / "run" / "history.csv").read_text().splitlines()
    serial_rows = (serial["sod"] / "history.csv").read_text().splitlines()
    assert len(rows) == len(serial_rows) and rows[0] == serial_rows[0]
    mass = [float(r.split(",")[3]) for r in rows[1:]]
    serial_mass = [float(r.split(",")[3]) for r in serial_rows[1:]]
    assert np.allclose(mass, serial_mass, rtol=1e-13, atol=0)


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 4])
def test_cruciform_bit_identical(serial, tmp_path, ranks):
    """Paper test 1: two materials, PLIC remap and fragment cleanups across block sides;
    the output reads back (spsim.open, export, plot) as the serial run's."""
    done = spsim_run(CRUCIFORM, CRUCIFORM_SET, tmp_path / "run", ranks)
    assert done.returncode == 0, done.stderr
    assert_bit_identical(serial["cruciform"], tmp_path / "run", ranks)
    assert_reads_as_serial(serial["cruciform"], tmp_path / "run", tmp_path)


@needs_mpi
def test_point_explosion_rz_bit_identical(serial, tmp_path):
    """Paper test 3 in rz: the axis a wall on the bottom blocks only, 2 x 2 blocks."""
    done = spsim_run(EXPLOSION, [*EXPLOSION_SET, "run.ranks=[2,2]"], tmp_path / "run", 4)
    assert done.returncode == 0, done.stderr
    assert_bit_identical(serial["explosion"], tmp_path / "run", 4)
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert_halo_as_planned(EXPLOSION, EXPLOSION_SET, info, 4, (2, 2))


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 4])
def test_converging_shell_rz_bit_identical(serial, tmp_path, ranks):
    """Paper test 4 in rz: three materials (a Mie-Gruneisen shell, gas, vacuum), PLIC
    in the ghost rows beside a block side (no mirror there), void nodes following."""
    done = spsim_run(SHELL, SHELL_SET, tmp_path / "run", ranks)
    assert done.returncode == 0, done.stderr
    assert_bit_identical(serial["shell"], tmp_path / "run", ranks)


STEADY = ROOT / "configs" / "paper" / "test2_steady_shock.toml"
STEADY_SET = ["mesh.cells=[40,6]", "run.t_end=2.0", "output.every=1.0"]
# The particle runs: sp and pic on each deck, the serial run once per module.
PARTICLE_DECKS = {
    "sod": (SOD, SOD_SET), "cruciform": (CRUCIFORM, CRUCIFORM_SET),
    "steady": (STEADY, STEADY_SET), "explosion": (EXPLOSION, EXPLOSION_SET),
    "shell": (SHELL, SHELL_SET),
}  # fmt: skip


@pytest.fixture(scope="module")
def serial_particles(tmp_path_factory):
    """The serial run of a (deck, method) of ``PARTICLE_DECKS``, made on first use."""
    base, runs = tmp_path_factory.mktemp("serial_particles"), {}

    def run(name: str, method: str) -> Path:
        if (name, method) not in runs:
            deck, sets = PARTICLE_DECKS[name]
            out = base / f"{name}-{method}"
            done = spsim_run(deck, [*sets, f"run.method={method}"], out)
            assert done.returncode == 0, done.stderr
            runs[name, method] = out
        return runs[name, method]

    return run


def particle_snapshots(folder: Path) -> list[tuple[float, int, dict[str, np.ndarray]]]:
    """Every listed snapshot of particles.xdmf, serial or an MPI run's (a spatial
    collection of the blocks' grids, each in its particles.rRRRR.h5): (time, grids, the
    particles' arrays by name, ordered by ident)."""
    root = ET.parse(folder / "particles.xdmf").getroot()
    snapshots = []
    for step in root.find("Domain/Grid").findall("Grid"):
        grids = step.findall("Grid") if step.get("CollectionType") == "Spatial" else [step]
        parts: dict[str, list] = {}
        for grid in grids:
            items = [("geometry", grid.find("Geometry")[0])]
            items += [(a.get("Name"), a[0]) for a in grid.findall("Attribute")]
            for name, item in items:
                file, path = item.text.split(":")
                with h5py.File(folder / file) as h5:
                    parts.setdefault(name, []).append(h5[path][()])
        arrays = {n: np.concatenate(v) for n, v in parts.items() if n != "cycle"}
        order = np.argsort(arrays["ident"])
        time = float(step.find("Time").get("Value"))
        snapshots.append((time, len(grids), {n: v[order] for n, v in arrays.items()}))
    return snapshots


def assert_same_particles(read, expected) -> None:
    """The same particles, every field of each (matched by ident)."""
    assert read.count == expected.count
    by_ident, serial_by_ident = np.argsort(read["ident"]), np.argsort(expected["ident"])
    for name in expected:
        assert np.array_equal(read[name][by_ident], expected[name][serial_by_ident]), name


def history_rows(folder: Path, serial_dir: Path):
    """The rows of a run's history.csv and of the serial run's, with the same columns
    and as many."""
    rows = np.genfromtxt(folder / "history.csv", delimiter=",", names=True)
    serial_rows = np.genfromtxt(serial_dir / "history.csv", delimiter=",", names=True)
    assert rows.dtype.names == serial_rows.dtype.names and rows.size == serial_rows.size
    return rows, serial_rows


def assert_particles_as_serial(serial_dir: Path, mpi_dir: Path, ranks: int) -> None:
    """Every field and every particle's every quantity bit-identical to the serial
    run's, the same idents; each rank's particles in its own file; history.csv's
    particle counts the serial ones, its totals to round-off (the blocks' sums)."""
    assert_bit_identical(serial_dir, mpi_dir, ranks)
    serial, mpi = particle_snapshots(serial_dir), particle_snapshots(mpi_dir)
    assert len(mpi) == len(serial) > 1
    for (t, _, expected), (t_mpi, grids, arrays) in zip(serial, mpi, strict=True):
        assert t_mpi == t and 1 <= grids <= ranks
        assert sorted(arrays) == sorted(expected)
        for name, values in arrays.items():
            assert np.array_equal(values, expected[name]), f"t = {t}: {name} differs"
    files = sorted(p.name for p in mpi_dir.glob("particles.r*.h5"))
    assert files == [f"particles.r{r:04d}.h5" for r in range(ranks)]
    import spsim  # spsim.open reads them back as the serial particles (in rank order)

    serial_result, result = spsim.open(serial_dir), spsim.open(mpi_dir)
    assert np.array_equal(result.particle_times, serial_result.particle_times)
    expected, read = serial_result.particles().load(), result.particles().load()
    assert sorted(read) == sorted(expected)
    assert_same_particles(read, expected)
    rows, serial_rows = history_rows(mpi_dir, serial_dir)
    # momentum's scale: |p| <= sqrt(2 M K)
    momentum = np.sqrt(2.0 * serial_rows["mass"].max() * serial_rows["kinetic_energy"].max())
    for name in rows.dtype.names:
        scale = np.abs(serial_rows[name]).max()
        scale = max(scale, momentum) if name.startswith("momentum") else scale
        assert np.allclose(rows[name], serial_rows[name], rtol=0, atol=1e-12 * scale), name
    assert np.array_equal(rows["particles"], serial_rows["particles"])
    # each sweep's ghost copies: one message to each neighbour along it, counted
    info = json.loads((mpi_dir / "run.json").read_text())
    px, py = info["ranks"]
    neighbours = [(r % px > 0) + (r % px < px - 1) + (r // px > 0) + (r // px < py - 1)
                  for r in range(ranks)]  # fmt: skip
    assert info["halo"]["particle_messages_per_cycle"] == [float(n) for n in neighbours]
    assert sum(info["halo"]["particle_bytes_per_cycle"]) > 0


@needs_mpi
@pytest.mark.parametrize("method", ["sp", "pic"])
@pytest.mark.parametrize(
    ("name", "ranks", "layout"),
    [("sod", 2, None), ("sod", 4, None), ("cruciform", 4, None), ("steady", 2, None),
     ("explosion", 4, (2, 2)), ("shell", 2, None)],
    ids=["sod-2", "sod-4", "test1-2x2", "test2-2", "test3-rz-2x2", "test4-rz-2"],
)  # fmt: skip
def test_particle_methods_bit_identical(serial_particles, tmp_path, method, name, ranks,
                                        layout):  # fmt: skip
    """sp and pic on several ranks: the serial run's fields and particles, bit for bit
    (the transport's block sides taken by both blocks from ghost copies, new idents
    numbered as in serial)."""
    deck, sets = PARTICLE_DECKS[name]
    sets = [*sets, f"run.method={method}"]
    if layout is not None:
        sets.append(f"run.ranks=[{layout[0]},{layout[1]}]")
    done = spsim_run(deck, sets, tmp_path / "run", ranks)
    assert done.returncode == 0, done.stderr
    assert_particles_as_serial(serial_particles(name, method), tmp_path / "run", ranks)


SPLIT_DECK = """
[run]
method = "sp"
t_end = 0.25
[mesh]
x = [0.0, 1.0]
y = [0.0, 1.0]
cells = [12, 12]
[boundary]
xmin = { kind = "outflow" }
xmax = { kind = "outflow" }
ymin = { kind = "outflow" }
ymax = { kind = "outflow" }
[[material]]
name = "ambient"
eos = { kind = "ideal_gas", gamma = 1.4 }
particles = { per_cell = 4 }
[[material]]
name = "disc"
eos = { kind = "ideal_gas", gamma = 1.4 }
particles = { per_cell = 4 }
[[region]]
material = "ambient"
shape = { kind = "everywhere" }
rho = 1.0
p = 1.0
u = [%(u)s, %(v)s]
[[region]]
material = "disc"
shape = { kind = "circle", center = [0.5, 0.5], radius = 0.25 }
rho = 4.0
p = 1.0
u = [%(u)s, %(v)s]
[output]
every = 0.05
"""


@needs_mpi
@pytest.mark.parametrize(
    "velocity",
    [(1.0, 0.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 1.0), (-1.0, -1.0)],
    ids=["right", "left", "down", "up-right", "down-left"],
)
def test_split_particles_cross_block_faces_as_in_serial(tmp_path, velocity):
    """A disc of a second material moving across the corner where 2 x 2 blocks meet: the
    particles its faces split move to the next block, in both directions along x, and
    diagonally through the corner, with the serial masses, volumes and lineage
    (mother, daughter, ident, where they started)."""
    deck = tmp_path / "split.toml"
    deck.write_text(SPLIT_DECK % {"u": velocity[0], "v": velocity[1]})
    serial, mpi = tmp_path / "serial", tmp_path / "mpi"
    assert spsim_run(deck, [], serial).returncode == 0
    done = spsim_run(deck, ["run.ranks=[2,2]"], mpi, 4)
    assert done.returncode == 0, done.stderr
    assert_particles_as_serial(serial, mpi, 4)
    spread = set()  # the blocks over which a family (a mother and her daughters) lies
    for _, _, particles in particle_snapshots(mpi):
        x, y = particles["geometry"].T
        block = (x >= 0.5) * 1 + (y >= 0.5) * 2
        daughter = particles["daughter"].astype(bool)
        family = np.where(daughter, particles["mother"], particles["ident"])
        for mother in np.unique(family[daughter]):
            spread.add(frozenset(block[family == mother].tolist()))
    assert any(len(blocks) > 1 for blocks in spread)  # a split's parts in two blocks
    if all(velocity):  # and through the corner, in diagonal neighbours
        assert any({0, 3} <= blocks or {1, 2} <= blocks for blocks in spread)


# The opening of a pvpython script reading sys.argv[1] with each of ParaView's XDMF
# readers in turn (``reader``), its findings gathered in ``result``.
PV_EACH_READER = (
    "import json, sys\n"
    "from paraview import simple\n"
    "from paraview.vtk.util.numpy_support import vtk_to_numpy\n"
    "result = {}\n"
    "for name in ('XDMFReader', 'Xdmf3ReaderS'):\n"
    "    key = 'FileNames' if name == 'XDMFReader' else 'FileName'\n"
    "    reader = getattr(simple, name)(**{key: [sys.argv[1]]})\n"
)


def _read_in_paraview(tmp_path: Path, body: str, xdmf: Path) -> dict:
    """What a pvpython script (``PV_EACH_READER`` then ``body``, which fills ``result``
    and dumps it to sys.argv[2]) finds in ``xdmf`` with each XDMF reader."""
    script, got = tmp_path / "read.py", tmp_path / "got.json"
    script.write_text(PV_EACH_READER + body)
    done = subprocess.run([shutil.which("pvpython"), str(script), str(xdmf), str(got)],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(got.read_text())


@needs_mpi
def test_particles_xdmf_opens_in_paraview_as_the_serial_particles(serial_particles, tmp_path):
    """Both ParaView readers read the 2 x 2 blocks' particles as one cloud per time: at
    every time the serial run's particles (by ident)."""
    pvpython = shutil.which("pvpython")
    if pvpython is None:
        pytest.skip("pvpython (ParaView) is not on PATH")
    out = tmp_path / "run"
    sets = [*CRUCIFORM_SET, "run.method=sp", "run.ranks=[2,2]"]
    assert spsim_run(CRUCIFORM, sets, out, 4).returncode == 0
    found = _read_in_paraview(
        tmp_path,
        "    merged = simple.MergeBlocks(Input=reader)\n"
        "    result[name] = {}\n"
        "    for time in reader.TimestepValues:\n"
        "        merged.UpdatePipeline(time)\n"
        "        data = merged.GetClientSideObject().GetOutputDataObject(0)\n"
        "        ident = vtk_to_numpy(data.GetPointData().GetArray('ident'))\n"
        "        result[name][repr(time)] = sorted(int(k) for k in ident)\n"
        "json.dump(result, open(sys.argv[2], 'w'))\n",
        out / "particles.xdmf",
    )
    expected = particle_snapshots(serial_particles("cruciform", "sp"))
    for reader, steps in found.items():
        assert [float(time) for time in steps] == [time for time, _, _ in expected], reader
        for idents, (_, _, particles) in zip(steps.values(), expected, strict=True):
            assert idents == particles["ident"].tolist(), reader


@needs_mpi
@pytest.mark.parametrize("method", ["sp", "pic"])
def test_particle_restart_on_the_same_ranks_is_bit_identical(serial_particles, tmp_path,
                                                             method):  # fmt: skip
    """A 2 x 2-rank sp or pic run stopped at run.max_cycles, its newest checkpoint
    removed: --restart on the same ranks goes on to the serial run's fields and particles
    bit for bit (the checkpoint holds every block's particles)."""
    out = tmp_path / "run"
    sets = [*CRUCIFORM_SET, f"run.method={method}", "output.checkpoint_every={cycles=5}"]
    done = spsim_run(CRUCIFORM, [*sets, "run.max_cycles=12"], out, 4)
    assert done.returncode == 1 and "run.max_cycles" in done.stderr, done.stderr
    newest = max((out / "checkpoints").iterdir())
    newest.unlink()
    resumed = spsim_run(CRUCIFORM, sets, out, 4, ["--restart", str(out)])
    assert resumed.returncode == 0, resumed.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "ok" and info["restarted_from"].endswith("cycle_000000010.ckpt")
    assert_particles_as_serial(serial_particles("cruciform", method), out, 4)


@needs_mpi
@pytest.mark.parametrize("method", ["sp", "pic"])
def test_blocks_that_move_with_the_work_keep_the_serial_run_and_restart_bit_identical(
    serial_particles, tmp_path, method
):
    """Test 1's cross moving across 2 blocks, the work counted every 2 cycles: the blocks'
    sides move (run.json), each snapshot's blocks in their files, which fields.xdmf
    names; the fields and particles are the serial run's bit for bit.  Stopped after the
    sides moved and --restart from a checkpoint written on moved blocks, the run goes on
    in them: the serial run again, and history.csv the uninterrupted run's to the digit
    (the counts that move the blocks are the same)."""
    sets = [*CRUCIFORM_SET, f"run.method={method}", "run.balance_every=2"]
    whole = tmp_path / "whole"
    done = spsim_run(CRUCIFORM, sets, whole, 2)
    assert done.returncode == 0, done.stderr
    info = json.loads((whole / "run.json").read_text())
    assert info["block_moves"] >= 2 and info["blocks"][0] != [[0, 15], [15, 15]]
    assert_particles_as_serial(serial_particles("cruciform", method), whole, 2)
    moved = sorted(whole.glob("fields.2x1.b*.r0000.h5"))
    assert moved
    for path in moved:
        with h5py.File(path) as h5:
            assert h5["x"].size != 16  # not the even split's 15 cells

    out = tmp_path / "stopped"
    checkpoints = [*sets, "output.checkpoint_every={cycles=5}"]
    done = spsim_run(CRUCIFORM, [*checkpoints, "run.max_cycles=12"], out, 2)
    assert done.returncode == 1 and "run.max_cycles" in done.stderr, done.stderr
    from spsim.checkpoint import read_checkpoint

    newest = max((out / "checkpoints").iterdir())
    assert read_checkpoint(newest).blocks not in (None, [[[0, 15], [15, 15]], [[0, 30]]])
    other = tmp_path / "other"  # the same checkpoint, restarted on 2 x 2 blocks
    shutil.copytree(out, other)
    resumed = spsim_run(CRUCIFORM, checkpoints, out, 2, ["--restart", str(out)])
    assert resumed.returncode == 0, resumed.stderr
    assert_particles_as_serial(serial_particles("cruciform", method), out, 2)
    assert (out / "history.csv").read_text() == (whole / "history.csv").read_text()
    resumed = spsim_run(CRUCIFORM, checkpoints, other, 4, ["--restart", str(other)])
    assert resumed.returncode == 0, resumed.stderr
    import spsim

    serial, result = spsim.open(serial_particles("cruciform", method)), spsim.open(other)
    assert np.array_equal(result.times, serial.times)
    for k in range(len(serial.times)):
        expected, read = serial.fields(index=k).load(), result.fields(index=k)
        assert all(np.array_equal(read[name], expected[name]) for name in expected), k
        assert_same_particles(result.particles(index=k).load(), serial.particles(index=k).load())


REPLAY_SCRIPT = """
import sys
from pathlib import Path
from mpi4py import MPI
from spsim.deck import load_deck
from spsim.mpi.block import Block
from spsim.run import OutputSchedule, balance_of, history_row, prepare, replay, time_steps

def sides(sim):
    return sim.block.x_ranges, sim.block.y_ranges

deck = load_deck(Path(sys.argv[1]), sys.argv[2:])
sim = prepare(deck, Path(sys.argv[1]), Block(MPI.COMM_WORLD, deck))
balance, rows, checked = balance_of(sim), {}, []
for _ in time_steps(sim, OutputSchedule(deck.output, deck.run.t_end)):
    cycle = sim.state.cycle
    rows[cycle] = history_row(sim)
    before = sides(sim)
    moved = balance.moved(sim)
    if cycle >= 4 and cycle % 2 == 0 and moved not in checked:  # counted: moved or not
        after = sides(sim)
        again = replay(sim, cycle, None)  # as a failure in the next step recomputes it
        assert history_row(again) == rows[cycle], (history_row(again), rows[cycle])
        assert sides(again) == before and sides(sim) == after  # the run's own untouched
        assert balance_of(again).moved(again) == moved and sides(again) == after
        checked.append(moved)
assert balance.moves >= 2 and sorted(checked) == [False, True], checked
print("moves", balance.moves)
"""


@needs_mpi
def test_the_last_good_state_recomputed_moves_the_blocks_as_the_run_did(tmp_path):
    """A failed run's last good state is recomputed (``replay``) with the blocks moving
    as the run's did: on test 1 under sp on 2 ranks, the blocks counted every 2 cycles,
    at a cycle after which they stayed and at one after which they moved, the same sides
    and history row to the digit, and the same move after it (made before the
    checkpoint of that state is written); the run's own blocks left as they were."""
    script = tmp_path / "replay.py"
    script.write_text(REPLAY_SCRIPT)
    sets = [*CRUCIFORM_SET, "run.method=sp", "run.balance_every=2"]
    command = [MPIEXEC, "-n", "2", sys.executable, str(script), str(CRUCIFORM), *sets]
    done = subprocess.run(command, capture_output=True, text=True, env=_env(), timeout=600)
    assert done.returncode == 0, done.stderr
    assert "moves" in done.stdout


@needs_mpi
def test_stitched_xdmf_opens_in_paraview_as_the_serial_grid(serial, tmp_path):
    """Both ParaView readers read the 2 x 2 blocks as one dataset: the serial cell count
    and, cell by cell (by their centres), the serial densities."""
    pvpython = shutil.which("pvpython")
    if pvpython is None:
        pytest.skip("pvpython (ParaView) is not on PATH")
    out = tmp_path / "run"
    done = spsim_run(CRUCIFORM, [*CRUCIFORM_SET, "run.ranks=[2,2]"], out, 4)
    assert done.returncode == 0, done.stderr
    found = _read_in_paraview(
        tmp_path,
        "    times = list(reader.TimestepValues)\n"
        "    merged = simple.CellCenters(Input=simple.MergeBlocks(Input=reader))\n"
        "    merged.UpdatePipeline(times[-1])\n"
        "    data = merged.GetClientSideObject().GetOutputDataObject(0)\n"
        "    points = vtk_to_numpy(data.GetPoints().GetData())\n"
        "    density = vtk_to_numpy(data.GetPointData().GetArray('density'))\n"
        "    result[name] = {'times': times, 'x': points[:, 0].tolist(),\n"
        "                    'y': points[:, 1].tolist(), 'density': density.tolist()}\n"
        "json.dump(result, open(sys.argv[2], 'w'))\n",
        out / "fields.xdmf",
    )
    with h5py.File(serial["cruciform"] / "fields.h5") as h5:
        steps = sorted(name for name in h5 if name.startswith("step_"))
        times = [float(h5[name].attrs["time"]) for name in steps]
        density = h5[steps[-1]]["density"][()]  # (ny, nx)
        x, y = h5["x"][()], h5["y"][()]
    for reader, result in found.items():
        assert result["times"] == pytest.approx(times, rel=1e-12), reader
        assert len(result["density"]) == density.size == 900, reader
        i = np.searchsorted(x, result["x"]) - 1
        j = np.searchsorted(y, result["y"]) - 1
        assert sorted(zip(i.tolist(), j.tolist(), strict=True)) == sorted(
            (a, b) for a in range(30) for b in range(30)
        ), reader  # every cell once
        # ParaView's arrays are float64 here: the values read back exactly
        assert np.array_equal(np.array(result["density"]), density[j, i]), reader


@needs_mpi
def test_a_layout_that_does_not_fit_is_bad_input(tmp_path):
    done = spsim_run(SOD, [*SOD_SET, "run.ranks=[2,2]"], tmp_path / "run", 2)
    assert done.returncode == 2
    assert "run.ranks = [2, 2]: 4 blocks for 2 MPI ranks" in done.stderr
    assert not (tmp_path / "run").exists()


HOT_SPOT_DECK = """
[run]
t_end = 0.01
[mesh]
x = [0.0, 1.0]
y = [0.0, 1.0]
cells = [10, 10]
[[material]]
name = "gas"
eos = { kind = "ideal_gas", gamma = 1.4 }
[[material]]
name = "hot"
eos = { kind = "ideal_gas", gamma = 1.4 }
[[region]]
material = "gas"
shape = { kind = "everywhere" }
rho = 1.0
e = 1.0
[[region]]
material = "hot"
shape = { kind = "box", x = %(x)s, y = %(x)s }
rho = 1.0
e = 10.0
"""


@needs_mpi
@pytest.mark.parametrize(("x", "code"), [("[0.511, 0.512]", 2), ("[0.1, 0.2]", 0)])
def test_a_region_painting_no_volume_is_bad_input_on_every_rank(tmp_path, x, code):
    """On 2 x 1 ranks the check is the whole grid's: a box between the sampling points of
    cell (5, 5) (0.005 apart) paints no block, and every rank exits 2, told once, nothing
    written; a box in rank 0's block alone paints none of rank 1's and runs."""
    deck = tmp_path / "hot.toml"
    deck.write_text(HOT_SPOT_DECK % {"x": x})
    done = spsim_run(deck, ["run.ranks=[2,1]"], tmp_path / "run", 2)
    assert done.returncode == code, done.stderr
    if code == 2:
        assert done.stderr.count("error:") == 1, done.stderr
        assert "region[1] (material hot, shape box) paints no volume on the grid" in done.stderr
        assert not (tmp_path / "run").exists()


@needs_mpi
def test_a_failed_step_stops_every_rank_with_exit_1(tmp_path):
    """run.max_cycles reached: every rank fails alike; run.json and the output kept."""
    out = tmp_path / "run"
    done = spsim_run(SOD, [*SOD_SET, "run.max_cycles=3"], out, 2)
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("error:") == 1
    assert "run.max_cycles = 3 reached" in done.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed" and info["cycles"] == 3
    assert len(stitched(out)) >= 1


# Rank 1's (sitecustomize): after the second cycle's remap, one of its particles' volume
# is off by 1e-6, which breaks eq. 16 in that particle's cell.
ONE_RANK_CORRUPT_PARTICLE = """
import os
if os.environ.get("PMI_RANK") == "1":
    from spsim.methods import ParticleHydro
    after_remap = ParticleHydro.after_remap
    def corrupt(solver):
        after_remap(solver)
        if solver.state.cycle == 1:
            solver.store.volume[0] *= 1.0 + 1e-6
    ParticleHydro.after_remap = corrupt
"""


@needs_mpi
@pytest.mark.parametrize(
    ("deck", "sets"),
    [(CRUCIFORM, [*CRUCIFORM_SET, "run.method=sp"]), (CRUCIFORM, CRUCIFORM_SET),
     (SOD, [*SOD_SET, "run.method=pic"]), (SHELL, [*SHELL_SET, "run.method=sp"])],
    ids=["test1-sp", "test1-egak", "sod-pic", "test4-sp"],
)  # fmt: skip
def test_run_check_holds_on_several_ranks(tmp_path, deck, sets):
    """run.check on 4 ranks (2 x 2; Sod's 40 x 6 as 4 x 1): every invariant, with the
    whole grid's bounds and masses, holds every cycle, as in serial."""
    ranks = ["run.ranks=[4,1]"] if deck == SOD else ["run.ranks=[2,2]"]
    done = spsim_run(deck, [*sets, *ranks, "run.check=true"], tmp_path / "run", 4)
    assert done.returncode == 0, done.stderr


@needs_mpi
def test_run_check_on_one_rank_stops_every_rank(tmp_path):
    """A particle corrupted on rank 1 only: every rank stops with exit 1 after that cycle,
    the violation told once, naming the check and the cell in the whole grid's index
    (one of rank 1's cells), as the serial check does."""
    env = _with_sitecustomize(tmp_path, ONE_RANK_CORRUPT_PARTICLE)
    deck = tmp_path / "split.toml"  # 12 x 12 cells, particles everywhere
    deck.write_text(SPLIT_DECK % {"u": 1.0, "v": 0.0})
    out = tmp_path / "run"
    command = [MPIEXEC, "-n", "2", sys.executable, "-m", "spsim", "run", str(deck), "--out",
               str(out), "--quiet", "--set", "run.check=true",
               "--set", "run.ranks=[2,1]"]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("eqs. 8, 16") == 1, done.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed" and "eqs. 8, 16" in info["message"]
    i = int(info["message"].split("cell i = ")[1].split(",")[0])
    assert 6 <= i < 12  # one of rank 1's cells (the 2 x 1 split's right half)


# Every rank's (sitecustomize): the step from cycle 4, after which test 1's blocks moved,
# fails half-way (its velocities wrecked), as a tangled cell fails a step.
FAIL_AFTER_A_MOVE = """
from spsim.methods import GridHydro, StepFailure
step = GridHydro.step
def failing(self, dt_limit):
    if self.state.cycle != 4:
        return step(self, dt_limit)
    self.state.xvel1[...] = 1e30
    raise StepFailure("a cell's volume became non-positive (ratio -3)")
GridHydro.step = failing
"""


@needs_mpi
def test_a_step_failing_after_the_blocks_moved_leaves_its_last_good_state_on_them(
    serial_particles, tmp_path
):
    """sp on 2 ranks, the blocks counted every 2 cycles: they move after cycle 4, and the
    next step fails on every rank, wrecking the state.  The checkpoint of cycle 4 is
    recomputed from t = 0 (``replay``, moving as the run did) on the moved blocks, and
    --restart from it goes on to the serial run's fields and particles, its history.csv
    the uninterrupted run's to the digit."""
    sets = [*CRUCIFORM_SET, "run.method=sp", "run.balance_every=2"]
    whole = tmp_path / "whole"
    done = spsim_run(CRUCIFORM, sets, whole, 2)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "run"
    command = [MPIEXEC, "-n", "2", sys.executable, "-m", "spsim", "run", str(CRUCIFORM),
               "--out", str(out), "--quiet", *[f"--set={value}" for value in sets]]  # fmt: skip
    env = _with_sitecustomize(tmp_path, FAIL_AFTER_A_MOVE)
    failed = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600)
    assert failed.returncode == 1 and "cycle 4" in failed.stderr, failed.stderr
    assert "no checkpoint" not in failed.stderr, failed.stderr
    from spsim.checkpoint import read_checkpoint

    (written,) = (out / "checkpoints").iterdir()
    checkpoint = read_checkpoint(written)
    even = [[[0, 15], [15, 15]], [[0, 30]]]
    assert checkpoint.cycle == 4 and checkpoint.blocks not in (None, even)  # the moved ones
    resumed = spsim_run(CRUCIFORM, sets, out, 2, ["--restart", str(out)])
    assert resumed.returncode == 0, resumed.stderr
    assert_particles_as_serial(serial_particles("cruciform", "sp"), out, 2)
    assert (out / "history.csv").read_text() == (whole / "history.csv").read_text()


SOD_LONG = ["mesh.cells=[200,6]"]  # 110 cycles to t_end: long enough to stop in


@pytest.fixture(scope="module")
def serial_sod_long(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "sod_long"
    done = spsim_run(SOD, SOD_LONG, out)
    assert done.returncode == 0, done.stderr
    return out


def _with_sitecustomize(tmp_path: Path, code: str) -> dict:
    """The ranks' environment with ``code`` as the sitecustomize every rank's interpreter
    imports at start (a fault injected into one rank: ``PMI_RANK``)."""
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(code)
    paths = [str(hook), *filter(None, [os.environ.get("PYTHONPATH")])]
    return _env() | {"PYTHONPATH": os.pathsep.join(paths)}


# Imported by every rank's interpreter (sitecustomize): rank 1's third HDF5 write finds
# the disk full, the fault an output folder on a rank's own disk meets.
ONE_RANK_DISK_FULL = """
import errno, os
if os.environ.get("PMI_RANK") == "1":
    import spsim.io.xdmf
    from spsim.io.errors import OutputError
    calls = []
    def check_room(path, data_bytes, _check=spsim.io.xdmf.check_room):
        calls.append(path)
        if len(calls) == 3:
            raise OutputError(path, OSError(errno.ENOSPC, "No space left on device"))
        _check(path, data_bytes)
    spsim.io.xdmf.check_room = check_room
"""


@needs_mpi
def test_an_output_fault_on_one_rank_stops_every_rank_resumable(serial_sod_long, tmp_path):
    """Rank 1 alone cannot write its block: it tells its fault once and aborts every
    rank (exit 1); every block file left opens, and ``--restart`` from the last
    checkpoint finishes the run bit-identical to the serial one."""
    env = _with_sitecustomize(tmp_path, ONE_RANK_DISK_FULL)
    out = tmp_path / "run"
    command = [MPIEXEC, "-n", "2", sys.executable, "-m", "spsim", "run", str(SOD), "--out",
               str(out), "--quiet", "--set", SOD_LONG[0],
               "--set", "output.checkpoint_every={cycles=10}"]  # fmt: skip
    failed = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600)
    assert failed.returncode == 1, failed.stderr
    assert failed.stderr.count("error: rank 1: cannot write") == 1, failed.stderr
    assert "No space left on device" in failed.stderr
    blocks = sorted(out.glob("fields.r*.h5"))
    assert len(blocks) == 2
    for block in blocks:
        with h5py.File(block, "r"):
            pass
    resumed = subprocess.run([*command, "--restart", str(out)], capture_output=True,
                             text=True, env=_env(), timeout=600)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "ok" and info["restarted_from"].endswith(".ckpt")
    assert_bit_identical(serial_sod_long, out, 2)


def _descendants(pid: int) -> list[int]:
    """The processes below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def _rank_process(launcher: int, rank: int) -> int:
    """The pid of MPI rank ``rank`` under the mpiexec ``launcher`` (its PMI_RANK)."""
    for pid in _descendants(launcher):
        try:
            environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"PMI_RANK={rank}".encode() in environ and b"PMI_SIZE=2" in environ:
            return pid
    raise AssertionError(f"no rank {rank} under mpiexec {launcher}")


@needs_mpi
@pytest.mark.parametrize(
    ("target", "signum"),
    [("mpiexec", signal.SIGTERM), ("rank 1", signal.SIGTERM), ("rank 1", signal.SIGHUP)],
)
def test_sigterm_stops_every_rank_readable_and_resumable(serial_sod_long, tmp_path, target, signum):
    """SIGTERM to mpiexec (a batch system's time limit), or SIGTERM or SIGHUP to one
    rank's process only: every rank stops before the same cycle, exit 143, run.json
    "interrupted" by that signal, told once, every block readable, a checkpoint written;
    ``--restart`` on the same ranks then finishes the run bit-identical to the
    uninterrupted serial one."""
    out = tmp_path / "run"
    command = [MPIEXEC, "-n", "2", sys.executable, "-m", "spsim", "run", str(SOD), "--out",
               str(out), "--quiet", "--set", SOD_LONG[0]]  # fmt: skip
    run = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, env=_env())
    history = out / "history.csv"
    deadline = time.monotonic() + 300
    while not (history.exists() and len(history.read_text().splitlines()) > 5):
        assert run.poll() is None and time.monotonic() < deadline, "the run ended early"
        time.sleep(0.05)
    if target == "mpiexec":
        run.send_signal(signum)
    else:
        os.kill(_rank_process(run.pid, 1), signum)
    _, stderr = run.communicate(timeout=120)
    assert run.returncode == 143, stderr
    assert stderr.count("terminated") == 1
    info = json.loads((out / "run.json").read_text())
    assert (info["status"], info["message"]) == ("interrupted", f"terminated ({signum.name})")
    assert info["t_reached"] < 0.2
    stopped_at = info["cycles"]
    assert info["last_checkpoint"]["cycle"] == stopped_at  # written at the stop
    assert len(stitched(out)) >= 1  # every block readable
    resumed = subprocess.run([*command, "--restart", str(out)], capture_output=True, text=True,
                             env=_env(), timeout=600)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "ok" and info["restarted_from"].endswith(
        f"cycle_{stopped_at:09d}.ckpt"
    )
    assert_bit_identical(serial_sod_long, out, 2)
    rows = history.read_text().splitlines()
    assert len(rows) == len((serial_sod_long / "history.csv").read_text().splitlines())


def _layout_files(kind: str, tag: str | None, blocks: int) -> list[str]:
    """The files of ``kind`` of a layout: a serial run's (``tag`` None) ``kind.h5``, an MPI
    run's one per block, ``kind.TAGrRRRR.h5`` ("" the output's first layout)."""
    if tag is None:
        return [f"{kind}.h5"]
    return [f"{kind}.{tag}r{rank:04d}.h5" for rank in range(blocks)]


def assert_restarts_as_serial(serial_dir: Path, out: Path, tmp_path: Path, layouts) -> None:
    """A run restarted on other layouts has every snapshot of the uninterrupted serial run
    ``serial_dir``, bit for bit: its fields (stitched from fields.xdmf, every time a
    spatial collection of blocks) and particles (particles.xdmf's, by ident), both read
    back by spsim.open and, with pvpython on PATH, by both ParaView readers as one series
    each (the fields' densities, the particles' idents at every time); each layout's
    files hold exactly its snapshots; history.csv has the serial rows (times, steps and
    cycles; particle counts).  ``layouts``: (last cycle, tag, blocks) of each stretch of
    snapshots in order (``_layout_files``)."""
    import spsim

    serial_result, result = spsim.open(serial_dir), spsim.open(out)
    cycles = [serial_result.fields(index=k).cycle for k in range(len(serial_result.times))]
    stretch = [next(k for k, (last, _, _) in enumerate(layouts) if c <= last) for c in cycles]
    with h5py.File(serial_dir / "fields.h5") as h5:
        steps = sorted(name for name in h5 if name.startswith("step_"))
        snapshots = stitched(out)
        assert len(snapshots) == len(steps) == len(cycles) > 3
        for name, (t, whole, count), k in zip(steps, snapshots, stretch, strict=True):
            assert count == layouts[k][2] and t == h5[name].attrs["time"]
            assert sorted(whole) == sorted(h5[name])
            for field, array in whole.items():
                assert np.array_equal(array, h5[name][field][()]), f"{name}/{field} differs"
    particles = (serial_dir / "particles.xdmf").exists()
    for kind in ("fields", "particles") if particles else ("fields",):
        for k, (_, tag, blocks) in enumerate(layouts):
            for file in _layout_files(kind, tag, blocks):
                with h5py.File(out / file) as h5:
                    held = sorted(name for name in h5 if name.startswith("step_"))
                wanted = [s for s, j in zip(steps, stretch, strict=True)
                          if layouts[j][1:] == layouts[k][1:]]  # fmt: skip
                assert held == wanted, file
    assert np.array_equal(result.times, serial_result.times)
    for k in range(len(cycles)):
        expected, read = serial_result.fields(index=k), result.fields(index=k)
        assert read.cycle == expected.cycle
        assert all(np.array_equal(read[n], expected[n]) for n in expected)
    if particles:
        serial, mpi = particle_snapshots(serial_dir), particle_snapshots(out)
        assert len(mpi) == len(serial) == len(cycles)
        for (t, _, expected), (t_mpi, _, arrays) in zip(serial, mpi, strict=True):
            assert t_mpi == t and sorted(arrays) == sorted(expected)
            for name, values in arrays.items():
                assert np.array_equal(values, expected[name]), f"t = {t}: {name} differs"
        assert np.array_equal(result.particle_times, serial_result.particle_times)
        for k in range(len(cycles)):
            expected = serial_result.particles(index=k).load()
            assert_same_particles(result.particles(index=k).load(), expected)
    rows, serial_rows = history_rows(out, serial_dir)
    for name in ("time", "dt", "cycle", *(["particles"] if particles else [])):
        assert np.array_equal(rows[name], serial_rows[name]), name
    if shutil.which("pvpython") is None:
        return
    cells = serial_result.fields().shape[0] * serial_result.fields().shape[1]
    found = _read_in_paraview(  # ParaView opens the layouts' snapshots as one series
        tmp_path,
        "    result[name] = []\n"
        "    merged = simple.MergeBlocks(Input=reader)\n"
        "    for time in reader.TimestepValues:\n"
        "        merged.UpdatePipeline(time)\n"
        "        data = merged.GetClientSideObject().GetOutputDataObject(0)\n"
        "        density = vtk_to_numpy(data.GetCellData().GetArray('density'))\n"
        "        result[name].append([time, len(density), sorted(density.tolist())])\n"
        "json.dump(result, open(sys.argv[2], 'w'))\n",
        out / "fields.xdmf",
    )
    for reader, steps in found.items():
        assert [t for t, _, _ in steps] == pytest.approx(list(serial_result.times), rel=1e-12)
        for k, (_, count, density) in enumerate(steps):
            expected = np.sort(serial_result.fields(index=k)["density"].ravel())
            assert count == cells and np.array_equal(density, expected), (reader, k)
    if not particles:
        return
    found = _read_in_paraview(  # and the layouts' particles as one series
        tmp_path,
        "    merged = simple.MergeBlocks(Input=reader)\n"
        "    result[name] = []\n"
        "    for time in reader.TimestepValues:\n"
        "        merged.UpdatePipeline(time)\n"
        "        data = merged.GetClientSideObject().GetOutputDataObject(0)\n"
        "        ident = vtk_to_numpy(data.GetPointData().GetArray('ident'))\n"
        "        result[name].append(sorted(int(k) for k in ident))\n"
        "json.dump(result, open(sys.argv[2], 'w'))\n",
        out / "particles.xdmf",
    )
    for reader, steps in found.items():
        assert steps == [p["ident"].tolist() for _, _, p in serial], reader


# sp on test 1: a snapshot every other cycle (16 cycles), a checkpoint every third; the
# blocks stay as each layout began them, so that each layout's snapshots are in its files
# (blocks that move and restarts from them: test_blocks_that_move_with_the_work_...).
RESTART_SET = ["mesh.cells=[30,30]", "run.t_end=2.0", "run.method=sp", "output.particles=true",
               "output.every_cycles=2", "output.checkpoint_every={cycles=3}",
               "run.balance_every=0"]  # fmt: skip


@needs_mpi
def test_a_restart_on_other_ranks_goes_on_bit_identical(tmp_path):
    """sp on 2 ranks as 1 x 2 blocks, stopped at run.max_cycles, goes on from its
    checkpoint on 4 ranks (2 x 2); stopped again and its newest checkpoint removed, it
    ends on 2 ranks as 2 x 1 from the one before.  Every snapshot is the uninterrupted
    serial run's, bit for bit (``assert_restarts_as_serial``); each layout's snapshots
    are in its own block files, and the last restart dropped the 2 x 2 files' snapshots
    after its checkpoint."""
    serial_dir, out = tmp_path / "serial", tmp_path / "run"
    done = spsim_run(CRUCIFORM, RESTART_SET, serial_dir)
    assert done.returncode == 0, done.stderr
    sets = [*RESTART_SET, "run.max_cycles=6", "run.ranks=[1,2]"]
    first = spsim_run(CRUCIFORM, sets, out, 2)
    assert first.returncode == 1 and "run.max_cycles" in first.stderr, first.stderr
    sets = [*RESTART_SET, "run.max_cycles=12"]
    second = spsim_run(CRUCIFORM, sets, out, 4, ["--restart", str(out)])
    assert second.returncode == 1 and "run.max_cycles" in second.stderr, second.stderr
    newest = max((out / "checkpoints").iterdir())
    assert newest.name == "cycle_000000012.ckpt"
    newest.unlink()  # the last restart goes on from cycle 9
    sets = [*RESTART_SET, "run.ranks=[2,1]"]
    last = spsim_run(CRUCIFORM, sets, out, 2, ["--restart", str(out)])
    assert last.returncode == 0, last.stderr
    assert json.loads((out / "run.json").read_text())["restarted_from"].endswith("09.ckpt")
    # the snapshots of cycles 0-6 on 1 x 2 blocks, 8 on 2 x 2, 10-16 on 2 x 1
    layouts = [(6, "", 2), (8, "2x2.", 4), (16, "2x1.", 2)]
    assert_restarts_as_serial(serial_dir, out, tmp_path, layouts)


@needs_mpi
def test_a_serial_run_goes_on_on_mpi_ranks_and_back_bit_identical(tmp_path):
    """sp in serial, stopped at run.max_cycles, goes on from its checkpoint on 2 ranks
    (1 x 2 blocks); stopped again and its newest checkpoint removed, it ends in serial
    from the one before.  Every snapshot is the uninterrupted serial run's, bit for bit
    (``assert_restarts_as_serial``): the serial ones in fields.h5 and particles.h5, the
    2-rank one in block files named by their layout; fields.xdmf lists every time as
    blocks, the serial ones as one; the last restart dropped the blocks' later
    snapshots; run.json and history.csv are the last run's, whole."""
    serial_dir, out = tmp_path / "serial", tmp_path / "run"
    done = spsim_run(CRUCIFORM, RESTART_SET, serial_dir)
    assert done.returncode == 0, done.stderr
    first = spsim_run(CRUCIFORM, [*RESTART_SET, "run.max_cycles=6"], out)
    assert first.returncode == 1 and "run.max_cycles" in first.stderr, first.stderr
    sets = [*RESTART_SET, "run.max_cycles=12", "run.ranks=[1,2]"]
    second = spsim_run(CRUCIFORM, sets, out, 2, ["--restart", str(out)])
    assert second.returncode == 1 and "run.max_cycles" in second.stderr, second.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["ranks"] == [1, 2] and info["restarted_from"].endswith("06.ckpt")
    newest = max((out / "checkpoints").iterdir())
    assert newest.name == "cycle_000000012.ckpt"
    newest.unlink()  # the serial restart goes on from cycle 9
    last = spsim_run(CRUCIFORM, RESTART_SET, out, 1, ["--restart", str(out)])
    assert last.returncode == 0, last.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "ok" and info["restarted_from"].endswith("09.ckpt")
    assert "ranks" not in info
    assert info["cycles"] == json.loads((serial_dir / "run.json").read_text())["cycles"]
    # the snapshots of cycles 0-6 in serial, 8 on 1 x 2 blocks, 10-16 in serial
    layouts = [(6, None, 1), (8, "1x2.", 2), (16, None, 1)]
    assert_restarts_as_serial(serial_dir, out, tmp_path, layouts)


@needs_mpi
def test_an_mpi_run_goes_on_in_serial_and_on_other_ranks_bit_identical(tmp_path):
    """egak on 2 ranks (1 x 2), stopped at run.max_cycles, goes on in serial (its
    snapshots in a new fields.h5) and, stopped again, ends on 4 ranks (2 x 2) from the
    serial run's checkpoint: every snapshot the uninterrupted serial run's, bit for bit
    (``assert_restarts_as_serial``)."""
    sets = [*RESTART_SET, "run.method=egak"]
    serial_dir, out = tmp_path / "serial", tmp_path / "run"
    done = spsim_run(CRUCIFORM, sets, serial_dir)
    assert done.returncode == 0, done.stderr
    first = spsim_run(CRUCIFORM, [*sets, "run.max_cycles=6", "run.ranks=[1,2]"], out, 2)
    assert first.returncode == 1 and "run.max_cycles" in first.stderr, first.stderr
    second = spsim_run(CRUCIFORM, [*sets, "run.max_cycles=12"], out, 1, ["--restart", str(out)])
    assert second.returncode == 1 and "run.max_cycles" in second.stderr, second.stderr
    last = spsim_run(CRUCIFORM, [*sets, "run.ranks=[2,2]"], out, 4, ["--restart", str(out)])
    assert last.returncode == 0, last.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "ok" and info["restarted_from"].endswith("12.ckpt")
    # the snapshots of cycles 0-6 on 1 x 2 blocks, 8-12 in serial, 14-16 on 2 x 2
    layouts = [(6, "", 2), (12, None, 1), (16, "2x2.", 4)]
    assert_restarts_as_serial(serial_dir, out, tmp_path, layouts)


@needs_mpi
@pytest.mark.parametrize(
    ("name", "deck", "sets", "every", "stop"),
    [("cruciform", CRUCIFORM, CRUCIFORM_SET, 5, 12), ("shell", SHELL, SHELL_SET, 4, 10)],
    ids=["test1", "test4-rz"],
)
def test_restart_on_the_same_ranks_is_bit_identical(serial, tmp_path, name, deck, sets, every,
                                                    stop):  # fmt: skip
    """A 2-rank run stopped at run.max_cycles, its newest checkpoint removed: --restart on
    2 ranks goes on from the one before (its later snapshots and history rows dropped) to
    every field of the uninterrupted serial run, bit for bit."""
    out = tmp_path / "run"
    sets = [*sets, f"output.checkpoint_every={{cycles={every}}}"]
    done = spsim_run(deck, [*sets, f"run.max_cycles={stop}"], out, 2)
    assert done.returncode == 1 and "run.max_cycles" in done.stderr, done.stderr
    newest, older = sorted((out / "checkpoints").iterdir(), reverse=True)
    assert newest.name == f"cycle_{stop:09d}.ckpt"
    newest.unlink()
    start = every * (stop // every)
    assert older.name == f"cycle_{start:09d}.ckpt"

    resumed = spsim_run(deck, sets, out, 2, ["--restart", str(out)])
    assert resumed.returncode == 0, resumed.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "ok" and info["restarted_from"].endswith(older.name)
    assert_bit_identical(serial[name], out, 2)
    rows = (out / "history.csv").read_text().splitlines()
    serial_rows = (serial[name] / "history.csv").read_text().splitlines()
    assert len(rows) == len(serial_rows)
    assert [r.split(",")[:3] for r in rows] == [r.split(",")[:3] for r in serial_rows]


def _compare(*args) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "spsim", "compare", str(SOD), "--quiet", *args]
    for value in SOD_SET:
        command += ["--set", value]
    return subprocess.run(command, capture_output=True, text=True, env=_env(), timeout=600)


def _csv(path: Path) -> dict[str, str]:
    header, row = path.read_text().splitlines()
    return dict(zip(header.split(","), row.split(","), strict=True))


@needs_mpi
def test_compare_ranks_runs_each_method_on_n_ranks(tmp_path):
    """spsim compare --ranks 2: egak's run is a 2-rank one, its field metrics the serial
    compare's exactly (the fields are bit-identical; the history's changes only to
    round-off), the command in compare.md."""
    assert _compare("--methods", "egak", "--out", str(tmp_path / "one")).returncode == 0
    done = _compare("--methods", "egak", "--ranks", "2", "--out", str(tmp_path / "two"))
    assert done.returncode == 0, done.stderr
    info = json.loads((tmp_path / "two" / "egak" / "run.json").read_text())
    assert info["status"] == "ok" and info["ranks"] == [2, 1]
    one, two = _csv(tmp_path / "one" / "compare.csv"), _csv(tmp_path / "two" / "compare.csv")
    for key in ("status", "cells", "cycles", "t_final", "density_l1", "density_min",
                "density_max", "undershoot", "overshoot"):  # fmt: skip
        assert two[key] == one[key], key
    assert abs(float(two["mass_change"]) - float(one["mass_change"])) < 1e-13
    assert "--ranks 2" in (tmp_path / "two" / "compare.md").read_text()


@needs_mpi
def test_compare_ranks_runs_a_particle_method_on_n_ranks(tmp_path):
    """spsim compare --methods sp --ranks 2: the serial compare's field metrics exactly
    and its particle counts (the runs' particles are the serial ones)."""
    assert _compare("--methods", "sp", "--out", str(tmp_path / "one")).returncode == 0
    done = _compare("--methods", "sp", "--ranks", "2", "--out", str(tmp_path / "two"))
    assert done.returncode == 0, done.stderr
    one, two = _csv(tmp_path / "one" / "compare.csv"), _csv(tmp_path / "two" / "compare.csv")
    keys = ["status", "cells", "cycles", "t_final", "density_l1", "density_min",
            "density_max", "particles_initial", "particles_max", "particles_final"]  # fmt: skip
    for key in keys:
        assert two[key] == one[key], key


def test_compare_ranks_below_one_is_bad_input(tmp_path):
    """--ranks 0: exit 2 naming the option, nothing run or written."""
    out = tmp_path / "cmp"
    done = _compare("--methods", "egak", "--ranks", "0", "--out", str(out))
    assert done.returncode == 2 and "--ranks 0: must be at least 1" in done.stderr
    assert not out.exists()
