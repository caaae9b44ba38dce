"""The discrete abstraction: continuous poses to the paper's cells and heading bins, and the front
field of view (which robot sees which). Sensors turn the field of view into readings
(:mod:`pursuit_physics.sensors`).

All functions are vectorized over any leading axes (K games, R robots).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from .constants import (
    N_HEADINGS,
    QUARTER_TURN,
    SENSOR_FOV,
    SENSOR_RANGE,
)

__all__ = ["cells", "heading_bins", "in_view", "observe", "sight"]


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
    lead, r = poses.shape[:-2], poses.shape[-2]
    flat = np.ascontiguousarray(poses.reshape(-1, r, 3))
    seen, distance, _, _ = sight(flat, None, sensor_range, fov, 0)
    return seen.reshape(*lead, r, r), distance.reshape(*lead, r, r)


_NO_MASK = np.ones((1, 1, 1), dtype=np.bool_)


def sight(
    poses: np.ndarray, facing: np.ndarray | None, sensor_range: float, fov: float, pursuers: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The field of view of ``(K, R, 3)`` poses in one pass: ``seen`` ``(K, R, R)`` (within range and
    angle, not itself, and where ``facing`` ``(K, R, R)`` allows: the pairs that may sense each
    other; None: all), the centres' ``distance`` ``(K, R, R)``, each robot's ``nearest`` ``(K, R)``
    facing robot (inf if none), and each robot's distance to the nearest of the first
    ``pursuers`` robots, ``to_pursuer`` ``(K, R)`` (inf with none)."""
    half = fov / 2
    right_angle = math.isclose(half, math.pi / 2)
    mask = _NO_MASK if facing is None else facing
    return _sight(poses, mask, facing is not None, float(sensor_range), float(np.cos(half)), right_angle, pursuers)


@njit(cache=True, nogil=True)
def _sight(
    poses: np.ndarray,
    facing: np.ndarray,
    masked: bool,
    sensor_range: float,
    cos_half: float,
    right_angle: bool,
    pursuers: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n, r = poses.shape[0], poses.shape[1]
    seen = np.zeros((n, r, r), dtype=np.bool_)
    distance = np.empty((n, r, r))
    nearest = np.full((n, r), np.inf)
    to_pursuer = np.full((n, r), np.inf)
    for k in range(n):
        for i in range(r):
            x, y, theta = poses[k, i, 0], poses[k, i, 1], poses[k, i, 2]
            c, s = math.cos(theta), math.sin(theta)
            for j in range(r):
                dx = poses[k, j, 0] - x  # from robot i to robot j
                dy = poses[k, j, 1] - y
                d = math.hypot(dx, dy)
                distance[k, i, j] = d
                # inside the field of view: the angle to the other robot is within fov/2 of the heading
                along = dx * c
                along += dy * s
                ahead = along >= 0.0 if right_angle else along >= cos_half * d
                allowed = facing[k, i, j] if masked else True
                seen[k, i, j] = ahead and d <= sensor_range and i != j and allowed
                if masked and allowed and d < nearest[k, i]:
                    nearest[k, i] = d
                if i < pursuers and d < to_pursuer[k, j]:
                    to_pursuer[k, j] = d
    return seen, distance, nearest, to_pursuer


def observe(poses: np.ndarray, z: np.ndarray, width: int, height: int) -> np.ndarray:
    """Discrete observations ``(..., R, 4)`` of ``(x, y, heading, z)`` from poses and sensor values."""
    z = np.asarray(z)
    flat = np.ascontiguousarray(np.asarray(poses, dtype=np.float64).reshape(-1, 3))
    out = _observe(flat, np.ascontiguousarray(z.reshape(-1), dtype=np.int64), int(width), int(height))
    return out.reshape(*z.shape, 4)


@njit(cache=True, nogil=True)
def _observe(poses: np.ndarray, z: np.ndarray, width: int, height: int) -> np.ndarray:
    """:func:`observe` of ``(n, 3)`` poses: the cell (the floor, clipped into the grid), the nearest
    heading bin and the reading, robot by robot (as :func:`cells` and :func:`heading_bins`)."""
    out = np.empty((poses.shape[0], 4), dtype=np.int64)
    for i in range(poses.shape[0]):
        out[i, 0] = min(max(int(math.floor(poses[i, 0])), 0), width - 1)
        out[i, 1] = min(max(int(math.floor(poses[i, 1])), 0), height - 1)
        out[i, 2] = int(np.rint(poses[i, 2] / QUARTER_TURN)) % N_HEADINGS
        out[i, 3] = z[i]
    return out
