"""The fields of an MPI run: one HDF5 file per block, one fields.xdmf of them all.

Rank ``r`` writes ``fields.rRRRR.h5``, laid out as the serial ``fields.h5`` for its
block (its nodes' ``/x``, ``/y``; ``/step_NNNNN`` groups of (ny, nx) arrays).  Rank 0
writes ``fields.xdmf``: a temporal collection whose every time is a spatial collection
of the blocks' ``2DRectMesh`` grids, so ParaView opens the whole grid as one dataset
(a multiblock of ``px x py`` blocks, the serial cell count; the nodes on a block side
are in both blocks with the same values).  It is rewritten after each snapshot, once
every rank has written its block, so it names only datasets that are there.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from spsim.io.fields import FieldWriter
from spsim.io.runinfo import write_text_atomic
from spsim.io.xdmf import SeriesState

# The .xdmf of a block's own series, which is never written (fields.xdmf is the one).
_EMPTY_SERIES = (
    '<Xdmf Version="3.0"><Domain><Grid Name="fields" GridType="Collection" '
    'CollectionType="Temporal" /></Domain></Xdmf>'
)


def block_file(rank: int) -> str:
    return f"fields.r{rank:04d}.h5"


class BlockFieldWriter(FieldWriter):
    """A block's fields.rRRRR.h5 (``FieldWriter`` without its own .xdmf)."""

    def write(self, time, cycle, cell_fields, node_fields):
        """Append one snapshot; returns its arrays by name as (centre, data)."""
        arrays = self._arrays(cycle, cell_fields, node_fields)
        self._series.write_group(float(time), cycle, {n: d for n, (_, d) in arrays.items()})
        return arrays


class BlockSnapshots:
    """``run.Snapshots`` of an MPI run (grid fields only: egak); ``resume`` (the
    checkpoint's state of fields.xdmf) continues them: rank 0's fields.xdmf back to
    then, every rank's block file cut back to its snapshots (after that, so the .xdmf
    never names a group that is gone)."""

    def __init__(self, block, sim, out_dir: Path, resume: SeriesState | None = None):
        self.block = block
        self.particles = None
        mesh = sim.mesh
        self.xdmf_path = Path(out_dir) / "fields.xdmf"
        if block.rank == 0:
            if resume is None:
                root = ET.Element("Xdmf", Version="3.0")
                ET.SubElement(
                    ET.SubElement(root, "Domain"), "Grid", Name="fields", GridType="Collection",
                    CollectionType="Temporal",
                )  # fmt: skip
            else:
                root = ET.fromstring(resume.xdmf)
                self._save(root)
            self._xdmf = root
            self._series = root.find("Domain/Grid")
        mine = None
        if resume is not None:
            block.comm.barrier()  # fields.xdmf names no later snapshot
            mine = SeriesState(_EMPTY_SERIES, list(resume.times))
        self.fields = _Collective(self, BlockFieldWriter(
            out_dir, mesh.x_nodes, mesh.y_nodes, h5_name=block_file(block.rank),
            xdmf_name=f".fields.r{block.rank:04d}.xdmf", resume=mine,
        ))  # fmt: skip

    def state(self) -> SeriesState:
        """fields.xdmf as a checkpoint keeps it (rank 0's; the others' hold only the times)."""
        times = list(self.fields.writer.state().times)
        if self.block.rank != 0:
            return SeriesState(_EMPTY_SERIES, times)
        return SeriesState(ET.tostring(self._xdmf, encoding="unicode"), times)

    def _save(self, root) -> None:
        ET.indent(root)
        write_text_atomic(self.xdmf_path, ET.tostring(root, encoding="unicode") + "\n")

    def write(self, sim) -> None:
        from spsim.run import write_fields

        write_fields(sim, self.fields)

    def _written(self, time: float, cycle: int, arrays) -> None:
        """Every rank has written the snapshot: rank 0 adds it to fields.xdmf."""
        block = self.block
        block.comm.barrier()
        if block.rank != 0:
            return
        step = f"step_{len(self._series.findall('Grid')):05d}"
        spatial = ET.SubElement(
            self._series, "Grid", Name=step, GridType="Collection", CollectionType="Spatial"
        )
        ET.SubElement(spatial, "Time", Value=repr(float(time)))
        for rank in range(block.size):
            _i0, _j0, nx, ny = block.block_of(rank)
            h5 = block_file(rank)
            grid = ET.SubElement(spatial, "Grid", Name=f"block_{rank:04d}", GridType="Uniform")
            ET.SubElement(
                grid, "Topology", TopologyType="2DRectMesh", Dimensions=f"{ny + 1} {nx + 1}"
            )
            geometry = ET.SubElement(grid, "Geometry", GeometryType="VXVY")
            _item(geometry, f"{h5}:/x", (nx + 1,), "Float")
            _item(geometry, f"{h5}:/y", (ny + 1,), "Float")
            for name, (center, data) in arrays.items():
                shape = {"Cell": (ny, nx), "Node": (ny + 1, nx + 1)}.get(center, data.shape)
                kind = "Int" if data.dtype.kind == "i" else "Float"
                attribute = ET.SubElement(
                    grid, "Attribute", Name=name, AttributeType="Scalar", Center=center
                )
                _item(attribute, f"{h5}:/{step}/{name}", shape, kind)
        self._save(self._xdmf)

    def close(self) -> None:
        self.fields.close()


class _Collective:
    """The block's writer, telling the snapshots when its block is written."""

    def __init__(self, snapshots: BlockSnapshots, writer: BlockFieldWriter):
        self.snapshots, self.writer = snapshots, writer

    def write(self, time, cycle, cell_fields, node_fields) -> None:
        arrays = self.writer.write(time, cycle, cell_fields, node_fields)
        self.snapshots._written(time, cycle, arrays)

    def state(self) -> SeriesState:
        return self.snapshots.state()

    def close(self) -> None:
        self.writer.close()


def _item(parent, path: str, shape, kind: str) -> None:
    item = ET.SubElement(
        parent, "DataItem", Format="HDF", Dimensions=" ".join(str(n) for n in shape),
        NumberType=kind, Precision="8",
    )  # fmt: skip
    item.text = path
