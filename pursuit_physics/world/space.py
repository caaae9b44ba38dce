"""The physics itself: games tiled in pymunk spaces, and the robots' drive.

Each game is a copy of the map's wall segments and R differential-drive
robots, tiled far enough apart that games never touch. State is kept as numpy
arrays with a leading K axis and a robot axis; a single game is K = 1.

The drive follows pymunk's ``examples/tank.py``, without its gear joint: each robot
is a dynamic circle, joined to a kinematic *control body* by a PivotJoint whose
finite ``max_force`` emulates wheel friction. The control body is moved exactly
along the commanded motion; the joint drags the robot after it, and the contact
solver pushes back where walls (or the other robot) are in the way, so robots
slide along walls and never pass through them. The robot's moment of inertia is
infinite and its angular velocity is the commanded one: contacts cannot spin it,
so its heading is exactly what its actions made it (tank.py's GearJoint to the
control body did the same with a torque limit, for 11-15% more native cost).

Why the joint corrects position errors fully (``error_bias = 0``): pymunk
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
``benchmarks/bench_physics.py``, they keep every tested invariant (forward, turns,
arcs, wall and robot clearance) with the margins of 20 iterations at 0.6 times
the cost. They do not fully converge, so results depend on the solver's order.

Why a world of many games holds several spaces (``games_per_space``, default
32): a game's floating-point result depends on everything in its space (the
order in which the solver meets contacts follows the space's spatial index),
so games are grouped into spaces of a fixed size, and a game's trajectory
depends only on its own space. The spaces can then be stepped by any number of
threads (``workers``) with the same results, and
small spaces keep the broad phase cheap (one space of 1024 games costs 2-3x
more per game than 32 spaces of 32).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from itertools import pairwise
from typing import Any

import numpy as np
import pymunk

from ..constants import ACTION_COMPONENTS, QUARTER_TURN, SOLVER_ITERATIONS, WALL_RADIUS
from ..maps import Map
from . import _pymunk, _step
from .threads import physics_pool

__all__ = ["Drive", "SpaceSpec", "tile_offsets", "wrap_angle"]

WALL_CATEGORY = 0b01
ROBOT_CATEGORY = 0b10
WALL_FILTER = pymunk.ShapeFilter(categories=WALL_CATEGORY)
WALL_QUERY = pymunk.ShapeFilter(mask=WALL_CATEGORY)
"""Segment queries against walls only (the sensor's occlusion test)."""
ROBOT_FILTER = pymunk.ShapeFilter(categories=ROBOT_CATEGORY)

_GAP = 4.0  # cells of empty space between tiled games, more than any robot can reach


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
        max_bias: fastest correction of a position error, in cells per time unit.
        friction: robot surface friction (walls have 0.2; pymunk multiplies them).
    """

    cell_speed: float = 1.0
    turn_rate: float = QUARTER_TURN
    wheel_base: float = 0.5
    max_wheel_speed: float = 1.5
    mass: float = 1.0
    max_force: float = 10.0
    max_bias: float = 0.5
    friction: float = 0.5

    def body_velocities(self) -> np.ndarray:
        """``(N_ACTIONS, 2)`` array of (linear, angular) body velocity per action, after wheel limits."""
        return self.body_velocity(ACTION_COMPONENTS)

    def body_velocity(self, components: np.ndarray) -> np.ndarray:
        """``(N, 2)`` (linear, angular) body velocities of ``(N, 2)`` commands in units of ``cell_speed``
        and ``turn_rate``, scaled down to the wheels' limit keeping the ratio of the two wheels."""
        lin = components[:, 0] * self.cell_speed
        ang = components[:, 1] * self.turn_rate
        left = lin - ang * self.wheel_base / 2
        right = lin + ang * self.wheel_base / 2
        fastest = np.maximum(np.abs(left), np.abs(right))
        scale = np.where(fastest > self.max_wheel_speed, self.max_wheel_speed / np.maximum(fastest, 1e-12), 1.0)
        left, right = left * scale, right * scale
        return np.stack([(left + right) / 2, (right - left) / self.wheel_base], axis=1)


def tile_offsets(game_map: Map, n_games: int) -> np.ndarray:
    """``(n_games, 2)`` world-space origins of games tiled on a square grid, far enough apart never to touch."""
    cols = math.ceil(math.sqrt(n_games))
    pitch = np.array([game_map.width + _GAP, game_map.height + _GAP])
    index = np.arange(n_games)
    return np.stack([index % cols, index // cols], axis=1) * pitch


def _in_ranges(games: np.ndarray, bounds: list[int]) -> list[np.ndarray]:
    """For each contiguous range ``[bounds[i], bounds[i + 1])`` of games, the mask of ``games`` in it."""
    return [(games >= a) & (games < b) for a, b in pairwise(bounds)]


STRAIGHT_BELOW = 1e-3
"""A commanded angular speed below this (radians per time unit) drives straight: the turning centre
of a near-straight arc would be far beyond the map."""


def command_rows(drive: Drive, commands: np.ndarray) -> np.ndarray:
    """``(N, 6)`` control rows, as :func:`_action_table`'s, of continuous ``(N, 2)`` commands: the
    linear and angular speed as fractions of the drive's ``cell_speed`` and ``turn_rate``, clipped
    to [-1, 1] and scaled down to the wheels' limit as the discrete actions are."""
    return _control_rows(drive.body_velocity(np.clip(commands, -1.0, 1.0)), STRAIGHT_BELOW)


def _action_table(drive: Drive) -> np.ndarray:
    """``(N_ACTIONS, 6)`` per action, lined up with a body row (angle, x, y, vx, vy, w) as
    :meth:`_Space.step` scales it: 0, the signed turning radius twice (0 on the spot or
    straight), the control body's linear speed twice (straight moves only) and its angular speed
    (turns and arcs only)."""
    return _control_rows(drive.body_velocities(), 1e-12)


def _control_rows(velocity: np.ndarray, straight_below: float) -> np.ndarray:
    """The control rows of ``(N, 2)`` body velocities; an angular speed at most ``straight_below``
    drives straight."""
    lin, ang = velocity[:, 0], velocity[:, 1]
    straight = np.abs(ang) <= straight_below
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.where(straight, 0.0, lin / ang)
    speed = np.where(straight, lin, 0.0)
    return np.stack([np.zeros_like(radius), radius, radius, speed, speed, np.where(straight, 0.0, ang)], axis=1)


@dataclass(frozen=True)
class SpaceSpec:
    """What one pymunk space of games is built from."""

    map: Map
    offsets: np.ndarray
    """``(n, 2)`` world-space origin of each of its games."""
    robots: int
    """robots per game"""
    robot_radius: float
    substeps: int
    drive: Drive
    iterations: int = SOLVER_ITERATIONS


class SpaceArrays:
    """The native state of every space of a world, one row per space, for compiled code that steps
    them all in one call (:func:`._step.step_spaces`); each :class:`_Space` works on views of its row.

    Args:
        sizes: games in each space.
        robots: robots per game.
    """

    def __init__(self, sizes: list[int], robots: int) -> None:
        n_spaces, most = len(sizes), max(sizes) * robots
        self.bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64) * robots
        """``(S + 1,)`` where each space's robots start in the world's game-major numbering, and the end."""
        self.pointers = np.zeros(n_spaces, dtype=np.uintp)
        """each ``cpSpace *``"""
        self.floats = np.zeros((n_spaces, 4), dtype=np.int32)
        """each space's batch ``pmFloatArray`` (see :class:`~._pymunk.NativeBodies`)"""
        self.data = np.zeros((n_spaces, 3), dtype=np.uintp)
        """each space's batch ``pmBatchedData``"""
        self.state = np.zeros((n_spaces, 2 * most + 1, _pymunk.BODY_FLOATS))
        """each space's body rows (angle, x, y, vx, vy, angular velocity), the first ``bodies[s]`` in use"""
        self.bodies = np.zeros(n_spaces, dtype=np.int64)
        """bodies in each space"""
        self.n_live = np.zeros(n_spaces, dtype=np.int64)
        """robots in each space: the first ``n_live[s]`` entries of the next three are theirs"""
        self.live = np.zeros((n_spaces, most), dtype=np.int64)
        """each space's robots in it, by their number in the space (game-major)"""
        self.robot_rows = np.zeros((n_spaces, most), dtype=np.int64)
        self.control_rows = np.zeros((n_spaces, most), dtype=np.int64)
        self.anchor_radius = np.zeros((n_spaces, most))
        """each robot's pivot anchor radius now, by its number in the space"""
        self.pivots = np.zeros((n_spaces, most), dtype=np.uintp)
        """each robot's pivot joint, as a native address"""
        self.parts = np.zeros((n_spaces, most, 3), dtype=np.uintp)
        """each robot's control body, body and shape, as native addresses (with its pivot, the parts
        :func:`._step.rebuild_games` takes out of the space and puts back)"""
        self.record = _step.SpacesRecord(
            self.pointers, self.data, self.floats, self.state, self.bodies, self.n_live, self.live,
            self.robot_rows, self.control_rows, self.anchor_radius, self.pivots, self.parts, self.bounds,
            _pymunk.ANCHOR_A_OFFSET, _pymunk.IMPULSE_OFFSET, _pymunk.BIAS_OFFSET,
        )  # fmt: skip
        """these arrays as :func:`._step.step_spaces` takes them (they change in place, never replaced)"""


class _Space:
    """Some games tiled in one pymunk space: the physics itself (see :class:`World` for the public face).

    Robots are numbered game-major: robot ``r`` of game ``g`` is ``g * R + r`` in the flat arrays.
    A robot taken out of its game (:meth:`remove`) leaves the space; its pose stays as it was.
    Its native state is row ``index`` of ``arrays`` (a one-space :class:`SpaceArrays` when not given).
    """

    def __init__(self, spec: SpaceSpec, arrays: SpaceArrays | None = None, index: int = 0) -> None:
        if arrays is None:
            arrays = SpaceArrays([len(spec.offsets)], spec.robots)
        self._arrays, self._index = arrays, index
        self.n_games = n = len(spec.offsets)
        self.n_robots = spec.robots
        self.offsets = spec.offsets
        self.robot_radius = spec.robot_radius
        self.substeps = spec.substeps
        self.dt = 1.0 / spec.substeps
        self.drive = spec.drive
        self._action_table = _action_table(spec.drive)
        self.spec_drive = spec.drive

        self.space = pymunk.Space()
        self.space.iterations = spec.iterations
        self.space.collision_slop = 0.005  # the default (0.1) is a third of a robot at our scale
        self._pointer = _pymunk.space_pointer(self.space)
        self._bodies = _pymunk.NativeBodies(self.space, arrays.floats[index], arrays.data[index], arrays.state[index])
        arrays.pointers[index] = self._bodies.space

        static = self.space.static_body
        for offset in spec.offsets:
            for (ax, ay), (bx, by) in spec.map.walls:
                seg = pymunk.Segment(
                    static, (ax + offset[0], ay + offset[1]), (bx + offset[0], by + offset[1]), WALL_RADIUS
                )
                seg.friction = 0.2
                seg.elasticity = 0.0
                seg.filter = WALL_FILTER
                self.space.add(seg)

        r = spec.robots
        self.robots: list[pymunk.Body | None] = [None] * (n * r)
        self.controls: list[pymunk.Body | None] = [None] * (n * r)
        self.pivots: list[pymunk.PivotJoint | None] = [None] * (n * r)
        self._pivots = arrays.pivots[index, : n * r]
        """Each robot's pivot joint, as a native address (0 for none yet)."""
        self._native_parts = arrays.parts[index, : n * r]
        """Each robot's control body, body and shape, as native addresses (0 for none yet)."""
        self._parts: list[list[object]] = [[] for _ in range(n * r)]
        self.present = np.zeros(n * r, dtype=bool)
        """``(n * R,)`` the robot is in the space."""
        self._anchor_radius = arrays.anchor_radius[index, : n * r]
        self._robot_ids = np.zeros(n * r, dtype=np.uintp)
        self._control_ids = np.zeros(n * r, dtype=np.uintp)
        self._flat_poses = np.zeros((n * r, 3))
        self._robot_offsets = np.zeros((n * r, 3))
        """Each robot's game origin as ``(x, y, 0)``: world minus this is map coordinates."""
        self._robot_offsets[:, :2] = np.repeat(spec.offsets, r, axis=0)
        self._every = np.arange(n * r)
        # Placeholder poses, apart; the world's owner places the robots.
        start = np.zeros((n, r, 3))
        start[:, :, 0] = 0.5 + np.arange(r)
        start[:, :, 1] = 0.5
        self.set_poses(start, np.arange(n))

    def _build_robots(self, g: int, poses: np.ndarray) -> None:
        """Create game ``g``'s robots at rest at ``poses`` ``(R, 3)`` (map coordinates)."""
        first = g * self.n_robots
        old = [p for i in range(first, first + self.n_robots) if self.present[i] for p in self._parts[i]]
        if old:
            _pymunk.remove(self.space, *old)
        parts = []
        for agent in range(self.n_robots):
            x, y, theta = poses[agent]
            position = (x + self.offsets[g, 0], y + self.offsets[g, 1])
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            # An infinite moment: contacts cannot spin the robot; step() commands its angular velocity.
            body = pymunk.Body(self.drive.mass, math.inf)
            body.position = control.position = position
            body.angle = control.angle = theta
            shape = pymunk.Circle(body, self.robot_radius)
            shape.friction = self.drive.friction
            shape.elasticity = 0.0
            shape.filter = ROBOT_FILTER
            pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
            pivot.error_bias = 0.0  # correct position errors fully each substep (see module doc)
            pivot.max_bias = self.drive.max_bias
            pivot.max_force = self.drive.max_force
            i = first + agent
            self._parts[i] = [control, body, shape, pivot]
            parts += self._parts[i]
            self.robots[i], self.controls[i], self.pivots[i] = body, control, pivot
            self._pivots[i] = _pymunk.address(_pymunk.constraint_pointer(pivot))
            self._native_parts[i] = [
                _pymunk.address(_pymunk.body_pointer(control)),
                _pymunk.address(_pymunk.body_pointer(body)),
                _pymunk.address(_pymunk.shape_pointer(shape)),
            ]
            self._robot_ids[i], self._control_ids[i] = body.id, control.id
        # One add for the whole game, in robot order: the bodies' iteration order, and so the
        # solver's, is then the same whatever the game's history.
        self.space.add(*parts)
        _pymunk.untrack_new_bodies(self.space)
        self.present[first : first + self.n_robots] = True
        self._anchor_radius[first : first + self.n_robots] = 0.0

    def _index_rows(self) -> None:
        """Rows of the batch state for every present robot and its control body, in iteration order,
        (the bodies' state rows are then read anew)."""
        body_ids = self._bodies.body_ids()
        order = np.argsort(body_ids)
        sorted_ids = body_ids[order]
        live = np.flatnonzero(self.present)
        arrays, s, m = self._arrays, self._index, len(live)
        arrays.n_live[s], arrays.bodies[s] = m, len(body_ids)
        # views of the rows the compiled round reads (contiguous, as the kernels take them)
        self._live = arrays.live[s, :m]
        self._robot_rows = arrays.robot_rows[s, :m]
        self._control_rows = arrays.control_rows[s, :m]
        self._live[:] = live
        self._robot_rows[:] = order[np.searchsorted(sorted_ids, self._robot_ids[live])]
        self._control_rows[:] = order[np.searchsorted(sorted_ids, self._control_ids[live])]
        self._bodies.resize(len(body_ids))

    def adopt_rows(self) -> None:
        """Take the live robots and body rows that compiled code left in the space's row of the
        arrays (a robot parked there, :func:`._step.park_games`), as :meth:`_index_rows` would."""
        arrays, s = self._arrays, self._index
        m = int(arrays.n_live[s])
        if m == len(self._live):
            return
        self._live = arrays.live[s, :m]
        self._robot_rows = arrays.robot_rows[s, :m]
        self._control_rows = arrays.control_rows[s, :m]
        present = np.zeros_like(self.present)
        present[self._live] = True
        gone = np.flatnonzero(self.present & ~present).tolist()
        # pymunk's own lists of the space's parts: they left through Chipmunk already, so pymunk only
        # forgets them (it removes natively what Chipmunk still holds, and that is none of them)
        _pymunk.remove(self.space, *(p for i in gone for p in self._parts[i]))
        self.present[:] = present
        self._bodies.state = self._bodies.rows[: int(arrays.bodies[s])]

    def _native(self) -> tuple[Any, ...]:
        """The arguments every kernel of :mod:`._step` starts with (the space's address as a uint64,
        as the compiled round's records hold it: one compiled signature for both)."""
        bodies = self._bodies
        return _pymunk.NATIVE_FUNCTIONS, np.uint64(bodies.space), bodies.data, bodies.floats

    def _read(self) -> None:
        self._publish(_step.read_poses(*self._read_arguments()))

    def _publish(self, poses: tuple[np.ndarray, np.ndarray]) -> None:
        # World coordinates (the absent keep the pose they left with) and map coordinates.
        self._flat_poses, local = poses
        self.poses = local.reshape(self.n_games, self.n_robots, 3)

    @property
    def _state(self) -> np.ndarray:
        """``(bodies, 6)`` every body's angle, x, y, vx, vy and angular velocity, as last read."""
        return self._bodies.state

    def velocities(self) -> np.ndarray:
        out = np.zeros((self.n_games * self.n_robots, 3))
        out[self._live] = self._state[self._robot_rows][:, 3:6]
        return out.reshape(self.n_games, self.n_robots, 3)

    def set_poses(self, poses: np.ndarray, games: np.ndarray) -> None:
        for g, pose in zip(games.tolist(), poses, strict=True):
            self._build_robots(g, pose)
        self._index_rows()
        self._read()

    def remove(self, games: np.ndarray, robots: np.ndarray) -> None:
        """Take robot ``robots[i]`` of game ``games[i]`` out of the space (until its game's next placement)."""
        flat = np.asarray(games) * self.n_robots + np.asarray(robots)
        gone = [i for i in flat.tolist() if self.present[i]]
        if not gone:
            return
        _pymunk.remove(self.space, *(p for i in gone for p in self._parts[i]))
        self.present[gone] = False
        self._index_rows()
        self._read()

    def snapshot(self) -> tuple[np.ndarray, ...]:
        """The games' state as pymunk exposes it: robot and control bodies (angle, position,
        velocity, angular velocity) of the present robots, each pivot's anchor radius, and which
        robots are present."""
        return (
            self.poses.copy(),
            self._state[self._robot_rows].copy(),
            self._state[self._control_rows].copy(),
            self._anchor_radius.copy(),
            self.present.copy(),
        )

    def restore(self, snapshot: tuple[np.ndarray, ...]) -> None:
        """Rebuild the robots and put back a :meth:`snapshot` (joint and contact impulses start anew)."""
        poses, robots, controls, radius, present = snapshot
        self.set_poses(poses, np.arange(self.n_games))
        absent = np.flatnonzero(~present)
        self.remove(absent // self.n_robots, absent % self.n_robots)
        self._state[self._robot_rows] = robots
        self._state[self._control_rows] = controls
        _step.write_bodies(*self._native())
        _step.set_anchors(self._live, radius[self._live], self._anchor_radius, self._pivots, _pymunk.ANCHOR_A_OFFSET)
        self._read()

    def step(self, actions: np.ndarray) -> None:
        """Apply ``(n, R)`` actions, or ``(n, R, 2)`` continuous commands (see :func:`command_rows`),
        for one time unit (those of absent robots are ignored)."""
        self._publish(self.run(self.step_arguments(actions)))

    def run(self, arguments: _step.StepArguments) -> tuple[np.ndarray, np.ndarray]:
        """:func:`._step.step_space` of :meth:`step_arguments` (any thread may call it), for :meth:`_publish`."""
        return _step.step_space(*arguments)

    def step_arguments(self, actions: np.ndarray) -> _step.StepArguments:
        """The arguments of :func:`._step.step_space` for one :meth:`step` of ``actions``: a thread
        can make the call without touching this object, and :meth:`_publish` its result."""
        if actions.ndim == 3:
            table, choice = command_rows(self.spec_drive, actions.reshape(-1, 2)), self._every
        else:
            table, choice = self._action_table, actions.reshape(-1)
        functions, space, data, floats = self._native()
        return _step.StepArguments(
            functions=functions,
            space=space,
            data=data,
            floats=floats,
            state=self._bodies.state,
            robot_rows=self._robot_rows,
            control_rows=self._control_rows,
            live=self._live,
            table=table,
            choice=choice,
            anchor_radius=self._anchor_radius,
            pivots=self._pivots,
            anchor_offset=_pymunk.ANCHOR_A_OFFSET,
            count=self.substeps,
            dt=self.dt,
            previous=self._flat_poses,
            robot_offsets=self._robot_offsets,
        )

    def _read_arguments(self) -> tuple[Any, ...]:
        """The arguments of :func:`._step.read_poses`."""
        return (
            *self._native(),
            self._bodies.state,
            self._robot_rows,
            self._live,
            self._flat_poses,
            self._robot_offsets,
        )

    def line_of_sight(self, games: np.ndarray, observers: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Whether the segment from robot ``observers[i]`` to robot ``targets[i]`` of game ``games[i]``
        is free of walls (cast against the wall shapes that collide)."""
        rows = self._flat_poses
        first = np.asarray(games) * self.n_robots
        starts = rows[first + observers, :2].tolist()
        ends = rows[first + targets, :2].tolist()
        return np.array(_pymunk.segments_clear(self._pointer, starts, ends, WALL_QUERY), dtype=bool)


class _Spaces:
    """The spaces of a contiguous range of games, stepped by ``threads`` threads at once.

    Each thread steps a contiguous block of spaces, one compiled call per space that holds no GIL
    (:mod:`._step`), so the blocks run on as many cores; this thread steps the first block. A game
    depends only on its own space, so the results are the same for any number of threads.
    """

    def __init__(self, specs: list[SpaceSpec], threads: int = 1) -> None:
        self.arrays = SpaceArrays([len(spec.offsets) for spec in specs], specs[0].robots)
        self.spaces = [_Space(spec, self.arrays, i) for i, spec in enumerate(specs)]
        self.bounds = [0]
        """Where each space's games start, and the end of the last."""
        for space in self.spaces:
            self.bounds.append(self.bounds[-1] + space.n_games)
        self.threads = max(1, min(int(threads), len(self.spaces)))
        cuts = np.linspace(0, len(self.spaces), self.threads + 1).round().astype(int)
        self._blocks = [list(range(a, b)) for a, b in pairwise(cuts.tolist())]
        self._pool = physics_pool(self.threads) if self.threads > 1 else None
        self._robot_offsets = np.concatenate([s._robot_offsets for s in self.spaces])
        self._gather()

    def native(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What :func:`._step.step_spaces` steps every space with: the action table, every robot's
        pose in world coordinates ``(K * R, 3)`` (a copy, for the call to update) and every robot's
        game origin ``(K * R, 3)``."""
        flat = np.concatenate([s._flat_poses for s in self.spaces])
        return self.spaces[0]._action_table, flat, self._robot_offsets

    def adopt(self, flat: np.ndarray, local: np.ndarray) -> np.ndarray:
        """Take the poses that compiled steps left in :meth:`native`'s ``flat`` and in ``local`` (map
        coordinates, ``(K * R, 3)``, not written again), as each space's own read would, and the
        robots they took out of the spaces."""
        for space, start, end in zip(self.spaces, self.arrays.bounds[:-1], self.arrays.bounds[1:], strict=True):
            space.adopt_rows()
            space._publish((flat[start:end].copy(), local[start:end]))
        self._gather()
        return self.poses

    def _gather(self) -> None:
        # Each space makes a new poses array at every read, so one space's array can be handed on as is.
        if len(self.spaces) == 1:
            self.poses = self.spaces[0].poses
        else:
            self.poses = np.concatenate([s.poses for s in self.spaces])

    def _call_block(self, block: list[int], calls: list[tuple[Any, ...]], results: list[Any]) -> None:
        spaces = self.spaces
        results.extend(spaces[i].run(arguments) for i, arguments in zip(block, calls, strict=True))

    def step(self, actions: np.ndarray, moving: np.ndarray | None = None) -> np.ndarray:
        """Step every space, or those where ``moving[i]``; the others keep their games as they are."""
        if moving is None and len(self.spaces) == 1:  # one game alone, the envs' case: no bookkeeping
            space = self.spaces[0]
            space.step(actions)
            self.poses = space.poses
            return self.poses
        # Every call is prepared here first: a thread handed its block then needs the GIL only to
        # enter each compiled call, not for the Python that builds its arguments.
        bounds, spaces = self.bounds, self.spaces
        blocks = [[i for i in block if moving is None or moving[i]] for block in self._blocks]
        calls = [[spaces[i].step_arguments(actions[bounds[i] : bounds[i + 1]]) for i in b] for b in blocks]
        results: list[list[Any]] = [[] for _ in blocks]
        tasks = [partial(self._call_block, *job) for job in zip(blocks, calls, results, strict=True)]
        if self._pool is None:  # one block, this thread's
            tasks[0]()
        else:
            self._pool.run(tasks)
        for block, block_results in zip(blocks, results, strict=True):
            for i, result in zip(block, block_results, strict=True):
                spaces[i]._publish(result)
        self._gather()
        return self.poses

    def set_poses(self, poses: np.ndarray, games: np.ndarray) -> np.ndarray:
        for space, start, mine in zip(self.spaces, self.bounds[:-1], _in_ranges(games, self.bounds), strict=True):
            if mine.any():
                space.set_poses(poses[mine], games[mine] - start)
        self._gather()
        return self.poses

    def remove(self, games: np.ndarray, robots: np.ndarray) -> np.ndarray:
        for space, start, mine in zip(self.spaces, self.bounds[:-1], _in_ranges(games, self.bounds), strict=True):
            if mine.any():
                space.remove(games[mine] - start, robots[mine])
        self._gather()
        return self.poses

    def line_of_sight(self, games: np.ndarray, observers: np.ndarray, targets: np.ndarray) -> np.ndarray:
        clear = np.ones(len(games), dtype=bool)
        for space, start, mine in zip(self.spaces, self.bounds[:-1], _in_ranges(games, self.bounds), strict=True):
            if mine.any():
                clear[mine] = space.line_of_sight(games[mine] - start, observers[mine], targets[mine])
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
