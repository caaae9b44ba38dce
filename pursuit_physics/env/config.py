"""The game's settings: one frozen :class:`GameConfig`, validated once, shared by every env, the
trainer, evaluation, rendering and the run folders."""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError, finite_number, whole_number
from ..constants import (
    CAPTURE_DISTANCE,
    DEFAULT_MAP,
    EVADER,
    MAX_STEPS,
    MAX_TEAM,
    N_HEADINGS,
    PURSUER,
    REWARD_CAPTURE,
    REWARD_SENSED,
    REWARD_STEP,
    ROBOT_RADIUS,
    SUBSTEPS,
    agent_names,
)
from ..maps import MAX_CELLS, Map, load_map
from ..sensors import FieldOfView, Sensor, make_sensor, make_tracker
from ..sensors.registry import is_sensor, is_tracker, unknown_sensor, unknown_tracker
from ..world import Drive

OBSERVATIONS = ("grid", "lidar")
"""What the envs can observe (see :attr:`GameSettings.observation`)."""

__all__ = [
    "GAME_SETTINGS",
    "OBSERVATIONS",
    "GameConfig",
    "GameSettings",
    "Rewards",
    "check_game_settings",
    "resolve_map",
]


def resolve_map(game_map: str | Path | Map, robot_radius: float = ROBOT_RADIUS) -> Map:
    """A :class:`Map` from a bundled name, a path or a Map, at the robots' clearance."""
    if isinstance(game_map, Map):
        return game_map.with_clearance(robot_radius)
    if isinstance(game_map, str | Path):
        return load_map(game_map, robot_radius=robot_radius)
    raise ConfigError("map", f"must be a name, a path or a Map, got {type(game_map).__name__}")


@dataclass(frozen=True)
class Rewards:
    """Per-step rewards, each a ``(pursuer, evader)`` pair (the paper's by default).

    Each agent's reward comes from its own sensor: ``step`` every step, plus ``sensed`` while it
    senses an opponent. A captured evader gets ``capture[1]`` instead, and in a step in which
    evaders are captured every pursuer gets ``capture[0]`` for each of them instead (a team
    reward: the pursuer whose centre came close and the others alike).
    """

    step: tuple[float, float] = REWARD_STEP
    sensed: tuple[float, float] = REWARD_SENSED
    capture: tuple[float, float] = REWARD_CAPTURE

    def __post_init__(self) -> None:
        for name in ("step", "sensed", "capture"):
            value = getattr(self, name)
            try:
                pair = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise ConfigError(f"rewards.{name}", f"expected (pursuer, evader) numbers, got {value!r}") from None
            if len(pair) != 2 or not all(math.isfinite(v) and abs(v) <= 1e9 for v in pair):
                raise ConfigError(f"rewards.{name}", f"expected two finite numbers, got {value!r}")
            object.__setattr__(self, name, pair)


