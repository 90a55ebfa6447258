"""Metrics of a computed field against an exact solution or its own bounds."""

import numpy as np


def l1_error(values, exact, widths) -> float:
    """Sum over cells of |value - exact| times the cell width (or volume)."""
    return float(np.sum(np.abs(np.asarray(values) - np.asarray(exact)) * np.asarray(widths)))


def observed_orders(cells, errors) -> np.ndarray:
    """Convergence orders log(e_k / e_k+1) / log(n_k+1 / n_k) between successive grids."""
    cells, errors = np.asarray(cells, dtype=float), np.asarray(errors, dtype=float)
    return np.log(errors[:-1] / errors[1:]) / np.log(cells[1:] / cells[:-1])


def crossing_position(x, profile, level) -> float:
    """First x where a profile that starts above ``level`` falls below it (linear interpolation)."""
    x, profile = np.asarray(x, dtype=float), np.asarray(profile, dtype=float)
    below = np.flatnonzero(profile < level)
    if below.size == 0 or below[0] == 0:
        raise ValueError(f"the profile does not fall below {level} after starting above it")
    k = below[0]
    return float(
        x[k - 1] + (x[k] - x[k - 1]) * (profile[k - 1] - level) / (profile[k - 1] - profile[k])
    )


def shell_statistics(radius, values, edges):
    """Per radius shell [edges[k], edges[k+1]): count, mean, min, max and std of the values."""
    radius, values = np.ravel(radius), np.ravel(values)
    shell = np.digitize(radius, edges) - 1
    rows = []
    for k in range(len(edges) - 1):
        inside = values[shell == k]
        if inside.size:
            rows.append((inside.size, inside.mean(), inside.min(), inside.max(), inside.std()))
        else:
            rows.append((0, np.nan, np.nan, np.nan, np.nan))
    return np.array(rows)


def front_radius(radius, values, background) -> float:
    """Radius of a blast front: outside the peak of the shell-mean profile, where it falls
    half-way from the peak back to the background (linear interpolation)."""
    radius, values = np.asarray(radius, dtype=float), np.asarray(values, dtype=float)
    peak = int(np.argmax(values))
    level = 0.5 * (values[peak] + background)
    return crossing_position(radius[peak:], values[peak:], level)
