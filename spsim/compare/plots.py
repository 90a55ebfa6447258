"""The plots of `spsim compare`, drawn from the runs' output folders (PNG, Agg backend).

Each function takes the deck, the finished runs by method and the PNG path; the
exact solution (where the deck names one and the field is the density) is drawn
with the runs.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from spsim.compare.problem import exact_density  # noqa: E402
from spsim.compare.runs import RunOutput  # noqa: E402
from spsim.deck import Deck  # noqa: E402
from spsim.deck.models import Sedov  # noqa: E402

DPI = 80
COLOURS = {"sp": "tab:blue", "pic": "tab:orange", "egak": "tab:green"}


def _save(figure, path: Path) -> None:
    figure.tight_layout()
    figure.savefig(path, dpi=DPI)
    plt.close(figure)


def _cell_values_at(x_nodes, y_nodes, values, x, y) -> np.ndarray:
    """Values of the cells containing the points (x, y)."""
    i = np.clip(np.searchsorted(x_nodes, x, side="right") - 1, 0, len(x_nodes) - 2)
    j = np.clip(np.searchsorted(y_nodes, y, side="right") - 1, 0, len(y_nodes) - 2)
    return values[i, j]


def plot_profile(deck: Deck, runs: dict[str, RunOutput], path: Path) -> None:
    """Cell values along the deck's profile line, every method and the exact solution."""
    line = deck.compare.plot.profile
    start, end = np.asarray(line.start), np.asarray(line.end)
    length = float(np.hypot(*(end - start)))
    figure, axes = plt.subplots(figsize=(6.0, 3.6))
    t = None
    for method, run in runs.items():
        x_nodes, y_nodes = run.nodes()
        samples = 4 * max(len(x_nodes), len(y_nodes))
        s = np.linspace(0.0, 1.0, samples)
        x, y = start[0] + s * (end[0] - start[0]), start[1] + s * (end[1] - start[1])
        t, fields = run.fields([line.field])
        values = _cell_values_at(x_nodes, y_nodes, fields[line.field], x, y)
        axes.plot(s * length, values, color=COLOURS[method], label=method, lw=1.2)
    if t is not None and line.field == "density":
        s = np.linspace(0.0, 1.0, 2000)
        x, y = start[0] + s * (end[0] - start[0]), start[1] + s * (end[1] - start[1])
        exact = exact_density(deck, x, y, t)
        if exact is not None:
            axes.plot(s * length, exact, color="black", ls="--", lw=1.0, label="exact")
    axes.set_xlabel(f"distance from ({start[0]:g}, {start[1]:g}) to ({end[0]:g}, {end[1]:g})")
    axes.set_ylabel(line.field)
    axes.set_title(f"{deck.run.title}, t = {t:.4g}", fontsize=9)
    axes.legend(fontsize=8)
    _save(figure, path)


def plot_radial(deck: Deck, runs: dict[str, RunOutput], path: Path) -> None:
    """Every cell's value against its radius, one panel per method (with Sedov's solution)."""
    radial = deck.compare.plot.radial
    figure, panels = plt.subplots(
        1, len(runs), figsize=(3.2 * len(runs), 3.0), sharey=True, squeeze=False
    )
    for axes, (method, run) in zip(panels[0], runs.items(), strict=True):
        x_nodes, y_nodes = run.nodes()
        xc = 0.5 * (x_nodes[1:] + x_nodes[:-1])
        yc = 0.5 * (y_nodes[1:] + y_nodes[:-1])
        radius = np.hypot(*np.meshgrid(xc - radial.center[0], yc - radial.center[1], indexing="ij"))
        t, fields = run.fields([radial.field])
        shown = np.ones(radius.shape, dtype=bool)
        if radial.r is not None:
            shown = (radius >= radial.r[0]) & (radius <= radial.r[1])
        axes.plot(radius[shown], fields[radial.field][shown], ".", ms=1.5, color=COLOURS[method])
        if radial.field == "density" and isinstance(deck.compare.exact, Sedov):
            r = np.linspace(radius[shown].min(), radius[shown].max(), 1000)
            exact = exact_density(deck, radial.center[0] + r, np.full_like(r, radial.center[1]), t)
            axes.plot(r, exact, color="black", ls="--", lw=1.0, label="exact")
            axes.legend(fontsize=8)
        axes.set_title(f"{method}, t = {t:.4g}", fontsize=9)
        axes.set_xlabel("radius")
    panels[0][0].set_ylabel(radial.field)
    _save(figure, path)


