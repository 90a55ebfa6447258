#!/usr/bin/env python
"""Benchmark: the cost of one checkpoint against one cycle, on CloverLeaf's problem.

Times the cycles of ``scripts/bench.py``'s problem and the checkpoints of the state
they reach, written as a run writes them into a scratch folder: the part the run waits
for (the arrays written to the file) and the part a thread finishes while the run goes
on (fsync, rename); reports both against one cycle.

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

from spsim.checkpoint import CheckpointWriter, OutputState, checkpoints  # noqa: E402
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
    waits, finishes = [], []
    with tempfile.TemporaryDirectory(dir=args.folder) as folder:
        writer = CheckpointWriter(Path(folder), [])
        for _ in range(args.checkpoints):
            started = time.perf_counter()
            writer.write(sim, output)
            waited = time.perf_counter()
            writer.wait()
            waits.append(waited - started)
            finishes.append(time.perf_counter() - waited)
        size = checkpoints(Path(folder))[0].stat().st_size
    cycle, wait, finish = (statistics.median(t) for t in (cycle_times, waits, finishes))
    print(
        f"{args.method}, {args.materials} material(s), {args.cells}^2, medians: one cycle "
        f"{1e3 * cycle:.1f} ms; one checkpoint ({size / 1e6:.1f} MB): the run waits "
        f"{1e3 * wait:.1f} ms ({wait / cycle:.2f} cycles; {1e3 * min(waits):.1f}-"
        f"{1e3 * max(waits):.1f} ms), fsync and rename finish in the background in "
        f"{1e3 * finish:.1f} ms ({finish / cycle:.2f} cycles)"
    )


if __name__ == "__main__":
    main()
