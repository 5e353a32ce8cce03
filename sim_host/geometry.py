"""Plane geometry of footprints: oriented rectangles, overlap tests and free-room search."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Footprint:
    """An oriented rectangle on the table: centre, yaw and half sizes."""

    x: float
    y: float
    yaw: float
    hx: float
    hy: float

    @property
    def radius(self) -> float:
        return math.hypot(self.hx, self.hy)

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([c, s]), np.array([-s, c])

    def support(self, direction: np.ndarray) -> float:
        """Half width of the rectangle along a unit ``direction``."""
        ax, ay = self.axes()
        return abs(float(direction @ ax)) * self.hx + abs(float(direction @ ay)) * self.hy

    def to_local(self, point: Sequence[float]) -> np.ndarray:
        ax, ay = self.axes()
        d = np.asarray(point[:2], dtype=float) - (self.x, self.y)
        return np.array([d @ ax, d @ ay])

    def contains(self, point: Sequence[float], margin: float = 0.0) -> bool:
        local = self.to_local(point)
        return abs(local[0]) <= self.hx + margin and abs(local[1]) <= self.hy + margin

    def moved(self, x: float, y: float) -> Footprint:
        return Footprint(x, y, self.yaw, self.hx, self.hy)


def separation(a: Footprint, b: Footprint) -> float:
    """Largest gap along a separating axis; negative when the rectangles overlap."""
    centre = np.array([b.x - a.x, b.y - a.y])
    gap = -math.inf
    for axis in (*a.axes(), *b.axes()):
        gap = max(gap, abs(float(centre @ axis)) - a.support(axis) - b.support(axis))
    return gap


def point_distance(f: Footprint, point: Sequence[float]) -> float:
    """Distance from a point to the rectangle (0 inside)."""
    local = f.to_local(point)
    dx = max(abs(local[0]) - f.hx, 0.0)
    dy = max(abs(local[1]) - f.hy, 0.0)
    return math.hypot(dx, dy)


def spiral(centre: Sequence[float], radius: float, step: float) -> list[tuple[float, float]]:
    """Grid points within ``radius`` of ``centre``, nearest first (ties in a fixed order)."""
    n = int(radius / step)
    points = []
    for i in range(-n, n + 1):
        for j in range(-n, n + 1):
            d = math.hypot(i, j) * step
            if d <= radius + 1e-9:
                points.append((d, i, j))
    points.sort()
    return [(centre[0] + i * step, centre[1] + j * step) for _, i, j in points]


def free_point(
    candidates: Iterable[tuple[float, float]],
    need: float,
    others: Sequence[Footprint],
    gap: float,
    allowed: Callable[[tuple[float, float]], bool] | None = None,
) -> tuple[float, float] | None:
    """First candidate where a disc of radius ``need`` keeps ``gap`` from every footprint."""
    for point in candidates:
        if allowed is not None and not allowed(point):
            continue
        if all(point_distance(f, point) >= need + gap for f in others):
            return point
    return None


def _axes(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c, s]), np.array([-s, c])


def separations(
    points: np.ndarray, yaw: float, hx: float, hy: float, other: Footprint
) -> np.ndarray:
    """Separating-axis gap between a rectangle placed at each of ``points`` and ``other``."""
    probe = Footprint(0.0, 0.0, yaw, hx, hy)
    delta = np.array([other.x, other.y]) - points
    gap = np.full(len(points), -np.inf)
    for axis in (*_axes(yaw), *other.axes()):
        reach = probe.support(axis) + other.support(axis)
        gap = np.maximum(gap, np.abs(delta @ axis) - reach)
    return gap


def extent(yaw: float, hx: float, hy: float) -> tuple[float, float]:
    """World-axis half extents of a rotated rectangle."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return c * hx + s * hy, s * hx + c * hy


def first_free(
    points: Sequence[tuple[float, float]],
    shapes: Sequence[Sequence[tuple[float, float, float]]],
    others: Sequence[Footprint],
    gap: float,
    inside: Footprint,
) -> tuple[tuple[float, float], int] | None:
    """The first point (and the index of the shape set) where every rectangle of one shape set
    (yaw, hx, hy, centred on the point) lies inside ``inside`` and keeps ``gap`` from ``others``.
    """
    if not points:
        return None
    pts = np.asarray(points, dtype=float)
    ax, ay = inside.axes()
    rel = pts - (inside.x, inside.y)
    local = np.stack([rel @ ax, rel @ ay], axis=1)
    best_index, best_choice = len(pts), -1
    for choice, rects in enumerate(shapes):
        ok = np.ones(len(pts), dtype=bool)
        for yaw, hx, hy in rects:
            ex, ey = extent(yaw - inside.yaw, hx, hy)
            ok &= (np.abs(local[:, 0]) + ex <= inside.hx) & (np.abs(local[:, 1]) + ey <= inside.hy)
            for other in others:
                ok &= separations(pts, yaw, hx, hy, other) >= gap
        hits = np.flatnonzero(ok)
        if len(hits) and hits[0] < best_index:
            best_index, best_choice = int(hits[0]), choice
    if best_choice < 0:
        return None
    return (float(pts[best_index][0]), float(pts[best_index][1])), best_choice
