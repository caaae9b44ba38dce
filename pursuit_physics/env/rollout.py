"""The one episode loop that every user of a batched game shares: K games playing a number of
episodes, each game starting the next when its episode ends, with the returns and the episodes'
ends recorded (:class:`Rollout`). The trainer, evaluation, recording and the SB3 adapter play
their episodes through it; the envs step a :class:`~pursuit_physics.env.core.Game` themselves.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .core import Game
from .step_result import StepResult

__all__ = ["EpisodeSlots", "Finished", "Rollout", "RolloutStep", "restart_games"]


class EpisodeSlots:
    """Deals ``n_episodes`` episodes out to K games, one at a time each.

    A game that finishes starts the next episode while some are left, then idles.
    Tracks which episode each game plays and the returns so far; numbering starts at ``first``.
    """

    def __init__(self, n_games: int, n_episodes: int, first: int = 0, n_agents: int = 2) -> None:
        self.episode_of = first + np.arange(n_games)
        """``(K,)`` the episode each game is playing (or last played, when idle)."""
        self.active = np.ones(n_games, dtype=bool)
        """``(K,)`` the game is playing an episode (games only ever leave it, when the episodes run out)."""
        self.all_active = True
        """Every game is playing (until the episodes run out)."""
        self.returns = np.zeros((n_games, n_agents))
        """``(K, R)`` returns of the current episodes."""
        self.finished = 0
        self._next = first + n_games
        self._end = first + n_episodes
        self.n_episodes = n_episodes

    @property
    def all_finished(self) -> bool:
        return self.finished >= self.n_episodes

    def record(self, result: StepResult) -> np.ndarray:
        """Add a step's rewards to the active games' returns; return the active games that just ended,
        in game order (the order their episodes are reported in)."""
        ended = result.captured | result.truncated
        if self.all_active:
            self.returns += result.rewards
        else:
            self.returns[self.active] += result.rewards[self.active]
            ended &= self.active
        return ended.nonzero()[0]

    def dealing(self) -> tuple[int, int]:
        """The next episode to deal and the end of those to deal (for compiled code that deals them)."""
        return self._next, self._end

    def dealt(self, next_episode: int, finished: int) -> None:
        """Take the count that compiled code dealing episodes as :meth:`release` does left: the next
        episode to deal and the episodes finished (``episode_of`` and ``returns`` it changed in place)."""
        self._next, self.finished = next_episode, finished

    def release(self, done: np.ndarray) -> np.ndarray:
        """Close the episodes of the ``done`` games; return those that start a new one (reset them)."""
        self.finished += len(done)
        self.returns[done] = 0.0
        restart = done[: max(0, self._end - self._next)]
        if len(restart) < len(done):
            self.active[done[len(restart) :]] = False
            self.all_active = False
        self.episode_of[restart] = self._next + np.arange(len(restart))
        self._next += len(restart)
        return restart


@dataclass
class Finished:
    """The episodes that ended in one step, in the order they are reported (game order)."""

    games: np.ndarray
    """``(n,)`` the games they were played in."""
    episodes: np.ndarray
    """``(n,)`` their episode numbers."""
    returns: np.ndarray
    """``(n, R)`` every agent's return."""
    steps: np.ndarray
    """``(n,)`` their lengths."""
    captured: np.ndarray
    """``(n,)`` every evader was captured."""
    evaders_captured: np.ndarray
    """``(n,)`` evaders captured."""


@dataclass
class RolloutStep:
    """One step of a :class:`Rollout`, as a learner sees it."""

    obs: np.ndarray
    """``(K, R, 4)`` the observations the actions were chosen from."""
    acting: np.ndarray
    """``(K, R)`` the agents that acted (in an active game and still in it)."""
    result: StepResult
    """what the step produced; ``result.obs`` are the next observations (before any reset)."""
    finished: Finished
    """the episodes that ended in this step."""


class Rollout:
    """K games playing ``n_episodes`` episodes: step, score, report finished episodes and restart
    their games, until all are played. The one episode loop of training, evaluation, recording
    and, through :func:`restart_games`, the vector env's autoreset.

    Args:
        game: the batched game.
        rng: the generator of every start state.
        n_episodes: the episodes to play.
        first: the number of the first episode.
    """

    def __init__(self, game: Game, rng: np.random.Generator, n_episodes: int, first: int = 0) -> None:
        self.game = game
        self.rng = rng
        self.slots = EpisodeSlots(game.n_games, n_episodes, first, game.config.n_agents)
        self.obs = game.reset(rng)
        """``(K, R, 4)`` the current observations."""
        r = game.config.n_agents
        none = np.zeros(0, dtype=np.int64)
        self._none_finished = Finished(none, none, np.zeros((0, r)), none, np.zeros(0, dtype=bool), none)
        """What a step that ends no episode reports (read-only arrays)."""
        for array in (none, self._none_finished.returns, self._none_finished.captured):
            array.flags.writeable = False
        self.before_restart: Callable[[np.ndarray], None] | None = None
        """called with the games whose episodes just ended, before they restart (the game still holds
        their final observations: what a learner that bootstraps from them reads)"""

    @property
    def all_finished(self) -> bool:
        return self.slots.all_finished

    @property
    def acting(self) -> np.ndarray:
        """``(K, R)`` the agents that act in the next step (read-only)."""
        if self.slots.all_active:
            return self.game.in_play  # read-only, replaced by every step
        return self.slots.active[:, None] & self.game.in_play

    def step(self, actions: np.ndarray) -> RolloutStep:
        """Play one step of every active game with ``(K, R)`` actions (others are ignored)."""
        obs, acting = self.obs, self.acting
        # With every game active, no mask: the same step for fewer calls.
        result = self.game.step(actions, None if self.slots.all_active else self.slots.active)
        return self.recorded(obs, acting, result)

    def recorded(self, obs: np.ndarray, acting: np.ndarray, result: StepResult) -> RolloutStep:
        """The end of a :meth:`step` that the game played from ``obs`` with ``acting`` (here, or in a
        compiled round): the returns, the episodes that ended, and the restarts."""
        done = self.slots.record(result)
        if not len(done):  # most steps: nothing ends, nothing restarts
            self.obs = result.obs
            return RolloutStep(obs, acting, result, self._none_finished)
        finished = Finished(
            done,
            self.slots.episode_of[done],
            self.slots.returns[done],
            self.game.steps[done],
            result.captured[done],
            (~result.in_play[done] & self.game._evader_mask).sum(axis=1),
        )
        if self.before_restart is not None:
            self.before_restart(done)
        restart = self.slots.release(done)
        idle = done[len(restart) :]
        if len(idle):  # no episode left for them: their robots leave the physics until the next reset
            self.game.park(idle)
        self.obs = restart_games(self.game, self.rng, restart, result.obs)
        return RolloutStep(obs, acting, result, finished)


def restart_games(game: Game, rng: np.random.Generator, games: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Start new episodes in ``games``; return ``obs`` with their rows replaced by their first
    observations (``obs`` itself when there are none). Every reset of finished games goes through
    this: the rollout's and the vector env's autoreset."""
    if not len(games):
        return obs
    obs = obs.copy()
    obs[games] = game.reset(rng, games)[games]
    return obs
