"""An XDMF temporal collection over one HDF5 file, the part the field and
particle writers share: one HDF5 group per snapshot (``/step_00000``, ...,
with attributes ``time`` and ``cycle``) and an .xdmf rewritten atomically
after every snapshot, its paths relative to its own folder.  A series resumes from
the ``SeriesState`` a checkpoint kept: the .xdmf of then, and the HDF5 groups written
since dropped.

An MPI run's series lists every time as a spatial collection of its blocks
(``spsim.mpi.output``).  ParaView's XDMF2 reader reads a series only if its times are
all of one kind, so once an MPI run has written a series, a serial run's snapshots in
it are spatial collections of one block too (``as_spatial``; a serial series resumed
from such a one goes on so)."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from spsim.io.errors import check_room, writing
from spsim.io.h5file import changing, create_empty
from spsim.io.runinfo import write_text_atomic


@dataclass
class SeriesState:
    """What a checkpoint keeps of a series: its .xdmf text and snapshot times."""

    xdmf: str
    times: list[float]


def cut_back(h5_path: Path, kept: int) -> None:
    """Drop a series file's snapshot groups after its first ``kept`` (``step_NNNNN``
    with NNNNN >= kept): those written after the checkpoint a run resumes from."""
    with writing(h5_path):
        try:
            check_room(h5_path, 0)
            with changing(h5_path) as h5:
                for name in [name for name in h5 if _later(name, kept)]:
                    del h5[name]
        except (KeyError, RuntimeError, ValueError, OSError):
            _copy_kept_groups(h5_path, kept)  # a write cut short left the file damaged


def as_spatial(series: ET.Element) -> None:
    """Make each uniform grid of a temporal collection (a serial run's snapshot) a spatial
    collection of that one block, as an MPI run's snapshots are."""
    for k, grid in enumerate(list(series)):
        if grid.tag == "Grid" and grid.get("GridType") == "Uniform":
            spatial = ET.Element(
                "Grid", Name=grid.get("Name"), GridType="Collection", CollectionType="Spatial"
            )
            time = grid.find("Time")
            grid.remove(time)
            grid.set("Name", "block_0000")
            spatial.extend([time, grid])
            series[k] = spatial


def _is_spatial(series: ET.Element) -> bool:
    """Whether a temporal collection lists its times as spatial collections of blocks."""
    return any(grid.get("GridType") == "Collection" for grid in series.findall("Grid"))


def _later(name: str, kept: int) -> bool:
    """Whether HDF5 object ``name`` is a snapshot group after the first ``kept``."""
    return name.startswith("step_") and int(name.removeprefix("step_")) >= kept


def _copy_kept_groups(h5_path: Path, kept: int) -> None:
    """Rewrite the HDF5 file with only the objects before snapshot ``kept``: a process
    killed inside HDF5 can leave the records of a new group half written."""
    tmp = h5_path.with_name(h5_path.name + ".tmp")
    try:
        with h5py.File(h5_path, "r") as old, h5py.File(tmp, "w") as new:
            for name in old:
                if not _later(name, kept):
                    old.copy(old[name], new, name=name)
    except (KeyError, RuntimeError, ValueError) as error:
        tmp.unlink(missing_ok=True)
        raise OSError(f"damaged before the checkpoint's last snapshot ({error})") from None
    os.replace(tmp, h5_path)


class TemporalSeries:
    """Snapshots at increasing times: HDF5 groups plus the XDMF grids that point into them."""

    def __init__(
        self, out_dir: Path, h5_name: str, xdmf_name: str, name: str, resume: SeriesState | None,
        new_file: bool = False,
    ) -> None:  # fmt: skip
        self.h5_name = h5_name
        self.h5_path = Path(out_dir) / h5_name
        self.xdmf_path = Path(out_dir) / xdmf_name
        self.closed = False
        # whether the HDF5 file is new: always without ``resume``; with it, ``new_file``
        # (the block file of a layout a restart changed to: ``spsim.mpi.output``)
        self.created = resume is None or new_file
        if resume is not None:
            self._resume(resume)
            return
        with writing(self.h5_path):
            self.h5_path.parent.mkdir(parents=True, exist_ok=True)
            create_empty(self.h5_path)
        self._xdmf = ET.Element("Xdmf", Version="3.0")
        self.series = ET.SubElement(
            ET.SubElement(self._xdmf, "Domain"),
            "Grid",
            Name=name,
            GridType="Collection",
            CollectionType="Temporal",
        )
        self.times: list[float] = []
        self.spatial = False  # each snapshot a spatial collection of one block (as_spatial)

    def state(self) -> SeriesState:
        """The series as a checkpoint keeps it."""
        return SeriesState(ET.tostring(self._xdmf, encoding="unicode"), list(self.times))

    def _resume(self, resume: SeriesState) -> None:
        """Continue after the checkpoint's last snapshot: the .xdmf back to what it was
        then (first, so it never lists a group that is gone), the later groups dropped."""
        parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
        self._xdmf = ET.fromstring(resume.xdmf, parser=parser)
        self.series = self._xdmf.find("Domain/Grid")
        self.times = list(resume.times)
        self.spatial = _is_spatial(self.series)
        if self.series.find("Grid") is not None:
            self.save()
        else:
            self.xdmf_path.unlink(missing_ok=True)
        if self.created:
            with writing(self.h5_path):
                create_empty(self.h5_path)
        else:
            cut_back(self.h5_path, len(self.times))

    def write_group(
        self, time: float, cycle: int, datasets: Mapping[str, np.ndarray], **attrs
    ) -> str:
        """Store one snapshot's datasets in a new group; returns the group's name."""
        if self.closed:
            raise RuntimeError(f"the series {self.xdmf_path.name} is closed")
        if self.times and not time > self.times[-1]:
            raise ValueError(f"snapshot times must increase: {time!r} after {self.times[-1]!r}")
        step = f"step_{len(self.times):05d}"
        check_room(self.h5_path, sum(np.asarray(data).nbytes for data in datasets.values()))
        with writing(self.h5_path), changing(self.h5_path) as h5:
            group = h5.create_group(step)
            group.attrs["time"] = time
            group.attrs["cycle"] = int(cycle)
            for key, value in attrs.items():
                group.attrs[key] = value
            for key, data in datasets.items():
                group[key] = data
        self.times.append(time)
        return step

    def grid(self, step: str, time: float) -> ET.Element:
        """A new uniform grid of the collection at ``time`` (``spatial``: the one block of
        the spatial collection at that time)."""
        grid = ET.SubElement(self.series, "Grid", Name=step, GridType="Uniform")
        ET.SubElement(grid, "Time", Value=repr(time))
        if self.spatial:
            as_spatial(self.series)
        return grid

    def data_item(self, parent: ET.Element, h5_path: str, data: np.ndarray) -> None:
        """An HDF5 DataItem referencing dataset ``h5_path`` (8-byte int or float ``data``)."""
        item = ET.SubElement(
            parent,
            "DataItem",
            Format="HDF",
            Dimensions=" ".join(str(n) for n in data.shape),
            NumberType="Int" if data.dtype.kind == "i" else "Float",
            Precision=str(data.dtype.itemsize),
        )
        item.text = f"{self.h5_name}:{h5_path}"

    def attribute(self, grid: ET.Element, step: str, name: str, center: str, data) -> None:
        """A scalar attribute of ``grid`` read from dataset ``name`` of group ``step``."""
        attribute = ET.SubElement(
            grid, "Attribute", Name=name, AttributeType="Scalar", Center=center
        )
        self.data_item(attribute, f"/{step}/{name}", data)

    def save(self) -> None:
        """Rewrite the .xdmf (atomically: a reader never sees a half-written file)."""
        ET.indent(self._xdmf)
        write_text_atomic(self.xdmf_path, ET.tostring(self._xdmf, encoding="unicode") + "\n")

    def close(self) -> None:
        """Finish the series; the files are already complete after each snapshot."""
        self.closed = True
