#!/usr/bin/env python
"""Weak scaling on paper: the halo an MPI run sends per cycle, 4 to 1024 ranks.

Each rank holds 1000 x 1000 cells of CloverLeaf's benchmark problem (scripts/bench.py,
egak, one material); the grid is the ranks' most square split, (1000 px) x (1000 py),
which is also the split a run chooses (checked).  The counts are the code's own: the
exchanges a cycle asks for, recorded from the block pipeline itself run on one rank
(``spsim.mpi.halo.exchange_log``), and what each rank's ``Block`` sends for them
(``Block.planned``: the messages and views the exchange sends from), for every rank of
every layout, without MPI.  ``--check`` first runs the problem under ``mpiexec`` on 2
and 4 ranks (64 x 64 cells each) and compares each rank's counters (``run.json``'s
``halo``, counted as the exchange sends) with the same bookkeeping's.

    python scripts/halo_table.py                 # the table (Markdown)
    python scripts/halo_table.py --check         # the real 2- and 4-rank runs' check first
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench import clover_deck  # noqa: E402

from spsim.mpi.halo import exchange_log, planned  # noqa: E402
from spsim.mpi.layout import choose_layout  # noqa: E402

PER_RANK = 1000
RANKS = [4, 8, 16, 32, 64, 128, 256, 512, 1024]


def deck(cells) -> object:
    base = clover_deck(16, 1, "egak")
    run = base.run.model_copy(update={"t_end": 0.1})
    mesh = base.mesh.model_copy(update={"cells": tuple(cells)})
    return base.model_copy(update={"run": run, "mesh": mesh})


def square(ranks: int) -> tuple[int, int]:
    """The most square px x py = ranks, px <= py."""
    px = max(p for p in range(1, int(ranks**0.5) + 1) if ranks % p == 0)
    return px, ranks // px


def check(log) -> None:
    """Real runs' counters against the bookkeeping, on 2 and 4 ranks."""
    from spsim.mpi import mpiexec

    launcher = mpiexec()
    for ranks, cells in ((2, (128, 64)), (4, (128, 128))):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "run"
            command = [launcher, "-n", str(ranks), sys.executable, __file__, "--run", str(out),
                       str(cells[0]), str(cells[1])]  # fmt: skip
            subprocess.run(command, check=True)
            info = json.loads((out / "run.json").read_text())
        measured = list(zip(info["halo"]["messages_per_cycle"], info["halo"]["bytes_per_cycle"],
                            strict=True))  # fmt: skip
        expected = planned(log, cells, ranks)
        same = measured == [(float(m), float(b)) for m, b in expected]
        print(f"check: mpiexec -n {ranks}, {cells[0]} x {cells[1]} cells as {info['ranks']}: "
              f"measured per rank {measured}, bookkeeping {expected}: "
              f"{'equal' if same else 'DIFFERENT'}")  # fmt: skip
        if not same:
            raise SystemExit(1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with real 2/4-rank runs")
    parser.add_argument("--run", nargs=3, metavar=("OUT", "NX", "NY"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.run:  # one rank of a --check run (started by mpiexec)
        import spsim

        spsim.run(deck((int(args.run[1]), int(args.run[2]))), out=args.run[0])
        return
    log, collectives = exchange_log(deck((16, 16)))
    if args.check:
        check(log)
    fields = sum(len(entry) for _, entry in log)
    print(
        f"One cycle asks for {len(log)} exchanges ({len(log) // 2} per axis) of {fields} "
        f"fields in all; {collectives} collective calls (allgather and the like) per cycle.\n"
    )
    print(
        "| ranks | blocks | cells | messages / cycle / rank (max) | halo bytes / cycle / "
        "rank (max) | mean bytes / rank | messages / cycle (all ranks) | "
        "halo MB / cycle (all ranks) |"
    )
    print("|---:|:---:|---:|---:|---:|---:|---:|---:|")
    for ranks in RANKS:
        layout = square(ranks)
        cells = (PER_RANK * layout[0], PER_RANK * layout[1])
        assert choose_layout(ranks, cells) == layout, (ranks, layout)
        counts = planned(log, cells, ranks)
        messages = [m for m, _ in counts]
        sizes = [b for _, b in counts]
        print(
            f"| {ranks} | {layout[0]} x {layout[1]} | {cells[0]} x {cells[1]} | "
            f"{max(messages)} | {max(sizes):,} | {sum(sizes) / ranks:,.0f} | "
            f"{sum(messages):,} | {sum(sizes) / 1e6:,.1f} |"
        )


if __name__ == "__main__":
    main()
