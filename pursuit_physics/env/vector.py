"""A Gymnasium vector env over the batched world: K games in pymunk spaces, one learning agent."""

from __future__ import annotations

import logging
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..constants import ACTION_COMPONENTS, DEFAULT_MAP, N_ACTIONS, TEAMS
from ..maps import Map
from .config import GameConfig
from .core import Game
from .parallel import RENDER_FPS, agent_spaces
from .rollout import restart_games

log = logging.getLogger(__name__)

__all__ = ["BatchedOpponent", "PursuitEvasionVectorEnv"]

BatchedOpponent = Callable[[np.ndarray, np.ndarray, np.random.Generator], np.ndarray]
"""``policy(observations (K, R - 1, 4), poses (K, R, 3), rng) -> actions (K, R - 1)`` for the other
robots of every game, in agent order (``(K,)`` is accepted when there is one other robot)."""


def _random_opponent(obs: np.ndarray, poses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return rng.integers(N_ACTIONS, size=obs.shape[:2])


class PursuitEvasionVectorEnv(VectorEnv):
    """K pursuit-evasion games stepped together, seen by one role, as a Gymnasium ``VectorEnv``.

    ## Description

    The batched form of :class:`~pursuit_physics.env.single.SingleAgentEnv`: the K
    games live in pymunk spaces of 32 games each, and one ``step`` advances them all
    with one compiled physics update per space (in ``workers`` threads if asked).
    The learner controls ``role`` in every game (``"pursuer"`` or ``"evader"``: the first
    robot of that team, or an agent name); a batched ``opponent`` policy drives the other
    robots (uniformly random by default).

    ## Action Space

    ``MultiDiscrete([6] * K)``: one action per game (stop, forward, turn left,
    turn right, move and turn left, move and turn right). With ``continuous_actions=True``,
    ``(K, 2)`` floats in [-1, 1], the linear and angular speed as fractions of the drive's maxima
    (the opponents still play the paper's actions).

    ## Observation Space

    ``(K, 4)`` integers, each row the learner's ``(x cell, y cell, heading bin, sensor z)``;
    ``single_observation_space`` is ``MultiDiscrete([W, H, 4, n_z])``. With
    ``observation="lidar"``, ``(K, D)`` float32 rows in [-1, 1] (see
    :class:`~pursuit_physics.env.parallel.PursuitEvasionEnv`).

    ## Rewards

    The learner's per-step reward of the game (see
    :class:`~pursuit_physics.env.parallel.PursuitEvasionEnv`).

    ## Starting State

    Every game starts as the multi-agent env does, from this env's generator.

    ## Episode End and autoreset

    Termination when the learner's episode ends by capture, truncation at ``max_steps``, per game.
    ``metadata["autoreset_mode"]`` is ``NEXT_STEP`` (Gymnasium's default): the
    step *after* a game ends resets that game, returns its first observation
    with reward 0 and ``False`` flags, and ignores the action given for it.

    ## Arguments

    * ``num_envs``: K.
    * ``role``: ``"pursuer"``, ``"evader"`` or an agent name.
    * ``opponent``: batched policy of the other robots (see ``BatchedOpponent``).
    * ``map``, ``config`` and every game setting (``pursuers``, ``evaders``, ``sensor``, ...):
      as :class:`~pursuit_physics.env.parallel.PursuitEvasionEnv`.
    * ``workers``: threads that step the physics, or ``"auto"`` (the results do not depend on it).
    * ``render_mode``: ``None``, ``"rgb_array"`` (``render()`` returns one frame per game) or
      ``"human"`` (a matplotlib window shows game 0 at every step; refused without a display).

    ``pickle`` and ``copy.deepcopy`` work (SuperSuit and Stable-Baselines3 copy envs this way);
    see :meth:`__getstate__` for how close a copy's physics stays to the original's.

    ``infos`` hold ``pose`` ``(K, 3)`` (the learner's continuous pose), ``captured``
    and ``step`` ``(K,)``; with the lidar observation ``lidar`` ``(K, rays)`` in cells, with a
    tracker ``belief`` ``(K, opponents, W, H)`` (and the Kalman ``belief_mean``, ``belief_cov``).
    """

    metadata = {
        "render_modes": ["human", "rgb_array"],
        "render_fps": RENDER_FPS,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 16,
        role: str = "pursuer",
        opponent: BatchedOpponent | None = None,
        map: str | Path | Map = DEFAULT_MAP,  # noqa: A002 - the documented argument name
        *,
        config: GameConfig | None = None,
        workers: int | str = 1,
        render_mode: str | None = None,
        **settings: Any,
    ) -> None:
        # what a copy is built from
        self._settings = {
            "num_envs": num_envs,
            "role": role,
            "opponent": opponent,
            "map": map,
            "config": config,
            "workers": workers,
            "render_mode": render_mode,
            **settings,
        }
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if config is not None and settings:
            raise ValueError(f"give a config or settings, not both (got {sorted(settings)})")
        config = config if config is not None else GameConfig.make(map, **settings)
        if role in TEAMS:
            role = f"{role}_0"
        if role not in config.agents:
            raise ValueError(f"role must be 'pursuer', 'evader' or one of {list(config.agents)}, got {role!r}")
        self.render_mode = render_mode
        if render_mode == "human":
            from ..window import check_display

            check_display()
        self._window = None
        self._renderer: Any = None
        self.num_envs = int(num_envs)
        self.config = config
        self.role = role
        self.me = config.agents.index(role)
        self._others = np.array([i for i in range(config.n_agents) if i != self.me])
        self.opponent = opponent or _random_opponent
        self.game = Game(config, self.num_envs, workers=workers)
        self.game.cast_lidar_for([self.me])  # the opponents' policies read the grid and poses
        self._lidar = config.observation == "lidar"
        self._continuous = config.continuous_actions
        self.single_observation_space, self.single_action_space = agent_spaces(config)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.np_random = np.random.default_rng()
        self._started = False
        self._obs = np.zeros((self.num_envs, config.n_agents, 4), dtype=np.int64)
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._captured = np.zeros(self.num_envs, dtype=bool)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            # One generator for all K games (they share one world); a list of seeds seeds it jointly.
            self.np_random = np.random.default_rng(seed)
        self._obs = self.game.reset(self.np_random)
        self._started = True
        self._needs_reset[:] = False
        self._captured[:] = False
        if self.render_mode == "human":
            self.render()
        return self._mine(self._obs), self._infos()

    def _mine(self, obs: np.ndarray) -> np.ndarray:
        """The learner's observations, one row per game."""
        if self._lidar:
            return self.game.vector_observation()[:, self.me]
        return obs[:, self.me].copy()

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("step() called before reset()")
        actions = np.asarray(actions)
        others = self.opponent(self._obs[:, self._others], self.game.poses, self.np_random)
        others = np.asarray(others).reshape(self.num_envs, len(self._others))
        restart = np.flatnonzero(self._needs_reset)
        if self._continuous:
            if actions.shape != (self.num_envs, 2) or actions.dtype.kind not in "fiu" or not np.isfinite(actions).all():
                raise ValueError(f"actions must be {self.num_envs} pairs of finite numbers in [-1, 1], got {actions!r}")
            every = np.empty((self.num_envs, self.config.n_agents, 2))
            every[:, self.me] = np.clip(actions, -1.0, 1.0)
            every[:, self._others] = ACTION_COMPONENTS[others]  # the opponents play the paper's actions
        else:
            if actions.shape != (self.num_envs,) or actions.dtype.kind not in "iu":
                raise ValueError(f"actions must be {self.num_envs} integers, got {actions!r}")
            if actions.min() < 0 or actions.max() >= N_ACTIONS:
                raise ValueError(f"actions must be in [0, {N_ACTIONS}), got {actions!r}")
            every = np.empty((self.num_envs, self.config.n_agents), dtype=np.int64)
            every[:, self.me] = actions
            every[:, self._others] = others
        every[restart] = 0  # their actions are ignored: these games start anew after this step
        result = self.game.step(every)
        rewards = result.rewards[:, self.me].copy()
        terminated = result.terminated[:, self.me].copy()
        truncated = result.truncated.copy()
        obs = restart_games(self.game, self.np_random, restart, result.obs)
        if len(restart):
            rewards[restart] = 0.0
            terminated[restart] = False
            truncated[restart] = False
        self._obs = obs
        self._captured = terminated
        # the learner's episode ends at its own termination (or every robot's truncation)
        self._needs_reset = terminated | truncated
        if self.render_mode == "human":
            self.render()
        return self._mine(obs), rewards, terminated, truncated, self._infos()

    def _infos(self) -> dict[str, Any]:
        infos = {
            "pose": self.game.poses[:, self.me].copy(),
            "captured": self._captured.copy(),
            "step": self.game.steps.copy(),
        }
        features = self.game.features()
        if features is not None:  # a sensor with float features: the learner's, one row per game
            infos["features"] = features[:, self.me].copy()
        if self._lidar:  # the lidar's readings in cells
            infos["lidar"] = self.game.lidar()[:, self.me].copy()
        mine = self.game.beliefs_of(self.me)
        if mine is not None:  # a tracker: the learner's beliefs of its opponents, one row per game
            infos.update(mine)  # fresh arrays: indexed out of the game's
        return infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One RGB frame per game (as Gymnasium's ``CartPoleVectorEnv``) when ``render_mode="rgb_array"``;
        with ``"human"``, game 0's frame shown in the window (reset and step call this), and None."""
        if self.render_mode is None:
            return None
        frames = self._frames()
        if self.render_mode == "human":
            if self._window is None:
                from ..window import HumanWindow

                self._window = HumanWindow(f"pursuit_physics: {self.game.map.name}", self.metadata["render_fps"])
            self._window.show(frames[0])
            return None
        return frames

    def _frames(self) -> tuple[np.ndarray, ...]:
        if self._renderer is None:
            from ..render import Renderer  # the renderer is optional at import time

            self._renderer = Renderer(
                self.game.map,
                field_of_view=self.game.field_of_view,
                robot_radius=self.game.world.robot_radius,
                sensor=self.game.sensor,
            )
        poses = self.game.poses
        _, sensed, _ = self.game.observe()
        captured = ~self.game.in_play
        belief, estimate = self.game.drawn_belief(self.me)
        frames = []
        for g in range(self.num_envs):
            self._renderer.reset()  # no trails: one frame per game, from one shared renderer
            frames.append(
                self._renderer.draw(
                    poses[g],
                    sensed=sensed[g],
                    captured=captured[g],
                    step=int(self.game.steps[g]),
                    teams=self.config.teams,
                    belief=None if belief is None else belief[g],
                    estimate=None if estimate is None else (estimate[0][g], estimate[1][g]),
                )
            )
        return tuple(frames)

    def __getstate__(self) -> dict[str, Any]:
        """A pickle or deep copy holds the settings and a :meth:`World.snapshot` of the games (poses,
        velocities, control bodies, step counts), not pymunk objects. Joint and contact impulses
        that pymunk does not expose start anew in the copy, so a game's poses can drift from the
        original's by up to a few hundredths of a cell in contacts until its next reset; the
        discrete observations stayed the same in our measurements (see
        :meth:`~pursuit_physics.world.World.snapshot`). A tracker is copied with its beliefs (a
        plugin's tracker must pickle for that)."""
        state = {
            "settings": self._settings,
            "world": self.game.world.snapshot(),
            "in_play": self.game.in_play.copy(),
            "started": self._started,
            "rng_state": self.np_random.bit_generator.state,
            "obs": self._obs.copy(),
            "needs_reset": self._needs_reset.copy(),
            "captured": self._captured.copy(),
        }
        try:  # pickled once here, so a deep copy does not walk the beliefs a second time
            state["tracker"] = pickle.dumps(self.game.tracker_state())
        except Exception as exc:  # a plugin's tracker that does not pickle: the copy restarts it
            log.warning("tracker %r does not pickle (%s); the copy's trackers start over", self.config.tracker, exc)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["settings"])
        self.game.world.restore(state["world"])
        if "tracker" in state:  # copies from before trackers were copied restart them
            self.game.set_tracker_state(pickle.loads(state["tracker"]))
        in_play = np.array(state["in_play"], dtype=bool)
        in_play.flags.writeable = False  # the game replaces it, never changes it in place
        self.game.in_play = in_play
        self._started = state["started"]
        self.np_random.bit_generator.state = state["rng_state"]
        self._obs = state["obs"]
        self._needs_reset = state["needs_reset"]
        self._captured = state["captured"]

    def close(self, **kwargs: Any) -> None:
        window = getattr(self, "_window", None)
        if window is not None:
            window.close()
            self._window = None
        game = getattr(self, "game", None)  # None when __init__ raised (close also runs from __del__)
        if game is not None:
            game.close()
        super().close(**kwargs)
