"""Results do not depend on the thread count: every field and every particle
bit-identical for 1, 2 and 4 threads (the kernels gather, never scatter, and their
reductions run in a fixed order)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent

CASES = [
    ("sod.toml", ["mesh.cells=[100,4]", "run.t_end=0.05"]),
    ("paper/test1_cruciform.toml", ["mesh.cells=[30,30]", "run.t_end=1.0"]),
    ("paper/test2_steady_shock.toml", ["mesh.cells=[50,2]", "mesh.y=[0.0,2.0]", "run.t_end=3.0"]),
    ("paper/test4_converging_shell.toml", ["mesh.cells=[22,22]", "run.t_end=0.1"]),
]

# Runs every case at 1, 2 and 4 threads in one process (NUMBA_NUM_THREADS=4 allows
# set_num_threads(4) on a 2-core machine) and prints, per case, a digest per count.
SCRIPT = """
import hashlib, json, sys
import numba, numpy as np
sys.path.insert(0, sys.argv[1])
from simulate import CONFIGS, run
digests = {}
for deck, overrides in json.loads(sys.argv[2]):
    for method in ("egak", "sp", "pic"):
        key = f"{deck} {method}"
        digests[key] = []
        for threads in (1, 2, 4):
            numba.set_num_threads(threads)
            sim = run(CONFIGS / deck, [*overrides, f"run.method={method}"])
            h = hashlib.sha256()
            for name in ("fraction", "mat_density0", "mat_energy0", "xvel0", "yvel0"):
                h.update(np.ascontiguousarray(getattr(sim.state, name)).tobytes())
            h.update(repr((sim.state.time, sim.state.cycle)).encode())
            store = getattr(sim.solver, "store", None)
            if store is not None:
                for name, array in sorted(store.fields().items()):
                    h.update(name.encode() + np.ascontiguousarray(array).tobytes())
            digests[key].append(h.hexdigest())
print(json.dumps(digests))
"""


@pytest.fixture(scope="module")
def digests():
    env = {**os.environ, "NUMBA_NUM_THREADS": "4"}
    cases = [(deck, o) for deck, o in CASES]
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(TESTS), json.dumps(cases)],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("method", ["egak", "sp", "pic"])
@pytest.mark.parametrize("deck", [deck for deck, _ in CASES])
def test_results_do_not_depend_on_the_thread_count(digests, deck, method):
    one, two, four = digests[f"{deck} {method}"]
    assert one == two == four


# The fragment cleanup on a grid full of fragments (a fifth of the fractions under the
# cutoff, the sums off by round-off): every output at 1, 2 and 4 threads, as digests.
CLEANUP_SCRIPT = """
import hashlib, json
import numba, numpy as np
from spsim.mesh import GHOSTS as g
from spsim.remap.cleanup import clean_fragments
n, nmat = 40, 3
shape, cells = (n + 2 * g + 1, n + 2 * g + 1), (nmat, n + 2 * g + 1, n + 2 * g + 1)
rng = np.random.default_rng(7)
fraction = rng.random(cells)
fraction[rng.random(cells) < 0.2] = 1e-10
fraction /= fraction.sum(axis=0) * (1.0 + 1e-15)
density, energy = 1.0 + rng.random(cells), rng.random(cells)
xvel, yvel, volume = rng.random(shape), rng.random(shape), 0.5 + rng.random(shape)
digests = []
for threads in (1, 2, 4):
    numba.set_num_threads(threads)
    state = [fraction.copy(), density.copy(), energy.copy()]
    records = (np.zeros(cells, np.int8), np.zeros(cells), np.zeros(cells))
    outputs = (np.zeros(cells), np.zeros(cells), np.zeros(cells, np.bool_), np.zeros(shape))
    error = clean_fragments(
        n, n, (g, g + n, g, g + n), 1e-9, volume, *state, xvel, yvel,
        np.ones(nmat, np.bool_), True, records, outputs,
    )
    h = hashlib.sha256(repr(error).encode())
    for array in (*state, *outputs):
        h.update(np.ascontiguousarray(array).tobytes())
    digests.append((h.hexdigest(), int(outputs[2].sum())))
print(json.dumps(digests))
"""


def test_the_fragment_cleanup_does_not_depend_on_the_thread_count():
    """Every output of the cleanup (fractions, densities, energies, what the particles
    follow) bit-identical at 1, 2 and 4 threads, with hundreds of fragments moved."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "4"}
    done = subprocess.run(
        [sys.executable, "-c", CLEANUP_SCRIPT], env=env, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    digests = json.loads(done.stdout.strip().splitlines()[-1])
    assert digests[0][1] > 100
    assert digests[0] == digests[1] == digests[2]
