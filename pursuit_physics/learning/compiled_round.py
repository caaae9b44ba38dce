"""The trainer's steps in one compiled call: many steps of all K games with no Python in between.

A step of the trainer's Python loop (:meth:`~pursuit_physics.learning.trainer.Trainer.run_round`)
is: the seats' and frozen sides' actions, the physics of every space, the observation, the rules,
and each seat's update and next choice. Where every part is a bundled one (tabular ``q`` or
``sarsa`` seats, a frozen side that is ``random`` or none, a bundled front sensor whose walls do
not block sight, no tracker), :func:`play_steps` runs those steps in one
nogil call, through the very kernels the Python loop calls one at a time: the game's step
:func:`~pursuit_physics.env.core.play_step` (the physics, the observation and the rules), the learners'
:func:`~pursuit_physics.learning.kernels.td_update` and :func:`~pursuit_physics.learning.kernels.epsilon_greedy`,
and numpy's own random draws (:mod:`pursuit_physics.draws`). Every generator is drawn from in the
Python loop's order, so both loops give the same bytes (tested).

The call returns to Python at the first step in which an episode ends or an evader is caught,
with that step played up to its rules: Python then finishes it as its own loop does (the evaders
leave, the episodes are recorded, the games restart, the seats learn and choose). It also returns
after a budget of steps, so that a Ctrl-C is seen within a fraction of a second: at most
:data:`WORK_PER_CALL` game-steps, and fewer where the last call's steps took longer than
:data:`CALL_SECONDS` would allow (a map of many walls). Where a call stops changes nothing (tested).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from .._jit import njit
from ..constants import Action
from ..draws import bounded, generator_handle
from ..env.core import Game, Observed, RulesRecord, play_step
from ..env.rollout import Rollout, RolloutStep
from ..world import NativePhysics
from ..world.threads import check_threading_layer, compiled_threads
from .kernels import epsilon_greedy, td_update
from .qlearning import QLearner, SarsaLearner

__all__ = ["CompiledSteps", "FrozenRecord", "SeatsRecord", "StepsPlayed", "play_steps", "step_budget"]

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


class StepsPlayed(NamedTuple):
    """What :func:`play_steps` did: ``steps`` whole steps and, when ``ended``, one more played up to
    its rules, whose observation and rules' results follow (those of the last whole step otherwise)."""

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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
def _rows(table: np.ndarray, games: np.ndarray, agents: np.ndarray) -> np.ndarray:
    """``table[games, agents]`` of a ``(K, R, D)`` array."""
    out = np.empty((len(games), table.shape[2]), dtype=table.dtype)
    for i in range(len(games)):
        for d in range(table.shape[2]):
            out[i, d] = table[games[i], agents[i], d]
    return out


@njit(cache=True, nogil=True)
def _entries(table: np.ndarray, games: np.ndarray, agents: np.ndarray) -> np.ndarray:
    """``table[games, agents]`` of a ``(K, R)`` array."""
    out = np.empty(len(games), dtype=table.dtype)
    for i in range(len(games)):
        out[i] = table[games[i], agents[i]]
    return out


