"""K batched games as one Stable-Baselines3 ``VecEnv``: one robot learns, the others play fixed policies.

Stable-Baselines3 expects its own vector API (``step_async`` / ``step_wait``, same-step autoreset
with ``terminal_observation`` in the infos), not Gymnasium's next-step autoreset of
:class:`~pursuit_physics.env.vector.PursuitEvasionVectorEnv`; this adapter drives the one
episode loop (:class:`~pursuit_physics.env.rollout.Rollout`) directly, so every game restarts in
the step its episode ends, as the tabular trainer's do. Imported only by
:mod:`~pursuit_physics.learning.deep`, after Stable-Baselines3 is known to be installed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from ..env.config import GameConfig
from ..env.core import Game
from ..env.parallel import agent_spaces
from ..env.rollout import Finished, Rollout
from .baselines import Policy, action_buffer, as_actions, reads_lidar, team_actions

__all__ = ["GameVecEnv"]

ENDLESS = 10**15
"""Episodes a training rollout deals out: more than any budget plays."""


class GameVecEnv(VecEnv):
    """``n_games`` games in which robot ``me`` takes the learner's actions and each ``(members, policy,
    rng)`` of ``others`` plays its robots.

    Observations are robot ``me``'s lidar vectors; actions are the paper's 6 or ``(2,)`` commands as
    the game's ``continuous_actions`` says. ``on_episodes(finished)`` sees every episode that ends.
    """

    def __init__(
        self,
        config: GameConfig,
        n_games: int,
        me: int,
        others: Sequence[tuple[np.ndarray, Policy, np.random.Generator]],
        rng: np.random.Generator,
        on_episodes: Callable[[Finished], None],
        workers: int = 1,
    ) -> None:
        self.game = Game(config, n_games, workers=workers)
        self.me = me
        self.others = list(others)
        readers = [me] + [int(m) for members, policy, _ in self.others if reads_lidar(policy) for m in members]
        self.game.cast_lidar_for(readers)  # the rays of robots whose policies do not read them are not cast
        self.rng = rng
        self.on_episodes = on_episodes
        observation, action = agent_spaces(config)
        self.render_mode = None  # videos come from `pursuit-physics render`
        super().__init__(n_games, observation, action)
        self._buffer = action_buffer(config, n_games)
        self._rollout: Rollout | None = None
        self._actions: np.ndarray | None = None
        self._final: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        """Start every game anew (Stable-Baselines3 calls this once per ``learn``, or after a resume)."""
        self._rollout = Rollout(self.game, self.rng, ENDLESS)
        self._rollout.before_restart = self._keep_final
        return self._observe()

    def _observe(self) -> np.ndarray:
        return self.game.vector_observation()[:, self.me].copy()

    def _keep_final(self, games: np.ndarray) -> None:
        self._final = self.game.vector_observation()[games, self.me].copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        rollout, buffer = self._rollout, self._buffer
        if rollout is None or self._actions is None:
            raise RuntimeError("step before reset")
        team_actions(self.game, rollout.obs, self.others, buffer)
        mine = self._actions.astype(np.float64) if buffer.ndim == 3 else self._actions.astype(np.int64).reshape(-1)
        buffer[:, self.me] = as_actions(mine, buffer)
        step = rollout.step(buffer)
        result = step.result
        rewards = result.rewards[:, self.me].astype(np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        ended = step.finished
        if len(ended.games):
            dones[ended.games] = True
            truncated = result.truncated & ~result.terminated[:, self.me]
            for i, g in enumerate(ended.games.tolist()):
                infos[g]["terminal_observation"] = self._final[i]
                infos[g]["TimeLimit.truncated"] = bool(truncated[g])
                infos[g]["episode"] = {"r": float(ended.returns[i, self.me]), "l": int(ended.steps[i])}
            self.on_episodes(ended)
        return self._observe(), rewards, dones, infos

    def close(self) -> None:
        self.game.close()

    def seed(self, seed: int | None = None) -> list[int | None]:
        # the games draw from the run's own generator, seeded with the run
        return [seed] * self.num_envs

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
