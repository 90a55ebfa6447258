"""The fields of an MPI run: one HDF5 file per block, one fields.xdmf of them all; and
its particles (pic, sp) likewise, one particles.xdmf of the blocks' particle files.

Rank ``r`` writes ``fields.rRRRR.h5``, laid out as the serial ``fields.h5`` for its
block (its nodes' ``/x``, ``/y``; ``/step_NNNNN`` groups of (ny, nx) arrays).  Rank 0
writes ``fields.xdmf``: a temporal collection whose every time is a spatial collection
of the blocks' ``2DRectMesh`` grids, so ParaView opens the whole grid as one dataset
(a multiblock of ``px x py`` blocks, the serial cell count; the nodes on a block side
are in both blocks with the same values).  It is rewritten after each snapshot, once
every rank has written its block, so it names only datasets that are there.

A restart on other blocks than the output's first (another rank count or
``run.ranks``, or an output a serial run began) goes on in files named by its layout,
``fields.PXxPY.rRRRR.h5`` (``spsim.io.layouts``): each time of fields.xdmf names its own
blocks' files, so the series reads as one whatever the layouts it went through; a
serial run's snapshots in it become spatial collections of one block
(``spsim.io.xdmf.as_spatial``).

Particles: rank ``r`` writes ``particles.rRRRR.h5``, laid out as the serial
``particles.h5`` for its block's particles; ``particles.xdmf`` is a temporal collection
whose every time is a spatial collection of the blocks' ``Polyvertex`` grids, the blocks
without particles left out (ParaView's readers fail on empty grids, as in serial:
``spsim.io.particles``); a time without any particle is a comment.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from spsim.io.fields import FieldWriter
from spsim.io.layouts import cut_other_layouts, is_new, layout_file
from spsim.io.particles import ParticleWriter
from spsim.io.runinfo import write_text_atomic
from spsim.io.xdmf import SeriesState, as_spatial

# The .xdmf of a block's own series, which is never written (fields.xdmf is the one).
_EMPTY_SERIES = (
    '<Xdmf Version="3.0"><Domain><Grid Name="fields" GridType="Collection" '
    'CollectionType="Temporal" /></Domain></Xdmf>'
)


def _block_series(
    block, out_dir: Path, kind: str, resume: SeriesState | None, restart: bool = True
) -> dict:
    """The writer's arguments for this rank's block file of ``kind``: its name, the
    ``SeriesState`` it resumes from and whether the file is new.  A restart on other
    blocks than the output's first (another layout, or sides a balance moved) goes on in
    files of its own (the earlier snapshots stay in theirs, which fields.xdmf names), new
    unless an earlier run wrote those blocks; so does a run whose blocks a balance moved
    (``restart`` False).  At a restart rank 0 drops the snapshots after ``resume`` from
    the other blocks' files (a serial run's fields.h5 too)."""
    name = block.file(kind, block.rank)
    hidden = f".{name.removesuffix('.h5')}.xdmf"
    if resume is None:
        return {"h5_name": name, "xdmf_name": hidden}
    block.comm.barrier()  # the .xdmf names no later snapshot
    if block.rank == 0 and restart:
        mine = {block.file(kind, rank) for rank in range(block.size)}
        cut_other_layouts(out_dir, kind, mine, len(resume.times))
    first_name = layout_file(kind, block.rank, block.first_layout, block.first_layout)
    new_file = is_new(out_dir, name, first_name)
    mine = SeriesState(_EMPTY_SERIES, list(resume.times))
    return {"h5_name": name, "xdmf_name": hidden, "resume": mine, "new_file": new_file}


class BlockFieldWriter(FieldWriter):
    """A block's fields.rRRRR.h5 (``FieldWriter`` without its own .xdmf)."""

    def write(self, time, cycle, cell_fields, node_fields):
        """Append one snapshot; returns its arrays by name as (centre, data)."""
        arrays = self._arrays(cycle, cell_fields, node_fields)
        self._series.write_group(float(time), cycle, {n: d for n, (_, d) in arrays.items()})
        return arrays


class BlockParticleWriter(ParticleWriter):
    """A block's particles.rRRRR.h5 (``ParticleWriter`` without its own .xdmf)."""

    def __init__(self, rank: int, out_dir: Path, **kwargs):
        super().__init__(out_dir, **kwargs)
        self.rank = rank

    def write(self, time, cycle, store):
        """Append one snapshot of the block's particles; returns its XDMF grid as text,
        None without particles."""
        step, arrays = self._write_group(float(time), cycle, store)
        if len(store) == 0:
            return None
        grid = self._add_grid(step, float(time), arrays)
        self._series.series.remove(grid)
        grid.remove(grid.find("Time"))
        grid.set("Name", f"block_{self.rank:04d}")
        return ET.tostring(grid, encoding="unicode")


