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
