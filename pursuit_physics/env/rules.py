"""The game's rules as compiled kernels: what each robot senses with a bundled front sensor, who is
caught, the rewards, and which episodes end; and one step of every game in one call.

These kernels are the rules. :class:`~pursuit_physics.env.core.Game` calls them one at a time from
Python, its compiled step calls :func:`play_step`, and the trainer's compiled round
(:mod:`pursuit_physics.learning.compiled_round`) calls them for many steps; ``NUMBA_DISABLE_JIT=1``
runs the same code.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import njit
from ..constants import EVADER
from ..discrete import _cell, _heading, _sight
from ..sensors.compiled import track_measure, track_predict
from ..sensors.front import front_reading
from ..sensors.tracker import NoTracker, TrackerRecord
from ..world import NativePhysics, step_spaces
from .config import Rewards

__all__ = ["RulesRecord", "front_observation", "judge_games", "play_step", "reward_vectors", "score"]


def reward_vectors(rewards: Rewards, teams: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per robot: step reward, sensor bonus, capture reward, and whether it is an evader."""
    step, bonus, capture = (
        np.array(getattr(rewards, name), dtype=np.float64)[teams] for name in ("step", "sensed", "capture")
    )
    return step, bonus, capture, teams == EVADER


def score(
    vectors: tuple[np.ndarray, ...], sensed: np.ndarray, captured: np.ndarray, in_play: np.ndarray | None
) -> np.ndarray:
    step, bonus, capture, evader = vectors
    everyone = np.ones(sensed.shape, dtype=np.bool_) if in_play is None else np.asarray(in_play, dtype=np.bool_)
    return _score_games(step, bonus, capture, evader, sensed, captured, everyone)


@njit(cache=True, nogil=True, inline="always")
def _score_games(
    step: np.ndarray,
    bonus: np.ndarray,
    capture: np.ndarray,
    evader: np.ndarray,
    sensed: np.ndarray,
    captured: np.ndarray,
    in_play: np.ndarray,
) -> np.ndarray:
    """The rules of :func:`score`, game by game."""
    games, robots = sensed.shape
    out = np.empty((games, robots))
    for g in range(games):
        caught = 0
        for i in range(robots):
            if captured[g, i] and evader[i]:
                caught += 1
        for i in range(robots):
            value = step[i] + (bonus[i] if sensed[g, i] else 0.0)
            if captured[g, i] and evader[i]:
                value = capture[i]
            elif caught > 0 and not evader[i]:
                value = capture[i] * caught  # every pursuer: the capture reward per evader caught
            if not in_play[g, i]:
                value = 0.0
            out[g, i] = value
    return out