@dataclass(frozen=True, eq=False)
class GameSettings:
    """A game's plain settings, its map as a name or path: what a job holds (``TrainConfig.game``) and
    a run folder records. The one declaration of these fields; :class:`GameConfig` is the same
    settings with the map loaded. Construction checks every setting that needs no map."""

    map: str = DEFAULT_MAP
    """bundled map name or path to a map file"""
    pursuers: int = 1
    """robots of the pursuing team"""
    evaders: int = 1
    """robots of the evading team"""
    robot_radius: float = ROBOT_RADIUS
    """robot radius in cells"""
    substeps: int = SUBSTEPS
    """physics steps per action"""
    max_steps: int = MAX_STEPS
    """steps after which an episode is truncated (the paper: 999)"""
    capture_distance: float = CAPTURE_DISTANCE
    """an evader is captured when a pursuer's centre is this close to its own (the paper's code: 1.5)"""
    sensor: str = "binary"
    """sensor: binary (the paper's), range (distance in 5 bins) or a registered plugin's"""
    occlusion: bool = False
    """walls block the sensor (the paper: they do not)"""
    tracker: str = "none"
    """tracker of the unseen opponent, read into the state: none (the paper's), histogram (a Bayes filter on the cells),
    kalman (a constant-velocity Kalman filter), oracle (the true bearing: an upper bound) or a plugin's"""

    observation: str = "grid"
    """what the envs observe: grid (the paper's cell, heading and sensor reading) or lidar (a float vector: own pose
    and speeds, lidar_rays wall distances, the opponents in view and a tracker's estimate)"""
    lidar_rays: int = 16
    """rays of the lidar observation, evenly spaced over 360 degrees from the heading"""
    lidar_range: float = 10.0
    """reach of the lidar rays, in cells (readings are scaled by it)"""
    continuous_actions: bool = False
    """the envs take Box(-1, 1, (2,)) actions, the linear and angular speed as fractions of the drive's maxima,
    instead of the paper's 6"""

    def __post_init__(self) -> None:
        if not isinstance(self.map, str) or not self.map or not self.map.isprintable():
            raise ConfigError("map", f"expected a map name or path, got {self.map!r}")
        for name, value in check_game_settings(self._plain()).items():
            object.__setattr__(self, name, value)

    def _plain(self) -> dict[str, Any]:
        """The settings besides the map, by name."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(GameSettings) if f.name != "map"}

    def config(self, game_map: Map | None = None) -> GameConfig:
        """The game these settings play: on ``game_map`` when given, else on the map they name (loaded
        at the robots' clearance). Validated: a ConfigError names a bad setting, a MapError the map."""
        game_map = game_map if game_map is not None else resolve_map(self.map, self.robot_radius)
        return GameConfig(game_map, **self._plain())


@dataclass(frozen=True, eq=False)
class GameConfig(GameSettings):
    """Everything that defines a game: the map, the teams, the robots, the sensor and the rules.

    Build one with :meth:`make` from plain settings (a map name or path, the sensor by name), as the
    envs take them as keyword arguments, or with :meth:`GameSettings.config`; constructing it
    directly validates it the same way. Bad values raise :class:`~pursuit_physics.config.ConfigError`
    (a ValueError) naming the setting. Its fields are :class:`GameSettings`' (the map loaded), the
    drive and the rewards.
    """

    map: Map  # type: ignore[assignment] - the settings' map, loaded
    """the map, at the robots' clearance"""
    drive: Drive = field(default_factory=Drive)
    """the robots' drive"""
    rewards: Rewards = field(default_factory=Rewards)
    """the reward table"""

    def __post_init__(self) -> None:
        if not isinstance(self.map, Map):
            raise ConfigError("map", f"expected a Map (GameConfig.make loads names and paths), got {self.map!r}")
        set_ = object.__setattr__
        for name, value in check_game_settings({f.name: getattr(self, f.name) for f in _FIELDS}).items():
            set_(self, name, value)
        game_map = self.map.with_clearance(self.robot_radius)
        set_(self, "map", game_map)
        self._check_spawns(game_map)
        # derived once: what every step needs
        set_(self, "_agents", agent_names(self.pursuers, self.evaders))
        teams = np.array([PURSUER] * self.pursuers + [EVADER] * self.evaders)
        set_(self, "_teams", teams)
        set_(self, "_opponents", teams[:, None] != teams[None, :])

    def _check_spawns(self, game_map: Map) -> None:
        """Enough spawn cells for each team, and some pursuer and evader cells farther apart than
        the capture distance (else the robots would start captured)."""
        for team, count in (("pursuer", self.pursuers), ("evader", self.evaders)):
            if len(game_map.spawn[team]) < count:
                raise ConfigError(
                    f"{team}s",
                    f"{count} robots need as many {team} spawn cells, map {game_map.name} has "
                    f"{len(game_map.spawn[team])} free for robots of radius {self.robot_radius:g}",
                )
        cells = set(game_map.spawn["pursuer"]) | set(game_map.spawn["evader"])
        if len(cells) < self.pursuers + self.evaders:
            raise ConfigError(
                "pursuers",
                f"map {game_map.name} has {len(cells)} spawn cells for {self.pursuers + self.evaders} robots",
            )
        if not _spawn_apart(game_map, self.capture_distance):
            raise ConfigError(
                "capture_distance",
                f"no pursuer and evader spawn cells of map {game_map.name} are more than "
                f"{self.capture_distance:g} apart (the robots would start captured)",
            )

    @classmethod
    def make(cls, map: str | Path | Map = DEFAULT_MAP, **settings: Any) -> GameConfig:  # noqa: A002
        """A config from plain settings: ``map`` a bundled name, a path or a :class:`Map`, the others
        as the fields (``rewards`` may also be a mapping of its fields). An unknown setting is
        refused with the nearest known name."""
        for key in settings:
            if key not in GAME_SETTINGS:
                hint = difflib.get_close_matches(key, GAME_SETTINGS, n=1)
                more = f"; did you mean {hint[0]!r}?" if hint else f" (known: {', '.join(GAME_SETTINGS)})"
                raise ConfigError(key, f"unknown game setting{more}")
        radius = finite_number("robot_radius", settings.get("robot_radius", ROBOT_RADIUS), 0.05, 0.5 - 1e-9)
        rewards = settings.get("rewards")
        if isinstance(rewards, dict):
            settings["rewards"] = Rewards(**rewards)
        if settings.get("drive") is None:
            settings.pop("drive", None)
        return cls(resolve_map(map, radius), **settings)

    # ------------------------------------------------------------------ derived

    @property
    def agents(self) -> tuple[str, ...]:
        """``pursuer_0, ..., evader_0, ...``: the order of every robot axis."""
        return self._agents  # type: ignore[attr-defined]

    @property
    def n_agents(self) -> int:
        return self.pursuers + self.evaders

    @property
    def teams(self) -> np.ndarray:
        """``(R,)`` team index of each robot (``PURSUER`` or ``EVADER``)."""
        return self._teams  # type: ignore[attr-defined]

    @property
    def opponents(self) -> np.ndarray:
        """``(R, R)`` bool: robot ``i`` and robot ``j`` are on different teams."""
        return self._opponents  # type: ignore[attr-defined]

    def team_agents(self, team: int | str) -> np.ndarray:
        """Robot indices of a team (``0``/``"pursuer"`` or ``1``/``"evader"``)."""
        index = team if isinstance(team, int) else ("pursuer", "evader").index(team)
        return np.flatnonzero(self.teams == index)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """Each agent's discrete state dimensions ``(W, H, 4, n_z)``: its Q-table is this x 6."""
        return (self.map.width, self.map.height, N_HEADINGS, self.sensor_model.n_values * self.tracker_values)

    @property
    def opponent_slots(self) -> int:
        """The most opponents any robot has: the opponent slots of each lidar observation vector."""
        return max(self.pursuers, self.evaders)

    @property
    def vector_size(self) -> int:
        """Length of each robot's lidar observation vector (see :mod:`~pursuit_physics.sensors.lidar`)."""
        from ..sensors.lidar import lidar_size

        return lidar_size(self.lidar_rays, self.opponent_slots, self.tracker != "none")

    @property
    def tracker_values(self) -> int:
        """How many readings the tracker adds per sensor reading (1 without a tracker)."""
        n = self.__dict__.get("_tracker_values")
        if n is None:
            tracker = make_tracker(self.tracker)
            n = 1 if tracker is None else tracker.n_values
            object.__setattr__(self, "_tracker_values", n)
        return n

    @property
    def sensor_model(self) -> Sensor:
        """The sensor instance of this game (built once from the registry; not pickled)."""
        sensor = self.__dict__.get("_sensor_model")
        if sensor is None:
            sensor = make_sensor(self.sensor)
            object.__setattr__(self, "_sensor_model", sensor)
        return sensor

    @property
    def field_of_view(self) -> FieldOfView:
        """The front field of view: what counts as seeing an opponent (range, angle, occlusion)."""
        return FieldOfView(self.occlusion)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_sensor_model", None)  # a plugin's class may not unpickle elsewhere: rebuilt on use
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    def replace(self, **changes: Any) -> GameConfig:
        """A copy with some settings changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def settings(self) -> dict[str, Any]:
        """The settings as plain JSON values (the map by name; the drive and rewards as mappings)."""
        out: dict[str, Any] = {"map": self.map.name}
        for f in dataclasses.fields(self):
            if f.name != "map":
                value = getattr(self, f.name)
                out[f.name] = dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
        return out


_FIELDS = [f for f in dataclasses.fields(GameConfig) if f.name != "map"]
GAME_SETTINGS: tuple[str, ...] = tuple(f.name for f in _FIELDS)
"""The keyword settings every env takes besides ``map`` (the fields of :class:`GameConfig`)."""


def check_game_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """Check the settings of a game that do not need its map (any subset of :data:`GAME_SETTINGS`);
    return them normalized (plain ints, floats and bools). Raises :class:`ConfigError` naming the
    first bad one. The job configs check their game settings with this, before any map is loaded."""
    out = dict(settings)
    checks = {
        "pursuers": lambda v: whole_number("pursuers", v, 1, MAX_TEAM),
        "evaders": lambda v: whole_number("evaders", v, 1, MAX_TEAM),
        "robot_radius": lambda v: finite_number("robot_radius", v, 0.05, 0.5 - 1e-9),
        "substeps": lambda v: whole_number("substeps", v, 2, 1000),
        "max_steps": lambda v: whole_number("max_steps", v, 1, 1_000_000),
    }
    for name, check in checks.items():
        if name in out:
            out[name] = check(out[name])
    if "capture_distance" in out:
        # more than the robots' diameter, else they would touch before capture
        low = 2 * out.get("robot_radius", ROBOT_RADIUS)
        out["capture_distance"] = finite_number(
            "capture_distance", out["capture_distance"], low, MAX_CELLS * math.sqrt(2), low_open=True
        )
    if "sensor" in out and not is_sensor(out["sensor"]):
        raise ConfigError("sensor", unknown_sensor(out["sensor"]))
    if "tracker" in out and not is_tracker(out["tracker"]):
        raise ConfigError("tracker", unknown_tracker(out["tracker"]))
    if "observation" in out and out["observation"] not in OBSERVATIONS:
        raise ConfigError("observation", f"must be one of {', '.join(OBSERVATIONS)}, got {out['observation']!r}")
    if "lidar_rays" in out:
        out["lidar_rays"] = whole_number("lidar_rays", out["lidar_rays"], 1, 4096)
    if "lidar_range" in out:
        out["lidar_range"] = finite_number("lidar_range", out["lidar_range"], 0.0, MAX_CELLS * 2.0, low_open=True)
    if "continuous_actions" in out:
        if not isinstance(out["continuous_actions"], bool | np.bool_):
            raise ConfigError("continuous_actions", f"must be true or false, got {out['continuous_actions']!r}")
        out["continuous_actions"] = bool(out["continuous_actions"])
    if "occlusion" in out:
        if not isinstance(out["occlusion"], bool | np.bool_):
            raise ConfigError("occlusion", f"must be true or false, got {out['occlusion']!r}")
        out["occlusion"] = bool(out["occlusion"])
    if "drive" in out and not isinstance(out["drive"], Drive):
        raise ConfigError("drive", f"expected a Drive, got {out['drive']!r}")
    if "rewards" in out and not isinstance(out["rewards"], Rewards):
        raise ConfigError("rewards", f"expected a Rewards, got {out['rewards']!r}")
    return out


def _spawn_apart(game_map: Map, distance: float) -> bool:
    """Whether some pursuer and evader spawn cells are more than ``distance`` apart.

    The largest distance between two point sets is reached between corners of their convex
    hulls, so only those are compared: a few hundred cells on any map, not cells x cells.
    """
    import cv2

    def hull(cells: list[tuple[int, int]]) -> np.ndarray:
        points = np.array(cells, dtype=np.float32).reshape(-1, 1, 2)
        return cv2.convexHull(points).reshape(-1, 2).astype(np.float64)

    p, e = hull(game_map.spawn["pursuer"]), hull(game_map.spawn["evader"])
    return bool((np.linalg.norm(p[:, None, :] - e[None, :, :], axis=2) > distance).any())
