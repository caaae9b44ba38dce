"""What the trainer, evaluation, recording and run folders need of a learner, and who plays for whom.

A *seat* is one learner and the agents it plays: one agent per seat by default (independent
learners, as the paper), or a whole team with ``share_tables`` (its members' transitions
composed into one batch per step). Seats are named by agent (``pursuer_0``) or by team
(``pursuers``); run folders store one table per seat under that name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..constants import TEAMS
from ..env.config import GameConfig

__all__ = ["Learner", "Seat", "seat_layout"]


@runtime_checkable
class Learner(Protocol):
    """A learning agent over batches of discrete observations ``(n, 4)``.

    The rollout loop calls :meth:`act` for the agents a learner plays, steps the games, then
    :meth:`update` with the transitions. An ``on_policy`` learner is updated after it has
    chosen its next actions, so ``next_actions`` holds them (SARSA); an off-policy one before,
    so its next choice already sees the update (Q-learning, the paper's order), and
    ``next_actions`` is None.

    The arrays handed in are the trainer's own and read-only to a learner: often views (a
    column of the step's observations, the games' exploration rates), so copy what is kept.

    Optional, for ``replay`` (which shows why a policy acts): ``action_values(obs)`` returns
    ``(n, n_actions)`` floats, one row per observation: what the greedy choice maximizes (a
    Q-learner's table rows, a policy's action probabilities), named by an attribute
    ``values_label`` (default ``"Q-value"``). It must not draw from a generator. A learner without
    it replays with "values not available".
    """

    on_policy: bool
    rng: np.random.Generator

    def act(self, obs: np.ndarray, epsilon: np.ndarray | float) -> np.ndarray:
        """Exploring actions ``(n,)``."""
        ...

    def greedy(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """The learned policy's actions ``(n,)``; ties broken by ``rng`` (default: its own)."""
        ...

    def update(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminal: np.ndarray,
        next_actions: np.ndarray | None = None,
    ) -> None:
        """Learn from ``n`` transitions. ``terminal`` marks those that ended the agent's episode
        by capture (no bootstrap). ``next_actions`` (on-policy learners) is each agent's action
        at ``next_obs``, or -1 where its episode ended in the transition (terminal or truncated)."""
        ...

    def state(self) -> dict[str, np.ndarray]:
        """Arrays that restore the learner exactly (its generator state is kept separately)."""
        ...

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        """Put back a :meth:`state`."""
        ...


@dataclass(frozen=True)
class Seat:
    """One learner's place in the game: its name and the robots (agent indices) it plays."""

    name: str
    agents: tuple[int, ...]
    team: int


def seat_layout(config: GameConfig, share_tables: bool = False) -> list[Seat]:
    """The seats of a game, in agent order: one per agent, or one per team with ``share_tables``."""
    if share_tables:
        return [Seat(f"{TEAMS[team]}s", tuple(int(a) for a in config.team_agents(team)), team) for team in (0, 1)]
    return [Seat(name, (i,), int(config.teams[i])) for i, name in enumerate(config.agents)]
