"""The two-player game as a PettingZoo ParallelEnv."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..constants import AGENTS, CAPTURE_DISTANCE, DEFAULT_MAP, MAX_STEPS, N_ACTIONS, ROBOT_RADIUS, SUBSTEPS
from ..maps import Map
from ..world import Drive
from .core import Game, resolve_map

__all__ = ["PursuitEvasionEnv", "RENDER_FPS", "resolve_map"]

RENDER_FPS = 10


class PursuitEvasionEnv(ParallelEnv):
    """One pursuer against one evader: two differential-drive robots in a pymunk world.

    ## Description

    The game of "Reinforcement Learning in Pursuit-Evasion Games", made physical.
    Two circular differential-drive robots move among the walls of a map; the
    pursuer tries to catch the evader. Neither knows the other's position: each
    sees only its own grid cell, heading bin and a front sensor that tells whether
    the other robot is in view. The robots are pymunk rigid bodies, driven through
    joints with finite force, so walls push back and robots slide along them.

    ## Action Space

    ``Discrete(6)`` per agent, in the paper's order
    (:class:`~pursuit_physics.constants.Action`):

    | Num | Action             | linear (cells) | angular (quarter turns) |
    |-----|--------------------|----------------|-------------------------|
    | 0   | stop               | 0              | 0                       |
    | 1   | forward            | 1              | 0                       |
    | 2   | turn left          | 0              | +1                      |
    | 3   | turn right         | 0              | -1                      |
    | 4   | move and turn left | 1              | +1 (a true arc)         |
    | 5   | move and turn right| 1              | -1 (a true arc)         |

    ## Observation Space

    ``MultiDiscrete([W, H, 4, n_z])`` per agent, the agent's own state:

    | Num | Observation | Min | Max     | Meaning                                              |
    |-----|-------------|-----|---------|------------------------------------------------------|
    | 0   | x cell      | 0   | W - 1   | floor of the x position, clipped into the grid       |
    | 1   | y cell      | 0   | H - 1   | floor of the y position                              |
    | 2   | heading bin | 0   | 3       | nearest of 0, 90, 180, 270 degrees (0 = +x)          |
    | 3   | sensor z    | 0   | n_z - 1 | binary: 0 = other robot sensed, 1 = not sensed;      |
    |     |             |     |         | range: distance bin 0-4 when sensed, 5 when not      |

    The sensor sees the other robot's centre within range 5 and inside the
    180-degree field of view around the heading; with ``occlusion=True`` walls
    block it. ``infos[agent]`` holds the continuous ``pose`` ``(x, y, theta)``
    (theta in radians), ``captured``, ``sensed``, ``distance`` and ``step``.

    ## Rewards

    Per step, for each agent, from its own sensor:

    | event                    | pursuer | evader |
    |--------------------------|---------|--------|
    | no capture               | -1      | +1     |
    | its sensor sees the other| +2      | -2     |
    | capture (replaces both)  | +100    | -100   |

    ## Starting State

    Each robot at rest at the centre of a random spawn cell of its own (a
    random free cell of the largest connected region where the map names no
    spawn cells), heading a random one of the four; never within
    ``capture_distance`` of each other.

    ## Episode End

    * Termination: capture, when the robots' centres are at most
      ``capture_distance`` apart after a step.
    * Truncation: ``max_steps`` steps without capture.

    ## Copies

    ``pickle`` and ``copy.deepcopy`` work (SuperSuit's vector wrappers copy envs this way). A
    copy rebuilds the world and replays the current episode from its start, so it continues
    exactly, pose for pose, as the original does.

    ## Arguments

    * ``map``: bundled map name, path to a map file, or a :class:`~pursuit_physics.maps.Map` (default ``"paper"``).
    * ``robot_radius``: robot radius in cells (0.3).
    * ``substeps``: physics steps per action (10).
    * ``max_steps``: truncation length (999).
    * ``capture_distance``: capture radius between centres (1.5).
    * ``sensor``: ``"binary"`` or ``"range"``.
    * ``occlusion``: walls block the sensor (False, as in the paper).
    * ``render_mode``: ``None`` or ``"rgb_array"``.

    ```python
    from pursuit_physics import PursuitEvasionEnv
    env = PursuitEvasionEnv(map="paper")
    obs, infos = env.reset(seed=0)
    obs, rewards, terminations, truncations, infos = env.step({"pursuer": 1, "evader": 2})
    ```
    """

    metadata = {
        "name": "pursuit_evasion_v0",
        "render_modes": ["rgb_array"],
        "render_fps": RENDER_FPS,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        map: str | Path | Map = DEFAULT_MAP,  # noqa: A002 - the documented argument name
        robot_radius: float = ROBOT_RADIUS,
        substeps: int = SUBSTEPS,
        max_steps: int = MAX_STEPS,
        capture_distance: float = CAPTURE_DISTANCE,
        sensor: str = "binary",
        occlusion: bool = False,
        render_mode: str | None = None,
        drive: Drive | None = None,
    ) -> None:
        self._settings = {k: v for k, v in locals().items() if k != "self"}  # what a copy is built from
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.game = Game.from_settings(
            map, 1, robot_radius, substeps, max_steps, capture_distance, sensor, occlusion, drive
        )
        self.map = self.game.map
        self.render_mode = render_mode
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._obs_space = spaces.MultiDiscrete(list(self.game.shape))
        self._act_space = spaces.Discrete(N_ACTIONS)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}
        w, h = self.map.width, self.map.height
        self.state_space = spaces.Box(
            low=np.array([[0.0, 0.0, -np.pi]] * 2), high=np.array([[w, h, np.pi]] * 2), dtype=np.float64
        )
        """Space of :meth:`state`: both robots' ``(x, y, theta)``."""
        self.np_random = np.random.default_rng()
        self._returns = np.zeros(2)
        self._last: dict[str, Any] = {}
        self._renderer: Any = None
        # What a copy needs to replay this episode exactly: the generator before its reset, its actions.
        self._reset_rng_state: dict[str, Any] | None = None
        self._actions: list[np.ndarray] = []

    def __getstate__(self) -> dict[str, Any]:
        """A pickle or deep copy holds the settings and the episode so far (its start and its
        actions), not pymunk objects: the copy rebuilds the world and replays the episode, so it
        continues exactly as the original does. The renderer's trails are not copied."""
        return {
            "settings": self._settings,
            "reset_rng_state": self._reset_rng_state,
            "actions": np.array(self._actions, dtype=np.int64).reshape(-1, 1, 2),
            "rng_state": self.np_random.bit_generator.state,
            "agents": list(self.agents),
            "returns": self._returns.copy(),
            "last": dict(self._last),
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["settings"])
        if state["reset_rng_state"] is not None:
            self.np_random.bit_generator.state = state["reset_rng_state"]
            self._reset_rng_state = state["reset_rng_state"]
            self.game.reset(self.np_random)
            for chosen in state["actions"]:
                self.game.step(chosen)
            self._actions = list(state["actions"])
        self.np_random.bit_generator.state = state["rng_state"]
        self.agents = state["agents"]
        self._returns = state["returns"]
        self._last = state["last"]

    def observation_space(self, agent: str) -> spaces.MultiDiscrete:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self.action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self._reset_rng_state = self.np_random.bit_generator.state
        self._actions = []
        self.game.reset(self.np_random)
        obs, sensed, distance = self.game.observe()
        self.agents = list(self.possible_agents)
        self._returns[:] = 0.0
        self._last = {"captured": False, "sensed": sensed[0], "distance": float(distance[0])}
        if self._renderer is not None:
            self._renderer.reset()
        return self._obs(obs), self._infos(False, sensed[0], float(distance[0]))

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        chosen = np.empty((1, 2), dtype=np.int64)
        for i, agent in enumerate(self.possible_agents):
            if agent not in actions:
                raise ValueError(f"missing action for {agent!r}; got actions for {sorted(actions)}")
            chosen[0, i] = _action(agent, actions[agent])
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise ValueError(f"unknown agent(s) {sorted(unknown)}; agents are {self.possible_agents}")
        result = self.game.step(chosen)
        self._actions.append(chosen)
        captured = bool(result.captured[0])
        truncated = bool(result.truncated[0])
        self._returns += result.rewards[0]
        self._last = {"captured": captured, "sensed": result.sensed[0], "distance": float(result.distance[0])}
        obs = self._obs(result.obs)
        rewards = {a: float(result.rewards[0, i]) for i, a in enumerate(self.possible_agents)}
        terminations = {a: captured for a in self.possible_agents}
        truncations = {a: truncated for a in self.possible_agents}
        infos = self._infos(captured, result.sensed[0], float(result.distance[0]))
        if captured or truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def _obs(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {a: obs[0, i].copy() for i, a in enumerate(self.possible_agents)}

    def _infos(self, captured: bool, sensed: np.ndarray, distance: float) -> dict[str, dict[str, Any]]:
        poses = self.game.poses[0]
        step = int(self.game.steps[0])
        return {
            a: {
                "pose": poses[i].copy(),
                "captured": captured,
                "sensed": bool(sensed[i]),
                "distance": distance,
                "step": step,
            }
            for i, a in enumerate(self.possible_agents)
        }

    def state(self) -> np.ndarray:
        """The continuous poses ``(2, 3)`` of both robots (see ``state_space``)."""
        return self.game.poses[0].copy()

    def render(self) -> np.ndarray | None:
        """An RGB frame of the current state when ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from ..render import Renderer  # the renderer is optional at import time

            self._renderer = Renderer(self.map, sensor=self.game.sensor, robot_radius=self.game.world.robot_radius)
        return self._renderer.draw(
            self.game.poses[0],
            sensed=self._last.get("sensed"),
            captured=self._last.get("captured", False),
            step=int(self.game.steps[0]),
            returns=self._returns,
        )

    def close(self) -> None:
        self._renderer = None


def _action(agent: str, value: Any) -> int:
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"action for {agent!r} must be an integer in [0, {N_ACTIONS}), got {value!r}")
    if not 0 <= int(value) < N_ACTIONS:
        raise ValueError(f"action for {agent!r} must be in [0, {N_ACTIONS}), got {value}")
    return int(value)
