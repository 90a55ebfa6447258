"""A deck's [compare] table applied to one run: exact solutions and metric values.

Metrics are measured on the run's last snapshot (fields.h5) and its history.csv;
``metric_descriptions`` lists them in the order the reports show them.
"""

import numpy as np

from spsim.compare.exact.riemann import GasState, cell_average, riemann_solution
from spsim.compare.exact.sedov import sedov_solution, shock_radius
from spsim.compare.exact.translation import translated_fractions
from spsim.compare.metrics import (
    bounds_excess,
    crossing_position,
    flatness,
    front_radius,
    l1_error,
    peak,
    shell_statistics,
    step_cell_averages,
    symmetry_spread,
)
from spsim.compare.runs import RunOutput
from spsim.deck import Deck
from spsim.deck.models import HalfPlane, IdealGas, Riemann, Sedov, SteadyShock, Translation
from spsim.eos import eos_from_deck
from spsim.mesh import build_mesh
from spsim.setup import region_energy
from spsim.shapes import shape_from_deck

MIXED = 1e-9  # a cell is mixed when a fraction lies in (MIXED, 1 - MIXED)


def metric_descriptions(deck: Deck) -> dict[str, str]:
    """The deck's metrics, name -> what it measures, in report order."""
    compare = deck.compare
    if compare is None:
        return {}
    exact = compare.exact
    found: dict[str, str] = {}
    if isinstance(exact, Translation):
        found["fraction_l1"] = (
            f"L1 error of {exact.material}'s volume fraction against the exact translation "
            "(sum of |fraction - exact| times the cell area)"
        )
        found["mixed_cells"] = "cells holding more than one material"
        found["mixed_cells_exact"] = "cells the exact translated region cuts"
    if isinstance(exact, SteadyShock):
        found["shock_position"] = (
            "where the density profile crosses the mean of its two states (nan: it never does)"
        )
        found["shock_position_exact"] = "exact shock position"
    if isinstance(exact, Riemann | SteadyShock):
        found["density_l1"] = (
            "L1 error of the density (column means over y) against the exact cell averages"
        )
    if isinstance(exact, SteadyShock) and exact.plateau is not None:
        x0, x1 = exact.plateau
        found["plateau_std"] = f"standard deviation of the density for {x0:g} <= x <= {x1:g}"
        found["plateau_deviation"] = (
            f"largest |density / {exact.density[0]:g} - 1| for {x0:g} <= x <= {x1:g}"
        )
    if isinstance(exact, Sedov):
        found["front_radius"] = (
            "blast front: where the shell-mean density falls half-way from its peak to the "
            "still gas's (shells of dx/2)"
        )
        found["front_radius_exact"] = "Sedov's shock radius"
    if compare.density_bounds:
        low, high = density_bounds(deck)
        found["density_min"] = "smallest cell density"
        found["density_max"] = "largest cell density"
        found["undershoot"] = f"(initial bound {low:g} - smallest density) / {low:g}, 0 if within"
        found["overshoot"] = f"(largest density - initial bound {high:g}) / {high:g}, 0 if within"
    if compare.symmetry is not None:
        sym = compare.symmetry
        shells = (
            f"shells of width {sym.shell_width:g} dx laid from ({sym.center[0]:g}, "
            f"{sym.center[1]:g}), those centred in {sym.r[0]:g} <= r < {sym.r[1]:g}"
        )
        found["shell_spread"] = f"largest max - min of {sym.field} in {shells}"
        found["shell_std"] = f"largest standard deviation of {sym.field} in {shells}"
    for column in compare.history_max:
        found[f"max_{column}"] = f"largest {column} (history.csv)"
        found[f"time_of_max_{column}"] = f"time of the largest {column}"
        found[f"particles_at_max_{column}"] = f"particles at the time of the largest {column}"
    for column in compare.history_final:
        found[f"final_{column}"] = f"final {column} (history.csv)"
    return found


def density_bounds(deck: Deck) -> tuple[float, float]:
    """Lowest and highest density of the initial regions and the inflows."""
    densities = [region.rho for region in deck.region]
    sides = (deck.boundary.xmin, deck.boundary.xmax, deck.boundary.ymin, deck.boundary.ymax)
    densities += [side.rho for side in sides if side.kind == "inflow"]
    return min(densities), max(densities)


