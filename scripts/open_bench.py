"""How long `spsim.open` takes on an output folder of 1000 snapshots (issue 15: < 1 s).

Builds the folder with the run's own writers (FieldWriter, HistoryWriter, run.json) on
a 64 x 48 grid, then times, each in a fresh process (a cold start, as a notebook's; the
folder, 105 MB, takes minutes to build: the run's .xdmf is rewritten at every snapshot):
`spsim.open`, its `.times`, one `.fields(t)` with one array read, and `.history`.

    python scripts/open_bench.py [--snapshots 1000] [--keep DIR]
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from spsim.io.fields import FieldWriter
from spsim.io.history import HistoryWriter
from spsim.io.runinfo import write_run_json

NX, NY = 64, 48

TIMED = """
import time
started = time.perf_counter()
import spsim
open_run = spsim.open  # imports spsim.results (numpy, h5py)
t0 = time.perf_counter()
result = open_run(FOLDER)
t1 = time.perf_counter()
times = result.times
t2 = time.perf_counter()
density = result.fields(times[len(times) // 2])["density"]
t3 = time.perf_counter()
history = result.history
t4 = time.perf_counter()
print(len(times), density.shape, len(history["time"]))
print(f"import {t0 - started:.3f} s; open {t1 - t0:.4f} s, times {t2 - t1:.3f} s, "
      f"fields(t)['density'] {t3 - t2:.3f} s, history {t4 - t3:.3f} s: "
      f"open to an array {t3 - t0:.3f} s")
"""


def build(folder: Path, snapshots: int) -> None:
    x, y = np.linspace(0.0, 4.0, NX + 1), np.linspace(0.0, 3.0, NY + 1)
    writer = FieldWriter(folder, x, y)
    history = HistoryWriter(folder / "history.csv", ["time", "dt", "cycle", "mass"])
    rng = np.random.default_rng(0)
    for k in range(snapshots):
        t = 0.01 * k
        cells = {name: rng.random((NX, NY)) for name in ("density", "pressure", "energy")}
        nodes = {"velocity_x": rng.random((NX + 1, NY + 1))}
        writer.write(t, k, cell_fields=cells, node_fields=nodes)
        history.append({"time": t, "dt": 0.01, "cycle": k, "mass": 1.0})
    writer.close()
    history.close()
    write_run_json(folder / "run.json", {"status": "ok", "resolved_deck": {}})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--snapshots", type=int, default=1000)
    parser.add_argument("--keep", type=Path, help="build the folder here and keep it")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp) / "run"
        started = time.perf_counter()
        built = "an earlier call"
        if not (folder / "run.json").is_file():  # --keep: built by an earlier call
            build(folder, args.snapshots)
            built = f"{time.perf_counter() - started:.1f} s"
        size = sum(p.stat().st_size for p in folder.iterdir()) / 1e6
        print(f"{folder}: {args.snapshots} snapshots of {NX}x{NY}, {size:.0f} MB, built in {built}")
        for _ in range(3):
            code = f"FOLDER = {str(folder)!r}\n" + TIMED
            out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
            print(out.stdout.strip() or out.stderr)


if __name__ == "__main__":
    main()
