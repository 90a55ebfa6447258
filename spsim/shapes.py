"""Region shapes of a deck: point membership and signed distance.

Every shape answers, for arrays of points, ``contains(x, y)`` (boolean) and
``distance(x, y)``: the signed distance to its boundary (negative inside),
exact or a lower bound on its magnitude.  Setup uses the distance to find the
cells a boundary cuts, and sub-samples only those.
"""

import numpy as np


class Everywhere:
    def contains(self, x, y):
        return np.ones(np.shape(x), dtype=bool)

    def distance(self, x, y):
        return np.full(np.shape(x), -np.inf)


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