def riemann_states(deck: Deck) -> tuple[GasState, GasState, float]:
    """Left and right states and the split x0 of a shock-tube deck: split by its last
    half_plane region with a normal along x, each state the region painted on top half-way
    between the split and the grid's end. Raises ValueError with the reason otherwise."""
    splits = [
        region.shape
        for region in deck.region
        if isinstance(region.shape, HalfPlane) and region.shape.normal[1] == 0.0
    ]
    if not splits:
        raise ValueError("needs a half_plane region with a normal along x (the split)")
    x0 = splits[-1].point[0]
    (x_min, x_max), y_mid = deck.mesh.x, 0.5 * sum(deck.mesh.y)
    if not x_min < x0 < x_max:
        raise ValueError(f"the split x = {x0} is not inside the grid")
    eos_of = {material.name: material.eos for material in deck.material}
    states = []
    for x in (0.5 * (x_min + x0), 0.5 * (x0 + x_max)):
        region = _region_at(deck, np.array([x]), np.array([y_mid]))[0]
        eos = eos_of[region.material]
        if not isinstance(eos, IdealGas):
            raise ValueError(f"material {region.material!r} is not an ideal gas")
        e = region_energy(region, eos_from_deck(eos))
        p = (eos.gamma - 1.0) * region.rho * e
        states.append(GasState(region.rho, region.u[0], p, eos.gamma))
    return states[0], states[1], x0


def _region_at(deck: Deck, x, y) -> list:
    """The region painted on top at each point (x, y)."""
    top = np.full(np.shape(x), -1)
    for index, region in enumerate(deck.region):
        top[shape_from_deck(region.shape).contains(x, y)] = index
    return [deck.region[k] for k in top.ravel()]


def compare_problems(deck: Deck) -> list[str]:
    """Problems of the [compare] table that need the deck's shapes (shown at its key)."""
    if deck.compare is not None and isinstance(deck.compare.exact, Riemann):
        try:
            riemann_states(deck)
        except ValueError as error:
            return [f'compare.exact.kind = "riemann": {error}']
    return []


def exact_density(deck: Deck, x, y, t: float) -> np.ndarray | None:
    """The exact density at points (x, y) and time t, or None without an exact solution."""
    exact = deck.compare.exact if deck.compare is not None else None
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if isinstance(exact, Translation):
        regions = _region_at(deck, x - exact.velocity[0] * t, y - exact.velocity[1] * t)
        return np.array([region.rho for region in regions]).reshape(x.shape)
    if isinstance(exact, Riemann):
        left, right, x0 = riemann_states(deck)
        return riemann_solution(left, right, x, t, x0)[0]
    if isinstance(exact, SteadyShock):
        behind, ahead = exact.density
        return np.where(x < _shock_position(deck, exact, t), behind, ahead)
    if isinstance(exact, Sedov):
        radius = np.hypot(x - exact.center[0], y - exact.center[1])
        j = _sedov_j(deck)
        return sedov_solution(radius, t, exact.energy, exact.density, exact.gamma, j)[0]
    return None


def _shock_position(deck: Deck, exact: SteadyShock, t: float) -> float:
    start = exact.shock_start if exact.shock_start is not None else deck.mesh.x[0]
    return start + exact.shock_speed * t


def _sedov_j(deck: Deck) -> int:
    """3 (spherical) in rz, 2 (cylindrical) in planar geometry."""
    return 3 if deck.mesh.geometry == "rz" else 2


