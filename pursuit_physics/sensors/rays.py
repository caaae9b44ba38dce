"""Rays cast against the map's walls as the physics sees them: segments with a radius (capsules).

One compiled loop over rays and segments, no physics query per ray: the building block of
range-finding sensors (a bumper, a lidar).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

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
    segments = np.ascontiguousarray(np.asarray(walls, dtype=np.float64).reshape(-1, 4))
    out = _cast(segments, origins.reshape(-1, 2), angles.reshape(-1), float(max_range), float(wall_radius))
    return out.reshape(angles.shape)


@njit(cache=True, nogil=True)
def _cast(segments: np.ndarray, origins: np.ndarray, angles: np.ndarray, max_range: float, r: float) -> np.ndarray:
    n = origins.shape[0]
    out = np.empty(n)
    for i in range(n):
        ox, oy = origins[i, 0], origins[i, 1]
        dx, dy = math.cos(angles[i]), math.sin(angles[i])
        best = max_range
        for k in range(segments.shape[0]):
            ax, ay, bx, by = segments[k, 0], segments[k, 1], segments[k, 2], segments[k, 3]
            ex, ey = bx - ax, by - ay
            length = math.sqrt(ex * ex + ey * ey)
            # inside the capsule already: the surface is here
            if length > 0.0:
                s = ((ox - ax) * ex + (oy - ay) * ey) / (length * length)
                s = min(max(s, 0.0), 1.0)
            else:
                s = 0.0
            px, py = ax + s * ex - ox, ay + s * ey - oy
            if px * px + py * py <= r * r:
                best = 0.0
                break
            # the two flat sides, the segment moved by r along either normal
            if length > 0.0:
                nx, ny = -ey / length * r, ex / length * r
                for side in (1.0, -1.0):
                    t = _ray_segment(ox, oy, dx, dy, ax + side * nx, ay + side * ny, ex, ey)
                    if 0.0 <= t < best:
                        best = t
            # the two round ends
            for cx, cy in ((ax, ay), (bx, by)):
                t = _ray_circle(ox, oy, dx, dy, cx, cy, r)
                if 0.0 <= t < best:
                    best = t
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
