"""Single-agent Gymnasium views of the game: one role learns, a given policy drives the other."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from ..constants import AGENTS, N_ACTIONS
from .parallel import PursuitEvasionEnv

__all__ = ["OpponentPolicy", "SingleAgentEnv", "random_policy"]

OpponentPolicy = Callable[[np.ndarray, dict[str, Any], np.random.Generator], int]
"""``policy(observation, info, rng) -> action`` for the robot the learner does not control."""


def random_policy(observation: np.ndarray, info: dict[str, Any], rng: np.random.Generator) -> int:
    """Uniformly random actions, from the env's own generator."""
    return int(rng.integers(N_ACTIONS))


class SingleAgentEnv(gym.Env):
    """One robot of :class:`~pursuit_physics.env.parallel.PursuitEvasionEnv` as a Gymnasium env.

    ## Description

    The learner controls ``role`` (``"pursuer"`` or ``"evader"``); ``opponent``
    drives the other robot (uniformly random by default, drawing from this env's
    generator, so ``reset(seed=...)`` fixes both).

    ## Action Space

    ``Discrete(6)``: stop, forward, turn left, turn right, move and turn left,
    move and turn right.

    ## Observation Space

    ``MultiDiscrete([W, H, 4, n_z])``: the learner's own ``(x cell, y cell,
    heading bin, sensor z)``, as in the two-player env.

    ## Rewards

    The learner's reward from the two-player env: pursuer -1 per step, +2
    while its sensor sees the evader, +100 at capture; the evader the opposite.

    ## Starting State

    As the two-player env: both robots at random spawn cell centres with
    random headings, never within capture distance.

    ## Episode End

    Termination at capture; truncation after ``max_steps`` steps.

    ## Arguments

    * ``role``: ``"pursuer"`` or ``"evader"``.
    * ``opponent``: ``policy(observation, info, rng) -> action`` for the other robot.
    * every other keyword goes to :class:`~pursuit_physics.env.parallel.PursuitEvasionEnv`.

    ```python
    import gymnasium as gym
    import pursuit_physics  # registers the envs
    env = gym.make("pursuit_physics/Pursuer-v0", map="maze")
    ```
    """

    metadata = PursuitEvasionEnv.metadata

    def __init__(self, role: str = "pursuer", opponent: OpponentPolicy | None = None, **kwargs: Any) -> None:
        if role not in AGENTS:
            raise ValueError(f"role must be one of {AGENTS}, got {role!r}")
        self.role = role
        self.other = AGENTS[1 - AGENTS.index(role)]
        self.opponent = opponent or random_policy
        self.game = PursuitEvasionEnv(**kwargs)
        self.render_mode = self.game.render_mode
        self.observation_space = self.game.observation_space(role)
        self.action_space = self.game.action_space(role)
        self._other_obs: np.ndarray | None = None
        self._other_info: dict[str, Any] = {}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        obs, infos = self.game.reset(seed=seed, options=options)
        self._other_obs, self._other_info = obs[self.other], infos[self.other]
        return obs[self.role], infos[self.role]

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        other_action = self.opponent(self._other_obs, self._other_info, self.game.np_random)
        obs, rewards, terms, truncs, infos = self.game.step({self.role: action, self.other: other_action})
        self._other_obs, self._other_info = obs[self.other], infos[self.other]
        return obs[self.role], rewards[self.role], terms[self.role], truncs[self.role], infos[self.role]

    def render(self) -> np.ndarray | None:
        return self.game.render()

    def close(self) -> None:
        self.game.close()
