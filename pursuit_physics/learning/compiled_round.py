"""The trainer's steps in one compiled call: many steps of all K games with no Python in between.

A step of the trainer's Python loop (:meth:`~pursuit_physics.learning.trainer.Trainer.run_round`)
is: the seats' and frozen sides' actions, the physics of every space, the observation, the rules,
and each seat's update and next choice. Where every part is a bundled one (tabular ``q`` or
``sarsa`` seats, a frozen side that is ``random`` or none, a bundled front sensor whose walls do
not block sight, no tracker or a bundled one with compiled steps: ``histogram``, ``oracle``),
:func:`play_steps` runs those steps in one nogil call, through the very kernels the Python loop
calls one at a time: the game's step :func:`~pursuit_physics.env.rules.play_step` (the physics,
the tracker's predict and measure, the observation and the rules), the learners'
:func:`~pursuit_physics.learning.kernels.td_update` and :func:`~pursuit_physics.learning.kernels.epsilon_greedy`,
and numpy's own random draws (:mod:`pursuit_physics.draws`). Every generator is drawn from in the
Python loop's order, so both loops give the same bytes (tested).

Episodes end and the next ones start inside the call, as the rollout and the trainer finish such
a step between calls: the episodes are reported (:attr:`CompiledSteps.finished`, whose metrics
rows Python writes after the call), the next ones dealt, their start poses drawn from the
rollout's generator (:func:`~pursuit_physics.env.spawn.spawn_poses`), their robots rebuilt from
the same bodies, shapes and joints (:func:`~pursuit_physics.world._step.rebuild_games`, the bytes of
a reset with new ones), observed and given their exploration rates; a game left with no episode
to play is parked (:func:`~pursuit_physics.world._step.park_games`, :meth:`Game.park`'s calls),
and the seats' batches drop it. The call hands a step back to Python, played up to its rules,
where an evader is caught in a game that goes on or the step reports more episodes than the call
holds: Python then finishes it as its own loop does. It also returns
after a budget of steps, so that a Ctrl-C is seen within a fraction of a second: at most
:data:`WORK_PER_CALL` game-steps, and fewer where the last call's steps took longer than
:data:`CALL_SECONDS` would allow (a map of many walls). Where a call stops changes nothing (tested).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from .._jit import njit
from .._kernel_cache import has_machine_code
from ..constants import EVADER, N_ACTIONS, Action
from ..draws import bounded, generator_handle
from ..env.core import Game
from ..env.rollout import Finished, Rollout, RolloutStep
from ..env.rules import RulesRecord, front_observation, play_step
from ..env.spawn import spawn_poses
from ..env.step_result import Observed
from ..sensors.compiled import track_measure, track_reset
from ..sensors.tracker import NoTracker, TrackerRecord
from ..world import NativePhysics
from ..world._step import park_games, rebuild_games
from ..world.threads import IdleGauge, check_threading_layer, compiled_threads
from .kernels import epsilon_greedy, td_update
from .qlearning import QLearner, SarsaLearner

__all__ = [
    "CompiledSteps",
    "FrozenRecord",
    "RestartsRecord",
    "SeatsRecord",
    "StepsPlayed",
    "play_steps",
    "seat_where",
    "step_budget",
]

WORK_PER_CALL = 8_000
"""Game-steps one call plays at most (about 0.1 s of work on the paper's map)."""

CALL_SECONDS = 0.1
"""Seconds of work one call aims for at most, from the last call's seconds per step: a Ctrl-C
(seen between calls) waits for no more than about this."""


def step_budget(n_games: int) -> int:
    """Steps one call of :func:`play_steps` plays at most, for ``n_games`` games."""
    return max(1, WORK_PER_CALL // n_games)


class SeatsRecord(NamedTuple):
    """The learning seats as :func:`play_steps` takes them (one table per seat, all of one kind)."""

    values: tuple[np.ndarray, ...]
    """each seat's flat table (states x actions), updated in place"""
    handles: np.ndarray
    """``(seats, 3)`` each seat's generator handle (:func:`~pursuit_physics.draws.generator_handle`)"""
    members: np.ndarray
    """``(seats, most)`` each seat's agents, the first ``n_members[s]`` of them"""
    n_members: np.ndarray
    strides: np.ndarray
    """the state's strides into a table row (``state_strides``)"""
    n_actions: int
    lr: float
    gamma: float
    on_policy: bool
    """SARSA's order (choose, then learn from the choice) rather than Q-learning's"""
    chosen: np.ndarray
    """``(seats, K * most)`` each seat's actions for the next step, in its batch order (member after
    member, the games where the member is in play); read and written in place"""


class FrozenRecord(NamedTuple):
    """The sides that play uniformly random actions, as :func:`play_steps` takes them."""

    members: np.ndarray
    """``(sides, most)`` each side's agents, the first ``n_members[f]`` of them"""
    n_members: np.ndarray
    handles: np.ndarray
    """``(sides, 3)`` each side's generator handle"""
    n_actions: int
    """the actions they draw from (a variable, not a literal: ``bounded`` compiles once)"""


class RestartsRecord(NamedTuple):
    """What :func:`play_steps` needs to end episodes and start the next ones inside the call, as
    the rollout and the trainer do between calls, and where it reports the episodes that ended."""

    enabled: bool
    """restarts happen inside the call (else the call returns at the first step that ends an episode)"""
    handle: np.ndarray
    """the rollout's generator (every start state), as a generator handle"""
    cells: np.ndarray
    """``(R, most, 2)`` each robot's spawn cells (:meth:`Game.spawn_record` and what follows it)"""
    n_cells: np.ndarray
    pursuers: np.ndarray
    evaders: np.ndarray
    capture_distance: float
    tries: int
    evader_mask: np.ndarray
    """``(R,)`` which agents are evaders"""
    schedule: np.ndarray
    """each episode's exploration rate, from episode ``first`` to the round's last"""
    first: int
    episode_of: np.ndarray
    """``(K,)`` the episode each game plays (the rollout's), changed in place"""
    counters: np.ndarray
    """``(4,)`` the next episode to deal, the end of the round's, the episodes finished and the
    episodes reported in this call; read and written in place"""
    games: np.ndarray
    """``(capacity,)`` where each episode reported in the call was played, then its number, returns
    ``(capacity, R)``, length, whether it ended in a capture and the evaders caught"""
    episodes: np.ndarray
    returns: np.ndarray
    lengths: np.ndarray
    captured: np.ndarray
    evaders_captured: np.ndarray


class StepsPlayed(NamedTuple):
    """What :func:`play_steps` did: ``steps`` whole steps (restarts inside the call included) and,
    when ``ended``, one more played up to its rules, whose observation and rules' results follow.
    When not ``ended``, ``obs`` are the observations the seats chose their next actions from."""

    ended: bool
    steps: int
    env_steps: int
    before: np.ndarray
    """``(K, R, 4)`` the observations the last step's actions were chosen from"""
    obs: np.ndarray
    sensed: np.ndarray
    distance: np.ndarray
    rewards: np.ndarray
    caught: np.ndarray
    in_play: np.ndarray
    captured: np.ndarray
    truncated: np.ndarray
    terminated: np.ndarray
    anyone: bool
    spawn_failed: bool
    """a restart inside the call found no start poses (the run cannot go on)"""


def seat_where(acting: np.ndarray, agents: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """A seat's batch as the trainer indexes it: ``(games, agents)`` of its ``agents`` that act in
    ``acting`` ``(K, R)``, member after member, each member's games in order (:func:`_batch`'s
    order, which the compiled calls keep)."""
    if len(agents) == 1:  # the common seat: no joining (the trainer's Python loop asks every step)
        games = np.flatnonzero(acting[:, agents[0]])
        return games, np.full(len(games), agents[0])
    each = [np.flatnonzero(acting[:, a]) for a in agents]
    members = [np.full(len(g), a) for g, a in zip(each, agents, strict=True)]
    return np.concatenate(each), np.concatenate(members)


@njit(cache=True, nogil=True, inline="always")
def _batch(in_play: np.ndarray, members: np.ndarray, n_members: int) -> tuple[np.ndarray, np.ndarray]:
    """A seat's batch: the ``(games, agents)`` in play, member after member (the trainer's ``Where``)."""
    games_count = in_play.shape[0]
    n = 0
    for j in range(n_members):
        for g in range(games_count):
            if in_play[g, members[j]]:
                n += 1
    games = np.empty(n, dtype=np.int64)
    agents = np.empty(n, dtype=np.int64)
    i = 0
    for j in range(n_members):
        for g in range(games_count):
            if in_play[g, members[j]]:
                games[i], agents[i] = g, members[j]
                i += 1
    return games, agents


@njit(cache=True, nogil=True, inline="always")
def _rows(table: np.ndarray, games: np.ndarray, agents: np.ndarray) -> np.ndarray:
    """``table[games, agents]`` of a ``(K, R, D)`` array."""
    out = np.empty((len(games), table.shape[2]), dtype=table.dtype)
    for i in range(len(games)):
        for d in range(table.shape[2]):
            out[i, d] = table[games[i], agents[i], d]
    return out


@njit(cache=True, nogil=True, inline="always")
def _entries(table: np.ndarray, games: np.ndarray, agents: np.ndarray) -> np.ndarray:
    """``table[games, agents]`` of a ``(K, R)`` array."""
    out = np.empty(len(games), dtype=table.dtype)
    for i in range(len(games)):
        out[i] = table[games[i], agents[i]]
    return out


@njit(cache=True, nogil=True, inline="always")
def _games_to_restart(
    restarts: RestartsRecord, playing: np.ndarray, captured: np.ndarray, truncated: np.ndarray, caught: np.ndarray
) -> tuple[bool, np.ndarray]:
    """Whether the call can finish a step that ended episodes, and the games whose episodes ended,
    in order (the first as many as there are episodes left to deal restart, the others are
    parked): not where an evader leaves a game that is not over, or more episodes end than the
    call can report (Python's part, as the call hands it back)."""
    n_games, n_robots = caught.shape
    done = np.empty(n_games, dtype=np.int64)
    n_done = 0
    for g in playing:
        if captured[g] or truncated[g]:
            done[n_done] = g
            n_done += 1
        if not captured[g]:
            for i in range(n_robots):
                if caught[g, i]:
                    return False, done[:0]
    counters = restarts.counters
    return counters[3] + n_done <= len(restarts.games), done[:n_done]


@njit(cache=True, nogil=True, inline="always")
def _deal(
    restarts: RestartsRecord,
    done: np.ndarray,
    playing: np.ndarray,
    returns: np.ndarray,
    rewards: np.ndarray,
    steps: np.ndarray,
    captured: np.ndarray,
    now_in_play: np.ndarray,
    epsilons: np.ndarray,
    n_restart: int,
) -> None:
    """The bookkeeping of :meth:`Rollout.recorded` and the trainer for the ``done`` games: the
    returns, the episodes reported (in game order), and for the first ``n_restart`` of them the
    next episodes dealt, their step counts and exploration rates."""
    n_robots = returns.shape[1]
    counters = restarts.counters
    for g in playing:
        for i in range(n_robots):
            returns[g, i] += rewards[g, i]
    for j in range(len(done)):
        g, row = done[j], counters[3] + j
        restarts.games[row], restarts.episodes[row] = g, restarts.episode_of[g]
        for i in range(n_robots):
            restarts.returns[row, i] = returns[g, i]
            returns[g, i] = 0.0
        restarts.lengths[row], restarts.captured[row] = steps[g], captured[g]
        left = 0
        for i in range(n_robots):
            left += restarts.evader_mask[i] and not now_in_play[g, i]
        restarts.evaders_captured[row] = left
        if j < n_restart:
            restarts.episode_of[g] = counters[0] + j
            epsilons[g] = restarts.schedule[restarts.episode_of[g] - restarts.first]
            steps[g] = 0
    counters[0] += n_restart
    counters[2] += len(done)
    counters[3] += len(done)


@njit(cache=True, nogil=True, inline="always")
def _acting(active: np.ndarray, in_play: np.ndarray, acting: np.ndarray) -> np.ndarray:
    """``acting`` set to who acts: the agents in play of the active games."""
    for g in range(in_play.shape[0]):
        for i in range(in_play.shape[1]):
            acting[g, i] = active[g] and in_play[g, i]
    return acting


@njit(cache=True, nogil=True)
def _group(
    active: np.ndarray,
    in_play: np.ndarray,
    acting: np.ndarray,
    seats: SeatsRecord,
    batch_games: np.ndarray,
    batch_agents: np.ndarray,
    batch_sizes: np.ndarray,
) -> int:
    """Each seat's batch of who acts, into the batch arrays (a seat's row, its size); returns the
    games in which anyone acts."""
    _acting(active, in_play, acting)
    for s in range(seats.handles.shape[0]):
        games, agents = _batch(acting, seats.members[s], seats.n_members[s])
        batch_sizes[s] = len(games)
        _put(batch_games[s], games)
        _put(batch_agents[s], agents)
    return _acting_games(acting)


@njit(cache=True, nogil=True)
def _acting_games(acting: np.ndarray) -> int:
    """The games in which anyone acts."""
    count = 0
    for g in range(acting.shape[0]):
        anyone = False
        for i in range(acting.shape[1]):
            anyone = anyone or acting[g, i]
        count += anyone
    return count


@njit(cache=True, nogil=True)
def _of_space(games: np.ndarray, first: int, low: int, high: int) -> tuple[np.ndarray, int]:
    """The games of ``games`` (in game order, from index ``first`` on) that space ``[low, high)``
    holds, by their numbers in it, and the index after them."""
    last = first
    while last < len(games) and games[last] < high:
        last += 1
    in_space = np.empty(last - first, dtype=np.int64)
    for j in range(last - first):
        in_space[j] = games[first + j] - low
    return in_space, last


@njit(cache=True, nogil=True)
def _park(physics: NativePhysics, games: np.ndarray, n_robots: int, active: np.ndarray, local: np.ndarray) -> None:
    """Take the robots of ``games`` (in game order) out of the physics and out of play, space by
    space, as :meth:`Game.park` does."""
    spaces = physics.spaces
    first = 0
    for s in range(spaces.pointers.shape[0]):
        in_space, last = _of_space(games, first, spaces.bounds[s] // n_robots, spaces.bounds[s + 1] // n_robots)
        if last > first:
            park_games(physics.functions, spaces, s, in_space, n_robots, physics.flat, physics.robot_offsets, local)
        first = last
    for g in games:
        active[g] = False


@njit(cache=True, nogil=True)
def play_steps(
    physics: NativePhysics,
    rules: RulesRecord,
    tracker: TrackerRecord | NoTracker,
    seats: SeatsRecord,
    frozen: FrozenRecord,
    restarts: RestartsRecord,
    steps: np.ndarray,
    in_play: np.ndarray,
    active: np.ndarray,
    obs: np.ndarray,
    returns: np.ndarray,
    epsilons: np.ndarray,
    local: np.ndarray,
    budget: int,
    threaded: bool,
) -> StepsPlayed:
    """Play up to ``budget`` steps of the ``active`` games (see the module's doc): ``steps`` (each
    game's step count), ``returns`` (the episodes' returns), the seats' tables and choices, the
    generators, each game's ``epsilons``, ``physics.flat`` and ``restarts``' episodes change in
    place, and ``local`` ``(K * R, 3)``, which holds the poses in map coordinates, receives the
    last ones. ``in_play`` ``(K, R)`` and ``active`` ``(K,)`` hold for the whole call: a step that
    would change them (an evader caught in a game that goes on, a game left with no episode) is
    handed back, as is every step that ends an episode unless ``restarts.enabled`` and every game
    is active with all its agents in play. A space none of whose games is active does not step
    (as ``World.step``)."""
    n_games, n_robots = in_play.shape
    n_seats = seats.handles.shape[0]
    # Who acts changes only where games are parked (their episodes ran out): nobody else leaves.
    everyone = True  # every active game's agents all in play (restarts keep it so)
    for g in range(n_games):
        for i in range(n_robots):
            everyone = everyone and (in_play[g, i] or not active[g])
    restart_here = restarts.enabled and everyone
    acting = np.empty((n_games, n_robots), dtype=np.bool_)
    # each seat's batch, as rows of arrays (a list of arrays costs seconds of compiling)
    batch_games = np.empty((n_seats, n_games * n_robots), dtype=np.int64)
    batch_agents = np.empty((n_seats, n_games * n_robots), dtype=np.int64)
    batch_sizes = np.empty(n_seats, dtype=np.int64)
    acting_games = _group(active, in_play, acting, seats, batch_games, batch_agents, batch_sizes)
    old_games = np.empty(n_games * n_robots, dtype=np.int64)  # a seat's batch before a parking
    old_agents = np.empty(n_games * n_robots, dtype=np.int64)
    n_playing = 0
    for g in range(n_games):
        n_playing += active[g]
    playing = np.empty(n_playing, dtype=np.int64)  # the active games (a loop: flatnonzero compiles slowly)
    n_playing = 0
    for g in range(n_games):
        if active[g]:
            playing[n_playing] = g
            n_playing += 1
    next_of = np.empty(n_games * n_robots, dtype=np.int64)  # a SARSA seat's next actions, by agent
    env_steps = 0
    actions = np.empty(n_games * n_robots, dtype=np.int64)
    no_next = np.full(n_games * n_robots, -1, dtype=np.int64)
    restarted = np.empty(n_games, dtype=np.bool_)  # the games the last step restarted
    before = obs
    played = 0
    while True:
        # The actions: the seats' choices, then the frozen sides' draws, the others stopped.
        actions.fill(Action.STOP)
        for s in range(n_seats):
            games, agents = batch_games[s, : batch_sizes[s]], batch_agents[s, : batch_sizes[s]]
            for i in range(len(games)):
                actions[games[i] * n_robots + agents[i]] = seats.chosen[s, i]
        for f in range(frozen.handles.shape[0]):
            for g in playing:
                for j in range(frozen.n_members[f]):
                    actions[g * n_robots + frozen.members[f, j]] = bounded(frozen.handles[f], frozen.n_actions)
        after, sensed, distance, rewards, caught, now_in_play, captured, truncated, terminated, anyone = play_step(
            physics, rules, tracker, actions, active, in_play, local, steps, threaded
        )  # fmt: skip
        ended = anyone
        for g in playing:
            ended = ended or captured[g] or truncated[g]
        following = after  # what the seats choose from next: the next observations, or a new episode's
        env_steps += acting_games
        parked = False
        if ended:
            # As the rollout and the trainer finish it between calls (Rollout.recorded): the
            # episodes reported, the next ones dealt, their games started afresh (start poses
            # drawn from the rollout's generator, the same bodies rebuilt) and observed.
            finish, done = _games_to_restart(restarts, playing, captured, truncated, caught)
            n_restart = min(len(done), restarts.counters[1] - restarts.counters[0])  # the rest are parked
            found = True
            if restart_here and finish:
                poses, found = spawn_poses(
                    restarts.handle, restarts.cells, restarts.n_cells, restarts.pursuers, restarts.evaders,
                    restarts.capture_distance, restarts.tries, n_restart,
                )  # fmt: skip
            if not (restart_here and finish and found):  # Python finishes this step, as its own loop does
                return StepsPlayed(
                    True, played, env_steps - acting_games, before, after, sensed, distance, rewards, caught,
                    now_in_play, captured, truncated, terminated, anyone, not found,
                )  # fmt: skip
            _deal(restarts, done, playing, returns, rewards, steps, captured, now_in_play, epsilons, n_restart)
            parked = n_restart < len(done)
            if parked:  # no episode left for these: their robots leave the physics (Game.park)
                _park(physics, done[n_restart:], n_robots, active, local)
            # each space's games among them (``done`` is in game order), by their numbers in it;
            # loops and plain slices: array expressions and masks cost seconds of compiling
            spaces = physics.spaces
            first = 0
            for s in range(spaces.pointers.shape[0]):
                low, high = spaces.bounds[s] // n_robots, spaces.bounds[s + 1] // n_robots
                in_space, last = _of_space(done[:n_restart], first, low, high)
                if last > first:
                    rebuild_games(
                        physics.functions, spaces, s, in_space, poses[first:last], physics.flat,
                        physics.robot_offsets, local,
                    )  # fmt: skip
                first = last
            poses_now = local.reshape(n_games, n_robots, 3)
            seen, pair_distance, _, _, _, fresh = front_observation(
                poses_now, rules.facing, rules.sensor_range, rules.cos_half, rules.right_angle, rules.pursuers,
                rules.front_rule, rules.width, rules.height,
            )  # fmt: skip
            # the tracker starts over in the restarted games and measures them (its other games'
            # beliefs, measured again from the same view, would not change: Tracker.measure)
            track_reset(tracker, done[:n_restart])
            track_measure(tracker, poses_now, seen, pair_distance, in_play, done[:n_restart], fresh, threaded)
            following = after.copy()
            for g in range(n_games):
                restarted[g] = False
            for j in range(len(done)):
                g = done[j]
                restarted[g] = True  # the episode ended: no next action in it
                if j < n_restart:
                    for i in range(n_robots):
                        for d in range(following.shape[2]):
                            following[g, i, d] = fresh[g, i, d]
        else:
            for g in playing:
                for i in range(n_robots):
                    returns[g, i] += rewards[g, i]
        if parked:  # the batches the seats choose for from now on, without the parked games
            n_playing = 0
            for g in range(n_games):
                if active[g]:
                    playing[n_playing] = g
                    n_playing += 1
            playing = playing[:n_playing]
        for s in range(n_seats):
            n = batch_sizes[s]
            games, agents = old_games[:n], old_agents[:n]  # the batch that played this step
            for i in range(n):
                games[i], agents[i] = batch_games[s, i], batch_agents[s, i]
            if parked:
                new_games, new_agents = _batch(_acting(active, in_play, acting), seats.members[s], seats.n_members[s])
                batch_sizes[s] = len(new_games)
                _put(batch_games[s], new_games)
                _put(batch_agents[s], new_agents)
            else:
                new_games, new_agents = games, agents
            values, handle = seats.values[s], seats.handles[s]
            transition_obs = _rows(before, games, agents)
            transition_next = _rows(after, games, agents)
            choose_from = transition_next if not ended else _rows(following, new_games, new_agents)
            taken = seats.chosen[s, :n].copy()
            gained = _entries(rewards, games, agents)
            ends = _entries(terminated, games, agents)
            explore = _entries_1d(epsilons, new_games)
            if seats.on_policy:  # chooses first, then learns from the choice (none where an episode ended)
                chosen = epsilon_greedy(values, seats.n_actions, seats.strides, choose_from, explore, handle)
                following_actions = chosen
                if ended:
                    for i in range(len(new_games)):
                        next_of[new_games[i] * n_robots + new_agents[i]] = chosen[i]
                    following_actions = np.empty(n, dtype=np.int64)
                    for i in range(n):
                        following_actions[i] = -1 if restarted[games[i]] else next_of[games[i] * n_robots + agents[i]]
                td_update(
                    values, seats.n_actions, seats.strides, transition_obs, taken, gained, transition_next, ends,
                    following_actions, seats.lr, seats.gamma,
                )  # fmt: skip
            else:  # the paper's order: learns, then chooses with the updated table
                td_update(
                    values, seats.n_actions, seats.strides, transition_obs, taken, gained, transition_next, ends,
                    no_next[:n], seats.lr, seats.gamma,
                )  # fmt: skip
                chosen = epsilon_greedy(values, seats.n_actions, seats.strides, choose_from, explore, handle)
            _put(seats.chosen[s], chosen)
        if parked:  # the seats' batches are the new ones already: only the count is left
            acting_games = _acting_games(_acting(active, in_play, acting))
        before = following
        played += 1
        if played >= budget or len(playing) == 0:  # the budget spent, or every game parked
            return StepsPlayed(
                False, played, env_steps, before, before, sensed, distance, rewards, caught,
                now_in_play, captured, truncated, terminated, anyone, False,
            )  # fmt: skip


@njit(cache=True, nogil=True, inline="always")
def _put(row: np.ndarray, values: np.ndarray) -> None:
    """``row[:len(values)] = values``, element by element: a slice assignment has numba compile
    its shape-error message, seconds of a first run."""
    for i in range(len(values)):
        row[i] = values[i]


@njit(cache=True, nogil=True, inline="always")
def _entries_1d(values: np.ndarray, games: np.ndarray) -> np.ndarray:
    """``values[games]``."""
    out = np.empty(len(games))
    for i in range(len(games)):
        out[i] = values[games[i]]
    return out


def _padded(groups: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Groups of agents as ``(groups, most)`` rows and their lengths."""
    most = max([len(g) for g in groups], default=1)
    rows = np.zeros((len(groups), max(most, 1)), dtype=np.int64)
    for i, group in enumerate(groups):
        rows[i, : len(group)] = group
    return rows, np.array([len(g) for g in groups], dtype=np.int64)


class CompiledSteps:
    """The trainer's steps of one round played by :func:`play_steps` (see :meth:`applies`).

    Args:
        game: the round's game.
        rollout: its rollout.
        seats: each learning seat's agents and learner, in the trainer's seat order.
        frozen: each random side's agents and generator, in the trainer's order.
        schedule: the exploration rate by episode number (the trainer's).
        restarts: end episodes and start the next ones inside the calls (else each call returns
            at the first step that ends one, for Python to finish; the same bytes either way).
        gauge: where each call's thread count comes from (``--workers auto``: the cores idle
            now); None: the world's ``workers``. Any count gives the same bytes.
    """

    def __init__(
        self,
        game: Game,
        rollout: Rollout,
        seats: Sequence[tuple[np.ndarray, QLearner]],
        frozen: Sequence[tuple[np.ndarray, np.random.Generator]],
        schedule: Callable[[np.ndarray], np.ndarray],
        restarts: bool = True,
        gauge: IdleGauge | None = None,
    ) -> None:
        self.game, self.rollout, self.gauge = game, rollout, gauge
        self._members = [np.asarray(m) for m, _ in seats]
        learners = [learner for _, learner in seats]
        first = learners[0]
        members, n_members = _padded([np.asarray(m) for m, _ in seats])
        self.seats = SeatsRecord(
            tuple(learner._values for learner in learners),
            np.stack([learner._handle(learner.rng) for learner in learners]),
            members,
            n_members,
            first._strides,
            first.n_actions,
            first.lr,
            first.gamma,
            bool(first.on_policy),
            np.zeros((len(learners), game.n_games * members.shape[1]), dtype=np.int64),
        )
        frozen_members, frozen_counts = _padded([np.asarray(m) for m, _ in frozen])
        handles = [generator_handle(rng) for _, rng in frozen]
        self._generators = [rng for _, rng in frozen]  # kept alive while their handles are in use
        self.frozen = FrozenRecord(
            frozen_members,
            frozen_counts,
            np.stack(handles) if handles else np.zeros((0, 3), dtype=np.uint64),
            N_ACTIONS,
        )
        slots = rollout.slots
        end = slots.dealing()[1]
        first_episode = end - slots.n_episodes
        capacity = 2 * game.n_games + 1024  # a call with more episodes to report hands the step back
        r = game.config.n_agents
        self.restarts = RestartsRecord(
            bool(restarts and rollout.before_restart is None),
            generator_handle(rollout.rng),
            *game.spawn_record(),
            np.asarray(game.teams == EVADER),
            np.asarray(schedule(np.arange(first_episode, end)), dtype=np.float64),
            int(first_episode),
            slots.episode_of,
            np.zeros(4, dtype=np.int64),
            np.zeros(capacity, dtype=np.int64),
            np.zeros(capacity, dtype=np.int64),
            np.zeros((capacity, r)),
            np.zeros(capacity, dtype=np.int64),
            np.zeros(capacity, dtype=np.bool_),
            np.zeros(capacity, dtype=np.int64),
        )
        self._epsilons = np.zeros(game.n_games)
        self.tracker = game.tracker_record()
        self.budget = step_budget(game.n_games)
        self.finished: Finished | None = None
        """the episodes that ended inside the last call and were restarted there (None: none)"""

    def _arguments(self, physics: NativePhysics, local: np.ndarray, threaded: bool) -> tuple[Any, ...]:
        """:func:`play_steps`'s arguments for a call from the game's and rollout's state now."""
        game, rollout = self.game, self.rollout
        slots = rollout.slots
        return (
            physics, game.rules_record(), self.tracker, self.seats, self.frozen, self.restarts, game.world.steps,
            game.in_play, slots.active, rollout.obs, slots.returns, self._epsilons, local, self.budget, threaded,
        )  # fmt: skip

    def machine_code_ready(self) -> bool:
        """Whether numba holds :func:`play_steps`'s machine code for this round's records already
        (compiled in this process or cached on disk), so that playing it compiles nothing."""
        world = self.game.world
        return has_machine_code(
            play_steps, self._arguments(world.native_physics(), world.poses.reshape(-1, 3).copy(), False)
        )

    @staticmethod
    def applies(game: Game, learners: Sequence[Any], frozen_policies: Sequence[Any], random_policy: Any) -> bool:
        """Whether every part of a round is one that :func:`play_steps` plays: bundled tabular
        learners of one kind and settings (not subclasses, which may change any method), frozen
        sides that play ``random_policy``, and rules that compile (:attr:`Game.compiled_rules`: a
        bundled tracker with compiled steps, or none)."""
        kinds = {type(learner) for learner in learners}
        if not learners or len(kinds) != 1 or not kinds <= {QLearner, SarsaLearner}:
            return False
        if len({(learner.lr, learner.gamma, learner.n_actions) for learner in learners}) != 1:
            return False
        return all(policy is random_policy for policy in frozen_policies) and game.compiled_rules

    def play(
        self, chosen: dict[str, tuple[Any, np.ndarray]], names: Sequence[str], epsilons: np.ndarray
    ) -> RolloutStep | None:
        """Play steps from the seats' current choices (``chosen`` by seat name, in ``names`` order,
        updated in place) and each game's exploration rate ``epsilons``, until the budget is spent
        (None) or a step is one to finish in Python (an evader caught in a game that goes on, an
        episode that ends with none left to deal, or any episode's end without restarts): that
        step, finished as :meth:`Rollout.step` finishes one. The episodes that ended and restarted
        inside the call are in :attr:`finished`."""
        game, rollout, world = self.game, self.rollout, self.game.world
        picks = self.seats.chosen
        for s, name in enumerate(names):
            acts = chosen[name][1]
            picks[s, : len(acts)] = acts
        physics = world.native_physics()
        local = world.poses.reshape(-1, 3).copy()  # the spaces that do not step keep these
        before, acting = game.in_play, rollout.acting
        n_spaces = physics.spaces.pointers.shape[0]
        wanted = world.workers if self.gauge is None else min(self.gauge.threads(), n_spaces)
        threaded = compiled_threads(wanted) > 1  # numba's threads share out the spaces
        slots, counters = rollout.slots, self.restarts.counters
        active_before = np.count_nonzero(slots.active)
        counters[:2] = slots.dealing()
        counters[2], counters[3] = slots.finished, 0
        self._epsilons[:] = epsilons
        start = time.perf_counter()
        played = play_steps(*self._arguments(physics, local, threaded))
        took = time.perf_counter() - start
        if played.steps > 0 and took > 0.0:  # the next call's budget: about CALL_SECONDS of these steps
            self.budget = min(step_budget(game.n_games), max(1, int(CALL_SECONDS * played.steps / took)))
        if threaded:
            check_threading_layer()
        world.adopt_native(physics, local)
        if np.count_nonzero(slots.active) < active_before:  # games were parked inside the call
            slots.all_active = False
            acting = rollout.acting  # who acted in the call's last step, too
            for s, name in enumerate(names):  # each seat's batch is theirs from now on
                where = seat_where(acting, self._members[s])
                chosen[name] = (where, chosen[name][1][: len(where[0])])
        reported = int(counters[3])
        slots.dealt(int(counters[0]), int(counters[2]))
        self.finished = None
        if reported:
            r = self.restarts
            self.finished = Finished(
                r.games[:reported].copy(), r.episodes[:reported].copy(), r.returns[:reported].copy(),
                r.lengths[:reported].copy(), r.captured[:reported].copy(), r.evaders_captured[:reported].copy(),
            )  # fmt: skip
        if played.spawn_failed:
            raise RuntimeError(game.spawn_error())
        game.forget_view(played.ended and played.anyone)
        for s, name in enumerate(names):
            where, _ = chosen[name]
            chosen[name] = (where, picks[s, : len(where[0])].copy())
        self.env_steps = played.env_steps
        if not played.ended:
            rollout.obs = played.obs
            return None
        observed = Observed(played.obs, played.sensed, played.distance)
        result = game.judged(
            before, observed, played.rewards, played.caught, played.in_play, played.captured, played.truncated,
            played.terminated, played.anyone,
        )  # fmt: skip
        return rollout.recorded(played.before, acting, result)
