"""The oracle: a tracker that knows where every opponent is, an upper bound for the others."""

from __future__ import annotations

import numpy as np

from ..discrete import cells
from .base import SensorView
from .tracker import Tracker, bearing_readings, opponent_pairs

__all__ = ["OracleTracker"]


class OracleTracker(Tracker):
    """Reads each opponent's true bearing sector, always confident; its belief is the opponent's cell.

    The same readings as the other trackers, so the same Q-table, with perfect information: what a
    tracker could at best give a learner.
    """

    def __init__(self) -> None:
        self._positions = np.zeros((0, 0, 2))

    def reset(self, view: SensorView, games: np.ndarray) -> None:
        self.pairs = opponent_pairs(view.teams)
        self._size = (view.map.width, view.map.height)

    def predict(self) -> None:
        return None

    def measure(self, view: SensorView) -> np.ndarray:
        observers, targets = self.pairs[:, 0], self.pairs[:, 1]
        usable = view.in_play[:, observers] & view.in_play[:, targets]
        self._positions = view.poses[:, targets, :2].copy()
        confident = np.ones(usable.shape, dtype=bool)
        return bearing_readings(view.poses, self.pairs, self._positions, confident, usable, self.sectors)

    def point_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        return self._positions, np.ones(self._positions.shape[:2], dtype=bool)

    def belief(self) -> np.ndarray:
        k, p = self._positions.shape[:2]
        out = np.zeros((k, p, *self._size))
        at = cells(self._positions, *self._size)
        out[np.arange(k)[:, None], np.arange(p)[None, :], at[..., 0], at[..., 1]] = 1.0
        return out
