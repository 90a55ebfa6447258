"""Read an .xdmf file with ParaView (`pvpython` in a subprocess) and report what it got.

`paraview.simple` imports only in the system Python, and ParaView's XDMF readers
report failures on stderr rather than by raising, so each check runs in its
own `pvpython` process whose stderr is scanned for errors.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

READERS = ("XDMFReader", "Xdmf3ReaderS")

# Reader trouble on stderr: VTK/loguru errors and warnings ("ERR|", "WARN|", "ERROR: In",
# "Warning: In"), XDMF's "XDMF Error", HDF5's "Error detected", "Failed to read ...".
_ERROR = re.compile(r"ERR\||WARN\||error|warning: in|failed to read", re.IGNORECASE)

_SCRIPT = r"""
import json
import sys

from paraview import simple

params = json.load(open(sys.argv[1]))
XDMF2 = params["reader"] == "XDMFReader"
reader = getattr(simple, params["reader"])(
    **{"FileNames" if XDMF2 else "FileName": [params["xdmf"]]}
)
times = reader.TimestepValues  # a float, not a list, when there is one time step
times = [times] if isinstance(times, float) else list(times)


def read(time_index):
    reader.UpdatePipeline(times[time_index])
    return reader.GetClientSideObject().GetOutputDataObject(0)


def names(arrays):
    return [arrays.GetArrayName(i) for i in range(arrays.GetNumberOfArrays())]


def describe(data):
    return {
        "data_type": data.GetClassName(),
        "n_cells": data.GetNumberOfCells(),
        "n_points": data.GetNumberOfPoints(),
        "bounds": list(data.GetBounds()),
        "cell_arrays": names(data.GetCellData()),
        "point_arrays": names(data.GetPointData()),
        "field_arrays": names(data.GetFieldData()),
    }


def sample(array_name, time_index, ids):
    data = read(time_index)
    for association, arrays in (
        ("cell", data.GetCellData()),
        ("point", data.GetPointData()),
        ("field", data.GetFieldData()),
    ):
        array = arrays.GetArray(array_name)
        if array is not None:
            break
    else:
        return {"array": array_name, "time_index": time_index, "association": None}
    tuples = [array.GetTuple(i) for i in range(array.GetNumberOfTuples())]
    columns = list(zip(*tuples))
    return {
        "array": array_name,
        "time_index": time_index,
        "association": association,
        "n_components": array.GetNumberOfComponents(),
        "n_tuples": len(tuples),
        "min": [min(c) for c in columns],
        "max": [max(c) for c in columns],
        "mean": [sum(c) / len(c) for c in columns],
        "values": [list(tuples[i]) for i in ids],
    }


result = {
    "times": times,
    "steps": [describe(read(k)) for k in range(len(times))],
    "samples": [sample(s["array"], s["time_index"], s.get("ids", [])) for s in params["samples"]],
}
json.dump(result, open(sys.argv[2], "w"))
"""


def check_with_paraview(xdmf: Path, reader: str, expect: dict) -> dict:
    """Open `xdmf` with ParaView's `reader` ("XDMFReader" or "Xdmf3ReaderS") and report.

    `expect` says what to sample: {"samples": [{"array": name, "time_index": k,
    "ids": [flat VTK cell/point ids]}, ...]}. Every array is loaded, as the reader
    enables it by default (nothing is unticked).
    Returns {"times", "steps": [per time step: data_type, n_cells, n_points, bounds,
    cell_arrays, point_arrays, field_arrays], "samples": [per sample: association
    ("cell" | "point" | "field" | None), n_components, n_tuples, min, max, mean
    (per component), values (tuples at ids)], "stderr"}. Fails the test if
    pvpython exits non-zero or prints a reader error or warning; skips it without
    pvpython.
    """
    pvpython = shutil.which("pvpython")
    if pvpython is None:
        if os.environ.get("SPSIM_REQUIRE_PARAVIEW"):
            pytest.fail("pvpython (ParaView) is not on PATH and SPSIM_REQUIRE_PARAVIEW is set")
        pytest.skip("pvpython (ParaView) is not on PATH")
    if reader not in READERS:
        raise ValueError(f"reader must be one of {READERS}, got {reader!r}")
    params = {
        "xdmf": str(Path(xdmf).resolve()),
        "reader": reader,
        "samples": expect.get("samples", []),
    }
    with tempfile.TemporaryDirectory(prefix="pvcheck-") as tmp:
        script, params_file, result_file = (
            Path(tmp) / n for n in ("check.py", "in.json", "out.json")
        )
        script.write_text(_SCRIPT)
        params_file.write_text(json.dumps(params))
        proc = subprocess.run(
            [pvpython, str(script), str(params_file), str(result_file)],
            capture_output=True,
            text=True,
            timeout=300,
            stdin=subprocess.DEVNULL,
        )
        errors = [line for line in proc.stderr.splitlines() if _ERROR.search(line)]
        if proc.returncode != 0 or errors:
            pytest.fail(
                f"{reader} on {xdmf}: exit code {proc.returncode}, errors {errors}\n"
                f"stderr:\n{proc.stderr}\nstdout:\n{proc.stdout}"
            )
        result = json.loads(result_file.read_text())
    result["stderr"] = proc.stderr
    return result
