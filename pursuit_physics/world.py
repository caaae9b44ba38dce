"""The physical world: one pymunk space holding K independent games.

Each game is a copy of the map's wall segments and two differential-drive
robots (pursuer, evader), tiled far enough apart that games never touch.
State is kept as numpy arrays with a leading K axis; a single game is K = 1.

The drive follows pymunk's ``examples/tank.py``: each robot is a dynamic
circle, joined to a kinematic *control body* by a PivotJoint and a GearJoint
whose finite ``max_force`` emulates wheel friction. The control body is moved
exactly along the commanded motion; the joints drag the robot after it, and
the contact solver pushes back where walls (or the other robot) are in the
way, so robots slide along walls and never pass through them.

Why the joints correct position errors fully (``error_bias = 0``): pymunk
integrates positions *before* it solves constraints, so with a pure velocity
joint a robot started from rest lags its control body by one substep (0.90
cells instead of 1.00 for a forward). With full error correction the robot
catches up in the second substep and lands on the control body at the end of
the action, so in free space one ``forward`` moves exactly one cell.

Why the walls are 0.2 cells thick (``WALL_RADIUS`` either side of the
segment) and the drive's catch-up is gentle (``max_bias`` 0.5, ``max_force``
10): pymunk detects a contact only after a substep has moved the robot, so a
robot at one cell per time unit can overlap a wall by a tenth of a cell before
the solver pushes back, and a strong catch-up pull around a corner overlaps it
by more. The thickness takes that overlap, so a robot's centre never comes
closer than its radius to a wall's centre line; the gentle catch-up still
absorbs the one-substep lag within an action.

Why the control body sits at the turning centre for arcs: a kinematic body
has a constant velocity during an action, so a true arc cannot be driven by
its velocity alone. Instead the control body is placed at the arc's
instantaneous centre of rotation and spun; the pivot's anchor on it is the
robot's offset from that centre, which then traces the arc exactly.

Why 5 solver iterations (``SOLVER_ITERATIONS``): measured by
``scripts/bench_physics.py``, they keep every tested invariant (forward, turns,
arcs, wall and robot clearance) with the margins of 20 iterations at 0.6 times
the cost. They do not fully converge, so results depend on the solver's order.

Why a world of many games holds several spaces (``games_per_space``, default
32): a game's floating-point result depends on everything in its space (the
order in which the solver meets contacts follows the space's spatial index),
so games are grouped into spaces of a fixed size, and a game's trajectory
depends only on its own space. The spaces can then be stepped in this process
or split between worker processes (``workers``) with the same results, and
small spaces keep the broad phase cheap (one space of 1024 games costs 2-3x
more per game than 32 spaces of 32).
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from itertools import pairwise
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pmb
from pymunk._chipmunk_cffi import ffi as _ffi
from pymunk._chipmunk_cffi import lib as _lib

from .constants import (
    ACTION_COMPONENTS,
    GAMES_PER_SPACE,
    N_ACTIONS,
    QUARTER_TURN,
    ROBOT_RADIUS,
    SOLVER_ITERATIONS,
    SUBSTEPS,
    WALL_RADIUS,
)
from .maps import Map

__all__ = ["Drive", "PhysicsWorkers", "World", "auto_workers", "resolve_workers", "tile_offsets", "wrap_angle"]

WALL_CATEGORY = 0b01
ROBOT_CATEGORY = 0b10
WALL_FILTER = pymunk.ShapeFilter(categories=WALL_CATEGORY)
WALL_QUERY = pymunk.ShapeFilter(mask=WALL_CATEGORY)
"""Segment queries against walls only (the sensor's occlusion test)."""

_GAP = 4.0  # cells of empty space between tiled games, more than any robot can reach
_BODY_FIELDS = (
    pmb.BodyFields.ANGLE | pmb.BodyFields.POSITION | pmb.BodyFields.VELOCITY | pmb.BodyFields.ANGULAR_VELOCITY
)
_BODY_LAYOUT = pmb.get_body_layout(_BODY_FIELDS)
_max = np.maximum.reduce  # ndarray.max() goes through a Python wrapper first


def wrap_angle(theta: np.ndarray | float) -> np.ndarray:
    """Angles wrapped into ``[-pi, pi)``."""
    return (np.asarray(theta) + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class Drive:
    """Differential drive of one robot.

    Attributes:
        cell_speed: cells per time unit of an action's linear component 1.
        turn_rate: radians per time unit of an action's angular component 1 (a quarter turn).
        wheel_base: distance between the two wheels, in cells.
        max_wheel_speed: the wheels' speed limit, in cells per time unit; faster
            commands are scaled down keeping the ratio of the two wheels.
        mass: robot mass.
        max_force: the drive's force limit (wheel friction); walls and the other
            robot push back against it.
        max_torque: the drive's torque limit.
        max_bias: fastest correction of a position error, in cells per time unit.
        friction: robot surface friction (walls have 0.2; pymunk multiplies them).
    """

    cell_speed: float = 1.0
    turn_rate: float = QUARTER_TURN
    wheel_base: float = 0.5
    max_wheel_speed: float = 1.5
    mass: float = 1.0
    max_force: float = 10.0
    max_torque: float = 5.0
    max_bias: float = 0.5
    friction: float = 0.5

    def body_velocities(self) -> np.ndarray:
        """``(N_ACTIONS, 2)`` array of (linear, angular) body velocity per action, after wheel limits."""
        lin = ACTION_COMPONENTS[:, 0] * self.cell_speed
        ang = ACTION_COMPONENTS[:, 1] * self.turn_rate
        left = lin - ang * self.wheel_base / 2
        right = lin + ang * self.wheel_base / 2
        fastest = np.maximum(np.abs(left), np.abs(right))
        scale = np.where(fastest > self.max_wheel_speed, self.max_wheel_speed / np.maximum(fastest, 1e-12), 1.0)
        left, right = left * scale, right * scale
        return np.stack([(left + right) / 2, (right - left) / self.wheel_base], axis=1)


AUTO_WORKERS_MIN_GAMES = 128
"""Below this many games ``workers="auto"`` steps the physics in this process: with fewer spaces
than that the per-step messages to a worker cost more than its share saves (measured with
scripts/bench.py)."""


def usable_cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def auto_workers(n_games: int, games_per_space: int = GAMES_PER_SPACE) -> int:
    """The physics process count ``workers="auto"`` means for ``n_games`` games: one per usable
    core that other work leaves idle, at
    most one per space, and 1 below ``AUTO_WORKERS_MIN_GAMES`` games. A worker pinned to a core
    that another program also wants waits for it every step, so a busy machine gets fewer
    (the cores are sampled for a tenth of a second when the world is built)."""
    if n_games < AUTO_WORKERS_MIN_GAMES:
        return 1
    cores = usable_cores()
    idle = int(min(float(cores), idle_cores()) + 0.5)
    return max(1, min(cores, math.ceil(n_games / games_per_space), idle))


def idle_cores(seconds: float = 0.1) -> float:
    """How many cores were idle over the last ``seconds`` (from ``/proc/stat``; elsewhere from the
    one-minute load average, which lags)."""

    def sample() -> tuple[int, int]:
        with open("/proc/stat", encoding="ascii") as f:
            fields = [int(v) for v in f.readline().split()[1:]]
        return fields[3] + fields[4], sum(fields[:8])  # idle + iowait, all but guest time

    try:
        idle0, total0 = sample()
        time.sleep(seconds)
        idle1, total1 = sample()
    except (OSError, ValueError, IndexError):
        busy = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
        return max(0.0, (os.cpu_count() or 1) - busy)
    return (os.cpu_count() or 1) * (idle1 - idle0) / max(1, total1 - total0)


def resolve_workers(setting: int | str, n_games: int) -> int:
    """A workers setting (a positive count or ``"auto"``) as a process count."""
    return auto_workers(n_games) if setting == "auto" else int(setting)


def tile_offsets(game_map: Map, n_games: int) -> np.ndarray:
    """``(n_games, 2)`` world-space origins of games tiled on a square grid, far enough apart never to touch."""
    cols = math.ceil(math.sqrt(n_games))
    pitch = np.array([game_map.width + _GAP, game_map.height + _GAP])
    index = np.arange(n_games)
    return np.stack([index % cols, index // cols], axis=1) * pitch


def _in_ranges(games: np.ndarray, bounds: list[int]) -> list[np.ndarray]:
    """For each contiguous range ``[bounds[i], bounds[i + 1])`` of games, the mask of ``games`` in it."""
    return [(games >= a) & (games < b) for a, b in pairwise(bounds)]


def _action_table(drive: Drive) -> np.ndarray:
    """``(N_ACTIONS, 3)`` per action: signed turning radius (0 on the spot or straight), the control
    body's linear speed (straight moves only) and its angular speed (turns and arcs only)."""
    velocity = drive.body_velocities()
    lin, ang = velocity[:, 0], velocity[:, 1]
    straight = np.abs(ang) <= 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.where(straight, 0.0, lin / ang)
    return np.stack([radius, np.where(straight, lin, 0.0), np.where(straight, 0.0, ang)], axis=1)


class _Space:
    """Some games tiled in one pymunk space: the physics itself (see :class:`World` for the public face)."""

    def __init__(
        self,
        game_map: Map,
        offsets: np.ndarray,
        robot_radius: float,
        substeps: int,
        drive: Drive,
        iterations: int = SOLVER_ITERATIONS,
    ) -> None:
        self.n_games = len(offsets)
        self.offsets = offsets
        self.robot_radius = robot_radius
        self.substeps = substeps
        self.dt = 1.0 / substeps
        self.drive = drive
        self._action_table = _action_table(drive)

        self.space = pymunk.Space()
        self.space.iterations = iterations
        self.space.collision_slop = 0.005  # the default (0.1) is a third of a robot at our scale
        self._space_ptr = self.space._space
        self._native_step = _lib.cpSpaceStep

        static = self.space.static_body
        for offset in offsets:
            for (ax, ay), (bx, by) in game_map.walls:
                seg = pymunk.Segment(
                    static, (ax + offset[0], ay + offset[1]), (bx + offset[0], by + offset[1]), WALL_RADIUS
                )
                seg.friction = 0.2
                seg.elasticity = 0.0
                seg.filter = WALL_FILTER
                self.space.add(seg)

        n = self.n_games
        self._moment = pymunk.moment_for_circle(drive.mass, 0, robot_radius)
        self.robots: list[list[pymunk.Body]] = [[] for _ in range(n)]
        self.controls: list[list[pymunk.Body]] = [[] for _ in range(n)]
        self.pivots: list[list[pymunk.PivotJoint]] = [[] for _ in range(n)]
        self._parts: list[list[object]] = [[] for _ in range(n)]
        self._anchor_radius = np.zeros((n, 2))
        self._robot_ids = np.zeros((n, 2), dtype=np.uintp)
        self._control_ids = np.zeros((n, 2), dtype=np.uintp)
        # pymunk.batch.Buffer never frees its native arrays: keep one of each for the space's lifetime.
        self._buffer = pmb.Buffer()
        self._id_buffer = pmb.Buffer()
        self._write_buffer = pmb.Buffer()
        # What pymunk.batch.get/set_space_bodies build at every call, built once: the same native calls.
        self._read_data = self._batch_data(self._buffer)
        self._write_data = self._batch_data(self._write_buffer)
        self._each_body = _lib.cpSpaceEachBody
        self._get_func = _ffi.addressof(_lib, "pmSpaceBodyGetIteratorFuncBatched")
        self._set_func = _ffi.addressof(_lib, "pmSpaceBodySetIteratorFuncBatched")
        self._state = np.zeros((0, _BODY_LAYOUT.float_stride))
        # Placeholder poses, apart; the world's owner places the robots.
        start = np.zeros((n, 2, 3))
        start[:, :, :2] = [[0.5, 0.5], [1.5, 0.5]]
        self.set_poses(start, np.arange(n))

    def _build_robots(self, g: int, poses: np.ndarray) -> None:
        """Create game ``g``'s two robots at rest at ``poses`` ``(2, 3)`` (map coordinates)."""
        if self._parts[g]:
            self.space.remove(*self._parts[g])
        robots, controls, pivots, parts = [], [], [], []
        for agent in range(2):
            x, y, theta = poses[agent]
            position = (x + self.offsets[g, 0], y + self.offsets[g, 1])
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            body = pymunk.Body(self.drive.mass, self._moment)
            body.position = control.position = position
            body.angle = control.angle = theta
            shape = pymunk.Circle(body, self.robot_radius)
            shape.friction = self.drive.friction
            shape.elasticity = 0.0
            shape.filter = pymunk.ShapeFilter(categories=ROBOT_CATEGORY)
            pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
            pivot.error_bias = 0.0  # correct position errors fully each substep (see module doc)
            pivot.max_bias = self.drive.max_bias
            pivot.max_force = self.drive.max_force
            gear = pymunk.GearJoint(control, body, 0.0, 1.0)
            gear.error_bias = 0.0
            gear.max_bias = 4 * self.drive.turn_rate
            gear.max_force = self.drive.max_torque
            parts += [control, body, shape, pivot, gear]
            robots.append(body)
            controls.append(control)
            pivots.append(pivot)
        self.space.add(*parts)
        # Space.step would check these bodies' masses and forget them; the native step does neither,
        # so forget them here (the masses are ours and valid), or every rebuilt robot stays referenced.
        self.space._bodies_to_check.clear()
        self.robots[g], self.controls[g], self.pivots[g], self._parts[g] = robots, controls, pivots, parts
        self._robot_ids[g] = [b.id for b in robots]
        self._control_ids[g] = [b.id for b in controls]
        self._anchor_radius[g] = 0.0

    def _index_rows(self) -> None:
        """Rows of the batch buffer for every robot and control body, in pymunk's body iteration order."""
        ids = self._id_buffer
        ids.clear()
        pmb.get_space_bodies(self.space, pmb.BodyFields.BODY_ID, ids)
        body_ids = np.frombuffer(ids.int_buf(), dtype=np.uintp).copy()
        order = np.argsort(body_ids)
        sorted_ids = body_ids[order]
        self._robot_rows = order[np.searchsorted(sorted_ids, self._robot_ids)]
        self._control_rows = order[np.searchsorted(sorted_ids, self._control_ids)]
        # (row, field) of every robot's x, y and angle in the state: one gather reads the poses
        self._pose_index = (self._robot_rows[..., None], np.array([1, 2, 0]))
        if len(self._state) != len(body_ids):
            self._state = np.zeros((len(body_ids), _BODY_LAYOUT.float_stride))

    @staticmethod
    def _batch_data(buffer: pmb.Buffer) -> Any:
        data = _ffi.new("pmBatchedData *")
        data.fields = _BODY_FIELDS.value
        data.floatArray = buffer._float_arr
        data.intArray = buffer._int_arr
        return data

    def _read(self) -> None:
        self._buffer.clear()
        self._each_body(self._space_ptr, self._get_func, self._read_data)
        self._state = np.frombuffer(self._buffer.float_buf(), dtype=np.float64).reshape(self._state.shape).copy()
        poses = self._state[self._pose_index]  # (n, 2, 3): x, y, angle of each robot
        poses[..., :2] -= self.offsets[:, None, :]
        theta = poses[..., 2]
        theta += math.pi  # wrapped into [-pi, pi) in place, as wrap_angle does
        np.remainder(theta, 2 * math.pi, out=theta)
        theta -= math.pi
        self.poses = poses

    def _write(self) -> None:
        self._write_buffer.set_float_buf(self._state.ravel())  # points at our array: nothing is copied
        floats = self._write_buffer._float_arr
        count, floats.num = floats.num, 0  # the setter walks the array from its start
        self._each_body(self._space_ptr, self._set_func, self._write_data)
        floats.num = count

    def velocities(self) -> np.ndarray:
        return self._state[self._robot_rows][..., 3:6].copy()

    def set_poses(self, poses: np.ndarray, games: np.ndarray) -> None:
        for g, pose in zip(games.tolist(), poses, strict=True):
            self._build_robots(g, pose)
        self._index_rows()
        self._read()

    def snapshot(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The games' state as pymunk exposes it: robot and control bodies (angle, position,
        velocity, angular velocity) and each pivot's anchor radius."""
        return (
            self.poses.copy(),
            self._state[self._robot_rows].copy(),
            self._state[self._control_rows].copy(),
            self._anchor_radius.copy(),
        )

    def restore(self, snapshot: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> None:
        """Rebuild the robots and put back a :meth:`snapshot` (joint and contact impulses start anew)."""
        poses, robots, controls, radius = snapshot
        self.set_poses(poses, np.arange(self.n_games))
        self._state[self._robot_rows] = robots
        self._state[self._control_rows] = controls
        self._write()
        self._set_anchor(radius)
        self._read()

    def _set_anchor(self, radius: np.ndarray) -> None:
        """Put each pivot's control-side anchor at the robot's offset from its turning centre."""
        changed = np.flatnonzero(self._anchor_radius != radius)
        if len(changed):
            values = radius.ravel()[changed]
            self._anchor_radius.ravel()[changed] = values
            for i, r in zip(changed.tolist(), values.tolist(), strict=True):
                _lib.cpPivotJointSetAnchorA(self.pivots[i // 2][i % 2]._constraint, (0.0, -r))

    def step(self, actions: np.ndarray) -> None:
        robot = self._state[self._robot_rows]  # (n, 2, 6): angle, x, y, vx, vy, w
        theta = robot[..., 0]
        row = self._action_table[actions]  # (n, 2, 3): turning radius, linear speed, angular speed
        r, lin = row[..., 0], row[..., 1]
        cos, sin = np.cos(theta), np.sin(theta)
        control = robot  # a fresh copy (fancy indexing): fill it in place
        # The turning centre, r to the left of the robot (the robot itself when r = 0); a straight
        # move slides the control body, a turn or an arc spins it about the turning centre.
        control[..., 1] += r * -sin
        control[..., 2] += r * cos
        control[..., 3] = lin * cos
        control[..., 4] = lin * sin
        control[..., 5] = row[..., 2]
        self._state[self._control_rows] = control
        self._write()
        self._set_anchor(r)
        # pymunk's Space.step wraps the native step with bookkeeping for callbacks and deferred
        # removals, which this world never uses; the native call is the same physics, a third cheaper.
        native, space, dt = self._native_step, self._space_ptr, self.dt
        for _ in range(self.substeps):
            native(space, dt)
        self._read()

    def line_of_sight(self, games: np.ndarray, agents: np.ndarray) -> np.ndarray:
        rows = self._state[self._robot_rows]
        clear = np.ones(len(games), dtype=bool)
        for i, (g, a) in enumerate(zip(games.tolist(), agents.tolist(), strict=True)):
            start = rows[g, a, 1:3]
            end = rows[g, 1 - a, 1:3]
            hit = self.space.segment_query_first(tuple(start), tuple(end), 0.0, WALL_QUERY)
            clear[i] = hit is None
        return clear


class _Spaces:
    """The spaces of a contiguous range of games, stepped one after the other.

    The in-process world holds one of these for all its games; each worker process one for its share.
    """

    def __init__(self, specs: list[tuple[Map, np.ndarray, float, int, Drive, int]]) -> None:
        self.spaces = [_Space(*spec) for spec in specs]
        self.bounds = [0]
        """Where each space's games start, and the end of the last."""
        for space in self.spaces:
            self.bounds.append(self.bounds[-1] + space.n_games)
        self._gather()

    def _gather(self) -> None:
        # Each space makes a new poses array at every read, so one space's array can be handed on as is.
        if len(self.spaces) == 1:
            self.poses = self.spaces[0].poses
        else:
            self.poses = np.concatenate([s.poses for s in self.spaces])

    def step(self, actions: np.ndarray, moving: np.ndarray | None = None) -> np.ndarray:
        """Step every space, or those where ``moving[i]``; the others keep their games as they are."""
        for i, (space, (a, b)) in enumerate(zip(self.spaces, pairwise(self.bounds), strict=True)):
            if moving is None or moving[i]:
                space.step(actions[a:b])
        self._gather()
        return self.poses

    def set_poses(self, poses: np.ndarray, games: np.ndarray) -> np.ndarray:
        for space, start, mine in zip(self.spaces, self.bounds[:-1], _in_ranges(games, self.bounds), strict=True):
            if mine.any():
                space.set_poses(poses[mine], games[mine] - start)
        self._gather()
        return self.poses

    def line_of_sight(self, games: np.ndarray, agents: np.ndarray) -> np.ndarray:
        clear = np.ones(len(games), dtype=bool)
        for space, start, mine in zip(self.spaces, self.bounds[:-1], _in_ranges(games, self.bounds), strict=True):
            if mine.any():
                clear[mine] = space.line_of_sight(games[mine] - start, agents[mine])
        return clear

    def velocities(self) -> np.ndarray:
        return np.concatenate([s.velocities() for s in self.spaces])

    def snapshot(self) -> list[Any]:
        return [s.snapshot() for s in self.spaces]

    def restore(self, snapshots: list[Any]) -> np.ndarray:
        for space, snapshot in zip(self.spaces, snapshots, strict=True):
            space.restore(snapshot)
        self._gather()
        return self.poses


class World:
    """K independent pursuit-evasion games, in pymunk spaces of ``games_per_space`` games each.

    Poses are ``(K, 2, 3)`` arrays of ``(x, y, theta)`` in each game's own map
    coordinates (cells), agent axis ordered pursuer, evader; theta in radians,
    wrapped into ``[-pi, pi)``.

    Args:
        game_map: the map every game is played on.
        n_games: K, the number of games.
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
        workers: ``1`` steps every space in this process; ``n > 1`` shares the spaces out
            between this process and ``n - 1`` worker processes it starts (stopped by
            :meth:`close`); ``"auto"`` picks ``n`` with :func:`auto_workers`; a
            :class:`PhysicsWorkers` shares already started ones. The results are the same
            either way.
    """

    def __init__(
        self,
        game_map: Map,
        n_games: int = 1,
        robot_radius: float = ROBOT_RADIUS,
        substeps: int = SUBSTEPS,
        drive: Drive | None = None,
        offsets: np.ndarray | None = None,
        games_per_space: int = GAMES_PER_SPACE,
        workers: int | str | PhysicsWorkers = 1,
        iterations: int = SOLVER_ITERATIONS,
    ) -> None:
        if n_games < 1:
            raise ValueError(f"n_games must be at least 1, got {n_games}")
        if substeps < 2:
            raise ValueError(f"substeps must be at least 2, got {substeps}")
        if not 0.05 <= robot_radius < 0.5:
            raise ValueError(f"robot_radius must be in [0.05, 0.5) cells, got {robot_radius}")
        if games_per_space < 1:
            raise ValueError(f"games_per_space must be at least 1, got {games_per_space}")
        self.map = game_map
        self.n_games = n_games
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
            (game_map, self.offsets[a:b], self.robot_radius, self.substeps, self.drive, iterations) for a, b in ranges
        ]
        self._space_starts = np.array([a for a, _ in ranges])
        self._space_sizes = np.array([b - a for a, b in ranges])
        self.steps = np.zeros(n_games, dtype=np.int64)
        """``(K,)`` actions applied since each game's last reset."""
        if workers == "auto":
            workers = auto_workers(n_games, games_per_space)
        if isinstance(workers, PhysicsWorkers):
            self._workers: PhysicsWorkers | None = workers
            self._own_workers = False
        elif isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1:
            self._workers = PhysicsWorkers(workers) if workers > 1 else None
            self._own_workers = workers > 1
        else:
            raise ValueError(f"workers must be a positive integer or PhysicsWorkers, got {workers!r}")
        # The spaces are built with placeholder poses, apart; Game.reset() places the robots.
        if self._workers is None:
            self._local: _Spaces | None = _Spaces(specs)
            self._publish(self._local.poses)
        else:
            self._local = None
            self._host, poses = self._workers._host(specs)
            self._publish(poses)

    @property
    def poses(self) -> np.ndarray:
        """``(K, 2, 3)`` robot poses ``(x, y, theta)`` in map coordinates (read-only; copy to change)."""
        return self._poses

    @property
    def velocities(self) -> np.ndarray:
        """``(K, 2, 3)`` robot velocities ``(vx, vy, omega)``."""
        if self._local is not None:
            return self._local.velocities()
        return np.concatenate(self._host.call_all("velocities", [()] * len(self._host.slots)))

    def _publish(self, poses: np.ndarray) -> np.ndarray:
        poses.flags.writeable = False  # shared by every reader until the next step
        self._poses = poses
        return poses

    def set_poses(self, poses: np.ndarray, games: np.ndarray | None = None) -> None:
        """Place robots at ``poses`` (``(n, 2, 3)``, map coordinates) at rest, for ``games`` (default all).

        The games' robots and joints are rebuilt, so no joint impulse or contact
        cached from an earlier episode carries over: a game started from the same
        poses evolves the same way whatever came before. Resets the step counters.
        """
        games = np.arange(self.n_games) if games is None else np.asarray(games, dtype=np.int64)
        poses = np.asarray(poses, dtype=np.float64).reshape(len(games), 2, 3)
        if not np.isfinite(poses).all():
            raise ValueError("poses must be finite")
        if len(games) and (games.min() < 0 or games.max() >= self.n_games):
            raise ValueError(f"games must be in [0, {self.n_games}), got {games!r}")
        if self._local is not None:
            self._publish(self._local.set_poses(poses, games))
        else:
            self._publish(self._host.set_poses(poses, games, self._poses))
        self.steps[games] = 0

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """Apply one action per robot for one time unit; return the new ``(K, 2, 3)`` poses.

        Args:
            actions: ``(K, 2)`` integer actions (see :class:`~pursuit_physics.constants.Action`).
            active: ``(K,)`` which games are in play (default all). A space whose games are all
                out of play is not stepped: its games keep their poses and step counts. The
                other games are unaffected (spaces are independent), so results do not change;
                a trainer's last games of a round no longer pay for the idle ones.
        """
        actions = np.asarray(actions)
        if actions.shape != (self.n_games, 2):
            raise ValueError(f"actions must have shape ({self.n_games}, 2), got {actions.shape}")
        # One reduction checks both bounds: a negative action viewed as unsigned is huge.
        if actions.dtype.kind not in "iu" or _max(actions.astype(np.int64).view(np.uint64), axis=None) >= N_ACTIONS:
            raise ValueError(f"actions must be integers in [0, {N_ACTIONS}), got {actions!r}")
        moving = None
        if active is not None:
            active = np.asarray(active, dtype=bool).reshape(self.n_games)
            moving = np.logical_or.reduceat(active, self._space_starts)
        poses = self._local.step(actions, moving) if self._local is not None else self._host.step(actions, moving)
        if moving is None:
            self.steps += 1
        else:
            self.steps += np.repeat(moving, self._space_sizes)
        return self._publish(poses)

    def snapshot(self) -> dict[str, Any]:
        """The state of every game as pymunk exposes it, to :meth:`restore` into a world built with
        the same settings (this is how the envs are pickled and copied).

        A restored world continues with the same bodies, velocities and step counts; the joints'
        and contacts' accumulated impulses, which pymunk keeps but does not expose, start anew,
        so a game's poses then drift from the original's while its robots touch walls or each
        other, until its next reset rebuilds them: measured over 40 games x 500 random steps,
        the median gap was 0, the largest 4e-4 cells on the paper map and 0.06 on the maze,
        and every discrete observation was the same."""
        if self._local is not None:
            spaces = self._local.snapshot()
        else:
            spaces = [s for part in self._host.call_all("snapshot", [()] * len(self._host.slots)) for s in part]
        return {"spaces": spaces, "steps": self.steps.copy()}

    def restore(self, snapshot: dict[str, Any]) -> None:
        """Put back a :meth:`snapshot` of a world with the same map, game count and settings."""
        spaces, steps = snapshot["spaces"], np.asarray(snapshot["steps"], dtype=np.int64)
        if len(spaces) != len(self._space_sizes) or steps.shape != self.steps.shape:
            raise ValueError("the snapshot is of a world with another number of games")
        if self._local is not None:
            self._publish(self._local.restore(spaces))
        else:
            args = [([spaces[i] for i in block],) for block in self._host.blocks]
            self._publish(np.concatenate(self._host.call_all("restore", args)))
        self.steps[:] = steps

    def line_of_sight(self, games: np.ndarray, agents: np.ndarray) -> np.ndarray:
        """Whether the segment from robot ``agents[i]`` to the other robot of game ``games[i]`` is free of walls.

        Casts against the same pymunk wall shapes that collide.
        """
        games = np.asarray(games, dtype=np.int64)
        agents = np.asarray(agents, dtype=np.int64)
        if self._local is not None:
            return self._local.line_of_sight(games, agents)
        return self._host.line_of_sight(games, agents)

    def close(self) -> None:
        """Stop the worker processes this world started (a no-op otherwise)."""
        if self._own_workers and self._workers is not None:
            self._workers.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------- worker processes


class WorkerError(RuntimeError):
    """A physics worker process died or cannot be reached."""


def _serve_socket(fd: int, cpu: int | None = None) -> None:
    """Entry point of a worker process: serve the main process over the socket ``fd``, on core ``cpu``
    (and spinning between calls), or anywhere (and sleeping between calls) when ``cpu`` is None."""
    if cpu is not None:
        # Pinned, one worker a core: the scheduler otherwise wakes the workers on the core of the
        # main process that woke them, and they take turns there until it rebalances.
        os.sched_setaffinity(0, {cpu})
    _serve(Connection(fd), _SPIN_SECONDS if cpu is not None else 0.0)


_SPIN_SECONDS = 0.002
"""How long a process waiting for the next call or reply polls before it sleeps."""


def _spin_until_ready(conn: Connection, seconds: float) -> None:
    """Poll ``conn`` without sleeping for up to ``seconds``: a process that sleeps between the calls
    of a step loop is woken late on a virtual machine (its idle core is descheduled), and on a
    core of its own the spinning costs no one anything."""
    deadline = time.perf_counter() + seconds
    while not conn.poll(0) and time.perf_counter() < deadline:
        pass


def _dispatch(spaces: _Spaces | None, command: str, args: Any) -> tuple[_Spaces | None, Any]:
    """Carry out one call on a share of a world's spaces; return the (new) share and the reply."""
    if command == "build":
        spaces = _Spaces(args)
        return spaces, spaces.poses
    if spaces is None:
        raise WorkerError("no world is hosted yet")
    if command == "step":
        return spaces, spaces.step(*args)
    if command == "set_poses":
        return spaces, spaces.set_poses(*args)
    if command == "line_of_sight":
        return spaces, spaces.line_of_sight(*args)
    if command == "velocities":
        return spaces, spaces.velocities()
    if command == "snapshot":
        return spaces, spaces.snapshot()
    if command == "restore":
        return spaces, spaces.restore(*args)
    raise WorkerError(f"unknown command {command!r}")


def _serve(conn: Connection, spin: float = 0.0) -> None:
    """A worker process: host some spaces of a world and answer the main process's calls."""
    # Workers run in their own session, out of reach of the terminal's Ctrl-C; this covers a
    # SIGINT sent to the process group some other way: the main process decides when to stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    spaces: _Spaces | None = None
    while True:
        try:
            _spin_until_ready(conn, spin)
            command, args = conn.recv()
        except (EOFError, OSError):
            return  # the main process is gone
        if command == "close":
            return
        try:
            spaces, result = _dispatch(spaces, command, args)
            reply: tuple[bool, Any] = (True, result)
        except Exception as exc:  # noqa: BLE001 - sent back and raised in the main process
            reply = (False, exc)
        try:
            conn.send(reply)
        except OSError:
            return  # the main process is gone


_HERE = -1
"""The worker index of the main process's own share."""


class _Hosted:
    """A world's spaces as shared out: which process holds which contiguous range of games."""

    def __init__(
        self, workers: PhysicsWorkers, generation: int, slots: list[tuple[int, int, int]], blocks: list[np.ndarray]
    ) -> None:
        self.workers = workers
        self.generation = generation
        self.slots = slots  # (worker index or _HERE, first game, end game)
        self.blocks = blocks  # the spaces of each slot
        self.bounds = [a for _, a, _ in slots] + [slots[-1][2]]
        self.here: _Spaces | None = None  # the main process's own share

    def call_all(self, command: str, args: list[Any], slots: list[int] | None = None) -> list[Any]:
        """Send ``command`` to the workers of every slot (or of ``slots``), carry out this process's
        own share while they work, then collect their replies."""
        if self.workers._generation != self.generation:
            raise WorkerError("these physics workers now host another world")
        chosen = list(range(len(self.slots))) if slots is None else slots
        for i, arg in zip(chosen, args, strict=True):
            if self.slots[i][0] != _HERE:
                self.workers._send(self.slots[i][0], command, arg)
        replies = {}
        for i, arg in zip(chosen, args, strict=True):
            if self.slots[i][0] == _HERE:
                self.here, replies[i] = _dispatch(self.here, command, arg)
        return [replies[i] if i in replies else self.workers._receive(self.slots[i][0]) for i in chosen]

    def step(self, actions: np.ndarray, moving: np.ndarray | None) -> np.ndarray:
        args = [
            (actions[a:b], None if moving is None else moving[block])
            for (_, a, b), block in zip(self.slots, self.blocks, strict=True)
        ]
        return np.concatenate(self.call_all("step", args))

    def set_poses(self, poses: np.ndarray, games: np.ndarray, current: np.ndarray) -> np.ndarray:
        """Place the ``games``; only the workers that hold some of them are asked, the others' games
        keep their ``current`` poses."""
        masks = _in_ranges(games, self.bounds)
        chosen = [i for i, m in enumerate(masks) if m.any()]
        args = [(poses[masks[i]], games[masks[i]] - self.slots[i][1]) for i in chosen]
        parts = dict(zip(chosen, self.call_all("set_poses", args, chosen), strict=True))
        return np.concatenate([parts[i] if i in parts else current[a:b] for i, (_, a, b) in enumerate(self.slots)])

    def line_of_sight(self, games: np.ndarray, agents: np.ndarray) -> np.ndarray:
        masks = _in_ranges(games, self.bounds)
        args = [(games[m] - a, agents[m]) for m, (_, a, _) in zip(masks, self.slots, strict=True)]
        clear = np.ones(len(games), dtype=bool)
        for m, part in zip(masks, self.call_all("line_of_sight", args), strict=True):
            clear[m] = part
        return clear


class PhysicsWorkers:
    """Processes that step a world's pymunk spaces in parallel: this one and ``n - 1`` workers.

    The spaces are shared out in contiguous blocks, one to this process (stepped while
    the workers step theirs) and one to each worker. Start them once and pass them to
    every :class:`World` (or ``Game``) that should use them; they host one world at a
    time (building a new world on them retires the previous one). Close them with
    :meth:`close` or a ``with`` block. Workers run in their own session, so a terminal's
    Ctrl-C reaches only this process, and they exit when it dies.

    Args:
        n: number of processes that step physics, this one included.
    """

    def __init__(self, n: int) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"workers must be a positive integer, got {n!r}")
        # Plain subprocesses, not multiprocessing: spawn would re-run the user's main script in every
        # worker (a script without a __main__ guard would recurse), and fork can deadlock a process
        # that has threads (progress bars, video encoders).
        # One BLAS thread: idle BLAS threads of numpy spin on the cores the other workers need.
        env = dict(
            os.environ,
            PYTHONPATH=os.pathsep.join(p for p in sys.path if p),
            OPENBLAS_NUM_THREADS="1",
            OMP_NUM_THREADS="1",
            MKL_NUM_THREADS="1",
        )
        self._connections: list[Connection] = []
        self._processes: list[subprocess.Popen] = []
        self._generation = 0
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        self.n = n
        """Processes that step physics, this one included."""
        # With a core for each process, waiting processes spin instead of sleeping (see _spin_until_ready).
        # Pinned and spinning only with an idle core for each process: pinned to a core another
        # program also wants, a worker waits for it at every step (measured: 0.3-0.7x one process).
        own_cores = n <= len(cpus) and idle_cores() >= n - 0.5
        self._spin = _SPIN_SECONDS if own_cores else 0.0
        for i in range(n - 1):
            ours, theirs = socket.socketpair()
            # from the last core down: the main process (not pinned) finds the first one free
            cpu = cpus[-1 - i] if own_cores else None
            code = f"from pursuit_physics.world import _serve_socket; _serve_socket({theirs.fileno()}, {cpu})"
            process = subprocess.Popen(
                [sys.executable, "-c", code], pass_fds=(theirs.fileno(),), env=env, start_new_session=True
            )
            theirs.close()
            self._connections.append(Connection(ours.detach()))
            self._processes.append(process)

    def _send(self, w: int, command: str, args: Any) -> None:
        try:
            self._connections[w].send((command, args))
        except (BrokenPipeError, OSError, ValueError) as exc:
            raise self._dead(w) from exc

    def _receive(self, w: int) -> Any:
        try:
            _spin_until_ready(self._connections[w], self._spin)
            ok, reply = self._connections[w].recv()
        except (EOFError, OSError, ValueError) as exc:
            raise self._dead(w) from exc
        if not ok:
            raise reply
        return reply

    def _dead(self, w: int) -> WorkerError:
        process = self._processes[w]
        try:
            code = process.wait(timeout=0.5)
        except subprocess.TimeoutExpired:
            code = None
        return WorkerError(f"physics worker {w} (pid {process.pid}) exited unexpectedly (exit code {code})")

    def _host(self, specs: list[tuple[Map, np.ndarray, float, int, Drive, int]]) -> tuple[_Hosted, np.ndarray]:
        """Spread the spaces ``specs`` over the processes in contiguous blocks and build them there;
        return where they are and the games' (placeholder) poses."""
        self._generation += 1
        blocks = [b for b in np.array_split(np.arange(len(specs)), self.n) if len(b)]
        sizes = np.array([len(spec[1]) for spec in specs])
        starts = np.concatenate([[0], np.cumsum(sizes)])
        slots = [(w - 1 if w else _HERE, int(starts[b[0]]), int(starts[b[-1] + 1])) for w, b in enumerate(blocks)]
        hosted = _Hosted(self, self._generation, slots, blocks)
        poses = hosted.call_all("build", [[specs[i] for i in b] for b in blocks])
        return hosted, np.concatenate(poses)

    def close(self) -> None:
        """Stop the processes (waiting briefly for each to exit)."""
        for connection in self._connections:
            try:
                connection.send(("close", None))
            except (BrokenPipeError, OSError, ValueError):
                pass
        for process, connection in zip(self._processes, self._connections, strict=True):
            try:
                process.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=1.0)
            connection.close()
        self._connections, self._processes = [], []

    def __enter__(self) -> PhysicsWorkers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
