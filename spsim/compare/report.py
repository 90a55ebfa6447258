"""compare.csv and compare.md: one row per method, its run figures and the deck's metrics."""

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spsim.compare.driver import MethodRun
from spsim.compare.metrics import relative_change
from spsim.compare.problem import metric_descriptions, run_metrics
from spsim.compare.runs import RunOutput
from spsim.deck import Deck

RUN_COLUMNS = {
    "status": "ok, failed (the run's exit code 1), or the exit code",
    "cells": "grid cells",
    "particles_initial": "particles at t = 0 (pic, sp)",
    "particles_max": "most particles during the run",
    "particles_final": "particles at the end",
    "cycles": "cycles run",
    "t_final": "time reached",
    "wall_seconds": "the run's wall time (run.json; JIT compilation included)",
    "mass_change": "(final - initial) / max |mass| of the grid's total mass",
    "total_energy_change": "(final - initial) / max |total energy| of the grid's total energy",
}


@dataclass
class MethodRow:
    """One method's line of the report: run figures and metrics, by column name."""

    method: str
    reason: str
    values: dict[str, float | int | str] = field(default_factory=dict)


def method_row(deck: Deck, run: MethodRun) -> MethodRow:
    """The report line of one method's run, read from its output folder."""
    output = RunOutput(run.folder)
    status = "ok" if run.ok else "failed" if run.exit_code == 1 else f"exit {run.exit_code}"
    nx, ny = deck.mesh.cells
    row = MethodRow(run.method, run.reason, {"status": status, "cells": nx * ny})
    info, history = output.info, output.history()
    if "particles" in history:
        count = history["particles"]
        row.values |= {"particles_initial": int(count[0]), "particles_max": int(count.max()),
                       "particles_final": int(count[-1])}  # fmt: skip
    if "cycles" in info:
        row.values |= {"cycles": info["cycles"], "t_final": info["t_final"],
                       "wall_seconds": info["wall_seconds"]}  # fmt: skip
    if "mass" in history:
        row.values["mass_change"] = relative_change(history["mass"])
        row.values["total_energy_change"] = relative_change(history["total_energy"])
    if run.ok:
        try:
            row.values |= run_metrics(deck, output)
        except ValueError as error:  # e.g. a profile with no shock to find
            row.reason = f"metrics: {error}"
    return row


def columns(deck: Deck) -> list[str]:
    """Columns of compare.csv after `method` and `reason`."""
    return [*RUN_COLUMNS, *metric_descriptions(deck)]


def write_csv(path: Path, deck: Deck, rows: list[MethodRow]) -> None:
    """compare.csv: a header, then one line per method; empty cells where a value is absent."""
    names = columns(deck)
    with open(path, "w", newline="", encoding="utf-8") as file:
        writer = csv.writer(file)
        writer.writerow(["method", *names, "reason"])
        for row in rows:
            cells = [_csv_value(row.values.get(name, "")) for name in names]
            writer.writerow([row.method, *cells, row.reason])


def _csv_value(value) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _shown(value) -> str:
    """A value as a table cell: integers whole, floats to 4 significant digits."""
    if isinstance(value, str):
        return value or "–"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if not math.isfinite(value):
        return str(value)
    return f"{value:.4g}"


def write_markdown(
    path: Path,
    deck: Deck,
    rows: list[MethodRow],
    command: str,
    plots: list[Path],
) -> None:
    """compare.md: what was run, the run table, the metrics table, notes and the plots."""
    methods = [row.method for row in rows]
    lines = [
        f"# spsim compare: {deck.run.title or 'untitled deck'}",
        "",
        f"Command: `{command}`",
        "",
        "## Runs",
        "",
        _table(
            ["", *methods],
            [[name, *(_shown(r.values.get(name, "")) for r in rows)] for name in RUN_COLUMNS],
        ),  # fmt: skip
        "",
    ]
    lines += [f"- {name}: {meaning}" for name, meaning in RUN_COLUMNS.items()]
    open_sides = [
        f"{side} {getattr(deck.boundary, side).kind}"
        for side in ("xmin", "xmax", "ymin", "ymax")
        if getattr(deck.boundary, side).kind != "wall"
    ]
    if open_sides:
        lines.append(
            f"- open boundaries ({', '.join(open_sides)}): mass and energy may flow in or "
            "out, so their changes are not conservation errors."
        )
    descriptions = metric_descriptions(deck)
    if descriptions:
        body = [[name, *(_shown(r.values.get(name, "")) for r in rows), meaning]
                for name, meaning in descriptions.items()]  # fmt: skip
        lines += ["", "## Metrics", "", _table(["metric", *methods, "what"], body)]
    problems = [f"- {row.method}: {row.reason}" for row in rows if row.reason]
    if problems:
        lines += ["", "## Problems", "", *problems]
    if plots:
        lines += ["", "## Plots", ""]
        lines += [f"![{plot.stem}]({plot.name})" for plot in plots]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _table(header: list[str], body: list[list[str]]) -> str:
    """A Markdown table."""
    rows = [header, ["---"] * len(header), *body]
    return "\n".join("| " + " | ".join(row) + " |" for row in rows)
