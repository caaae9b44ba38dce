"""Single-agent Gymnasium views of the game: one role learns, a given policy drives the other."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from ..constants import N_ACTIONS, TEAMS
from .parallel import PursuitEvasionEnv

__all__ = ["OpponentPolicy", "SingleAgentEnv", "random_policy"]

OpponentPolicy = Callable[[np.ndarray, dict[str, Any], np.random.Generator], int]
"""``policy(observation, info, rng) -> action`` for a robot the learner does not control."""


def random_policy(observation: np.ndarray, info: dict[str, Any], rng: np.random.Generator) -> int:
    """Uniformly random actions, from the env's own generator."""
    return int(rng.integers(N_ACTIONS))


class SingleAgentEnv(gym.Env):
    """One robot of :class:`~pursuit_physics.env.parallel.PursuitEvasionEnv` as a Gymnasium env.

    ## Description

    The learner controls ``role`` (``"pursuer"`` or ``"evader"``: the first robot of
    that team, or an agent name such as ``"pursuer_1"``); ``opponent`` drives every
    other robot, teammates included (uniformly random by default, drawing from this
    env's generator, so ``reset(seed=...)`` fixes them all).

    ## Action Space

    ``Discrete(6)``: stop, forward, turn left, turn right, move and turn left,
    move and turn right.

    ## Observation Space

    ``MultiDiscrete([W, H, 4, n_z])``: the learner's own ``(x cell, y cell,
    heading bin, sensor z)``, as in the multi-agent env.

    ## Rewards

    The learner's reward from the multi-agent env: pursuer -1 per step, +2
    while its sensor sees an evader, +100 per capture; an evader the opposite.

    ## Starting State

    As the multi-agent env: every robot at a random spawn cell centre of its team
    with a random heading, no pursuer within capture distance of an evader.

    ## Episode End

    Termination when the learner's episode ends by capture (an evader: its own
    capture; a pursuer: the last evader's); truncation after ``max_steps`` steps.

    ## Arguments

    * ``role``: ``"pursuer"``, ``"evader"`` or an agent name.
    * ``opponent``: ``policy(observation, info, rng) -> action``, called for each other robot.
    * every other keyword goes to :class:`~pursuit_physics.env.parallel.PursuitEvasionEnv`.

    ```python
    import gymnasium as gym
    import pursuit_physics  # registers the envs
    env = gym.make("pursuit_physics/Pursuer-v0", map="maze")
    ```
    """

    metadata = PursuitEvasionEnv.metadata

    def __init__(self, role: str = "pursuer", opponent: OpponentPolicy | None = None, **kwargs: Any) -> None:
        self.game = PursuitEvasionEnv(**kwargs)
        agents = self.game.possible_agents
        if role in TEAMS:
            role = f"{role}_0"
        if role not in agents:
            raise ValueError(f"role must be 'pursuer', 'evader' or one of {agents}, got {role!r}")
        self.role = role
        self.others = [a for a in agents if a != role]
        self.opponent = opponent or random_policy
        self.render_mode = self.game.render_mode
        self.observation_space = self.game.observation_space(role)
        self.action_space = self.game.action_space(role)
        self._obs: dict[str, np.ndarray] = {}
        self._infos: dict[str, dict[str, Any]] = {}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._obs, self._infos = self.game.reset(seed=seed, options=options)
        return self._obs[self.role], self._infos[self.role]

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        actions = {self.role: action}
        for other in self.others:
            if other in self.game.agents:
                actions[other] = self.opponent(self._obs[other], self._infos[other], self.game.np_random)
        obs, rewards, terms, truncs, infos = self.game.step(actions)
        self._obs.update(obs)
        self._infos.update(infos)
        return obs[self.role], rewards[self.role], terms[self.role], truncs[self.role], infos[self.role]

    def render(self) -> np.ndarray | None:
        return self.game.render()

    def close(self) -> None:
        self.game.close()
