"""Exact volume fractions of a polygon moved as a whole (paper test 1's cross).

The area of a polygon P inside the quadrant {x <= X, y <= Y} is, by Green's
theorem, F(X, Y) = -sum over edges of the integral of min(y(x), Y) dx along
the edge for x <= X (counter-clockwise order); the area inside a cell
[x0, x1] x [y0, y1] is then F(x1, y1) - F(x0, y1) - F(x1, y0) + F(x0, y0).
Every integral is closed form, so the fractions are exact to round-off.
"""

import numpy as np


def _integral_of_min(x_start, x_end, y_start, y_end, X, Y):
    """Signed integral from x_start to x_end of min(y(x), Y) dx over x <= X, y linear
    from y_start to y_end along the edge; every argument broadcasts."""
    lo, hi = np.minimum(x_start, x_end), np.maximum(x_start, x_end)
    slope = np.divide(
        y_end - y_start, x_end - x_start, out=np.zeros_like(y_end - y_start), where=hi > lo
    )
    top = np.clip(X, lo, hi)
    length = top - lo
    g0 = y_start + slope * (lo - x_start) - Y  # y - Y at the two ends of [lo, top]
    g1 = y_start + slope * (top - x_start) - Y
    change = g1 - g0
    above = np.where(
        change != 0.0,
        (np.maximum(g1, 0.0) ** 2 - np.maximum(g0, 0.0) ** 2)
        / (2.0 * np.where(change != 0.0, change, 1.0)),
        np.maximum(g0, 0.0),
    )
    integral = length * (0.5 * (g0 + g1) + Y - above)
    return np.sign(x_end - x_start) * integral


def polygon_area_below(points, X, Y):
    """Area of the polygon (vertices in either order) inside {x <= X, y <= Y}."""
    px, py = np.asarray(points, dtype=float).T
    qx, qy = np.roll(px, -1), np.roll(py, -1)
    orientation = np.sign(np.sum(px * qy - qx * py))  # +1 counter-clockwise
    X, Y = np.asarray(X, dtype=float)[..., None], np.asarray(Y, dtype=float)[..., None]
    return -orientation * _integral_of_min(px, qx, py, qy, X, Y).sum(axis=-1)


def cells_met(points, x_nodes, y_nodes) -> np.ndarray:
    """Which cells of the grid (nx, ny) an edge of the polygon meets, or may: each edge
    cut into pieces no longer than the smallest cell side, the cells that a piece's
    bounding box touches (sides included; at most 3 x 3) are marked."""
    start = np.asarray(points, dtype=float)
    end = np.roll(start, -1, axis=0)
    step = min(np.diff(x_nodes).min(), np.diff(y_nodes).min())
    pieces = np.maximum(1, np.ceil(np.hypot(*(end - start).T) / step)).astype(np.int64)
    edge = np.repeat(np.arange(start.shape[0]), pieces)
    first = np.cumsum(pieces) - pieces
    along = (np.arange(edge.size) - first[edge]) / pieces[edge]
    a = start[edge] + along[:, None] * (end - start)[edge]
    b = start[edge] + (along + 1.0 / pieces[edge])[:, None] * (end - start)[edge]
    low, high = np.minimum(a, b), np.maximum(a, b)
    i_low = np.maximum(np.searchsorted(x_nodes, low[:, 0], "left") - 1, 0)
    i_high = np.minimum(np.searchsorted(x_nodes, high[:, 0], "right"), x_nodes.size - 1)
    j_low = np.maximum(np.searchsorted(y_nodes, low[:, 1], "left") - 1, 0)
    j_high = np.minimum(np.searchsorted(y_nodes, high[:, 1], "right"), y_nodes.size - 1)
    met = np.zeros((x_nodes.size - 1, y_nodes.size - 1), dtype=bool)
    for di in range(3):
        for dj in range(3):
            inside = (i_low + di < i_high) & (j_low + dj < j_high)
            met[i_low[inside] + di, j_low[inside] + dj] = True
    return met


def polygon_fractions(points, x_nodes, y_nodes) -> np.ndarray:
    """Fraction of each cell of the grid (nx, ny) covered by the polygon.  The
    differences of the quadrant areas carry their round-off (about 1e-9 of a cell for
    a 4096-gon on 120^2): a cell no edge meets is inside or outside, so exactly 1 or 0."""
    x_nodes, y_nodes = np.asarray(x_nodes, dtype=float), np.asarray(y_nodes, dtype=float)
    X, Y = np.meshgrid(x_nodes, y_nodes, indexing="ij")
    below = polygon_area_below(points, X, Y)
    area = below[1:, 1:] - below[:-1, 1:] - below[1:, :-1] + below[:-1, :-1]
    fractions = area / np.outer(np.diff(x_nodes), np.diff(y_nodes))
    whole = ~cells_met(points, x_nodes, y_nodes)
    fractions[whole] = np.round(fractions[whole])
    return fractions


def shape_vertices(shape) -> np.ndarray:
    """Vertices of a deck box or polygon shape, (n, 2)."""
    if shape.kind == "box":
        (x0, x1), (y0, y1) = shape.x, shape.y
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    return np.asarray(shape.points, dtype=float)


def translated_fractions(shape, shift, x_nodes, y_nodes) -> np.ndarray:
    """Fractions of the cells covered by a deck box or polygon moved by ``shift``."""
    return polygon_fractions(shape_vertices(shape) + np.asarray(shift), x_nodes, y_nodes)
