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
from typing import ClassVar, NamedTuple

import numpy as np

from .._jit import njit
from .base import Sensor, SensorView

__all__ = [
    "CONFIDENT_RADIUS",
    "HISTOGRAM",
    "NO_TRACKER",
    "ORACLE",
    "SECTORS",
    "NoTracker",
    "Tracker",
    "TrackerRecord",
    "bearing_readings",
    "opponent_pairs",
    "tracker_record",
    "read_bearings",
    "usable_pairs",
]

SECTORS = 4
"""Bearing sectors of the bundled trackers' readings: ahead, left, behind, right (a tracker class
sets its own with :attr:`Tracker.sectors`; the environments page compares 4 with 8)."""
CONFIDENT_RADIUS = 1.5
"""A belief is confident when the opponent is within this many cells of the estimate with
probability at least a half (the capture distance: close enough to act on)."""


NO_TRACKER, HISTOGRAM, ORACLE = 0, 1, 2
"""The kinds of :class:`TrackerRecord`: the bundled trackers that compiled steps play."""


class TrackerRecord(NamedTuple):
    """A bundled tracker as compiled steps take it (:meth:`Tracker.compiled`): its state arrays,
    shared with the tracker (the compiled steps update them in place), and its settings. One type
    for every kind, so that one compiled round plays them all; the fields a kind does not use are
    the tracker's own, unread."""

    kind: int
    """:data:`HISTOGRAM` or :data:`ORACLE`"""
    n_values: int
    sectors: int
    pairs: np.ndarray
    """``(P, 2)`` the ``(observer, opponent)`` pairs"""
    estimates: np.ndarray
    """``(K, P, 2)`` each pair's point estimate, read out by :func:`read_bearings`"""
    confident: np.ndarray
    """``(K, P)`` each estimate's confidence bit"""
    prior: np.ndarray
    """``(K, P, C)`` the histogram's predicted belief"""
    post: np.ndarray
    """``(K, P, C)`` the histogram's belief after the step's measure"""
    neighbours: np.ndarray
    """``(C, N)`` the cells each cell reaches in a step, padded with -1 (:class:`~.cells.CellMoves`)"""
    move: np.ndarray
    stay: np.ndarray
    cells: np.ndarray
    walls: np.ndarray
    leak: float
    uniform: float
    """a belief's share of each cell when it starts over"""
    resolution: float
    sensor_range: float
    fov: float
    occlusion: bool
    sight_clearance: float
    margin: float
    confident_radius: float


def tracker_record(
    kind: int,
    n_values: int,
    sectors: int,
    pairs: np.ndarray,
    estimates: np.ndarray,
    confident: np.ndarray,
    prior: np.ndarray | None = None,
    post: np.ndarray | None = None,
    neighbours: np.ndarray | None = None,
    move: np.ndarray | None = None,
    stay: np.ndarray | None = None,
    cells: np.ndarray | None = None,
    walls: np.ndarray | None = None,
    leak: float = 0.0,
    uniform: float = 0.0,
    resolution: float = 0.0,
    sensor_range: float = 0.0,
    fov: float = 0.0,
    occlusion: bool = False,
    sight_clearance: float = 0.0,
    margin: float = 0.0,
    confident_radius: float = 0.0,
) -> TrackerRecord:
    """A :class:`TrackerRecord` whose fields have one type whatever the kind (one compiled round):
    the state arrays are the tracker's own (C-ordered and writable: updated in place), the others
    copied where they are not of that form, the missing ones empty."""

    def state(array: np.ndarray, dtype: type) -> np.ndarray:
        if array.dtype != dtype or not (array.flags.c_contiguous and array.flags.writeable):
            raise TypeError(f"a tracker's state must be a writable C-ordered {np.dtype(dtype)} array")
        return array

    def setting(array: np.ndarray | None, dtype: type, ndim: int) -> np.ndarray:
        if array is None:
            return np.zeros((0,) * ndim, dtype=dtype)
        return np.require(array, dtype=dtype, requirements=("C", "W"))

    return TrackerRecord(
        int(kind), int(n_values), int(sectors), setting(pairs, np.int64, 2), state(estimates, np.float64),
        state(confident, np.bool_), state(prior, np.float64) if prior is not None else np.zeros((0, 0, 0)),
        state(post, np.float64) if post is not None else np.zeros((0, 0, 0)), setting(neighbours, np.int64, 2),
        setting(move, np.float64, 1), setting(stay, np.float64, 1), setting(cells, np.int64, 2),
        setting(walls, np.float64, 2), float(leak), float(uniform), float(resolution), float(sensor_range),
        float(fov), bool(occlusion), float(sight_clearance), float(margin), float(confident_radius),
    )  # fmt: skip


