"""The bundled trackers' steps as compiled code calls them: predict, start over, measure.

A compiled step (:func:`~pursuit_physics.env.rules.play_step`, the compiled round) takes a game's
tracker as a record: a :class:`~.tracker.TrackerRecord` of a bundled tracker's own arrays
(:meth:`~.tracker.Tracker.compiled`) or :class:`~.tracker.NoTracker`. The three functions below
call the very kernels that the trackers' Python methods call, on those arrays, so both give the
same bytes. Each is compiled by the record's type: for :class:`~.tracker.NoTracker` it is
nothing at all, so a game without a tracker compiles no tracker code.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload

from .._jit import njit, prange
from .histogram import _predict, _update
from .tracker import HISTOGRAM, NO_TRACKER, ORACLE, NoTracker, TrackerRecord, read_bearings, usable_pairs

__all__ = ["track_measure", "track_predict", "track_reset"]


def track_predict(tracker: TrackerRecord | NoTracker, threaded: bool) -> None:
    """:meth:`Tracker.predict` of every game (``threaded``: numba's threads share out the games)."""
    if tracker.kind != NO_TRACKER:
        _predict_record(tracker, threaded)


def track_reset(tracker: TrackerRecord | NoTracker, games: np.ndarray) -> None:
    """:meth:`Tracker.reset` of ``games`` (after the first: the state is allocated)."""
    if tracker.kind != NO_TRACKER:
        _reset_record(tracker, games)


def track_measure(
    tracker: TrackerRecord | NoTracker,
    poses: np.ndarray,
    seen: np.ndarray,
    distance: np.ndarray,
    in_play: np.ndarray,
    games: np.ndarray,
    obs: np.ndarray,
    threaded: bool,
) -> None:
    """:meth:`Tracker.measure` of ``games`` from the step's view (``poses`` ``(K, R, 3)``, ``seen``
    and ``distance`` ``(K, R, R)``, ``in_play`` ``(K, R)``), its readings folded into the
    observations ``obs`` ``(K, R, 4)`` as the game folds them: ``z * n_values + reading``
    (``threaded``: numba's threads share out the games; each game's figures are its own, so any
    thread count gives the same bytes)."""
    if tracker.kind != NO_TRACKER:
        _measure_record(tracker, poses, seen, distance, in_play, games, obs, threaded)


@njit(cache=True, nogil=True, inline="always")
def _predict_record(tracker: TrackerRecord, threaded: bool) -> None:
    if tracker.kind != HISTOGRAM:
        return
    k, p, c = tracker.post.shape
    post, prior = tracker.post.reshape(k * p, c), tracker.prior.reshape(k * p, c)
    if threaded and k > 1:
        _predict_threaded(tracker, post, prior, p)
    else:
        _predict(post, tracker.neighbours, tracker.move, tracker.stay, tracker.leak, prior)


@njit(cache=True, nogil=True, parallel=True)
def _predict_threaded(tracker: TrackerRecord, post: np.ndarray, prior: np.ndarray, pairs: int) -> None:
    """The histogram's predict, games shared out over numba's threads (rows are independent)."""
    for g in prange(post.shape[0] // pairs):  # numba hands each thread a block of games
        low, high = g * pairs, (g + 1) * pairs
        _predict(post[low:high], tracker.neighbours, tracker.move, tracker.stay, tracker.leak, prior[low:high])


@njit(cache=True, nogil=True, inline="always")
def _reset_record(tracker: TrackerRecord, games: np.ndarray) -> None:
    if tracker.kind == HISTOGRAM:
        prior = tracker.prior
        for g in games:
            for p in range(prior.shape[1]):
                for c in range(prior.shape[2]):
                    prior[g, p, c] = tracker.uniform


@njit(cache=True, nogil=True, inline="always")
def _measure_record(
    tracker: TrackerRecord,
    poses: np.ndarray,
    seen: np.ndarray,
    distance: np.ndarray,
    in_play: np.ndarray,
    games: np.ndarray,
    obs: np.ndarray,
    threaded: bool,
) -> None:
    usable = usable_pairs(in_play, tracker.pairs)
    if threaded and len(games) > 1:
        _measure_threaded(tracker, poses, seen, distance, usable, games, obs)
    else:
        _measure_games(tracker, poses, seen, distance, usable, games, obs)


@njit(cache=True, nogil=True, parallel=True)
def _measure_threaded(
    tracker: TrackerRecord,
    poses: np.ndarray,
    seen: np.ndarray,
    distance: np.ndarray,
    usable: np.ndarray,
    games: np.ndarray,
    obs: np.ndarray,
) -> None:
    for j in prange(len(games)):  # numba hands each thread a block of games
        _measure_games(tracker, poses, seen, distance, usable, games[j : j + 1], obs)


@njit(cache=True, nogil=True)
def _measure_games(
    tracker: TrackerRecord,
    poses: np.ndarray,
    seen: np.ndarray,
    distance: np.ndarray,
    usable: np.ndarray,
    games: np.ndarray,
    obs: np.ndarray,
) -> None:
    pairs, estimates = tracker.pairs, tracker.estimates
    if tracker.kind == HISTOGRAM:
        _update(
            tracker.prior, tracker.post, poses, pairs, seen, usable, distance, tracker.resolution, tracker.cells,
            tracker.walls, tracker.sensor_range, tracker.fov, tracker.occlusion, tracker.sight_clearance,
            tracker.margin, tracker.confident_radius, estimates, tracker.confident, games,
        )  # fmt: skip
    elif tracker.kind == ORACLE:  # the opponents' true positions
        for k in games:
            for p in range(pairs.shape[0]):
                estimates[k, p, 0] = poses[k, pairs[p, 1], 0]
                estimates[k, p, 1] = poses[k, pairs[p, 1], 1]
    readings = np.zeros(obs.shape[:2], dtype=np.int64)
    read_bearings(poses, pairs, estimates, tracker.confident, usable, tracker.sectors, games, readings)
    for k in games:
        for i in range(obs.shape[1]):
            obs[k, i, 3] = obs[k, i, 3] * tracker.n_values + readings[k, i]


def _no_tracker(tracker: types.Type) -> bool:
    return isinstance(tracker, types.BaseNamedTuple) and tracker.instance_class is NoTracker


@overload(track_predict)
def _track_predict(tracker, threaded):  # noqa: ANN001, ANN202 (numba's typing)
    if _no_tracker(tracker):
        return lambda tracker, threaded: None
    return lambda tracker, threaded: _predict_record(tracker, threaded)


@overload(track_reset)
def _track_reset(tracker, games):  # noqa: ANN001, ANN202
    if _no_tracker(tracker):
        return lambda tracker, games: None
    return lambda tracker, games: _reset_record(tracker, games)


@overload(track_measure)
def _track_measure(tracker, poses, seen, distance, in_play, games, obs, threaded):  # noqa: ANN001, ANN202
    if _no_tracker(tracker):
        return lambda tracker, poses, seen, distance, in_play, games, obs, threaded: None
    return lambda tracker, poses, seen, distance, in_play, games, obs, threaded: _measure_record(
        tracker, poses, seen, distance, in_play, games, obs, threaded
    )
