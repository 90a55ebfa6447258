"""``spsim export``: every snapshot of an output folder in a format meshio writes, for
VisIt, PyVista and the rest.

The grid is a mesh of quads, point k = i + (nx + 1) j at (x_i, y_j) and cell
c = i + nx j (x fastest, as VTK orders a structured grid), with every cell field as
cell data and every node field as point data; the particles are a cloud of vertices
with every particle quantity as point data.  Formats with a time series of their own
(``xdmf``) hold the grid's snapshots in one file; otherwise each snapshot is one file,
``fields_NNNNN.<ext>`` and ``particles_NNNNN.<ext>``, and for the formats ParaView reads
through a ``.pvd`` collection (``vtu``) ``fields.pvd`` and ``particles.pvd`` give it
the snapshot times.  A particle snapshot without particles is left out (no format
here writes an empty cloud that reads back), as in particles.xdmf.

The export is written into a temporary folder beside ``out`` and renamed into place
when complete: a failed or interrupted export leaves nothing half written.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import numpy as np

import spsim
from spsim.io.folder import FolderError, check_folder, holder_text, live_holder
from spsim.results import Fields, Particles, Result, ResultError

# --format -> (meshio's format name, file extension, whether ParaView reads it in a .pvd)
FORMATS: dict[str, tuple[str, str, bool]] = {
    "vtu": ("vtu", ".vtu", True),
    "vtk": ("vtk", ".vtk", False),
    "xdmf": ("xdmf", ".xdmf", False),
    "med": ("med", ".med", False),
    "gmsh": ("gmsh", ".msh", False),
}
TIME_SERIES = {"xdmf"}  # formats that hold every grid snapshot in one file
MARKER = "export.json"  # what was exported, from where: marks the folder an export


def default_out(result: Result, fmt: str) -> Path:
    return result.folder / "export" / fmt


def check_format(fmt: str) -> None:
    if fmt not in FORMATS:
        raise ResultError(f"--format {fmt}: unknown format (formats: {', '.join(FORMATS)})")


def check_finished(folder: Path) -> None:
    """``ResultError`` if the run in ``folder`` is alive: its writer would race the
    export."""
    if live_holder(folder) is not None:
        raise ResultError(
            f"{folder}: the run is still running{holder_text(folder)}; export it when it "
            "has finished or stopped"
        )


def check_out(out: Path, overwrite: bool) -> None:
    """``ResultError`` unless ``out`` may be written: absent, empty, or (``overwrite``) a
    previous export (a folder holding its ``MARKER``)."""
    try:
        check_folder(out, overwrite, MARKER)
    except FolderError as error:
        raise ResultError(str(error)) from None


def grid_mesh(fields: Fields):
    """The points (n, 3), z = 0, and quads (m, 4) of the grid of ``fields``."""
    x, y = fields.x, fields.y
    nx, ny = x.size - 1, y.size - 1
    xs, ys = np.meshgrid(x, y)  # (ny + 1, nx + 1): x fastest
    points = np.column_stack((xs.ravel(), ys.ravel(), np.zeros(xs.size)))  # 3D for VTK
    corner = (np.arange(ny)[:, None] * (nx + 1) + np.arange(nx)[None, :]).ravel()
    quads = np.column_stack((corner, corner + 1, corner + nx + 2, corner + nx + 1))
    return points, quads


def grid_data(fields: Fields) -> tuple[dict, dict]:
    """Point data and cell data of one grid snapshot, in the mesh's order (x fastest)."""
    point_data = {name: np.ravel(fields[name].T) for name in fields.node}
    cell_data = {name: [np.ravel(fields[name].T)] for name in fields.cell}
    return point_data, cell_data


def particle_mesh(particles: Particles):
    """The particle cloud of one snapshot as a meshio mesh of vertices."""
    import meshio

    vertices = np.arange(particles.count).reshape(-1, 1)
    points = np.column_stack((particles.positions, np.zeros(particles.count)))
    point_data = {name: np.asarray(particles[name]) for name in particles}
    return meshio.Mesh(points, [("vertex", vertices)], point_data=point_data)


def export_run(result: Result, fmt: str, out: Path | None = None, overwrite: bool = False) -> Path:
    """Write every snapshot of ``result`` (fields and particles) as ``fmt`` into ``out``
    (default ``<run folder>/export/<fmt>``); returns ``out``.  ``ResultError`` for bad
    input, found before anything is written."""
    check_format(fmt)
    check_finished(result.folder)
    out = Path(out) if out is not None else default_out(result, fmt)
    check_out(out, overwrite)
    times = result.times
    if times.size == 0:
        raise ResultError(f"{result.folder}: no snapshot to export")
    out.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        _write(result, fmt, work)
        if out.exists():
            shutil.rmtree(out)
        os.replace(work, out)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return out


def _write(result: Result, fmt: str, work: Path) -> None:
    import meshio

    name, ext, pvd = FORMATS[fmt]
    result = Result(result.folder.resolve())  # read from its place while in ``work``
    times = result.times
    points, quads = grid_mesh(result.fields(times[0]))
    grid_times, cloud_times = [], []
    if fmt in TIME_SERIES:
        with _inside(work), meshio.xdmf.TimeSeriesWriter(f"fields{ext}") as writer:
            writer.write_points_cells(points, [("quad", quads)])
            for k, t in enumerate(times):
                point_data, cell_data = grid_data(result.fields(index=k).load())
                writer.write_data(float(t), point_data=point_data, cell_data=cell_data)
    else:
        for k, t in enumerate(times):
            point_data, cell_data = grid_data(result.fields(index=k).load())
            mesh = meshio.Mesh(points, [("quad", quads)], point_data, cell_data)
            path = work / f"fields_{k:05d}{ext}"
            meshio.write(path, mesh, file_format=name)
            grid_times.append((float(t), path.name))
    for k, t in enumerate(result.particle_times):
        particles = result.particles(index=k).load()
        if particles.count == 0:
            continue
        path = work / f"particles_{k:05d}{ext}"
        meshio.write(path, particle_mesh(particles), file_format=name)
        cloud_times.append((float(t), path.name))
    if pvd:
        write_pvd(work / "fields.pvd", grid_times)
        if cloud_times:
            write_pvd(work / "particles.pvd", cloud_times)
    about = {
        "spsim_version": spsim.__version__,
        "run": str(result.folder.resolve()),
        "format": fmt,
        "times": [float(t) for t in times],
        "particle_times": [t for t, _ in cloud_times],
    }
    (work / MARKER).write_text(json.dumps(about, indent=2) + "\n")


@contextlib.contextmanager
def _inside(folder: Path) -> Iterator[None]:
    """Work in ``folder``: meshio 5's TimeSeriesWriter puts its .h5 in the current
    folder, whatever the .xdmf's."""
    before = Path.cwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(before)


def write_pvd(path: Path, series: list[tuple[float, str]]) -> None:
    """A ParaView collection of ``(time, file name)`` entries."""
    root = ET.Element("VTKFile", type="Collection", version="0.1")
    collection = ET.SubElement(root, "Collection")
    for time, name in series:
        ET.SubElement(collection, "DataSet", timestep=repr(time), part="0", file=name)
    ET.indent(root)
    path.write_text('<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n")
