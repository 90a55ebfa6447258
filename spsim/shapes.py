"""Region shapes of a deck: point membership and signed distance.

Every shape answers, for arrays of points, ``contains(x, y)`` (boolean) and
``distance(x, y)``: the signed distance to its boundary (negative inside),
exact or a lower bound on its magnitude.  Setup uses the distance to find the
cells a boundary cuts, and sub-samples only those.  ``meets(x, y)`` says whether
the shape has some area in the rectangle ``x`` × ``y`` (the deck's check of a region
outside the mesh).
"""

import numpy as np


def _corners(x, y) -> tuple[np.ndarray, np.ndarray]:
    """The x and y of the four corners of the rectangle ``x`` × ``y``."""
    return np.array([x[0], x[1], x[0], x[1]]), np.array([y[0], y[0], y[1], y[1]])


class Everywhere:
    def contains(self, x, y):
        return np.ones(np.shape(x), dtype=bool)

    def distance(self, x, y):
        return np.full(np.shape(x), -np.inf)

    def meets(self, x, y) -> bool:
        return True


class Box:
    def __init__(self, x, y):
        self.x0, self.x1 = x
        self.y0, self.y1 = y

    def contains(self, x, y):
        return (x >= self.x0) & (x <= self.x1) & (y >= self.y0) & (y <= self.y1)

    def distance(self, x, y):
        qx = np.maximum(self.x0 - x, x - self.x1)
        qy = np.maximum(self.y0 - y, y - self.y1)
        outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
        return outside + np.minimum(np.maximum(qx, qy), 0.0)

    def meets(self, x, y) -> bool:
        return self.x0 < x[1] and x[0] < self.x1 and self.y0 < y[1] and y[0] < self.y1


class Annulus:
    """Points with r_inner <= |q - center| <= r_outer (a disc when r_inner = 0)."""

    def __init__(self, center, r_inner, r_outer):
        self.cx, self.cy = center
        self.r_inner, self.r_outer = r_inner, r_outer

    def _radius(self, x, y):
        return np.hypot(x - self.cx, y - self.cy)

    def contains(self, x, y):
        r = self._radius(x, y)
        return (r >= self.r_inner) & (r <= self.r_outer)

    def distance(self, x, y):
        r = self._radius(x, y)
        if self.r_inner == 0.0:
            return r - self.r_outer
        return np.maximum(r - self.r_outer, self.r_inner - r)

    def meets(self, x, y) -> bool:
        """The rectangle's distances from the centre run from its nearest point's to its
        farthest corner's: the ring meets it if the two ranges overlap."""
        nearest = np.hypot(np.clip(self.cx, *x) - self.cx, np.clip(self.cy, *y) - self.cy)
        farthest = self._radius(*_corners(x, y)).max()
        return bool(nearest < self.r_outer and farthest > self.r_inner)


class HalfPlane:
    """Points q with (q - point) . normal <= 0: the normal points out of the region."""

    def __init__(self, point, normal):
        self.px, self.py = point
        norm = np.hypot(*normal)
        self.nx, self.ny = normal[0] / norm, normal[1] / norm

    def distance(self, x, y):
        return (x - self.px) * self.nx + (y - self.py) * self.ny

    def contains(self, x, y):
        return self.distance(x, y) <= 0.0

    def meets(self, x, y) -> bool:
        return bool(self.distance(*_corners(x, y)).min() < 0.0)


class Polygon:
    """A simple polygon (vertices in either order), even-odd rule."""

    def __init__(self, points):
        self.points = np.asarray(points, dtype=float)

    def contains(self, x, y):
        inside = np.zeros(np.shape(x), dtype=bool)
        start = self.points
        end = np.roll(self.points, -1, axis=0)
        for (ax, ay), (bx, by) in zip(start, end, strict=True):
            crosses = (ay > y) != (by > y)
            with np.errstate(divide="ignore", invalid="ignore"):
                x_cross = ax + (y - ay) * (bx - ax) / (by - ay)
            inside ^= crosses & (x < x_cross)
        return inside

    def distance(self, x, y):
        best = np.full(np.shape(x), np.inf)
        start = self.points
        end = np.roll(self.points, -1, axis=0)
        for (ax, ay), (bx, by) in zip(start, end, strict=True):
            ex, ey = bx - ax, by - ay
            t = np.clip(((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
            best = np.minimum(best, np.hypot(x - ax - t * ex, y - ay - t * ey))
        return np.where(self.contains(x, y), -best, best)

    def meets(self, x, y) -> bool:
        """Whether the polygon clipped to the rectangle (Sutherland-Hodgman, one side of
        the rectangle at a time) keeps an area."""
        points = self.points
        for axis, (low, high) in enumerate((x, y)):
            points = _clipped(points, axis, low, 1.0)
            points = _clipped(points, axis, high, -1.0)
        if len(points) < 3:
            return False
        following = np.roll(points, -1, axis=0)
        area = 0.5 * abs(np.sum(points[:, 0] * following[:, 1] - following[:, 0] * points[:, 1]))
        return bool(area > 1e-12 * (x[1] - x[0]) * (y[1] - y[0]))


def _clipped(points: np.ndarray, axis: int, bound: float, side: float) -> np.ndarray:
    """The polygon ``points`` cut to where ``side * (q[axis] - bound) >= 0``."""
    kept = []
    for start, end in zip(points, np.roll(points, -1, axis=0), strict=True):
        a, b = side * (start[axis] - bound), side * (end[axis] - bound)
        if a >= 0.0:
            kept.append(start)
        if (a >= 0.0) != (b >= 0.0):  # the edge crosses the line: keep the crossing
            kept.append(start + (end - start) * a / (a - b))
    return np.array(kept).reshape(-1, 2)


def shape_from_deck(model):
    """The shape object of a deck's ``region.shape`` table."""
    kind = model.kind
    if kind == "everywhere":
        return Everywhere()
    if kind == "box":
        return Box(model.x, model.y)
    if kind == "circle":
        return Annulus(model.center, 0.0, model.radius)
    if kind in ("annulus", "shell"):
        return Annulus(model.center, model.r_inner, model.r_outer)
    if kind == "half_plane":
        return HalfPlane(model.point, model.normal)
    if kind == "polygon":
        return Polygon(model.points)
    raise ValueError(f"shape kind {kind!r} is unknown")
