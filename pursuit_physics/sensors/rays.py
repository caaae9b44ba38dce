"""Rays cast against the map's walls as the physics sees them: segments with a radius (capsules).

Compiled loops, no physics query per ray: :func:`cast_rays` tests every wall, the building block of
range-finding sensors (a bumper); :func:`ray_distance_grid` walks the grid cells a ray crosses and
tests only their walls (the lidar observation). Both use the one capsule test, ``_ray_capsule``.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..constants import WALL_RADIUS

__all__ = ["cast_rays"]


def cast_rays(
    walls: np.ndarray,
    origins: np.ndarray,
    angles: np.ndarray,
    max_range: float,
    wall_radius: float = WALL_RADIUS,
) -> np.ndarray:
    """Distance from each origin along its angle to the first wall surface, at most ``max_range``.

    Args:
        walls: ``(S, 2, 2)`` wall segments (``Map.walls``), in map coordinates.
        origins: ``(..., 2)`` ray origins.
        angles: ``(...)`` ray directions in radians (the same leading shape as ``origins``).
        max_range: the distance returned where no wall is hit within it.
        wall_radius: half the walls' thickness (the physics': ``WALL_RADIUS``).

    Returns:
        ``(...)`` distances; 0 for an origin inside a wall.
    """
    origins = np.asarray(origins, dtype=np.float64)
    angles = np.asarray(angles, dtype=np.float64)
    if origins.shape[:-1] != angles.shape or origins.shape[-1:] != (2,):
        raise ValueError(f"origins (..., 2) and angles (...) must match, got {origins.shape} and {angles.shape}")
    rows = _wall_rows(np.asarray(walls, dtype=np.float64).reshape(-1, 4), float(wall_radius))
    out = _cast(rows, origins.reshape(-1, 2), angles.reshape(-1), float(max_range), float(wall_radius))
    return out.reshape(angles.shape)


@njit(cache=True, nogil=True)
def _cast(rows: np.ndarray, origins: np.ndarray, angles: np.ndarray, max_range: float, r: float) -> np.ndarray:
    """Every ray against every wall (rows of :func:`_wall_rows`)."""
    n = origins.shape[0]
    out = np.empty(n)
    for i in range(n):
        ox, oy = origins[i, 0], origins[i, 1]
        dx, dy = math.cos(angles[i]), math.sin(angles[i])
        best = max_range
        for k in range(rows.shape[0]):
            t = _ray_capsule(rows[k], ox, oy, dx, dy, r)
            if 0.0 <= t < best:
                best = t
                if t == 0.0:  # inside a wall already
                    break
        out[i] = best
    return out


@njit(cache=True, inline="always")
def _ray_segment(ox: float, oy: float, dx: float, dy: float, px: float, py: float, ex: float, ey: float) -> float:
    """``t`` where the ray ``o + t d`` crosses the segment ``p + s e`` (``s`` in [0, 1]), or -1."""
    denom = dx * ey - dy * ex
    if denom == 0.0:
        return -1.0
    wx, wy = px - ox, py - oy
    t = (wx * ey - wy * ex) / denom
    s = (wx * dy - wy * dx) / denom
    if t < 0.0 or s < 0.0 or s > 1.0:
        return -1.0
    return t


@njit(cache=True, inline="always")
def _ray_circle(ox: float, oy: float, dx: float, dy: float, cx: float, cy: float, r: float) -> float:
    """The first ``t >= 0`` where the ray ``o + t d`` (``d`` a unit vector) meets the circle, or -1."""
    fx, fy = ox - cx, oy - cy
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - r * r
    disc = b * b - c
    if disc < 0.0:
        return -1.0
    t = -b - math.sqrt(disc)
    return t if t >= 0.0 else -1.0


def wall_grid(
    segments: np.ndarray, width: int, height: int, r: float = WALL_RADIUS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The walls by grid cell, for :func:`ray_distance_grid`: ``(rows, starts, walls)``, each wall's
    precomputed row, and the indices of the walls whose capsule may touch cell ``(x, y)`` at
    ``walls[starts[x * H + y]:starts[x * H + y + 1]]``."""
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    buckets: list[list[int]] = [[] for _ in range(width * height)]
    for k, (ax, ay, bx, by) in enumerate(segments):
        x0 = max(int(math.floor(min(ax, bx) - r)), 0)
        x1 = min(int(math.floor(max(ax, bx) + r)), width - 1)
        y0 = max(int(math.floor(min(ay, by) - r)), 0)
        y1 = min(int(math.floor(max(ay, by) + r)), height - 1)
        for x in range(x0, x1 + 1):
            for y in range(y0, y1 + 1):
                if _capsule_touches_cell(ax, ay, bx, by, r, x, y):
                    buckets[x * height + y].append(k)
    starts = np.zeros(width * height + 1, dtype=np.int64)
    starts[1:] = np.cumsum([len(b) for b in buckets])
    walls = np.array([k for b in buckets for k in b], dtype=np.int64)
    return _wall_rows(segments, r), starts, walls


