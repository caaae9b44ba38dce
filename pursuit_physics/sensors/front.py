"""The paper's front sensors: a binary bit, and the distance in bins (the paper's first try)."""

from __future__ import annotations

import numpy as np

from ..constants import NOT_SENSED, RANGE_BINS, SENSED
from .base import Sensor, SensorView

__all__ = ["BinarySensor", "RangeSensor"]


class BinarySensor(Sensor):
    """The paper's sensor: ``0`` while an opponent is in the front field of view, ``1`` otherwise."""

    n_values = 2

    def measure(self, view: SensorView) -> np.ndarray:
        return np.where(view.sensed, SENSED, NOT_SENSED).astype(np.int64, copy=False)


class RangeSensor(Sensor):
    """The distance to the nearest opponent in view in ``RANGE_BINS`` equal bins of the sensor
    range, and ``RANGE_BINS`` when none is in view."""

    n_values = RANGE_BINS + 1
    range_bins = RANGE_BINS

    def measure(self, view: SensorView) -> np.ndarray:
        distance = np.where(view.sensed, view.nearest_seen(), 0.0)  # inf where nothing is sensed
        bins = (distance / view.field_of_view.sensor_range * RANGE_BINS).astype(np.int64)
        return np.where(view.sensed, np.minimum(bins, RANGE_BINS - 1), RANGE_BINS).astype(np.int64)
