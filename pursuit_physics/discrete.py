"""The discrete abstraction: continuous poses to the paper's cells, heading bins and sensor readings.

All functions are vectorized over any leading axes (K games, R robots).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .constants import (
    N_HEADINGS,
    NOT_SENSED,
    QUARTER_TURN,
    RANGE_BINS,
    SENSED,
    SENSOR_FOV,
    SENSOR_RANGE,
)

__all__ = ["SENSOR_MODELS", "Sensor", "cells", "heading_bins", "in_view", "observe"]

SENSOR_MODELS = ("binary", "range")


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


@dataclass(frozen=True)
class Sensor:
    """A front sensor model.

    Attributes:
        model: ``"binary"`` (the paper's: ``0`` sensed, ``1`` not sensed) or ``"range"``
            (the paper's first try: the distance in ``RANGE_BINS`` bins when sensed,
            ``RANGE_BINS`` when not sensed).
        occlusion: walls block sight (cast against the physics' wall shapes).
        sensor_range: how far the sensor sees, in cells.
        fov: field of view in radians, centred on the heading.
    """

    model: str = "binary"
    occlusion: bool = False
    sensor_range: float = SENSOR_RANGE
    fov: float = SENSOR_FOV

    def __post_init__(self) -> None:
        if self.model not in SENSOR_MODELS:
            raise ValueError(f"sensor must be one of {SENSOR_MODELS}, got {self.model!r}")
        if not self.sensor_range > 0:
            raise ValueError(f"sensor_range must be positive, got {self.sensor_range}")
        if not 0 < self.fov <= 2 * math.pi:
            raise ValueError(f"fov must be in (0, 2*pi], got {self.fov}")

    @property
    def n_values(self) -> int:
        """Number of distinct readings (the ``z`` dimension of the state)."""
        return 2 if self.model == "binary" else RANGE_BINS + 1

    @property
    def not_sensed(self) -> int:
        """The reading meaning "no opponent is sensed"."""
        return NOT_SENSED if self.model == "binary" else RANGE_BINS

    def sensed(
        self,
        poses: np.ndarray,
        line_of_sight: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None,
        opponents: np.ndarray | None = None,
        present: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(sensed, nearest)`` for ``(K, R, 3)`` poses, both ``(K, R)``: whether each robot's sensor
        sees an opponent, and the distance to the nearest one it sees (``inf`` when none).

        Args:
            poses: the robots' poses.
            line_of_sight: ``line_of_sight(games, observers, targets)`` answers the occlusion test
                for the pairs in view (see :meth:`pursuit_physics.world.World.line_of_sight`);
                required when ``occlusion`` is on.
            opponents: ``(R, R)`` bool, which robots each robot senses (default: every other one).
            present: ``(K, R)`` bool, the robots still in their game (default: all); an absent
                robot neither senses nor is sensed.
        """
        seen, distance = in_view(poses, self.sensor_range, self.fov)
        if opponents is not None:
            seen &= opponents
        if present is not None:
            seen &= present[:, :, None] & present[:, None, :]
        if self.occlusion:
            if line_of_sight is None:
                raise ValueError("an occluding sensor needs a line_of_sight test")
            games, observers, targets = np.nonzero(seen)
            if len(games):
                seen[games, observers, targets] = line_of_sight(games, observers, targets)
        nearest = np.where(seen, distance, np.inf).min(axis=2)
        return seen.any(axis=2), nearest

    @property
    def uses_distance(self) -> bool:
        """The readings depend on the nearest sensed distance (else only on whether one is sensed)."""
        return self.model != "binary"

    def readings(self, sensed: np.ndarray, nearest: np.ndarray | None) -> np.ndarray:
        """Sensor values ``z`` for the ``sensed`` flags and nearest sensed distances (both ``(K, R)``;
        ``nearest`` may be None when the model does not :attr:`uses_distance`)."""
        if not self.uses_distance:
            return np.where(sensed, SENSED, NOT_SENSED).astype(np.int64, copy=False)
        if nearest is None:
            raise ValueError(f"the {self.model!r} sensor needs the nearest sensed distances")
        distance = np.where(sensed, nearest, 0.0)  # nearest is inf where nothing is sensed
        bins = np.minimum((distance / self.sensor_range * RANGE_BINS).astype(np.int64), RANGE_BINS - 1)
        return np.where(sensed, bins, RANGE_BINS).astype(np.int64)


def observe(poses: np.ndarray, z: np.ndarray, width: int, height: int) -> np.ndarray:
    """Discrete observations ``(..., R, 4)`` of ``(x, y, heading, z)`` from poses and sensor values."""
    out = np.empty(np.shape(z) + (4,), dtype=np.int64)
    cells(poses[..., :2], width, height, out=out[..., :2])
    heading_bins(poses[..., 2], out=out[..., 2])
    out[..., 3] = z
    return out
