"""The discrete abstraction: continuous poses to the paper's cells and heading bins, and the front
field of view (which robot sees which). Sensors turn the field of view into readings
(:mod:`pursuit_physics.sensors`).

All functions are vectorized over any leading axes (K games, R robots).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .constants import (
    N_HEADINGS,
    QUARTER_TURN,
    SENSOR_FOV,
    SENSOR_RANGE,
)

__all__ = ["cells", "heading_bins", "in_view", "observe"]


def cells(xy: np.ndarray, width: int, height: int, out: np.ndarray | None = None) -> np.ndarray:
    """Grid cell ``(i, j)`` of each position: the floor, clipped into the grid (written into
    ``out``, an int64 array of the same shape, when given)."""
    if out is None:
        out = np.floor(np.asarray(xy, dtype=np.float64)).astype(np.int64)
    else:
        out[...] = np.floor(xy)
    np.maximum(out, 0, out=out)
    np.minimum(out, _last_cell(width, height), out=out)
    return out


@lru_cache(maxsize=64)
def _last_cell(width: int, height: int) -> np.ndarray:
    return np.array([width - 1, height - 1])


def heading_bins(theta: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Heading bin (0 = +x, 1 = +y, 2 = -x, 3 = -y) nearest to each angle in radians (written into
    ``out``, an int64 array of the same shape, when given)."""
    nearest = np.rint(np.asarray(theta, dtype=np.float64) / QUARTER_TURN)
    if out is None:
        return nearest.astype(np.int64) % N_HEADINGS  # also for a scalar angle
    out[...] = nearest
    return np.remainder(out, N_HEADINGS, out=out)


@lru_cache(maxsize=64)
def _off_diagonal(n: int) -> np.ndarray:
    return ~np.eye(n, dtype=bool)


def in_view(
    poses: np.ndarray, sensor_range: float = SENSOR_RANGE, fov: float = SENSOR_FOV
) -> tuple[np.ndarray, np.ndarray]:
    """Whether each robot sees each other robot's centre, ignoring walls, and their distances.

    Args:
        poses: ``(..., R, 3)`` poses of the R robots of each game.

    Returns:
        ``(seen, distance)``, both ``(..., R, R)``: ``seen[..., i, j]`` robot ``i`` sees robot ``j``
        (never itself), ``distance[..., i, j]`` between their centres.
    """
    poses = np.asarray(poses, dtype=np.float64)
    x, y, theta = poses[..., 0], poses[..., 1], poses[..., 2]
    dx = x[..., None, :] - x[..., :, None]  # [..., i, j]: from robot i to robot j
    dy = y[..., None, :] - y[..., :, None]
    distance = np.hypot(dx, dy)
    # Inside the field of view: the angle to the other robot is within fov/2 of the heading.
    along = dx * np.cos(theta)[..., None]
    along += dy * np.sin(theta)[..., None]
    half = fov / 2
    if math.isclose(half, math.pi / 2):
        seen = along >= 0.0
    else:
        seen = along >= np.cos(half) * distance
    seen &= distance <= sensor_range
    seen &= _off_diagonal(poses.shape[-2])
    return seen, distance


def observe(poses: np.ndarray, z: np.ndarray, width: int, height: int) -> np.ndarray:
    """Discrete observations ``(..., R, 4)`` of ``(x, y, heading, z)`` from poses and sensor values."""
    out = np.empty(np.shape(z) + (4,), dtype=np.int64)
    cells(poses[..., :2], width, height, out=out[..., :2])
    heading_bins(poses[..., 2], out=out[..., 2])
    out[..., 3] = z
    return out
