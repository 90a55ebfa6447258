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


def step_cell_averages(x_nodes, position, behind, ahead) -> np.ndarray:
    """Cell averages of a step profile: ``behind`` for x < position, ``ahead`` beyond."""
    x_nodes = np.asarray(x_nodes, dtype=float)
    covered = np.clip((position - x_nodes[:-1]) / np.diff(x_nodes), 0.0, 1.0)
    return ahead + (behind - ahead) * covered


def bounds_excess(values, low: float, high: float) -> tuple[float, float]:
    """Undershoot below ``low`` and overshoot above ``high``, each relative to its bound
    (absolute for a bound of 0), 0 when the values stay within."""
    values = np.asarray(values, dtype=float)
    under = max(low - float(values.min()), 0.0)
    over = max(float(values.max()) - high, 0.0)
    return (under / low if low > 0 else under), (over / high if high > 0 else over)


def flatness(values, reference: float) -> tuple[float, float]:
    """Standard deviation of the values and their largest relative deviation from
    ``reference``."""
    values = np.asarray(values, dtype=float)
    return float(values.std()), float(np.abs(values / reference - 1.0).max())


def symmetry_spread(radius, values, edges) -> tuple[float, float]:
    """Largest (max - min) and largest standard deviation over the non-empty radius shells
    [edges[k], edges[k+1])."""
    stats = shell_statistics(radius, values, edges)
    filled = stats[stats[:, 0] > 0]
    if filled.size == 0:
        raise ValueError("no cell centre lies in the radius shells")
    return float(np.max(filled[:, 3] - filled[:, 2])), float(np.max(filled[:, 4]))


def peak(time, values) -> tuple[float, float]:
    """The largest value of a time series and the (first) time it is reached."""
    k = int(np.argmax(values))
    return float(values[k]), float(time[k])


def relative_change(series) -> float:
    """(last - first) over the largest magnitude of the series (0 for an all-zero series)."""
    series = np.asarray(series, dtype=float)
    scale = float(np.abs(series).max())
    return float(series[-1] - series[0]) / scale if scale > 0 else 0.0