@njit(cache=True, nogil=True)
def play_steps(
    physics: NativePhysics,
    rules: RulesRecord,
    seats: SeatsRecord,
    frozen: FrozenRecord,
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
    generators and ``physics.flat`` change in place, and ``local`` ``(K * R, 3)``, which holds the
    poses in map coordinates, receives the last ones; ``in_play`` ``(K, R)``, ``active`` ``(K,)``
    and each game's ``epsilons`` hold for the whole call, as no step of it ends an episode or
    catches an evader. A space none of whose games is active does not step (as ``World.step``)."""
    n_games, n_robots = in_play.shape
    n_seats = seats.handles.shape[0]
    # Who acts is the same at every step of the call: nobody leaves or joins.
    acting = np.empty((n_games, n_robots), dtype=np.bool_)
    acting_games = 0
    for g in range(n_games):
        any_acting = False
        for i in range(n_robots):
            acting[g, i] = active[g] and in_play[g, i]
            any_acting = any_acting or acting[g, i]
        if any_acting:
            acting_games += 1
    batch_games = []
    batch_agents = []
    for s in range(n_seats):
        games, agents = _batch(acting, seats.members[s], seats.n_members[s])
        batch_games.append(games)
        batch_agents.append(agents)
    playing = np.flatnonzero(active)
    actions = np.empty(n_games * n_robots, dtype=np.int64)
    no_next = np.full(n_games * n_robots, -1, dtype=np.int64)
    before = obs
    played = 0
    while True:
        # The actions: the seats' choices, then the frozen sides' draws, the others stopped.
        actions.fill(Action.STOP)
        for s in range(n_seats):
            games, agents = batch_games[s], batch_agents[s]
            for i in range(len(games)):
                actions[games[i] * n_robots + agents[i]] = seats.chosen[s, i]
        for f in range(frozen.handles.shape[0]):
            for g in playing:
                for j in range(frozen.n_members[f]):
                    actions[g * n_robots + frozen.members[f, j]] = bounded(frozen.handles[f], 6)
        after, sensed, distance, rewards, caught, now_in_play, captured, truncated, terminated, anyone = play_step(
            physics, rules, actions, active, in_play, local, steps, threaded
        )
        ended = anyone
        for g in playing:
            ended = ended or captured[g] or truncated[g]
        if ended:  # Python finishes this step, as its own loop does
            return StepsPlayed(
                True, played, played * acting_games, before, after, sensed, distance, rewards, caught,
                now_in_play, captured, truncated, terminated, anyone,
            )  # fmt: skip
        for g in playing:
            for i in range(n_robots):
                returns[g, i] += rewards[g, i]
        for s in range(n_seats):
            games, agents = batch_games[s], batch_agents[s]
            n = len(games)
            values, handle = seats.values[s], seats.handles[s]
            transition_obs = _rows(before, games, agents)
            transition_next = _rows(after, games, agents)
            taken = seats.chosen[s, :n].copy()
            gained = _entries(rewards, games, agents)
            ends = _entries(caught, games, agents)
            explore = _entries_1d(epsilons, games)
            if seats.on_policy:  # chooses first, then learns from the choice
                chosen = epsilon_greedy(values, seats.n_actions, seats.strides, transition_next, explore, handle)
                td_update(
                    values, seats.n_actions, seats.strides, transition_obs, taken, gained, transition_next, ends,
                    chosen, seats.lr, seats.gamma,
                )  # fmt: skip
            else:  # the paper's order: learns, then chooses with the updated table
                td_update(
                    values, seats.n_actions, seats.strides, transition_obs, taken, gained, transition_next, ends,
                    no_next[:n], seats.lr, seats.gamma,
                )  # fmt: skip
                chosen = epsilon_greedy(values, seats.n_actions, seats.strides, transition_next, explore, handle)
            _put(seats.chosen[s], chosen)
        before = after
        played += 1
        if played >= budget:
            return StepsPlayed(
                False, played, played * acting_games, before, after, sensed, distance, rewards, caught,
                now_in_play, captured, truncated, terminated, anyone,
            )  # fmt: skip


@njit(cache=True, nogil=True)
def _put(row: np.ndarray, values: np.ndarray) -> None:
    """``row[:len(values)] = values``, element by element: a slice assignment has numba compile
    its shape-error message, seconds of a first run."""
    for i in range(len(values)):
        row[i] = values[i]


@njit(cache=True, nogil=True)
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
    """

    def __init__(
        self,
        game: Game,
        rollout: Rollout,
        seats: Sequence[tuple[np.ndarray, QLearner]],
        frozen: Sequence[tuple[np.ndarray, np.random.Generator]],
    ) -> None:
        self.game, self.rollout = game, rollout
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
            frozen_members, frozen_counts, np.stack(handles) if handles else np.zeros((0, 3), dtype=np.uint64)
        )
        self.budget = step_budget(game.n_games)

    @staticmethod
    def applies(game: Game, learners: Sequence[Any], frozen_policies: Sequence[Any], random_policy: Any) -> bool:
        """Whether every part of a round is one that :func:`play_steps` plays: bundled tabular
        learners of one kind and settings (not subclasses, which may change any method), frozen
        sides that play ``random_policy``, and rules that compile (:attr:`Game.compiled_rules`)."""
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
        updated in place) until the budget is spent (None) or a step ends an episode or catches an
        evader: that step, finished as :meth:`Rollout.step` finishes one."""
        game, rollout, world = self.game, self.rollout, self.game.world
        picks = self.seats.chosen
        for s, name in enumerate(names):
            acts = chosen[name][1]
            picks[s, : len(acts)] = acts
        physics = world.native_physics()
        local = world.poses.reshape(-1, 3).copy()  # the spaces that do not step keep these
        before, acting = game.in_play, rollout.acting
        threaded = compiled_threads(world.workers) > 1  # numba's threads share out the spaces
        start = time.perf_counter()
        played = play_steps(
            physics, game.rules_record(), self.seats, self.frozen, world.steps, before, rollout.slots.active,
            rollout.obs, rollout.slots.returns, epsilons, local, self.budget, threaded,
        )  # fmt: skip
        took = time.perf_counter() - start
        if played.steps > 0 and took > 0.0:  # the next call's budget: about CALL_SECONDS of these steps
            self.budget = min(step_budget(game.n_games), max(1, int(CALL_SECONDS * played.steps / took)))
        if threaded:
            check_threading_layer()
        world.adopt_native(physics, local)
        game.forget_view(played.ended and played.anyone)
        for s, name in enumerate(names):
            where, acts = chosen[name]
            chosen[name] = (where, picks[s, : len(acts)].copy())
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