def _wall_rows(segments: np.ndarray, r: float) -> np.ndarray:
    """``(S, 9)`` per wall: ``a``, ``e = b - a``, ``1 / |e|^2`` (0 for a point), the normal scaled
    to ``r`` and ``b``: what a ray test needs, computed once."""
    a, b = segments[:, :2], segments[:, 2:]
    e = b - a
    length = np.hypot(e[:, 0], e[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = np.where(length > 0, 1.0 / (length * length), 0.0)
        normal = np.where(length[:, None] > 0, np.stack([-e[:, 1], e[:, 0]], axis=1) / length[:, None] * r, 0.0)
    return np.ascontiguousarray(np.column_stack([a, e, inverse, normal, b]))


def _capsule_touches_cell(ax: float, ay: float, bx: float, by: float, r: float, x: int, y: int) -> bool:
    """Whether the segment comes within ``r`` (plus a hair) of the unit cell at ``(x, y)``: sampled
    along the segment finely enough for a conservative answer."""
    length = math.hypot(bx - ax, by - ay)
    n = max(2, int(length / 0.05) + 2)
    t = np.linspace(0.0, 1.0, n)
    px, py = ax + t * (bx - ax), ay + t * (by - ay)
    gx = np.maximum(np.maximum(x - px, 0.0), px - (x + 1))
    gy = np.maximum(np.maximum(y - py, 0.0), py - (y + 1))
    return bool((np.hypot(gx, gy) <= r + 0.05).any())


@njit(cache=True, nogil=True)
def ray_distance_grid(
    rows: np.ndarray,
    starts: np.ndarray,
    walls: np.ndarray,
    width: int,
    height: int,
    ox: float,
    oy: float,
    dx: float,
    dy: float,
    max_range: float,
    r: float,
    marks: np.ndarray,
    stamp: int,
) -> float:
    """One ray of :func:`cast_rays`, testing only the walls of the grid cells the ray crosses (a DDA walk):
    the same distance, for a cost that grows with the ray's length, not the map's walls.

    A wall spans many cells; each is tested once per ray: ``marks`` (one int per wall row, kept by
    the caller) holds the ``stamp`` of the last ray that tested it, and ``stamp`` must differ from
    every earlier ray's (a counter). ``(dx, dy)`` is the ray's unit direction."""
    cx = min(max(int(math.floor(ox)), 0), width - 1)
    cy = min(max(int(math.floor(oy)), 0), height - 1)
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    inf = 1e300
    next_x = ((cx + (1 if dx > 0 else 0)) - ox) / dx if dx != 0.0 else inf
    next_y = ((cy + (1 if dy > 0 else 0)) - oy) / dy if dy != 0.0 else inf
    delta_x = abs(1.0 / dx) if dx != 0.0 else inf
    delta_y = abs(1.0 / dy) if dy != 0.0 else inf
    best = max_range
    while True:
        cell = cx * height + cy
        for m in range(starts[cell], starts[cell + 1]):
            k = walls[m]
            if marks[k] == stamp:  # its first hit along the whole ray is known already
                continue
            marks[k] = stamp
            t = _ray_capsule(rows[k], ox, oy, dx, dy, r)
            if 0.0 <= t < best:
                best = t
        leave = min(next_x, next_y)  # where the ray leaves this cell
        if best <= leave or leave > max_range:
            return best
        if next_x < next_y:
            cx += step_x
            next_x += delta_x
        else:
            cy += step_y
            next_y += delta_y
        if cx < 0 or cy < 0 or cx >= width or cy >= height:
            return best


@njit(cache=True, inline="always")
def _ray_capsule(row: np.ndarray, ox: float, oy: float, dx: float, dy: float, r: float) -> float:
    """The first ``t >= 0`` where the ray meets the capsule of a :func:`_wall_rows` row (0 from
    inside it), or -1."""
    ax, ay, ex, ey, inverse, nx, ny, bx, by = row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7], row[8]
    s = min(max(((ox - ax) * ex + (oy - ay) * ey) * inverse, 0.0), 1.0)
    px, py = ax + s * ex - ox, ay + s * ey - oy
    if px * px + py * py <= r * r:
        return 0.0
    best = -1.0
    if inverse > 0.0:
        for side in (1.0, -1.0):
            t = _ray_segment(ox, oy, dx, dy, ax + side * nx, ay + side * ny, ex, ey)
            if t >= 0.0 and (best < 0.0 or t < best):
                best = t
    # the round ends matter only where the ray passes within r of them
    for cx, cy in ((ax, ay), (bx, by)):
        t = _ray_circle(ox, oy, dx, dy, cx, cy, r)
        if t >= 0.0 and (best < 0.0 or t < best):
            best = t
    return best
