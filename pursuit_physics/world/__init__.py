"""The physical world: K independent pursuit-evasion games in pymunk spaces, as numpy arrays.

This package is the physics layer:

* :mod:`.space`: the games tiled in pymunk spaces and the robots' drive (pymunk's ``tank.py``);
* :mod:`._pymunk`: the one small adapter over pymunk internals (native functions, batch buffers);
* :mod:`._step`: a space's step as one compiled call that holds no GIL (through :mod:`pursuit_physics._ccall`);
* :mod:`.threads`: the threads that step a world's spaces on every core;
* this module: :class:`World`, the public face.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..constants import GAMES_PER_SPACE, N_ACTIONS, ROBOT_RADIUS, SOLVER_ITERATIONS, SUBSTEPS
from ..maps import Map
from . import _pymunk
from ._step import SpacesRecord, step_spaces
from .space import WALL_QUERY, Drive, SpaceSpec, _Spaces, tile_offsets, wrap_angle
from .threads import auto_workers, idle_cores, launch_compiled_runtime, resolve_workers, usable_cores

__all__ = [
    "WALL_QUERY",
    "Drive",
    "NativePhysics",
    "SpaceSpec",
    "World",
    "auto_workers",
    "idle_cores",
    "resolve_workers",
    "step_spaces",
    "tile_offsets",
    "usable_cores",
    "wrap_angle",
]

_max = np.maximum.reduce  # ndarray.max() goes through a Python wrapper first


class NativePhysics(NamedTuple):
    """Every game of a world as compiled code steps them, many time units in one call
    (:meth:`World.native_physics`): the arguments of :func:`step_spaces` but the actions."""

    functions: np.ndarray
    """the native functions' addresses (``NATIVE_FUNCTIONS``)"""
    spaces: SpacesRecord
    table: np.ndarray
    """``(N_ACTIONS, 6)`` each action's control row"""
    substeps: int
    dt: float
    flat: np.ndarray
    """``(K * R, 3)`` every robot's pose in world coordinates, updated in place by the steps"""
    robot_offsets: np.ndarray
    """``(K * R, 3)`` every robot's game origin"""


