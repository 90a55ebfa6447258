"""Particle time series as XDMF + HDF5 (`particles.xdmf`, `particles.h5`) for ParaView.

Layout (see the project's XDMF notes): one HDF5 file with one group per
snapshot, `/step_00000`, `/step_00001`, ..., holding the particle cloud of that
step: `geometry` (N, 2) float64 (x, y), `connectivity` (N,) int64 0..N-1, and
one point array per particle quantity (`POINT_ARRAYS`), plus `cycle` (int64,
shape (1,)); the group's attrs hold `time`, `cycle` and `count`. The .xdmf is a
temporal collection of `Polyvertex` grids (one vertex cell per particle, with
the explicit connectivity Xdmf3 needs) and `XY` geometry pointing into the .h5
by a path relative to the .xdmf's folder. Every array is a Scalar (velocity as
`velocity_x`, `velocity_y`, as in `fields.xdmf`). The particle count may change
from step to step.

A step without particles is written to the .h5 (`count` 0, empty datasets) but
not listed in the .xdmf, where an XML comment stands in its place: ParaView
5.11's XDMF2 reader (`XDMFReader`) fails on every empty-grid layout tried
(zero-size HDF or XML DataItems: "Error in Update() of Topology", or a crash;
no DataItems: Xdmf3 crashes; no Topology/Geometry or `NoTopology`: XDMF2
crashes), and no layout worked in both readers. In ParaView the cloud of the
previous listed step then stays on screen over such a time. For the same
reason the .xdmf is not created until a step with particles has been written
(an empty temporal collection crashes the XDMF2 reader).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from spsim.io.xdmf import SeriesState, TemporalSeries
from spsim.particles.store import ParticleStore

# Point array name -> the store's values for it.
POINT_ARRAYS = {
    "material": lambda s: s.material,
    "mass": lambda s: s.mass,
    "volume": lambda s: s.volume,
    "density": lambda s: s.density,
    "specific_internal_energy": lambda s: s.energy,
    "mother": lambda s: s.mother,
    "daughter": lambda s: s.daughter.astype(np.int32),
    "ident": lambda s: s.ident,
    "x0": lambda s: s.x0,
    "y0": lambda s: s.y0,
    "peak_pressure": lambda s: s.peak_pressure,
    "velocity_x": lambda s: s.u,
    "velocity_y": lambda s: s.v,
    "extent_x": lambda s: s.extent_x,
    "extent_y": lambda s: s.extent_y,
}


class ParticleWriter:
    """Write snapshots of a `ParticleStore`; the .xdmf is valid after every write."""

    def __init__(
        self,
        out_dir: Path,
        *,
        h5_name: str = "particles.h5",
        xdmf_name: str = "particles.xdmf",
        resume: SeriesState | None = None,
        new_file: bool = False,
    ) -> None:
        self._series = TemporalSeries(out_dir, h5_name, xdmf_name, "particles", resume, new_file)
        self.h5_path, self.xdmf_path = self._series.h5_path, self._series.xdmf_path

    def state(self) -> SeriesState:
        """The series as a checkpoint keeps it."""
        return self._series.state()

    def write(self, time: float, cycle: int, store: ParticleStore) -> None:
        """Append the particles of one snapshot and rewrite the .xdmf."""
        time = float(time)
        step, arrays = self._write_group(time, cycle, store)
        if len(store) == 0:
            note = f" {step} (time {time!r}, cycle {int(cycle)}): no particles, not listed "
            self._series.series.append(ET.Comment(note))
        else:
            self._add_grid(step, time, arrays)
        if self._series.series.find("Grid") is not None:
            self._series.save()

    def _write_group(self, time: float, cycle: int, store: ParticleStore):
        """The snapshot's group in the .h5: its name and arrays."""
        arrays = {
            "cycle": np.array([cycle], dtype=np.int64),
            "geometry": np.column_stack((store.x, store.y)),
            "connectivity": np.arange(len(store), dtype=np.int64),
        }
        arrays |= {name: np.ascontiguousarray(get(store)) for name, get in POINT_ARRAYS.items()}
        return self._series.write_group(time, cycle, arrays, count=len(store)), arrays

    def close(self) -> None:
        """Finish the series; the files are already complete after each write."""
        self._series.close()

    def _add_grid(self, step: str, time: float, arrays: dict[str, np.ndarray]) -> ET.Element:
        """Append the XDMF grid of one snapshot to the temporal collection; returns it."""
        grid = self._series.grid(step, time)
        topology = ET.SubElement(
            grid,
            "Topology",
            TopologyType="Polyvertex",
            NumberOfElements=str(arrays["connectivity"].size),
            NodesPerElement="1",
        )
        self._series.data_item(topology, f"/{step}/connectivity", arrays["connectivity"])
        geometry = ET.SubElement(grid, "Geometry", GeometryType="XY")
        self._series.data_item(geometry, f"/{step}/geometry", arrays["geometry"])
        for name, data in arrays.items():
            if name not in ("geometry", "connectivity"):
                center = "Grid" if name == "cycle" else "Node"
                self._series.attribute(grid, step, name, center, data)
        return grid
