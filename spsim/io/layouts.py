"""An output's snapshot files by layout: the [px, py] blocks of the run that wrote them.

A run writes each snapshot into the files of its layout, a serial run being the
layout [1, 1]: a serial run's ``fields.h5`` (and ``particles.h5``); an MPI run's one
file per rank, ``fields.rRRRR.h5`` for the layout that began the output and
``fields.PXxPY.rRRRR.h5`` for another one a restart changed to.  fields.xdmf (and
particles.xdmf) names each snapshot's files, so the series reads as one whatever
layouts it went through; once an MPI run has written it, every time of it is a
spatial collection of blocks, a serial snapshot one block (``spsim.io.xdmf``).

An MPI run whose blocks' sides moved to balance the work (``spsim.mpi.balance``) goes on
in files named by its sides too, ``fields.PXxPY.bHASH.rRRRR.h5`` (HASH: of the blocks'
columns and rows of cells), each holding blocks of one extent.

A restart goes on in its layout's files and drops the snapshots after its checkpoint
from every other layout's (``cut_other_layouts``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from spsim.io.xdmf import cut_back

SERIAL = (1, 1)


def layout_file(kind: str, rank: int, layout, first, cuts=None) -> str:
    """Rank ``rank``'s file of ``kind`` (fields, particles) in ``layout`` of an output
    that ``first`` began (layouts as (px, py)); ``cuts``: the blocks' columns and rows
    of cells, (first, count) each, where they are not the even split."""
    if tuple(layout) == SERIAL:
        return f"{kind}.h5"
    tag = "" if tuple(layout) == tuple(first) and cuts is None else f"{layout[0]}x{layout[1]}."
    if cuts is not None:
        sides = repr([[tuple(r) for r in ranges] for ranges in cuts]).encode()
        tag += f"b{hashlib.blake2b(sides, digest_size=4).hexdigest()}."
    return f"{kind}.{tag}r{rank:04d}.h5"


def layout_files(out_dir: Path, kind: str) -> list[Path]:
    """Every layout's files of ``kind`` in ``out_dir``: the serial one first."""
    serial = Path(out_dir) / f"{kind}.h5"
    blocks = sorted(Path(out_dir).glob(f"{kind}.*r[0-9][0-9][0-9][0-9].h5"))
    return [serial, *blocks] if serial.is_file() else blocks


def is_new(out_dir: Path, name: str, first_name: str) -> bool:
    """Whether a run going on in its file ``name`` starts it: one of other blocks than
    the output's first (whose file would be ``first_name``, there from t = 0) that no
    earlier restart or balance wrote."""
    return name != first_name and not (Path(out_dir) / name).exists()


def cut_other_layouts(out_dir: Path, kind: str, mine: set[str], kept: int) -> None:
    """Drop the snapshots after the first ``kept`` from the files of ``kind`` that are not
    ``mine`` (the restart's layout's): those written after the checkpoint it goes on from."""
    for path in layout_files(out_dir, kind):
        if path.name not in mine:
            cut_back(path, kept)