class BlockParticles:
    """``run.Snapshots.particles`` of an MPI run: every rank writes its block's particles,
    rank 0 particles.xdmf of them all (``resume``: the checkpoint's state of it)."""

    def __init__(self, block, out_dir: Path, resume: SeriesState | None):
        self.block, self.out_dir = block, Path(out_dir)
        self.xdmf_path = Path(out_dir) / "particles.xdmf"
        if block.rank == 0:
            xdmf = _EMPTY_SERIES.replace('"fields"', '"particles"')
            parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
            self._xdmf = ET.fromstring(resume.xdmf if resume else xdmf, parser=parser)
            self._series = self._xdmf.find("Domain/Grid")
            as_spatial(self._series)  # a serial run's snapshots, as one block each
            if self._series.find("Grid") is not None:
                self._save()
            else:
                self.xdmf_path.unlink(missing_ok=True)
        self.writer = BlockParticleWriter(
            block.rank, out_dir, **_block_series(block, out_dir, "particles", resume)
        )

    def moved(self) -> None:
        """The blocks moved (``spsim.mpi.balance``): go on in their files."""
        state = self.writer.state()
        self.writer.close()
        series = _block_series(self.block, self.out_dir, "particles", state, restart=False)
        self.writer = BlockParticleWriter(self.block.rank, self.out_dir, **series)

    def state(self) -> SeriesState:
        """particles.xdmf as a checkpoint keeps it (rank 0's; the others' the times)."""
        times = list(self.writer.state().times)
        if self.block.rank != 0:
            return SeriesState(_EMPTY_SERIES, times)
        return SeriesState(ET.tostring(self._xdmf, encoding="unicode"), times)

    def write(self, time, cycle, store) -> None:
        grids = self.block.comm.gather(self.writer.write(time, cycle, store), root=0)
        if self.block.rank != 0:
            return
        step = f"step_{len(self.writer.state().times) - 1:05d}"
        grids = [ET.fromstring(grid) for grid in grids if grid is not None]
        if not grids:
            note = f" {step} (time {float(time)!r}, cycle {int(cycle)}): no particles, not listed "
            self._series.append(ET.Comment(note))
            return
        spatial = ET.SubElement(
            self._series, "Grid", Name=step, GridType="Collection", CollectionType="Spatial"
        )
        ET.SubElement(spatial, "Time", Value=repr(float(time)))
        spatial.extend(grids)
        self._save()

    def _save(self) -> None:
        ET.indent(self._xdmf)
        write_text_atomic(self.xdmf_path, ET.tostring(self._xdmf, encoding="unicode") + "\n")

    def close(self) -> None:
        self.writer.close()


class BlockSnapshots:
    """``run.Snapshots`` of an MPI run; ``resume`` (the checkpoint's output state)
    continues them: rank 0's fields.xdmf back to then, every rank's block file cut back
    to its snapshots (after that, so the .xdmf never names a group that is gone); the
    particles (``BlockParticles``) likewise."""

    def __init__(self, block, sim, out_dir: Path, resume=None):
        from spsim.run import carries_particles

        self.block, self.out_dir = block, Path(out_dir)
        self._moved = False  # the blocks moved since the last snapshot
        wanted = carries_particles(sim.deck) and sim.deck.output.particles
        self.particles = (
            BlockParticles(block, out_dir, resume and resume.particles) if wanted else None
        )
        resume = resume and resume.fields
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
                as_spatial(root.find("Domain/Grid"))  # a serial run's snapshots, one block each
                self._save(root)
            self._xdmf = root
            self._series = root.find("Domain/Grid")
        self.fields = _Collective(self, BlockFieldWriter(
            out_dir, mesh.x_nodes, mesh.y_nodes, **_block_series(block, out_dir, "fields", resume)
        ))  # fmt: skip

    def moved(self) -> None:
        """The blocks moved (``spsim.mpi.balance``): the next snapshot goes into their
        files (made then: blocks that move on before it leave none)."""
        self._moved = True

    def _go_on_in_block_files(self, sim) -> None:
        state, mesh = self.fields.writer.state(), sim.mesh
        self.fields.writer.close()
        series = _block_series(self.block, self.out_dir, "fields", state, restart=False)
        self.fields.writer = BlockFieldWriter(self.out_dir, mesh.x_nodes, mesh.y_nodes, **series)
        if self.particles is not None:
            self.particles.moved()
        self._moved = False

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

        if self._moved:
            self._go_on_in_block_files(sim)
        write_fields(sim, self.fields)
        if self.particles is not None:
            self.particles.write(sim.state.time, sim.state.cycle, sim.solver.store)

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
            h5 = block.file("fields", rank)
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
        if self.particles is not None:
            self.particles.close()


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
