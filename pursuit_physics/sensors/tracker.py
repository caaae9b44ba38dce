"""The Tracker protocol: a stateful sensor that keeps, per robot and opponent, a belief over where
the opponent is, and reads it out as a discrete value.

A tracker sits behind the same seam as a sensor (it is a :class:`~pursuit_physics.sensors.Sensor`):
every step the game hands it the step's :class:`~pursuit_physics.sensors.SensorView`. Unlike a
sensor it remembers: :meth:`Tracker.predict` moves the belief one step forward (the opponent may
have moved), :meth:`Tracker.measure` folds in what the step's view says (seen or not) and returns
the reading, and :meth:`Tracker.reset` starts the games given over. The game multiplies the
sensor's and the tracker's readings, ``z = sensor_z * tracker.n_values + tracker_z``, so the
Q-table's shape follows from both.

The bundled trackers read the belief out the same way (:func:`bearing_readings`): the bearing
sector, relative to the robot's heading, of the belief's point estimate (:data:`SECTORS` sectors,
sector 0 straight ahead, counter-clockwise), and a confidence bit.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import ClassVar

import numpy as np

from .base import Sensor, SensorView

__all__ = ["CONFIDENT_RADIUS", "SECTORS", "Tracker", "bearing_readings", "opponent_pairs"]

SECTORS = 4
"""Bearing sectors of the bundled trackers' readings: ahead, left, behind, right (a tracker class
sets its own with :attr:`Tracker.sectors`; the environments page compares 4 with 8)."""
CONFIDENT_RADIUS = 1.5
"""A belief is confident when the opponent is within this many cells of the estimate with
probability at least a half (the capture distance: close enough to act on)."""


def opponent_pairs(teams: np.ndarray) -> np.ndarray:
    """``(P, 2)`` every ``(observer, opponent)`` pair of robots, observer-major in agent order."""
    teams = np.asarray(teams)
    return np.array(
        [(i, j) for i in range(len(teams)) for j in range(len(teams)) if teams[i] != teams[j]], dtype=np.int64
    )


def bearing_readings(
    poses: np.ndarray,
    pairs: np.ndarray,
    estimates: np.ndarray,
    confident: np.ndarray,
    usable: np.ndarray,
    sectors: int = SECTORS,
) -> np.ndarray:
    """``(K, R)`` readings ``sector * 2 + confident`` of each robot's estimate of its opponent.

    Args:
        poses: ``(K, R, 3)`` the robots' poses.
        pairs: ``(P, 2)`` the ``(observer, opponent)`` pairs (see :func:`opponent_pairs`).
        estimates: ``(K, P, 2)`` each pair's estimated opponent position.
        confident: ``(K, P)`` each estimate is confident.
        usable: ``(K, P)`` the pair counts (its opponent is still in the game); of a robot's usable
            pairs the nearest estimate is read, and a robot with none reads sector 0, not confident.
        sectors: how many equal bearing sectors, sector 0 centred on the heading, counter-clockwise.
    """
    observers = pairs[:, 0]
    mine = poses[:, observers]  # (K, P, 3)
    dx = estimates[..., 0] - mine[..., 0]
    dy = estimates[..., 1] - mine[..., 1]
    bearing = np.arctan2(dy, dx) - mine[..., 2]
    width = 2 * math.pi / sectors
    sector = np.floor(np.mod(bearing + width / 2, 2 * math.pi) / width).astype(np.int64) % sectors
    reading = sector * 2 + (confident & usable)
    k, r = poses.shape[:2]
    out = np.zeros((k, r), dtype=np.int64)
    if len(pairs) == r:  # one opponent each (one against one): no choosing
        out[:, observers] = np.where(usable, reading, 0)
        return out
    # several opponents: the nearest usable estimate of each robot
    distance = np.where(usable, np.hypot(dx, dy), np.inf)
    best = np.full((k, r), np.inf)
    for p, i in enumerate(observers):
        better = distance[:, p] < best[:, i]
        best[:, i] = np.where(better, distance[:, p], best[:, i])
        out[:, i] = np.where(better, reading[:, p], out[:, i])
    return out


class Tracker(Sensor):
    """A sensor with memory: one belief per robot and opponent, per game.

    Subclass it, implement :meth:`reset`, :meth:`predict`, :meth:`measure` and :meth:`belief`, and
    register a factory with :func:`pursuit_physics.register_tracker`; ``tracker="NAME"`` then
    works in every env, ``train``, ``eval``, ``render``, ``exploit`` and ``sweep``. Each game
    builds its own instance (a tracker keeps per-game state, unlike a sensor). The game calls, in
    this order: :meth:`reset` for games that start an episode, then :meth:`measure`; every step,
    :meth:`predict` then :meth:`measure`. :meth:`measure` may be called again in the same step
    (after a capture) and must then give the same result: it updates the predicted belief, it does
    not compound.
    """

    sectors: ClassVar[int] = SECTORS
    """Bearing sectors of the reading (see :func:`bearing_readings`); a subclass that changes it sets
    ``n_values = 2 * sectors`` too."""
    n_values: ClassVar[int] = 2 * SECTORS

    @abstractmethod
    def reset(self, view: SensorView, games: np.ndarray) -> None:
        """Forget what is known in ``games`` (the first call gives every game: allocate state then)."""

    @abstractmethod
    def predict(self) -> None:
        """Move every belief one step forward: the opponent may have moved since the last measure."""

    @abstractmethod
    def measure(self, view: SensorView) -> np.ndarray:
        """Fold the step's view into the predicted belief; return ``(K, R)`` readings in ``[0, n_values)``."""

    @abstractmethod
    def belief(self) -> np.ndarray:
        """``(K, P, W, H)`` the belief of each pair of :attr:`pairs` over the map's cells: each sums to 1
        and is 0 on cells where no robot's centre can be. A plugin's belief is checked where it is
        used (the envs' infos, videos): one that is not finite, has a negative value, does not sum
        to 1 (within 1e-4) or puts mass on a wall cell is a one-line error naming the tracker."""

    def point_estimate(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(positions (K, P, 2), confident (K, P))``: each pair's estimated opponent position and
        confidence bit at the last measure, what the reading is read from (None: the tracker gives
        none; a lidar observation then leaves its tracker entries 0)."""
        return None

    def estimate(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(mean (K, P, 2), covariance (K, P, 2, 2))`` of a Gaussian tracker, or None."""
        return None

    pairs: np.ndarray = np.zeros((0, 2), dtype=np.int64)
    """``(P, 2)`` the ``(observer, opponent)`` pairs the beliefs are of (set by :meth:`reset`)."""