class NoTracker(NamedTuple):
    """The tracker record of a game without one (a type of its own: compiled without tracker code)."""

    kind: int = NO_TRACKER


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
    k, r = np.shape(poses)[:2]
    out = np.zeros((k, r), dtype=np.int64)
    read_bearings(
        np.ascontiguousarray(poses, dtype=np.float64),
        np.ascontiguousarray(pairs, dtype=np.int64),
        np.ascontiguousarray(estimates, dtype=np.float64),
        np.ascontiguousarray(confident, dtype=np.bool_),
        np.ascontiguousarray(usable, dtype=np.bool_),
        int(sectors),
        np.arange(k, dtype=np.int64),
        out,
    )
    return out


@njit(cache=True, nogil=True)
def read_bearings(
    poses: np.ndarray,
    pairs: np.ndarray,
    estimates: np.ndarray,
    confident: np.ndarray,
    usable: np.ndarray,
    sectors: int,
    games: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`bearing_readings` of ``games`` into ``out`` ``(K, R)`` (its other rows untouched):
    the kernel that the trackers' Python steps and the compiled round both call."""
    n_robots = poses.shape[1]
    n_pairs = pairs.shape[0]
    width = 2 * math.pi / sectors
    whole = 2 * math.pi
    single = n_pairs == n_robots  # one opponent each (one against one): no choosing
    best = np.empty(n_robots)
    for k in games:
        for i in range(n_robots):
            out[k, i] = 0
            best[i] = np.inf
        for p in range(n_pairs):
            i = pairs[p, 0]
            dx = estimates[k, p, 0] - poses[k, i, 0]
            dy = estimates[k, p, 1] - poses[k, i, 1]
            bearing = math.atan2(dy, dx) - poses[k, i, 2]
            sector = np.int64(math.floor(((bearing + width / 2) % whole) / width)) % sectors
            reading = sector * 2 + np.int64(confident[k, p] and usable[k, p])
            if single:
                out[k, i] = reading if usable[k, p] else 0
            else:  # several opponents: the nearest usable estimate of each robot
                distance = math.hypot(dx, dy) if usable[k, p] else np.inf
                if distance < best[i]:
                    best[i] = distance
                    out[k, i] = reading


@njit(cache=True, nogil=True)
def usable_pairs(in_play: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """``(K, P)`` each pair counts: its observer and its opponent both in the game."""
    out = np.empty((in_play.shape[0], pairs.shape[0]), dtype=np.bool_)
    for k in range(in_play.shape[0]):
        for p in range(pairs.shape[0]):
            out[k, p] = in_play[k, pairs[p, 0]] and in_play[k, pairs[p, 1]]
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

    compiled_kind: ClassVar[int] = NO_TRACKER
    """A bundled tracker that compiled steps play (:meth:`compiled`): its :class:`TrackerRecord`
    kind (a plugin's class keeps :data:`NO_TRACKER`: its Python methods are called)."""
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

    def compiled(self) -> TrackerRecord:
        """This tracker's state and settings as compiled steps take them (after its first
        :meth:`reset`), for a class whose :attr:`compiled_kind` is a kind."""
        raise NotImplementedError(f"{type(self).__name__} has no compiled steps")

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
