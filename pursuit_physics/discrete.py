"""The discrete abstraction: continuous poses to the paper's cells and heading bins, and the front
field of view (which robot sees which). Sensors turn the field of view into readings
(:mod:`pursuit_physics.sensors`).

All functions are vectorized over any leading axes (K games, R robots).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit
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
    xy = np.asarray(xy, dtype=np.float64)
    result = _cells(np.ascontiguousarray(xy.reshape(-1, 2)), int(width), int(height)).reshape(xy.shape)
    if out is None:
        return result
    out[...] = result
    return out


def heading_bins(theta: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Heading bin (0 = +x, 1 = +y, 2 = -x, 3 = -y) nearest to each angle in radians (written into
    ``out``, an int64 array of the same shape, when given)."""
    theta = np.asarray(theta, dtype=np.float64)
    result = _headings(np.ascontiguousarray(theta.reshape(-1))).reshape(theta.shape)
    if out is None:
        return result[()]  # a number for a scalar angle
    out[...] = result
    return out


@njit(cache=True, inline="always")
def _cell(v: float, n: int) -> int:
    """The rule of :func:`cells` for one coordinate: the floor, clipped into ``[0, n)``."""
    return min(max(int(math.floor(v)), 0), n - 1)


@njit(cache=True, inline="always")
def _heading(theta: float) -> int:
    """The rule of :func:`heading_bins` for one angle: the nearest quarter turn (half to even), mod 4."""
    return int(np.rint(theta / QUARTER_TURN)) % N_HEADINGS


@njit(cache=True, nogil=True)
def _cells(xy: np.ndarray, width: int, height: int) -> np.ndarray:
    out = np.empty(xy.shape, dtype=np.int64)
    for i in range(xy.shape[0]):
        out[i, 0] = _cell(xy[i, 0], width)
        out[i, 1] = _cell(xy[i, 1], height)
    return out


@njit(cache=True, nogil=True)
def _headings(theta: np.ndarray) -> np.ndarray:
    out = np.empty(theta.shape, dtype=np.int64)
    for i in range(theta.shape[0]):
        out[i] = _heading(theta[i])
    return out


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
    everyone = np.ones((len(flat), r, r), dtype=np.bool_)
    seen, distance, _, _ = sight(flat, everyone, sensor_range, fov, 0)
    return seen.reshape(*lead, r, r), distance.reshape(*lead, r, r)


def sight(
    poses: np.ndarray, facing: np.ndarray, sensor_range: float, fov: float, pursuers: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The field of view of ``(K, R, 3)`` poses in one pass: ``seen`` ``(K, R, R)`` (within range and
    angle, not itself, and where ``facing`` ``(K, R, R)`` allows: the pairs that may sense each
    other), the centres' ``distance`` ``(K, R, R)``, each robot's ``nearest`` ``(K, R)`` facing
    robot (inf if none), and each robot's distance to the nearest of the first ``pursuers`` robots,
    ``to_pursuer`` ``(K, R)`` (inf with none)."""
    return _sight(poses, facing, float(sensor_range), *view_angles(fov), pursuers)


def view_angles(fov: float) -> tuple[float, bool]:
    """What :func:`sight`'s kernel takes of a field of view ``fov`` (radians): the cosine of its half
    angle, and whether the half angle is a right angle (tested exactly, not through the cosine)."""
    half = fov / 2
    return float(np.cos(half)), math.isclose(half, math.pi / 2)


@njit(cache=True, nogil=True, inline="always")
def _sight(
    poses: np.ndarray,
    facing: np.ndarray,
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
                allowed = facing[k, i, j]
                seen[k, i, j] = ahead and d <= sensor_range and i != j and allowed
                if allowed and d < nearest[k, i]:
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
    """:func:`observe` of ``(n, 3)`` poses: the cell, the heading bin (the rules of :func:`cells` and
    :func:`heading_bins`) and the reading, robot by robot."""
    out = np.empty((poses.shape[0], 4), dtype=np.int64)
    for i in range(poses.shape[0]):
        out[i, 0] = _cell(poses[i, 0], width)
        out[i, 1] = _cell(poses[i, 1], height)
        out[i, 2] = _heading(poses[i, 2])
        out[i, 3] = z[i]
    return out
