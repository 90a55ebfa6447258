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

import h5py
import numpy as np

from spsim.io.runinfo import write_text_atomic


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

    Fields are written as given, each a Scalar (no derived vectors; see the
    module docstring).
    """

    def __init__(
        self,
        out_dir: Path,
        x_nodes: np.ndarray,
        y_nodes: np.ndarray,
        *,
        h5_name: str = "fields.h5",
        xdmf_name: str = "fields.xdmf",
    ) -> None:
        self._x = _coordinates("x_nodes", x_nodes)
        self._y = _coordinates("y_nodes", y_nodes)
        self._nx, self._ny = self._x.size - 1, self._y.size - 1
        self._h5_name = h5_name
        self.h5_path = Path(out_dir) / h5_name
        self.xdmf_path = Path(out_dir) / xdmf_name
        self.h5_path.parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(self.h5_path, "w") as h5:
            h5["x"] = self._x
            h5["y"] = self._y
        self._xdmf = ET.Element("Xdmf", Version="3.0")
        self._series = ET.SubElement(
            ET.SubElement(self._xdmf, "Domain"),
            "Grid",
            Name="fields",
            GridType="Collection",
            CollectionType="Temporal",
        )
        self._times: list[float] = []
        self._closed = False

    def write(
        self,
        time: float,
        cycle: int,
        cell_fields: Mapping[str, np.ndarray],
        node_fields: Mapping[str, np.ndarray],
    ) -> None:
        """Append one snapshot (arrays in solver order [i, j]) and rewrite the .xdmf."""
        if self._closed:
            raise RuntimeError("FieldWriter is closed")
        time = float(time)
        if self._times and not time > self._times[-1]:
            raise ValueError(f"snapshot times must increase: {time!r} after {self._times[-1]!r}")
        arrays = self._arrays(cycle, cell_fields, node_fields)
        step = f"step_{len(self._times):05d}"
        with h5py.File(self.h5_path, "a") as h5:
            group = h5.create_group(step)
            group.attrs["time"] = time
            group.attrs["cycle"] = int(cycle)
            for name, (_, data) in arrays.items():
                group[name] = data
        self._add_grid(step, time, arrays)
        self._times.append(time)
        ET.indent(self._xdmf)
        write_text_atomic(self.xdmf_path, ET.tostring(self._xdmf, encoding="unicode") + "\n")

    def close(self) -> None:
        """Finish the series; the files are already complete after each write."""
        self._closed = True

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

    def _add_grid(self, step: str, time: float, arrays: dict[str, tuple[str, np.ndarray]]) -> None:
        """Append the XDMF grid of one snapshot to the temporal collection."""
        nx, ny = self._nx, self._ny
        grid = ET.SubElement(self._series, "Grid", Name=step, GridType="Uniform")
        ET.SubElement(grid, "Time", Value=repr(time))
        ET.SubElement(grid, "Topology", TopologyType="2DRectMesh", Dimensions=f"{ny + 1} {nx + 1}")
        geometry = ET.SubElement(grid, "Geometry", GeometryType="VXVY")
        self._data_item(geometry, "/x", self._x)
        self._data_item(geometry, "/y", self._y)
        for name, (center, data) in arrays.items():
            attribute = ET.SubElement(
                grid, "Attribute", Name=name, AttributeType="Scalar", Center=center
            )
            self._data_item(attribute, f"/{step}/{name}", data)

    def _data_item(self, parent: ET.Element, h5_path: str, data: np.ndarray) -> None:
        """An HDF5 DataItem referencing `h5_path` (8-byte int or float `data`) in the .h5."""
        item = ET.SubElement(
            parent,
            "DataItem",
            Format="HDF",
            Dimensions=" ".join(str(n) for n in data.shape),
            NumberType="Int" if data.dtype.kind == "i" else "Float",
            Precision=str(data.dtype.itemsize),
        )
        item.text = f"{self._h5_name}:{h5_path}"