def run_metrics(deck: Deck, run: RunOutput) -> dict[str, float]:
    """The deck's metrics of one finished run, by name (see ``metric_descriptions``)."""
    compare = deck.compare
    if compare is None:
        return {}
    mesh = build_mesh(deck.mesh.geometry, deck.mesh.x, deck.mesh.y, deck.mesh.cells)
    wanted = {"density"}
    if compare.symmetry is not None:
        wanted.add(compare.symmetry.field)
    if isinstance(compare.exact, Translation):
        wanted.add(f"volume_fraction_{compare.exact.material}")
    t, fields = run.fields(sorted(wanted))
    density = fields["density"]
    values: dict[str, float] = {}
    if compare.exact is not None:
        values |= _exact_metrics(deck, compare.exact, mesh, t, fields)
    if compare.density_bounds:
        low, high = density_bounds(deck)
        under, over = bounds_excess(density, low, high)
        values |= {"density_min": density.min(), "density_max": density.max(),
                   "undershoot": under, "overshoot": over}  # fmt: skip
    if compare.symmetry is not None:
        symmetry = compare.symmetry
        radius = _radius(mesh, symmetry.center)
        # Shells laid from the centre; those whose mid-radius is in [r0, r1) are measured.
        width = symmetry.shell_width * mesh.dx
        edges = np.arange(0.0, symmetry.r[1] + 2.0 * width, width)
        middle = 0.5 * (edges[1:] + edges[:-1])
        measured = np.flatnonzero((middle >= symmetry.r[0]) & (middle < symmetry.r[1]))
        edges = edges[measured[0] : measured[-1] + 2]
        spread, std = symmetry_spread(radius, fields[symmetry.field], edges)
        values |= {"shell_spread": spread, "shell_std": std}
    history = run.history()
    for column in compare.history_max:
        if column in history:
            top, when = peak(history["time"], history[column])
            values |= {f"max_{column}": top, f"time_of_max_{column}": when}
            if "particles" in history:
                at = int(np.argmax(history[column]))
                values[f"particles_at_max_{column}"] = int(history["particles"][at])
    for column in compare.history_final:
        if column in history:
            values[f"final_{column}"] = float(history[column][-1])
    return {name: v if isinstance(v, int) else float(v) for name, v in values.items()}


def _radius(mesh, center) -> np.ndarray:
    xc, yc = mesh.cell_centres()
    return np.hypot(xc - center[0], yc - center[1])


def _exact_metrics(deck: Deck, exact, mesh, t: float, fields) -> dict[str, float]:
    """Metrics of the final state against the deck's exact solution."""
    density = fields["density"]
    if isinstance(exact, Translation):
        fraction = fields[f"volume_fraction_{exact.material}"]
        shift = np.asarray(exact.velocity) * t
        expected = translated_fractions(deck.region[-1].shape, shift, mesh.x_nodes, mesh.y_nodes)
        return {
            "fraction_l1": l1_error(fraction, expected, mesh.dx * mesh.dy),
            "mixed_cells": _mixed_count(fraction),
            "mixed_cells_exact": _mixed_count(expected),
        }
    profile = density.mean(axis=1)  # the 1D problems: columns averaged over y
    widths = np.diff(mesh.x_nodes)
    if isinstance(exact, Riemann):
        left, right, x0 = riemann_states(deck)
        solution = lambda x, t: riemann_solution(left, right, x, t, x0)  # noqa: E731
        expected = cell_average(solution, mesh.x_nodes, t)[0]
        return {"density_l1": l1_error(profile, expected, widths)}
    if isinstance(exact, SteadyShock):
        behind, ahead = exact.density
        position = _shock_position(deck, exact, t)
        x = 0.5 * (mesh.x_nodes[1:] + mesh.x_nodes[:-1])
        try:
            shock = crossing_position(x, profile, 0.5 * (behind + ahead))
        except ValueError:  # the profile never falls through the mid density (emptied cells)
            shock = np.nan
        values = {
            "shock_position": shock,
            "shock_position_exact": position,
            "density_l1": l1_error(
                profile, step_cell_averages(mesh.x_nodes, position, behind, ahead), widths
            ),
        }
        if exact.plateau is not None:
            on = (x >= exact.plateau[0]) & (x <= exact.plateau[1])
            std, deviation = flatness(density[on], behind)
            values |= {"plateau_std": std, "plateau_deviation": deviation}
        return values
    radius = _radius(mesh, exact.center)  # Sedov: the front of the shell-mean profile
    edges = np.arange(0.0, radius.max(), 0.5 * mesh.dx)
    stats = shell_statistics(radius, density, edges)
    filled = stats[:, 0] > 0
    centres = 0.5 * (edges[1:] + edges[:-1])
    return {
        "front_radius": front_radius(centres[filled], stats[filled, 1], exact.density),
        "front_radius_exact": shock_radius(
            exact.energy, exact.density, t, exact.gamma, _sedov_j(deck)
        ),
    }


def _mixed_count(fraction) -> int:
    return int(np.count_nonzero((fraction > MIXED) & (fraction < 1.0 - MIXED)))
