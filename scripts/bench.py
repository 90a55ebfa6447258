#!/usr/bin/env python
"""Benchmark: cell-updates (and particle-updates) per second of the solver.

The problem is CloverLeaf's benchmark (DESIGN.md, "Benchmarks"): a 10 x 10
planar box with walls, ideal gas gamma = 1.4, background rho = 0.2, e = 1.0,
a block 0 <= x <= 5, 0 <= y <= 2 with rho = 1.0, e = 2.5, at rest.  A rate is
cells x cycles / wall seconds over the timed cycles; JIT compilation is
excluded by a short warm-up run first.

    python scripts/bench.py                    # 256^2 and 512^2, 50 cycles each
    python scripts/bench.py --cells 960 --cycles 87   # CloverLeaf's own size
    python scripts/bench.py --materials 2      # the block as a second material
    python scripts/bench.py --method sp        # split particles, 4 per cell in every material
    python scripts/bench.py --repeat 5         # five runs per size: the range of their rates
    python scripts/bench.py --threads 2        # numba threads (default 1)
    python scripts/bench.py --json             # one JSON object per size on stdout
    mpiexec -n 2 python scripts/bench.py --cells 512   # egak on 2 MPI ranks (blocks of the grid)

Under mpiexec each rank runs its block (spsim.mpi) and rank 0 prints the whole grid's
rate (the ranks start and end the timed cycles together); use the mpiexec of the mpi
extra (beside python), one thread per rank on a machine with as many cores as ranks.

With two materials the block is its own material (same EOS), so its edge is
a moving interface of mixed cells remapped by PLIC.
"""

import argparse
import json
import platform
import time
import tracemalloc
from pathlib import Path

import numba

from spsim.deck import Deck
from spsim.mpi import communicator, launched_rank
from spsim.run import balance_of, history_row, prepare


def clover_deck(cells: int, materials: int, method: str) -> Deck:
    gas = {"kind": "ideal_gas", "gamma": 1.4}
    names = ["gas", "block"][:materials]
    particles = None if method == "egak" else {"per_cell": 4}
    block = {"kind": "box", "x": [0.0, 5.0], "y": [0.0, 2.0]}
    return Deck.model_validate(
        {
            "run": {
                "title": "CloverLeaf benchmark",
                "t_end": 0.5,
                "dt_initial": 0.04,
                "method": method,
            },  # fmt: skip
            "mesh": {"x": [0.0, 10.0], "y": [0.0, 10.0], "cells": [cells, cells]},
            "material": [{"name": n, "eos": gas, "particles": particles} for n in names],
            "region": [
                {"material": "gas", "shape": {"kind": "everywhere"}, "rho": 0.2, "e": 1.0},
                {"material": names[-1], "shape": block, "rho": 1.0, "e": 2.5},
            ],
        }
    )


def measure(cells: int, cycles: int, materials: int, method: str) -> tuple[float, float, dict]:
    """Cell-updates and particle-updates per second over ``cycles`` cycles on a
    cells x cells grid (particle-updates: particles alive each cycle, summed), and the
    memory the run holds per cell after its first cycle (``bytes_per_cell`` in the row:
    every allocation Python and numpy report to tracemalloc, grid, work arrays and
    particles, over the cells of this rank's block; the timed cycles run untraced)."""
    deck = clover_deck(cells, materials, method)
    comm, block = communicator(), None  # None but under mpiexec on several ranks
    if comm is not None:
        from spsim.mpi.block import Block

        block = Block(comm, deck)
    tracemalloc.start()
    sim = prepare(deck, Path("bench"), block)
    sim.solver.step(float("inf"))
    sim.state.time += sim.state.dt
    held, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    store = getattr(sim.solver, "store", None)
    particle_updates = 0
    balance = balance_of(sim)  # on MPI ranks with particles the blocks move with the work
    if comm is not None:
        comm.barrier()
    started = time.perf_counter()
    for _ in range(cycles):
        particle_updates += len(store) if store is not None else 0
        sim.solver.step(float("inf"))
        sim.state.time += sim.state.dt
        if balance is not None:
            balance.moved(sim)
    if comm is not None:
        comm.barrier()
    wall = time.perf_counter() - started
    if comm is not None:  # every rank's particles
        particle_updates = comm.allreduce(particle_updates)
    row = history_row(sim) | {"bytes_per_cell": held / (sim.mesh.nx * sim.mesh.ny)}
    return cells * cells * cycles / wall, particle_updates / wall, row


def span(rates: list[float]) -> str:
    """Rates in millions, as 'low-high' over several runs."""
    low, high = min(rates) / 1e6, max(rates) / 1e6
    return f"{low:.2f}" if f"{low:.2f}" == f"{high:.2f}" else f"{low:.2f}-{high:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, nargs="+", default=[256, 512])
    parser.add_argument("--cycles", type=int, default=50)
    parser.add_argument("--materials", type=int, choices=(1, 2), default=1)
    parser.add_argument("--method", choices=("egak", "pic", "sp"), default="egak")
    parser.add_argument("--repeat", type=int, default=1, help="runs per size (a noisy machine)")
    parser.add_argument("--threads", type=int, default=1, help="numba threads")
    parser.add_argument("--json", action="store_true", help="JSON lines instead of text")
    args = parser.parse_args()
    numba.set_num_threads(args.threads)
    measure(32, 3, args.materials, args.method)  # compile / load the numba cache first
    for cells in args.cells:
        case = (cells, args.cycles, args.materials, args.method)
        runs = [measure(*case) for _ in range(args.repeat)]
        rates, particle_rates, row = [r[0] for r in runs], [r[1] for r in runs], runs[-1][2]
        if launched_rank() != 0:
            continue  # rank 0 tells
        if args.json:
            print(json.dumps({
                "method": args.method, "materials": args.materials, "cells": cells,
                "cycles": args.cycles, "threads": args.threads,
                "cell_updates_per_s": rates, "particle_updates_per_s": particle_rates,
                "bytes_per_cell": round(row["bytes_per_cell"], 1),
                "machine": platform.processor() or platform.machine(),
            }))  # fmt: skip
            continue
        particles = f", {span(particle_rates)} M particle-updates/s" if any(particle_rates) else ""
        print(
            f"{args.method}, {args.materials} material(s), {args.threads} thread(s), "
            f"grid {cells}x{cells}: "
            f"{args.cycles} cycles, {span(rates)} M cell-updates/s{particles} "
            f"(t = {row['time']:.4f}, kinetic energy {row['kinetic_energy']:.4f}), "
            f"{row['bytes_per_cell']:.0f} B per cell"
        )


if __name__ == "__main__":
    main()
