"""The rules of the game over K batched games: spawning, sensing, rewards, capture, truncation.

This is the one implementation of the game's rules. The PettingZoo env (K = 1),
the Gymnasium wrappers, the vector env and the trainers all step a :class:`Game`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import ConfigError
from ..constants import (
    CAPTURE_DISTANCE,
    MAX_STEPS,
    N_HEADINGS,
    QUARTER_TURN,
    REWARD_CAPTURE,
    REWARD_SENSED,
    REWARD_STEP,
    ROBOT_RADIUS,
    SUBSTEPS,
)
from ..discrete import Sensor, observe
from ..maps import Map, load_map
from ..world import Drive, PhysicsWorkers, World

__all__ = ["EpisodeSlots", "Game", "StepResult", "check_rules", "resolve_map", "step_rewards"]

_REWARD_STEP = np.array(REWARD_STEP)
_REWARD_SENSED = np.array(REWARD_SENSED)
_REWARD_CAPTURE = np.array(REWARD_CAPTURE)


def resolve_map(game_map: str | Path | Map, robot_radius: float = ROBOT_RADIUS) -> Map:
    """A :class:`Map` from a bundled name, a path or a Map."""
    if isinstance(game_map, Map):
        return game_map.with_clearance(robot_radius)
    if isinstance(game_map, str | Path):
        return load_map(game_map, robot_radius=robot_radius)
    raise ValueError(f"map must be a name, a path or a Map, got {type(game_map).__name__}")


def check_rules(game_map: Map, robot_radius: float, max_steps: int, capture_distance: float) -> Map:
    """Check that the rules can be played on a map; return the map at the robots' clearance.

    Raises :class:`~pursuit_physics.config.ConfigError` (a ValueError) naming the setting, or
    :class:`~pursuit_physics.maps.MapError` when no spawn cell is free for robots of that radius.
    """
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) or max_steps < 1:
        raise ConfigError("max_steps", f"must be a positive integer, got {max_steps!r}")
    if not capture_distance > 2 * robot_radius:
        raise ConfigError(
            "capture_distance", f"must exceed the robots' diameter {2 * robot_radius:g}, got {capture_distance!r}"
        )
    game_map = game_map.with_clearance(robot_radius)
    if not _spawn_apart(game_map, float(capture_distance)):
        raise ConfigError(
            "capture_distance",
            f"no pursuer and evader spawn cells of map {game_map.name} are more than {capture_distance:g} "
            "apart (the robots would start captured)",
        )
    return game_map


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


def step_rewards(sensed: np.ndarray, captured: np.ndarray) -> np.ndarray:
    """Per-step rewards ``(K, 2)`` (pursuer, evader) from each agent's own sensor and capture.

    No capture: pursuer -1, evader +1, plus +2 / -2 for an agent whose own sensor
    sees the other robot. Capture: +100 / -100 instead.
    """
    sensed = np.asarray(sensed, dtype=bool)
    rewards = _REWARD_STEP + np.where(sensed, _REWARD_SENSED, 0.0)
    return np.where(np.asarray(captured, dtype=bool)[..., None], _REWARD_CAPTURE, rewards)


@dataclass
class StepResult:
    """What one step of K games produced (arrays with a leading K axis)."""

    obs: np.ndarray
    """``(K, 2, 4)`` discrete observations ``(x, y, heading, z)`` per agent."""
    rewards: np.ndarray
    """``(K, 2)`` rewards (pursuer, evader)."""
    captured: np.ndarray
    """``(K,)`` the step ended in capture (termination)."""
    truncated: np.ndarray
    """``(K,)`` the step reached ``max_steps`` without capture."""
    sensed: np.ndarray
    """``(K, 2)`` each agent's sensor sees the other robot."""
    distance: np.ndarray
    """``(K,)`` centre distance between the two robots."""