class World:
    """K independent pursuit-evasion games, in pymunk spaces of ``games_per_space`` games each.

    Poses are ``(K, R, 3)`` arrays of ``(x, y, theta)`` in each game's own map
    coordinates (cells), one row per robot (the game decides which robot plays what);
    theta in radians, wrapped into ``[-pi, pi)``. A robot taken out of its game
    (:meth:`remove`) leaves the physics; it keeps the pose it left with until the game's
    robots are placed again.

    Args:
        game_map: the map every game is played on.
        n_games: K, the number of games.
        robots: R, robots per game.
        robot_radius: robot radius in cells.
        substeps: physics steps per action (one action lasts one time unit).
        drive: the robots' drive parameters.
        offsets: ``(K, 2)`` world-space origin of each game in its space (default: each
            space's games tiled on a square grid, far enough apart that games never touch).
            Floating-point rounding depends on where a game lies, so a lone game comes
            closest to game g of a batch at the same origin.
        games_per_space: games tiled in one pymunk space. A game's floating-point result
            depends on the other games of its space (the solver's order), never on the
            other spaces.
        iterations: pymunk solver iterations per substep (see ``SOLVER_ITERATIONS``).
        workers: the threads that step the spaces: ``1`` steps them in the calling thread;
            ``n > 1`` shares them out between it and ``n - 1`` threads of the process's physics
            pool, each step of a space one compiled call that holds no GIL, so they run on
            ``n`` cores; ``"auto"`` picks ``n`` with :func:`auto_workers` (one per idle core, at
            most one per space). The results are the same for any count.
    """

    def __init__(
        self,
        game_map: Map,
        n_games: int = 1,
        robots: int = 2,
        robot_radius: float = ROBOT_RADIUS,
        substeps: int = SUBSTEPS,
        drive: Drive | None = None,
        offsets: np.ndarray | None = None,
        games_per_space: int = GAMES_PER_SPACE,
        workers: int | str = 1,
        iterations: int = SOLVER_ITERATIONS,
    ) -> None:
        if n_games < 1:
            raise ValueError(f"n_games must be at least 1, got {n_games}")
        if substeps < 2:
            raise ValueError(f"substeps must be at least 2, got {substeps}")
        if not 0.05 <= robot_radius < 0.5:
            raise ValueError(f"robot_radius must be in [0.05, 0.5) cells, got {robot_radius}")
        if isinstance(robots, bool) or not isinstance(robots, int) or not 1 <= robots <= 64:
            raise ValueError(f"robots must be an integer in [1, 64], got {robots!r}")
        if games_per_space < 1:
            raise ValueError(f"games_per_space must be at least 1, got {games_per_space}")
        self.map = game_map
        self.n_games = n_games
        self.n_robots = robots
        self.robot_radius = float(robot_radius)
        self.substeps = int(substeps)
        self.dt = 1.0 / self.substeps
        self.drive = drive or Drive()
        ranges = [(a, min(a + games_per_space, n_games)) for a in range(0, n_games, games_per_space)]
        if offsets is None:
            offsets = np.concatenate([tile_offsets(game_map, b - a) for a, b in ranges])
        self.offsets = np.asarray(offsets, dtype=np.float64).reshape(n_games, 2)
        """``(K, 2)`` world-space origin of each game in its space."""
        if isinstance(iterations, bool) or not isinstance(iterations, int) or not 1 <= iterations <= 1000:
            raise ValueError(f"iterations must be an integer in [1, 1000], got {iterations!r}")
        specs = [
            SpaceSpec(game_map, self.offsets[a:b], robots, self.robot_radius, self.substeps, self.drive, iterations)
            for a, b in ranges
        ]
        self._space_starts = np.array([a for a, _ in ranges])
        self._space_sizes = np.array([b - a for a, b in ranges])
        self.present = np.ones((n_games, robots), dtype=bool)
        """``(K, R)`` the robot is in the world (not :meth:`remove`-d since its game's last placement)."""
        self.steps = np.zeros(n_games, dtype=np.int64)
        """``(K,)`` actions applied since each game's last reset."""
        if workers == "auto":
            workers = auto_workers(n_games, games_per_space)
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a positive integer or 'auto', got {workers!r}")
        self.workers = workers
        """Threads that step the spaces (at most one per space is used)."""
        # The spaces are built with placeholder poses, apart; Game.reset() places the robots.
        self._spaces = _Spaces(specs, workers)
        self._publish(self._spaces.poses)

    @property
    def poses(self) -> np.ndarray:
        """``(K, R, 3)`` robot poses ``(x, y, theta)`` in map coordinates (read-only; copy to change)."""
        return self._poses

    @property
    def velocities(self) -> np.ndarray:
        """``(K, R, 3)`` robot velocities ``(vx, vy, omega)`` (zero for absent robots)."""
        return self._spaces.velocities()

    def _publish(self, poses: np.ndarray) -> np.ndarray:
        poses.flags.writeable = False  # shared by every reader until the next step
        self._poses = poses
        return poses

    def set_poses(self, poses: np.ndarray, games: np.ndarray | None = None) -> None:
        """Place every robot of ``games`` (default all) at rest at ``poses`` (``(n, R, 3)``, map coordinates).

        The games' robots and joints are rebuilt, so no joint impulse or contact
        cached from an earlier episode carries over: a game started from the same
        poses evolves the same way whatever came before. Resets the step counters.
        """
        games = np.arange(self.n_games) if games is None else np.asarray(games, dtype=np.int64)
        poses = np.asarray(poses, dtype=np.float64).reshape(len(games), self.n_robots, 3)
        if not np.isfinite(poses).all():
            raise ValueError("poses must be finite")
        if len(games) and (games.min() < 0 or games.max() >= self.n_games):
            raise ValueError(f"games must be in [0, {self.n_games}), got {games!r}")
        self._publish(self._spaces.set_poses(poses, games))
        self.steps[games] = 0
        self.present[games] = True

    def remove(self, games: np.ndarray, robots: np.ndarray) -> None:
        """Take robot ``robots[i]`` of game ``games[i]`` out of the world: its body, joints and control
        body leave the space, so nothing collides with it and its actions are ignored, until the
        game's robots are placed again (:meth:`set_poses`)."""
        games = np.asarray(games, dtype=np.int64).reshape(-1)
        robots = np.asarray(robots, dtype=np.int64).reshape(-1)
        if len(games) != len(robots):
            raise ValueError("remove needs one robot index per game index")
        keep = self.present[games, robots]
        games, robots = games[keep], robots[keep]
        if not len(games):
            return
        self._publish(self._spaces.remove(games, robots))
        self.present[games, robots] = False

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """Apply one action per robot for one time unit; return the new ``(K, R, 3)`` poses.

        Args:
            actions: ``(K, R)`` integer actions (see :class:`~pursuit_physics.constants.Action`),
                or ``(K, R, 2)`` continuous commands, the linear and angular speed as fractions
                of the drive's maxima in [-1, 1] (clipped; the discrete actions are the commands
                ``ACTION_COMPONENTS[action]``); those of absent robots are ignored.
            active: ``(K,)`` which games are in play (default all). A space whose games are all
                out of play is not stepped: its games keep their poses and step counts. The
                other games are unaffected (spaces are independent), so results do not change;
                a trainer's last games of a round no longer pay for the idle ones.
        """
        actions = self.checked_actions(actions)
        moving = None
        if active is not None:
            active = np.asarray(active, dtype=bool).reshape(self.n_games)
            moving = np.logical_or.reduceat(active, self._space_starts)
            if np.logical_and.reduce(moving):
                moving = None  # every space steps: the same as no mask, for less
        poses = self._spaces.step(actions, moving)
        if moving is None:
            self.steps += 1
        else:
            self.steps += np.repeat(moving, self._space_sizes)
        return self._publish(poses)

    def checked_actions(self, actions: np.ndarray) -> np.ndarray:
        """``actions`` as :meth:`step` takes them (``(K, R)`` int64 actions or ``(K, R, 2)`` float64
        commands), or a ValueError that says what is wrong."""
        actions = np.asarray(actions)
        if actions.ndim == 3:
            if actions.shape != (self.n_games, self.n_robots, 2) or actions.dtype.kind != "f":
                raise ValueError(
                    f"commands must be floats of shape ({self.n_games}, {self.n_robots}, 2), got {actions.shape}"
                )
            if not np.isfinite(actions).all():
                raise ValueError("commands must be finite numbers")
            actions = actions.astype(np.float64, copy=False)
        elif actions.shape != (self.n_games, self.n_robots):
            raise ValueError(f"actions must have shape ({self.n_games}, {self.n_robots}), got {actions.shape}")
        else:
            if actions.dtype != np.int64:
                if actions.dtype.kind not in "iu":
                    raise ValueError(f"actions must be integers in [0, {N_ACTIONS}), got {actions!r}")
                actions = actions.astype(np.int64)
            # One reduction checks both bounds: a negative action viewed as unsigned is huge.
            if _max(actions.view(np.uint64), axis=None) >= N_ACTIONS:
                raise ValueError(f"actions must be integers in [0, {N_ACTIONS}), got {actions!r}")
        return actions

    def native_physics(self) -> NativePhysics:
        """What compiled code needs to step every game for many time units in one call (see
        :func:`~pursuit_physics.world._step.step_spaces`); give its poses back with :meth:`adopt_native`."""
        launch_compiled_runtime()  # the physics may run on numba's threads
        table, flat, offsets = self._spaces.native()
        return NativePhysics(
            _pymunk.NATIVE_FUNCTIONS, self._spaces.arrays.record, table, self.substeps, self.dt, flat, offsets
        )

    def adopt_native(self, physics: NativePhysics, local: np.ndarray) -> None:
        """Take the poses that compiled time units of every game left in ``physics.flat`` and
        ``local`` (``(K * R, 3)`` map coordinates), as :meth:`step` would have (the compiled code
        counts the steps in :attr:`steps` itself)."""
        self._publish(self._spaces.adopt(physics.flat, local))
        r = self.n_robots
        for space, first in zip(self._spaces.spaces, self._space_starts, strict=True):
            self.present[first : first + space.n_games] = space.present.reshape(-1, r)

    def snapshot(self) -> dict[str, Any]:
        """The state of every game as pymunk exposes it, to :meth:`restore` into a world built with
        the same settings (this is how the envs are pickled and copied).

        A restored world continues with the same bodies, velocities and step counts; the joints'
        and contacts' accumulated impulses, which pymunk keeps but does not expose, start anew,
        so a game's poses then drift from the original's while its robots touch walls or each
        other, until its next reset rebuilds them: measured over 40 games x 500 random steps,
        the median gap was 0, the largest 4e-4 cells on the paper map and 0.06 on the maze,
        and every discrete observation was the same."""
        return {"spaces": self._spaces.snapshot(), "steps": self.steps.copy(), "present": self.present.copy()}

    def restore(self, snapshot: dict[str, Any]) -> None:
        """Put back a :meth:`snapshot` of a world with the same map, game count and settings."""
        spaces, steps = snapshot["spaces"], np.asarray(snapshot["steps"], dtype=np.int64)
        if len(spaces) != len(self._space_sizes) or steps.shape != self.steps.shape:
            raise ValueError("the snapshot is of a world with another number of games")
        self._publish(self._spaces.restore(spaces))
        self.steps[:] = steps
        self.present[:] = snapshot["present"]

    def line_of_sight(self, games: np.ndarray, observers: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Whether the segment from robot ``observers[i]`` to robot ``targets[i]`` of game ``games[i]``
        is free of walls.

        Casts against the same pymunk wall shapes that collide.
        """
        games = np.asarray(games, dtype=np.int64)
        observers = np.asarray(observers, dtype=np.int64)
        targets = np.asarray(targets, dtype=np.int64)
        return self._spaces.line_of_sight(games, observers, targets)

    def close(self) -> None:
        """Nothing to release: the physics threads are the process's, shared by every world (kept so
        that a world can be used as a context manager, as the envs are)."""

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
