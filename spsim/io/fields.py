"""Grid time series as XDMF + HDF5 (`fields.xdmf`, `fields.h5`) for ParaView.

Layout (see the project's XDMF notes for why): one HDF5 file with the node
coordinates `/x` (nx+1,) and `/y` (ny+1,), and one group per snapshot,
`/step_00000`, `/step_00001`, ..., holding float64 arrays stored (ny, nx) in
C order (x fastest): cell fields (ny, nx) and node fields (ny+1, nx+1), plus
`cycle` (int64, shape (1,)); the group's attrs hold `time` and `cycle`. The
.xdmf is a temporal collection of `2DRectMesh` + `VXVY` grids pointing into the
.h5 by a path relative to the .xdmf's folder. Every array is a Scalar.

No vector is written: node vector components stay scalars (`velocity_x`,
`velocity_y`). ParaView 5.11's XDMF2 reader (`XDMFReader`) cannot read a node
vector on a 2D mesh (it logs `XDMF Error` / `Failed to read attribute data`), and
the files must load cleanly in both its XDMF readers with every array ticked. In
ParaView, build the vector with the Calculator filter:
`velocity_x*iHat+velocity_y*jHat`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from spsim.io.errors import check_room, writing
from spsim.io.h5file import changing
from spsim.io.xdmf import SeriesState, TemporalSeries


def _coordinates(name: str, nodes: np.ndarray) -> np.ndarray:
    """Node coordinates as float64, checked to be 1D, finite and increasing."""
    nodes = np.asarray(nodes, dtype=np.float64)
    if nodes.ndim != 1 or nodes.size < 2:
        raise ValueError(f"{name} must be 1D with at least 2 nodes, got shape {nodes.shape}")
    if not (np.all(np.isfinite(nodes)) and np.all(np.diff(nodes) > 0)):
        raise ValueError(f"{name} must be finite and strictly increasing")
    return nodes


def _file_order(name: str, values: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A solver-order (nx, ny) array as float64 (ny, nx), C order: x varies fastest."""
    values = np.asarray(values, dtype=np.float64)
    if values.shape != shape:
        raise ValueError(f"field {name!r} has shape {values.shape}, expected {shape}")
    return np.ascontiguousarray(values.T)


class FieldWriter:
    """Write snapshots of cell and node fields; the .xdmf is valid after every write.

    Node fields are written as scalars only (e.g. `velocity_x`, `velocity_y`):
    ParaView 5.11's XDMF2 reader (`XDMFReader`) cannot read node vectors on 2D
    meshes (it logs `XDMF Error` / "Failed to read attribute data"), and the
    files must load cleanly in both readers. Build a vector in ParaView with the
    Calculator filter: `velocity_x*iHat+velocity_y*jHat`.
    """

    def __init__(
        self,
        out_dir: Path,
        x_nodes: np.ndarray,
        y_nodes: np.ndarray,
        *,
        h5_name: str = "fields.h5",
        xdmf_name: str = "fields.xdmf",
        resume: SeriesState | None = None,
        new_file: bool = False,
    ) -> None:
        self._x = _coordinates("x_nodes", x_nodes)
        self._y = _coordinates("y_nodes", y_nodes)
        self._nx, self._ny = self._x.size - 1, self._y.size - 1
        self._series = TemporalSeries(out_dir, h5_name, xdmf_name, "fields", resume, new_file)
        self.h5_path, self.xdmf_path = self._series.h5_path, self._series.xdmf_path
        if self._series.created:
            check_room(self.h5_path, self._x.nbytes + self._y.nbytes)
            with writing(self.h5_path), changing(self.h5_path) as h5:
                h5["x"] = self._x
                h5["y"] = self._y

    def state(self) -> SeriesState:
        """The series as a checkpoint keeps it."""
        return self._series.state()

    def write(
        self,
        time: float,
        cycle: int,
        cell_fields: Mapping[str, np.ndarray],
        node_fields: Mapping[str, np.ndarray],
    ) -> None:
        """Append one snapshot (arrays in solver order [i, j]) and rewrite the .xdmf."""
        time = float(time)
        arrays = self._arrays(cycle, cell_fields, node_fields)
        step = self._series.write_group(time, cycle, {n: d for n, (_, d) in arrays.items()})
        nx, ny = self._nx, self._ny
        grid = self._series.grid(step, time)
        ET.SubElement(grid, "Topology", TopologyType="2DRectMesh", Dimensions=f"{ny + 1} {nx + 1}")
        geometry = ET.SubElement(grid, "Geometry", GeometryType="VXVY")
        self._series.data_item(geometry, "/x", self._x)
        self._series.data_item(geometry, "/y", self._y)
        for name, (center, data) in arrays.items():
            self._series.attribute(grid, step, name, center, data)
        self._series.save()

    def close(self) -> None:
        """Finish the series; the files are already complete after each write."""
        self._series.close()

    def _arrays(
        self,
        cycle: int,
        cell_fields: Mapping[str, np.ndarray],
        node_fields: Mapping[str, np.ndarray],
    ) -> dict[str, tuple[str, np.ndarray]]:
        """Checked arrays of one snapshot in file order by name, with their XDMF centre."""
        nx, ny = self._nx, self._ny
        arrays = {"cycle": ("Grid", np.array([cycle], dtype=np.int64))}

        def add(name: str, center: str, data: np.ndarray) -> None:
            if not name or "/" in name or name in arrays:
                raise ValueError(f"field name {name!r} is empty, has a '/' or is taken")
            arrays[name] = (center, data)

        for name, values in cell_fields.items():
            add(name, "Cell", _file_order(name, values, (nx, ny)))
        for name, values in node_fields.items():
            add(name, "Node", _file_order(name, values, (nx + 1, ny + 1)))
        return arrays