class Game:
    """K independent pursuit-evasion games: a :class:`World` plus the discrete abstraction and rules.

    Args:
        game_map: the map.
        n_games: K.
        robot_radius: robot radius in cells.
        substeps: physics steps per action.
        max_steps: steps after which an episode is truncated.
        capture_distance: capture when the centres are at most this far apart.
        sensor: the sensor model (see :class:`~pursuit_physics.discrete.Sensor`).
        drive: drive parameters of the robots.
        offsets: world-space origin of each game (see :class:`~pursuit_physics.world.World`).
        workers: processes that step the physics (see :class:`~pursuit_physics.world.World`);
            the results do not depend on it. Call :meth:`close` when done.
    """

    def __init__(
        self,
        game_map: Map,
        n_games: int = 1,
        robot_radius: float = ROBOT_RADIUS,
        substeps: int = SUBSTEPS,
        max_steps: int = MAX_STEPS,
        capture_distance: float = CAPTURE_DISTANCE,
        sensor: Sensor | None = None,
        drive: Drive | None = None,
        offsets: np.ndarray | None = None,
        workers: int | str | PhysicsWorkers = 1,
    ) -> None:
        self.map = check_rules(game_map, robot_radius, max_steps, capture_distance)
        self.world = World(self.map, n_games, robot_radius, substeps, drive, offsets, workers=workers)
        self.sensor = sensor or Sensor()
        self.n_games = n_games
        self.max_steps = int(max_steps)
        self.capture_distance = float(capture_distance)
        self._spawn = [np.array(self.map.spawn[a], dtype=np.float64) + 0.5 for a in ("pursuer", "evader")]

    @classmethod
    def from_settings(
        cls,
        game_map: str | Path | Map,
        n_games: int = 1,
        robot_radius: float = ROBOT_RADIUS,
        substeps: int = SUBSTEPS,
        max_steps: int = MAX_STEPS,
        capture_distance: float = CAPTURE_DISTANCE,
        sensor: str = "binary",
        occlusion: bool = False,
        drive: Drive | None = None,
        workers: int | str | PhysicsWorkers = 1,
    ) -> Game:
        """A game from plain settings, as the envs and jobs take them: a map name, path or Map,
        and the sensor model by name. Bad values raise a clear ValueError."""
        for name, value in (("robot_radius", robot_radius), ("capture_distance", capture_distance)):
            if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer):
            raise ValueError(f"substeps must be an integer, got {substeps!r}")
        return cls(
            resolve_map(game_map, robot_radius),
            n_games=n_games,
            robot_radius=robot_radius,
            substeps=int(substeps),
            max_steps=max_steps,
            capture_distance=capture_distance,
            sensor=Sensor(model=sensor, occlusion=bool(occlusion)),
            drive=drive,
            workers=workers,
        )

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """Per-agent state dimensions ``(W, H, 4, n_z)``."""
        return (self.map.width, self.map.height, N_HEADINGS, self.sensor.n_values)

    def spawn_poses(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, 2, 3)`` random start poses: cell centres of spawn cells, random headings among the 4,
        never within capture distance of each other."""
        poses = np.empty((n, 2, 3))
        todo = np.arange(n)
        while len(todo):
            for agent, cells in enumerate(self._spawn):
                poses[todo, agent, :2] = cells[rng.integers(len(cells), size=len(todo))]
            poses[todo, :, 2] = rng.integers(N_HEADINGS, size=(len(todo), 2)) * QUARTER_TURN
            d = np.linalg.norm(poses[todo, 0, :2] - poses[todo, 1, :2], axis=1)
            todo = todo[d <= self.capture_distance]
        return poses

    def reset(self, rng: np.random.Generator, games: np.ndarray | None = None) -> np.ndarray:
        """Start new episodes in ``games`` (default all); return the ``(K, 2, 4)`` observations of all games."""
        games = np.arange(self.n_games) if games is None else np.asarray(games, dtype=np.int64)
        if len(games):
            self.world.set_poses(self.spawn_poses(rng, len(games)), games)
        return self.observe()[0]

    def observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(obs, sensed, distance)`` of the current state of all games."""
        poses = self.world.poses
        sensed, distance = self.sensor.sensed(poses, self.world.line_of_sight)
        z = self.sensor.readings(sensed, distance)
        return observe(poses, z, self.map.width, self.map.height), sensed, distance

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> StepResult:
        """Apply ``(K, 2)`` actions for one time unit in every game and score the result.

        ``active`` ``(K,)`` marks the games in play, when some are not (see :meth:`World.step`).
        """
        self.world.step(actions, active)
        obs, sensed, distance = self.observe()
        captured = distance <= self.capture_distance
        truncated = ~captured & (self.world.steps >= self.max_steps)
        return StepResult(obs, step_rewards(sensed, captured), captured, truncated, sensed, distance)

    @property
    def poses(self) -> np.ndarray:
        """``(K, 2, 3)`` continuous poses."""
        return self.world.poses

    @property
    def steps(self) -> np.ndarray:
        """``(K,)`` steps taken in each game's current episode."""
        return self.world.steps

    def close(self) -> None:
        """Stop the physics worker processes the game started, if any."""
        self.world.close()


class EpisodeSlots:
    """Deals ``n_episodes`` episodes out to K games, one at a time each.

    A game that finishes starts the next episode while some are left, then idles.
    Tracks which episode each game plays and the returns so far; numbering starts at ``first``.
    """

    def __init__(self, n_games: int, n_episodes: int, first: int = 0) -> None:
        self.episode_of = first + np.arange(n_games)
        """``(K,)`` the episode each game is playing (or last played, when idle)."""
        self.active = np.ones(n_games, dtype=bool)
        """``(K,)`` the game is playing an episode."""
        self.returns = np.zeros((n_games, 2))
        """``(K, 2)`` returns of the current episodes."""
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
        self.returns[self.active] += result.rewards[self.active]
        return np.flatnonzero(self.active & (result.captured | result.truncated))

    def release(self, done: np.ndarray) -> np.ndarray:
        """Close the episodes of the ``done`` games; return those that start a new one (reset them)."""
        self.finished += len(done)
        self.returns[done] = 0.0
        restart = done[: max(0, self._end - self._next)]
        self.active[done[len(restart) :]] = False
        self.episode_of[restart] = self._next + np.arange(len(restart))
        self._next += len(restart)
        return restart
