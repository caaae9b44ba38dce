"""The paper's front sensors: a binary bit, and the distance in bins (the paper's first try).

Their readings are compiled rules (:func:`front_reading`), which the game's compiled observation
also runs for these two sensors, in the same kernel as the field of view; :meth:`measure` runs the
same rule over a :class:`SensorView`, as the game runs any other sensor.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .._jit import njit
from ..constants import NOT_SENSED, RANGE_BINS, SENSED
from .base import Sensor, SensorView

__all__ = ["BINARY_RULE", "RANGE_RULE", "BinarySensor", "FrontSensor", "RangeSensor", "front_reading", "front_readings"]

BINARY_RULE = 0
"""The binary sensor's rule: ``SENSED`` (0) while an opponent is in view, ``NOT_SENSED`` (1) otherwise."""
RANGE_RULE = 1
"""The range sensor's rule: the nearest opponent in view's distance in ``RANGE_BINS`` bins, ``RANGE_BINS`` if none."""


@njit(cache=True, nogil=True, inline="always")
def front_reading(
    rule: int, seen: np.ndarray, distance: np.ndarray, k: int, i: int, sensed: bool, sensor_range: float
) -> int:
    """Robot ``i``'s reading in game ``k`` by ``rule``, from the field of view's ``(K, R, R)``
    ``seen`` and ``distance``."""
    if rule == BINARY_RULE:
        return SENSED if sensed else NOT_SENSED
    if not sensed:
        return RANGE_BINS
    nearest = np.inf
    for j in range(seen.shape[2]):
        if seen[k, i, j] and distance[k, i, j] < nearest:
            nearest = distance[k, i, j]
    return min(int(nearest / sensor_range * RANGE_BINS), RANGE_BINS - 1)


@njit(cache=True, nogil=True)
def front_readings(
    rule: int, seen: np.ndarray, distance: np.ndarray, sensed: np.ndarray, sensor_range: float
) -> np.ndarray:
    """``(K, R)`` readings by ``rule`` (see :func:`front_reading`)."""
    games, robots = sensed.shape
    out = np.empty((games, robots), dtype=np.int64)
    for k in range(games):
        for i in range(robots):
            out[k, i] = front_reading(rule, seen, distance, k, i, sensed[k, i], sensor_range)
    return out


class FrontSensor(Sensor):
    """A sensor whose readings are one of the compiled front rules."""

    rule: ClassVar[int] = BINARY_RULE
    """the compiled rule of its readings"""

    def measure(self, view: SensorView) -> np.ndarray:
        return front_readings(self.rule, view.seen, view.distance, view.sensed, view.field_of_view.sensor_range)


class BinarySensor(FrontSensor):
    """The paper's sensor: ``0`` while an opponent is in the front field of view, ``1`` otherwise."""

    n_values = 2
    rule: ClassVar[int] = BINARY_RULE


class RangeSensor(FrontSensor):
    """The distance to the nearest opponent in view in ``RANGE_BINS`` equal bins of the sensor
    range, and ``RANGE_BINS`` when none is in view."""

    n_values = RANGE_BINS + 1
    range_bins = RANGE_BINS
    rule: ClassVar[int] = RANGE_RULE
