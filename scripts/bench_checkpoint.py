#!/usr/bin/env python
"""Benchmark: the cost of one checkpoint against one cycle, on CloverLeaf's problem.

Times the cycles of ``scripts/bench.py``'s problem and the writing of a checkpoint of
the state they reach (built in memory, written, fsynced and renamed, as a run writes it)
into a scratch folder, and reports both and their ratio.

    python scripts/bench_checkpoint.py                      # 512^2, one material, egak
    python scripts/bench_checkpoint.py --cells 256 --method sp --materials 2
    python scripts/bench_checkpoint.py --folder /scratch    # checkpoints on that disk
"""

import argparse
import math
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from bench import clover_deck  # noqa: E402

from spsim.checkpoint import OutputState, write_checkpoint  # noqa: E402
from spsim.io.xdmf import SeriesState  # noqa: E402
from spsim.run import prepare  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=512)
    parser.add_argument("--cycles", type=int, default=20)
    parser.add_argument("--checkpoints", type=int, default=10)
    parser.add_argument("--materials", type=int, choices=(1, 2), default=1)
    parser.add_argument("--method", choices=("egak", "pic", "sp"), default="egak")
    parser.add_argument("--folder", type=Path, default=None, help="Where to write them.")
    args = parser.parse_args()

    sim = prepare(clover_deck(args.cells, args.materials, args.method), Path("bench"))
    sim.solver.step(math.inf)  # compile (or load) the kernels
    cycle_times = []
    for _ in range(args.cycles):
        started = time.perf_counter()
        sim.solver.step(math.inf)
        sim.state.time += sim.state.dt
        cycle_times.append(time.perf_counter() - started)
    output = OutputState(SeriesState("<Xdmf/>", [0.0]), None, 0, {}, 0.0, 0.0)
    write_times = []
    with tempfile.TemporaryDirectory(dir=args.folder) as folder:
        for _ in range(args.checkpoints):
            started = time.perf_counter()
            path = write_checkpoint(Path(folder), sim, output)
            write_times.append(time.perf_counter() - started)
        size = path.stat().st_size
    cycle, write = statistics.median(cycle_times), statistics.median(write_times)
    print(
        f"{args.method}, {args.materials} material(s), {args.cells}^2: one cycle "
        f"{1e3 * cycle:.1f} ms (median of {args.cycles}), one checkpoint "
        f"{1e3 * write:.1f} ms (median of {args.checkpoints}; {size / 1e6:.1f} MB, "
        f"{1e3 * min(write_times):.1f}-{1e3 * max(write_times):.1f} ms): "
        f"{write / cycle:.2f} cycles"
    )


if __name__ == "__main__":
    main()