@njit(cache=True, nogil=True)
def judge_games(
    to_pursuer: np.ndarray,
    capture_distance: float,
    before: np.ndarray,
    active: np.ndarray,
    sensed: np.ndarray,
    step: np.ndarray,
    bonus: np.ndarray,
    capture: np.ndarray,
    evader: np.ndarray,
    steps: np.ndarray,
    max_steps: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """The rules of one step of :meth:`Game.step` after the observation, in one pass: the evaders
    caught, the rewards (:meth:`Game.score`), who is still in play, the games whose last evader
    was caught or that reached ``max_steps``, whose agents terminated, and whether anyone was caught."""
    games, robots = before.shape
    caught = np.zeros((games, robots), dtype=np.bool_)
    in_play = np.empty((games, robots), dtype=np.bool_)
    captured = np.zeros(games, dtype=np.bool_)
    truncated = np.zeros(games, dtype=np.bool_)
    terminated = np.zeros((games, robots), dtype=np.bool_)
    anyone = False
    for g in range(games):
        # An evader is caught when its nearest pursuer is within the capture distance.
        for i in range(robots):
            caught[g, i] = evader[i] and before[g, i] and active[g] and to_pursuer[g, i] <= capture_distance
            in_play[g, i] = before[g, i] and not caught[g, i]
        had_evader = False
        has_evader = False
        for i in range(robots):
            if evader[i]:
                had_evader = had_evader or before[g, i]
                has_evader = has_evader or in_play[g, i]
        captured[g] = had_evader and not has_evader
        truncated[g] = not captured[g] and steps[g] >= max_steps
        for i in range(robots):
            terminated[g, i] = caught[g, i] or (captured[g] and before[g, i] and not evader[i])
            anyone = anyone or caught[g, i]
    rewards = _score_games(step, bonus, capture, evader, sensed, caught, before)
    return rewards, caught, in_play, captured, truncated, terminated, anyone


@njit(cache=True, nogil=True)
def front_observation(
    poses: np.ndarray,
    facing: np.ndarray,
    sensor_range: float,
    cos_half: float,
    right_angle: bool,
    pursuers: int,
    rule: int,
    width: int,
    height: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The observation of a game whose sensor is a bundled front sensor (``rule``, see
    :mod:`~pursuit_physics.sensors.front`) and whose walls do not block sight, in one pass: the
    field of view of :func:`~pursuit_physics.discrete.sight`, what each robot senses, and the
    observations ``(K, R, 4)`` of :func:`~pursuit_physics.discrete.observe` with the sensor's readings."""
    seen, distance, nearest, to_pursuer = _sight(poses, facing, sensor_range, cos_half, right_angle, pursuers)
    games, robots = poses.shape[0], poses.shape[1]
    sensed = np.zeros((games, robots), dtype=np.bool_)
    obs = np.empty((games, robots, 4), dtype=np.int64)
    for k in range(games):
        for i in range(robots):
            sees = False
            for j in range(robots):
                if seen[k, i, j]:
                    sees = True
                    break
            sensed[k, i] = sees
            obs[k, i, 0] = _cell(poses[k, i, 0], width)
            obs[k, i, 1] = _cell(poses[k, i, 1], height)
            obs[k, i, 2] = _heading(poses[k, i, 2])
            obs[k, i, 3] = front_reading(rule, seen, distance, k, i, sees, sensor_range)
    return seen, distance, nearest, to_pursuer, sensed, obs


class RulesRecord(NamedTuple):
    """A game's rules as a compiled round applies them (:meth:`Game.rules_record`): the arguments of
    :func:`front_observation` and :func:`judge_games` that do not change from step to step."""

    facing: np.ndarray
    sensor_range: float
    cos_half: float
    right_angle: bool
    pursuers: int
    front_rule: int
    width: int
    height: int
    capture_distance: float
    step: np.ndarray
    bonus: np.ndarray
    capture: np.ndarray
    evader: np.ndarray
    max_steps: int


@njit(cache=True, nogil=True, inline="always")
def play_step(
    physics: NativePhysics,
    rules: RulesRecord,
    tracker: TrackerRecord | NoTracker,
    actions: np.ndarray,
    active: np.ndarray,
    before: np.ndarray,
    local: np.ndarray,
    steps: np.ndarray,
    threaded: bool,
) -> tuple:
    """One step of every game with a bundled front sensor in one call (:meth:`Game.step`): the
    physics of the spaces with an ``active`` game (``actions`` ``(K * R,)``), the tracker's
    predict (:meth:`Game.tracker_record`), the observation with the tracker's readings, and the
    rules; ``local`` ``(K * R, 3)`` receives the poses and ``steps`` counts the step."""
    n_games, n_robots = before.shape
    n_spaces = physics.spaces.pointers.shape[0]
    moving = np.zeros(n_spaces, dtype=np.bool_)
    for s in range(n_spaces):
        for g in range(physics.spaces.bounds[s] // n_robots, physics.spaces.bounds[s + 1] // n_robots):
            moving[s] = moving[s] or active[g]
    step_spaces(
        physics.functions, physics.spaces, physics.table, actions, physics.substeps, physics.dt, physics.flat,
        physics.robot_offsets, local, moving, threaded,
    )  # fmt: skip
    for s in range(n_spaces):
        if moving[s]:
            for g in range(physics.spaces.bounds[s] // n_robots, physics.spaces.bounds[s + 1] // n_robots):
                steps[g] += 1
    track_predict(tracker, threaded)
    poses = local.reshape(n_games, n_robots, 3)
    seen, pair_distance, distance, to_pursuer, sensed, obs = front_observation(
        poses, rules.facing, rules.sensor_range, rules.cos_half, rules.right_angle, rules.pursuers,
        rules.front_rule, rules.width, rules.height,
    )  # fmt: skip
    track_measure(tracker, poses, seen, pair_distance, before, np.arange(n_games), obs, threaded)
    rewards, caught, in_play, captured, truncated, terminated, anyone = judge_games(
        to_pursuer, rules.capture_distance, before, active, sensed, rules.step, rules.bonus, rules.capture,
        rules.evader, steps, rules.max_steps,
    )  # fmt: skip
    return obs, sensed, distance, rewards, caught, in_play, captured, truncated, terminated, anyone
