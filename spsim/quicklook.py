"""``spsim plot``: a quick look at an output folder without ParaView (PNG, Agg backend,
no display needed): a colour map of one field at one snapshot, the particles on top
if asked, and the history of the totals."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from spsim.results import Fields, Result, ResultError

DPI = 100
MAP_SIZE = (8.0, 6.0)  # inches: 800 x 600 pixels
HISTORY_SIZE = (10.0, 7.5)  # 1000 x 750 pixels
HISTORY_COLUMNS = ["dt", "mass", "total_energy", "internal_energy", "kinetic_energy", "particles"]
# A domain longer than this in one direction than the other is drawn stretched to fill.
MOST_ELONGATED = 4.0


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(figure, path: Path) -> None:
    """Write the PNG whole or not at all."""
    plt = _pyplot()
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        figure.savefig(tmp, dpi=DPI, format="png")
        os.replace(tmp, path)
    finally:
        plt.close(figure)
        tmp.unlink(missing_ok=True)


def _axes_names(result: Result) -> tuple[str, str]:
    geometry = result.info.get("resolved_deck", {}).get("mesh", {}).get("geometry")
    return ("z (axis)", "r") if geometry == "rz" else ("x", "y")


def plot_map(
    result: Result, path: Path, field: str = "density", time: float | None = None,
    particles: bool = False,
) -> Path:  # fmt: skip
    """A colour map of ``field`` at the snapshot nearest ``time`` (default: the last),
    with the particles of that snapshot on top if ``particles``; ``ResultError`` for a
    field, time or particles the run does not have (checked before drawing)."""
    snapshot = check_map(result, field, time, particles)
    cloud = result.particles(snapshot.time) if particles else None
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=MAP_SIZE)
    values = snapshot[field]
    x, y = snapshot.x, snapshot.y
    if field in snapshot.cell:
        mesh = axes.pcolormesh(x, y, values.T, shading="flat", cmap="viridis")
    else:
        mesh = axes.pcolormesh(x, y, values.T, shading="gouraud", cmap="viridis")
    figure.colorbar(mesh, ax=axes, label=field)
    if cloud is not None and cloud.count:
        axes.scatter(cloud.x, cloud.y, s=2.0, c="white", edgecolors="black", linewidths=0.2)
    width, height = x[-1] - x[0], y[-1] - y[0]
    if 1 / MOST_ELONGATED <= width / height <= MOST_ELONGATED:
        axes.set_aspect("equal")
    axes.set_xlim(x[0], x[-1])
    axes.set_ylim(y[0], y[-1])
    xname, yname = _axes_names(result)
    axes.set_xlabel(xname)
    axes.set_ylabel(yname)
    deck = result.info.get("resolved_deck", {})
    title = deck.get("run", {}).get("title") or result.folder.name
    method = deck.get("run", {}).get("method", "?")
    on_top = f", {cloud.count} particles" if cloud is not None else ""
    axes.set_title(f"{title} ({method}): {field}, t = {snapshot.time:.6g}{on_top}", fontsize=10)
    _save(figure, path)
    return path


def history_columns(result: Result) -> list[str]:
    """The totals, the particle count and the deck's diagnostics that history.csv has."""
    history = result.history
    deck = result.info.get("resolved_deck", {})
    diagnostics = [d["name"] for d in deck.get("diagnostic", [])]
    return [c for c in HISTORY_COLUMNS + diagnostics if c in history]


def plot_history(result: Result, path: Path) -> Path:
    """The history of the run's totals (and diagnostics) against time, one panel each."""
    history = result.history
    columns = history_columns(result)
    plt = _pyplot()
    rows = (len(columns) + 1) // 2
    figure, panels = plt.subplots(rows, 2, figsize=HISTORY_SIZE, sharex=True, squeeze=False)
    t = history["time"]
    for axes, column in zip(panels.flat, columns, strict=False):
        axes.plot(t, history[column], lw=1.2)
        axes.set_ylabel(column)
        axes.grid(alpha=0.3)
    for axes in list(panels.flat)[len(columns) :]:
        axes.set_visible(False)
    if len(columns) % 2 and rows > 1:  # the panel above the hidden one ends its column
        panels[-2, 1].tick_params(labelbottom=True)
        panels[-2, 1].set_xlabel("time")
    for axes in panels[-1]:
        axes.set_xlabel("time")
    title = result.info.get("resolved_deck", {}).get("run", {}).get("title") or result.folder.name
    figure.suptitle(f"{title}: history ({len(t)} cycles)", fontsize=11)
    figure.tight_layout()
    _save(figure, path)
    return path


def check_map(result: Result, field: str, time: float | None, particles: bool) -> Fields:
    """The snapshot to map; ``ResultError`` for a field, time or particles the run does
    not have."""
    if time is not None and not np.isfinite(time):
        raise ResultError(f"--time {time}: must be a finite number")
    try:
        snapshot = result.fields(time)
    except ResultError as error:
        message = str(error)
        raise ResultError("--" + message if message.startswith("time ") else message) from None
    if field not in snapshot:
        raise ResultError(f"--field {field}: no such field (fields: {', '.join(snapshot)})")
    if particles:
        result.particles(snapshot.time)
    return snapshot
