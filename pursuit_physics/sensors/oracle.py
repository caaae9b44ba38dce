"""The oracle: a tracker that knows where every opponent is, an upper bound for the others."""

from __future__ import annotations

import numpy as np

from ..discrete import cells
from .base import SensorView
from .tracker import ORACLE, Tracker, TrackerRecord, bearing_readings, opponent_pairs, tracker_record, usable_pairs

__all__ = ["OracleTracker"]


class OracleTracker(Tracker):
    """Reads each opponent's true bearing sector, always confident; its belief is the opponent's cell.

    The same readings as the other trackers, so the same Q-table, with perfect information: what a
    tracker could at best give a learner.
    """

    compiled_kind = ORACLE

    def __init__(self) -> None:
        self._positions = np.zeros((0, 0, 2))
        self._confident = np.ones((0, 0), dtype=bool)
        self._record = tracker_record(ORACLE, self.n_values, self.sectors, self.pairs, self._positions, self._confident)

    def reset(self, view: SensorView, games: np.ndarray) -> None:
        self.pairs = opponent_pairs(view.teams)
        self._size = (view.map.width, view.map.height)
        shape = (view.poses.shape[0], len(self.pairs))
        if self._positions.shape[:2] != shape:  # written in place from now on (compiled steps share it)
            self._positions = np.zeros((*shape, 2))
            self._confident = np.ones(shape, dtype=bool)
            self._record = tracker_record(
                ORACLE, self.n_values, self.sectors, self.pairs, self._positions, self._confident
            )

    def predict(self) -> None:
        return None

    def measure(self, view: SensorView) -> np.ndarray:
        usable = usable_pairs(view.in_play, self.pairs)
        self._positions[...] = view.poses[:, self.pairs[:, 1], :2]
        return bearing_readings(view.poses, self.pairs, self._positions, self._confident, usable, self.sectors)

    def compiled(self) -> TrackerRecord:
        return self._record

    def point_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        return self._positions, self._confident

    def belief(self) -> np.ndarray:
        k, p = self._positions.shape[:2]
        out = np.zeros((k, p, *self._size))
        at = cells(self._positions, *self._size)
        out[np.arange(k)[:, None], np.arange(p)[None, :], at[..., 0], at[..., 1]] = 1.0
        return out
