"""The game as a PettingZoo ParallelEnv: pursuer_0, ..., evader_0, ..."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..constants import ACTION_COMPONENTS, DEFAULT_MAP, N_ACTIONS, RENDER_FPS
from ..maps import Map
from .config import GameConfig
from .core import Game

__all__ = ["PursuitEvasionEnv", "RENDER_FPS", "agent_spaces"]


def agent_spaces(config: GameConfig) -> tuple[spaces.Space, spaces.Space]:
    """One agent's ``(observation, action)`` spaces in a game: ``MultiDiscrete([W, H, 4, n_z])`` or, with
    ``observation="lidar"``, ``Box(-1, 1, (D,))``; ``Discrete(6)`` or, with ``continuous_actions``,
    ``Box(-1, 1, (2,))``. Every env and the deep learners' env take theirs from here."""
    if config.observation == "lidar":
        observation: spaces.Space = spaces.Box(-1.0, 1.0, (config.vector_size,), np.float32)
    else:
        observation = spaces.MultiDiscrete(list(config.shape))
    action = spaces.Box(-1.0, 1.0, (2,), np.float32) if config.continuous_actions else spaces.Discrete(N_ACTIONS)
    return observation, action


class PursuitEvasionEnv(ParallelEnv):
    """Pursuers against evaders: differential-drive robots in a pymunk world (one against one by default).

    ## Description

    The game of "Reinforcement Learning in Pursuit-Evasion Games", made physical, and
    extended to teams (the paper's future work). Circular differential-drive robots move
    among the walls of a map; the pursuers try to catch the evaders. No agent knows where
    the others are: each sees only its own grid cell, heading bin and a front sensor that
    tells whether an opponent is in view. The robots are pymunk rigid bodies, driven
    through joints with finite force, so walls push back and robots slide along walls and
    push each other. Agents are ``pursuer_0 ... pursuer_{N-1}, evader_0 ... evader_{M-1}``.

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

    With ``continuous_actions=True``: ``Box(-1, 1, (2,))`` per agent, the commanded linear and
    angular speed as fractions of the drive's maxima (one cell and a quarter turn per step), scaled
    down to the wheels' limit as the discrete actions are; an integer is still taken as the paper's
    action (its command is the row above), which is how the baselines play.

    ## Observation Space

    ``MultiDiscrete([W, H, 4, n_z])`` per agent, the agent's own state:

    | Num | Observation | Min | Max     | Meaning                                              |
    |-----|-------------|-----|---------|------------------------------------------------------|
    | 0   | x cell      | 0   | W - 1   | floor of the x position, clipped into the grid       |
    | 1   | y cell      | 0   | H - 1   | floor of the y position                              |
    | 2   | heading bin | 0   | 3       | nearest of 0, 90, 180, 270 degrees (0 = +x)          |
    | 3   | sensor z    | 0   | n_z - 1 | binary: 0 = an opponent sensed, 1 = none sensed;     |
    |     |             |     |         | range: distance bin 0-4 of the nearest one sensed,   |
    |     |             |     |         | 5 when none is                                       |

    With ``observation="lidar"``: ``Box(-1, 1, (D,))`` float32 per agent: its own pose
    ``(x / W, y / H, cos, sin)``, forward and angular speed over the drive's maxima, ``lidar_rays``
    (16) wall distances over ``lidar_range`` (10 cells), evenly spaced over 360 degrees from the
    heading counter-clockwise, then per opponent slot (in view first, nearest first) in view,
    distance over the sensor range and bearing over pi, and with a tracker its estimate's offset
    (ahead, left) over the map's diagonal and confidence bit
    (:func:`~pursuit_physics.sensors.lidar.lidar_layout` names every entry). ``infos[agent]["lidar"]``
    holds the readings in cells.

    The sensor sees an opponent's centre within range 5 and inside the 180-degree
    field of view around the heading; with ``occlusion=True`` walls block it.
    Teammates are not sensed. ``infos[agent]`` holds the continuous ``pose``
    ``(x, y, theta)`` (theta in radians), ``captured`` (for an evader: it was caught;
    for a pursuer: every evader was), ``sensed``, ``distance`` (to the nearest
    opponent still in the game), ``evaders_captured`` and ``step``; with a sensor that has
    float features (``Sensor.n_features``), also ``features``, the agent's own ``(n_features,)``.

    With a tracker (``tracker="histogram"``, ``"kalman"`` or ``"oracle"``) each agent keeps a
    belief over where each opponent is, and the sensor reading ``z`` becomes
    ``sensor_z * 8 + tracker_z``: the tracker's reading is ``2 * sector + confident``, the bearing
    sector of its estimate relative to the heading (0 ahead, 1 left, 2 behind, 3 right) and whether
    the opponent is within 1.5 cells of it with probability at least a half. ``infos[agent]``
    then also holds ``belief``, an ``(opponents, W, H)`` array that sums to 1 per opponent and is
    0 on cells no robot's centre can be in; a Kalman tracker adds ``belief_mean`` ``(opponents, 2)``
    and ``belief_cov`` ``(opponents, 2, 2)``.

    ## Rewards

    Per step, for each agent, from its own sensor:

    | event                              | pursuer       | evader |
    |------------------------------------|---------------|--------|
    | no capture                         | -1            | +1     |
    | its sensor sees an opponent        | +2            | -2     |
    | capture (replaces both)            | +100 each     | -100   |

    An evader is captured when any pursuer's centre is within ``capture_distance`` of
    its own; it gets -100 and *every* pursuer gets +100 for each evader captured in that
    step (a team reward), instead of their step and sensor rewards. ``rewards`` changes
    the table (:class:`~pursuit_physics.env.config.Rewards`).

    ## Starting State

    Each robot at rest at the centre of a random spawn cell of its team (a random free
    cell of the largest connected region where the map names no spawn cells), heading a
    random one of the four; every robot in a cell of its own, and no pursuer within
    ``capture_distance`` of an evader.

    ## Episode End

    * Termination, per agent: a captured evader terminates and leaves the game (its
      body leaves the world and it is removed from ``agents``); the game goes on
      while evaders are left. When the last evader is captured every pursuer terminates.
    * Truncation: ``max_steps`` steps with evaders left truncates every agent in the game.

    Actions given for agents no longer in ``agents`` are ignored.

    ## Copies

    ``pickle`` and ``copy.deepcopy`` work (SuperSuit's vector wrappers copy envs this way). A
    copy rebuilds the world and replays the current episode from its start, so it continues
    exactly, pose for pose, as the original does.

    ## Arguments

    * ``map``: bundled map name, path to a map file, or a :class:`~pursuit_physics.maps.Map` (default ``"paper"``).
    * ``pursuers``, ``evaders``: team sizes (1 and 1).
    * ``robot_radius``: robot radius in cells (0.3).
    * ``substeps``: physics steps per action (10).
    * ``max_steps``: truncation length (999).
    * ``capture_distance``: capture radius between centres (1.5).
    * ``sensor``: ``"binary"`` or ``"range"``.
    * ``occlusion``: walls block the sensor (False, as in the paper).
    * ``tracker``: ``"none"`` (the paper's), ``"histogram"``, ``"kalman"``, ``"oracle"`` or a plugin's.
    * ``observation``: ``"grid"`` (the paper's) or ``"lidar"``; ``lidar_rays`` (16), ``lidar_range`` (10).
    * ``continuous_actions``: ``Box(-1, 1, (2,))`` actions instead of the paper's 6 (False).
    * ``drive``, ``rewards``: the robots' :class:`~pursuit_physics.world.Drive` and the reward table.
    * ``config``: a :class:`~pursuit_physics.env.config.GameConfig` instead of the settings above.
    * ``render_mode``: ``None``, ``"rgb_array"`` (``render()`` returns the frame) or ``"human"``
      (a matplotlib window shows every reset and step; refused in one line without a display).

    ```python
    from pursuit_physics import PursuitEvasionEnv
    env = PursuitEvasionEnv(map="paper", pursuers=2)
    obs, infos = env.reset(seed=0)
    obs, rewards, terminations, truncations, infos = env.step({"pursuer_0": 1, "pursuer_1": 2, "evader_0": 1})
    ```
    """

    metadata = {
        "name": "pursuit_evasion_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": RENDER_FPS,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        map: str | Path | Map = DEFAULT_MAP,  # noqa: A002 - the documented argument name
        *,
        config: GameConfig | None = None,
        render_mode: str | None = None,
        **settings: Any,
    ) -> None:
        # what a copy is built from
        self._settings = {"map": map, "config": config, "render_mode": render_mode, **settings}
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if config is not None and settings:
            raise ValueError(f"give a config or settings, not both (got {sorted(settings)})")
        self.config = config if config is not None else GameConfig.make(map, **settings)
        self.game = Game(self.config, 1)
        self.map = self.game.map
        self.render_mode = render_mode
        if render_mode == "human":
            from ..window import check_display

            check_display()
        self._window = None
        self.possible_agents = list(self.config.agents)
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._agent_set = frozenset(self.possible_agents)
        self._pursuer_rows = self.config.team_agents("pursuer")
        self._lidar = self.config.observation == "lidar"
        self._continuous = self.config.continuous_actions
        self._obs_space, self._act_space = agent_spaces(self.config)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}
        w, h, r = self.map.width, self.map.height, self.config.n_agents
        self.state_space = spaces.Box(
            low=np.array([[0.0, 0.0, -np.pi]] * r), high=np.array([[w, h, np.pi]] * r), dtype=np.float64
        )
        """Space of :meth:`state`: every robot's ``(x, y, theta)``, in agent order."""
        self.np_random = np.random.default_rng()
        self._returns = np.zeros(r)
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
            "actions": list(self._actions),
            "rng_state": self.np_random.bit_generator.state,
            "agents": list(self.agents),
            "returns": self._returns.copy(),
            "last": dict(self._last),
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        settings = dict(state["settings"])
        self.__init__(settings.pop("map"), **settings)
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
        obs = self.game.reset(self.np_random)
        _, sensed, distance = self.game.observe()
        self.agents = list(self.possible_agents)
        self._returns[:] = 0.0
        self._last = {"captured": np.zeros(self.config.n_agents, dtype=bool), "sensed": sensed[0]}
        if self._renderer is not None:
            self._renderer.reset()
        if self.render_mode == "human":
            self.render()
        return self._obs(obs, self.agents), self._infos(self.agents, self._last["captured"], sensed[0], distance[0])

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        if not self._agent_set.issuperset(actions):
            unknown = set(actions) - self._agent_set
            raise ValueError(f"unknown agent(s) {sorted(unknown)}; agents are {self.possible_agents}")
        index = self._index
        for agent in self.agents:
            if agent not in actions:
                raise ValueError(f"missing action for {agent!r}; got actions for {sorted(actions)}")
        if self._continuous:
            chosen_array = np.zeros((1, self.config.n_agents, 2))  # the captured stand still
            for agent in self.agents:
                chosen_array[0, index[agent]] = _command(agent, actions[agent])
        else:
            chosen = [0] * self.config.n_agents  # the captured keep "no-op": the world ignores them
            for agent in self.agents:
                chosen[index[agent]] = _action(agent, actions[agent])
            chosen_array = np.array([chosen], dtype=np.int64)
        playing = self.agents
        result = self.game.step(chosen_array)
        self._actions.append(chosen_array)
        truncated = bool(result.truncated[0])
        finished = truncated or bool(result.captured[0])
        self._returns += result.rewards[0]
        captured = ~result.in_play[0]
        captured[self._pursuer_rows] = bool(result.captured[0])
        self._last = {"captured": captured, "sensed": result.sensed[0]}
        reward_row, terminated_row = result.rewards[0].tolist(), result.terminated[0].tolist()
        rewards = {a: reward_row[index[a]] for a in playing}
        terminations = {a: terminated_row[index[a]] for a in playing}
        truncations = dict.fromkeys(playing, truncated)
        obs = self._obs(result.obs, playing)
        infos = self._infos(playing, captured, result.sensed[0], result.distance[0])
        self.agents = [] if finished else [a for a in playing if not terminations[a]]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _obs(self, obs: np.ndarray, agents: list[str]) -> dict[str, np.ndarray]:
        if self._lidar:
            obs = self.game.vector_observation()
        rows = list(obs[0].copy())  # one copy, a row (its own view) per agent
        return {a: rows[self._index[a]] for a in agents}

    def _infos(
        self, agents: list[str], captured: np.ndarray, sensed: np.ndarray, distance: np.ndarray
    ) -> dict[str, dict[str, Any]]:
        poses = list(self.game.poses[0].copy())
        step = int(self.game.steps[0])
        n_captured = self.config.n_agents - int(np.count_nonzero(self.game.in_play[0]))
        captured, sensed, distance = captured.tolist(), sensed.tolist(), distance.tolist()
        infos = {
            a: {
                "pose": poses[i],
                "captured": captured[i],
                "sensed": sensed[i],
                "distance": distance[i],
                "evaders_captured": n_captured,
                "step": step,
            }
            for a in agents
            for i in (self._index[a],)
        }
        features = self.game.features()
        if features is not None:  # a sensor with float features: each agent's own
            for a in agents:
                infos[a]["features"] = features[0, self._index[a]].copy()
        if self._lidar:  # the lidar's readings in cells
            lidar = self.game.lidar()[0]
            for a in agents:
                infos[a]["lidar"] = lidar[self._index[a]].copy()
        if self.game.tracker is not None:  # each agent's beliefs of its opponents
            for a in agents:
                for key, value in self.game.beliefs_of(self._index[a]).items():
                    infos[a][key] = value[0]  # a fresh array: indexed out of the game's
        return infos

    def state(self) -> np.ndarray:
        """The continuous poses ``(R, 3)`` of every robot, in agent order (see ``state_space``);
        a captured evader stays where it was caught."""
        return self.game.poses[0].copy()

    def render(self) -> np.ndarray | None:
        """An RGB frame of the current state when ``render_mode="rgb_array"``; with ``"human"``, the
        frame shown in the window (reset and step call this themselves), and None."""
        if self.render_mode is None:
            return None
        frame = self._frame()
        if self.render_mode == "human":
            if self._window is None:
                from ..window import HumanWindow

                self._window = HumanWindow(f"pursuit_physics: {self.map.name}", self.metadata["render_fps"])
            self._window.show(frame)
            return None
        return frame

    def _frame(self) -> np.ndarray:
        if self._renderer is None:
            from ..render import Renderer  # the renderer is optional at import time

            self._renderer = Renderer(
                self.map,
                field_of_view=self.game.field_of_view,
                robot_radius=self.config.robot_radius,
                sensor=self.game.sensor,
            )
        belief, estimate = self.game.drawn_belief()
        return self._renderer.draw(
            self.game.poses[0],
            sensed=self._last.get("sensed"),
            captured=self._last.get("captured"),
            step=int(self.game.steps[0]),
            returns=self._returns,
            teams=self.config.teams,
            belief=None if belief is None else belief[0],
            estimate=None if estimate is None else (estimate[0][0], estimate[1][0]),
        )

    def close(self) -> None:
        self._renderer = None
        if self._window is not None:
            self._window.close()
            self._window = None


def _command(agent: str, value: Any) -> np.ndarray:
    """A continuous action: ``(linear, angular)`` in [-1, 1] (clipped), or one of the paper's actions
    as an integer (its command, as the baselines play)."""
    if isinstance(value, int | np.integer) and not isinstance(value, bool):
        return ACTION_COMPONENTS[_action(agent, value)]
    command = np.asarray(value, dtype=np.float64) if not isinstance(value, str) else None
    if command is None or command.shape != (2,) or not np.isfinite(command).all():
        raise ValueError(f"action for {agent!r} must be two finite numbers (linear, angular) in [-1, 1], got {value!r}")
    return np.clip(command, -1.0, 1.0)


def _action(agent: str, value: Any) -> int:
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"action for {agent!r} must be an integer in [0, {N_ACTIONS}), got {value!r}")
    if not 0 <= int(value) < N_ACTIONS:
        raise ValueError(f"action for {agent!r} must be in [0, {N_ACTIONS}), got {value}")
    return int(value)
