"""A first run's kernels compiled in parallel (spsim.precompile) from the list of what the
methods' runs compile (spsim/kernels.json, scripts/kernel_list.py)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

from spsim import precompile

ROOT = Path(__file__).resolve().parents[1]
ENTRIES = json.loads(precompile.KERNELS.read_text())


def test_the_kernel_list_is_what_the_runs_compile():
    """Short runs of scripts/kernel_list.py's decks with each method call exactly the
    kernel signatures the list holds, for those methods (its --check)."""
    command = [sys.executable, str(ROOT / "scripts" / "kernel_list.py"), "--check"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stdout + done.stderr


def test_each_listed_signature_reads_back_as_written():
    for entry in ENTRIES:
        for kind in entry["signature"]:
            assert precompile.spelled(precompile.parsed(kind)) == kind


def test_the_shares_hold_a_methods_kernels_once_each_kernel_whole():
    """Every kernel signature of a method in one share; a kernel's all in the same one,
    the set-up's in the first (the run's own process)."""

    def key(entry):
        return entry["kernel"], tuple(entry["signature"])

    for method in ("egak", "pic", "sp"):
        listed = sorted(key(entry) for entry in ENTRIES if method in entry["methods"])
        for count in (1, 2, 3):
            split = precompile.shares(method, count)
            assert sorted(key(entry) for share in split for entry in share) == listed
            owner = {}
            for index, share in enumerate(split):
                for entry in share:
                    assert owner.setdefault(entry["kernel"], index) == index
                    assert index == 0 or not entry["setup"]


def datasets(path: Path) -> dict:
    """The arrays of an HDF5 file, by name."""
    found = {}

    def keep(name, item):
        if isinstance(item, h5py.Dataset):
            found[name] = item[()]

    with h5py.File(path) as file:
        file.visititems(keep)
    return found


def test_a_first_run_on_a_cold_cache_compiles_in_parallel_to_the_same_results(tmp_path):
    """With an empty cache (NUMBA_CACHE_DIR) a Sod run on two threads says it compiles and
    compiles egak's kernels in two processes: all are cached after it, and its output is
    the warm-cache run's, bit for bit."""
    sod = [str(ROOT / "configs" / "sod.toml"), "--set", "mesh.cells=[20,4]", "--threads", "2"]
    cold = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    said = {}
    for name, env in (("cold", cold), ("warm", os.environ)):
        command = [sys.executable, "-m", "spsim", "run", *sod, "--out", str(tmp_path / name)]
        done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, done.stderr
        said[name] = done.stderr
    assert "spsim: compiling kernels, first run only" in said["cold"]
    cached = {path.name.split("-")[0] for path in (tmp_path / "cache").rglob("*.nbi")}
    for entry in ENTRIES:
        if "egak" in entry["methods"]:
            module, name = entry["kernel"].rsplit(".", 1)
            assert f"{module.rsplit('.', 1)[1]}.{name}" in cached
    cold_fields, warm_fields = (datasets(tmp_path / name / "fields.h5") for name in said)
    assert cold_fields.keys() == warm_fields.keys() and cold_fields
    for name, values in cold_fields.items():
        assert np.array_equal(values, warm_fields[name])