def plot_map(deck: Deck, runs: dict[str, RunOutput], path: Path) -> None:
    """2D maps of a cell field side by side, optionally with the particles on top."""
    chart = deck.compare.plot.map
    x_range = chart.x or deck.mesh.x
    y_range = chart.y or deck.mesh.y
    aspect = (y_range[1] - y_range[0]) / (x_range[1] - x_range[0])
    height = float(np.clip(3.2 * aspect, 1.5, 4.0))
    figure, panels = plt.subplots(
        1, len(runs), figsize=(3.0 * len(runs) + 0.8, height + 0.5), squeeze=False,
        layout="constrained",
    )  # fmt: skip
    times = {method: run.fields([chart.field], chart.time) for method, run in runs.items()}
    low = min(float(fields[chart.field].min()) for _, fields in times.values())
    high = max(float(fields[chart.field].max()) for _, fields in times.values())
    for axes, (method, run) in zip(panels[0], runs.items(), strict=True):
        t, fields = times[method]
        x_nodes, y_nodes = run.nodes()
        image = axes.pcolormesh(
            x_nodes, y_nodes, fields[chart.field].T, vmin=low, vmax=high, cmap="viridis"
        )
        particles = run.particles(chart.time) if chart.particles else None
        if particles is not None:
            xy = particles[1]
            inside = (
                (xy[:, 0] >= x_range[0]) & (xy[:, 0] <= x_range[1])
                & (xy[:, 1] >= y_range[0]) & (xy[:, 1] <= y_range[1])
            )  # fmt: skip
            axes.plot(xy[inside, 0], xy[inside, 1], ",", color="white", alpha=0.6)
        axes.set_xlim(*x_range)
        axes.set_ylim(*y_range)
        axes.set_aspect("equal")
        axes.set_title(f"{method}, t = {t:.4g}", fontsize=9)
        axes.tick_params(labelsize=7)
    figure.colorbar(image, ax=list(panels[0]), shrink=0.9, label=chart.field)
    figure.savefig(path, dpi=DPI)
    plt.close(figure)


def plot_history(deck: Deck, runs: dict[str, RunOutput], path: Path) -> None:
    """history.csv columns against time, one panel per column, every method on each."""
    columns = deck.compare.plot.history
    figure, panels = plt.subplots(1, len(columns), figsize=(4.0 * len(columns), 3.0), squeeze=False)
    for axes, column in zip(panels[0], columns, strict=True):
        for method, run in runs.items():
            history = run.history()
            if column in history:
                axes.plot(history["time"], history[column], color=COLOURS[method], label=method)
        axes.set_xlabel("time")
        axes.set_ylabel(column)
        if axes.lines:
            axes.legend(fontsize=8)
    _save(figure, path)


PLOTS = {
    "profile": plot_profile,
    "radial": plot_radial,
    "map": plot_map,
    "history": plot_history,
}


def draw_plots(deck: Deck, runs: dict[str, RunOutput], folder: Path) -> list[Path]:
    """Draw every plot the deck asks for into ``folder``; returns the PNG paths."""
    settings = deck.compare.plot if deck.compare is not None else None
    if settings is None or not runs:
        return []
    paths = []
    for name, draw in PLOTS.items():
        if getattr(settings, name):
            paths.append(folder / f"{name}.png")
            draw(deck, runs, paths[-1])
    return paths
