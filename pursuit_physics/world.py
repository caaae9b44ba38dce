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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk
import pymunk.batch as pmb
from pymunk._chipmunk_cffi import lib as _lib

from .constants import ACTION_COMPONENTS, N_ACTIONS, QUARTER_TURN, ROBOT_RADIUS, SUBSTEPS, WALL_RADIUS
from .maps import Map

__all__ = ["Drive", "World", "wrap_angle"]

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


class World:
    """K independent pursuit-evasion games in one pymunk space.

    Poses are ``(K, 2, 3)`` arrays of ``(x, y, theta)`` in each game's own map
    coordinates (cells), agent axis ordered pursuer, evader; theta in radians,
    wrapped into ``[-pi, pi)``.

    Args:
        game_map: the map every game is played on.
        n_games: K, the number of games.
        robot_radius: robot radius in cells.
        substeps: physics steps per action (one action lasts one time unit).
        drive: the robots' drive parameters.
        offsets: ``(K, 2)`` world-space origin of each game (default: tiled on a square grid,
            far enough apart that games never touch). Floating-point rounding depends on
            where a game lies, so a lone game reproduces game g of a batch bit for bit only
            at the same origin.
    """

    def __init__(
        self,
        game_map: Map,
        n_games: int = 1,
        robot_radius: float = ROBOT_RADIUS,
        substeps: int = SUBSTEPS,
        drive: Drive | None = None,
        offsets: np.ndarray | None = None,
    ) -> None:
        if n_games < 1:
            raise ValueError(f"n_games must be at least 1, got {n_games}")
        if substeps < 2:
            raise ValueError(f"substeps must be at least 2, got {substeps}")
        if not 0.05 <= robot_radius < 0.5:
            raise ValueError(f"robot_radius must be in [0.05, 0.5) cells, got {robot_radius}")
        self.map = game_map
        self.n_games = n_games
        self.robot_radius = float(robot_radius)
        self.substeps = int(substeps)
        self.dt = 1.0 / self.substeps
        self.drive = drive or Drive()
        velocity = self.drive.body_velocities()
        lin, ang = velocity[:, 0], velocity[:, 1]
        straight = np.abs(ang) <= 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            radius = np.where(straight, 0.0, lin / ang)  # signed turning radius; 0 on the spot or straight
        # Per action: linear speed, angular speed, turning radius, straight or not.
        self._action_table = (lin, ang, radius, straight)

        self.space = pymunk.Space()
        # Enough solver iterations to converge: then a game's result does not depend on the order in
        # which the solver meets its contacts, which differs between a lone game and one among K.
        self.space.iterations = 20
        self.space.collision_slop = 0.005  # the default (0.1) is a third of a robot at our scale
        self._space_ptr = self.space._space
        self._native_step = _lib.cpSpaceStep
        if offsets is None:
            cols = math.ceil(math.sqrt(n_games))
            pitch = np.array([game_map.width + _GAP, game_map.height + _GAP])
            index = np.arange(n_games)
            offsets = np.stack([index % cols, index // cols], axis=1) * pitch
        self.offsets = np.asarray(offsets, dtype=np.float64).reshape(n_games, 2)
        """``(K, 2)`` world-space origin of each game."""

        static = self.space.static_body
        for offset in self.offsets:
            for (ax, ay), (bx, by) in game_map.walls:
                seg = pymunk.Segment(
                    static, (ax + offset[0], ay + offset[1]), (bx + offset[0], by + offset[1]), WALL_RADIUS
                )
                seg.friction = 0.2
                seg.elasticity = 0.0
                seg.filter = WALL_FILTER
                self.space.add(seg)

        self._moment = pymunk.moment_for_circle(self.drive.mass, 0, self.robot_radius)
        self.robots: list[list[pymunk.Body]] = [[] for _ in range(n_games)]
        """Per game, the pursuer's and the evader's dynamic bodies."""
        self.controls: list[list[pymunk.Body]] = [[] for _ in range(n_games)]
        """Per game, the kinematic control bodies that drive the robots."""
        self.pivots: list[list[pymunk.PivotJoint]] = [[] for _ in range(n_games)]
        self._parts: list[list[object]] = [[] for _ in range(n_games)]
        self._anchor_radius = np.zeros((n_games, 2))
        self._robot_ids = np.zeros((n_games, 2), dtype=np.uintp)
        self._control_ids = np.zeros((n_games, 2), dtype=np.uintp)
        # pymunk.batch.Buffer never frees its native arrays: keep one of each for the world's lifetime.
        self._buffer = pmb.Buffer()
        self._id_buffer = pmb.Buffer()
        self._write_buffer = pmb.Buffer()
        self._state = np.zeros((0, _BODY_LAYOUT.float_stride))
        self.steps = np.zeros(n_games, dtype=np.int64)
        """``(K,)`` actions applied since each game's last reset."""
        # Placeholder poses, apart; Game.reset() places the robots.
        start = np.zeros((n_games, 2, 3))
        start[:, :, :2] = [[0.5, 0.5], [1.5, 0.5]]
        self.set_poses(start)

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
        if len(self._state) != len(body_ids):
            self._state = np.zeros((len(body_ids), _BODY_LAYOUT.float_stride))

    # ------------------------------------------------------------------ state

    def _read(self) -> None:
        self._buffer.clear()
        pmb.get_space_bodies(self.space, _BODY_FIELDS, self._buffer)
        self._state = np.frombuffer(self._buffer.float_buf(), dtype=np.float64).reshape(self._state.shape).copy()
        rows = self._state[self._robot_rows]  # (K, 2, 6): angle, x, y, vx, vy, w
        poses = np.empty(rows.shape[:2] + (3,))
        poses[..., :2] = rows[..., 1:3] - self.offsets[:, None, :]
        poses[..., 2] = wrap_angle(rows[..., 0])
        poses.flags.writeable = False  # shared by every reader until the next step
        self._poses = poses

    def _write(self) -> None:
        self._write_buffer.set_float_buf(self._state.ravel())  # points at our array: nothing is copied
        pmb.set_space_bodies(self.space, _BODY_FIELDS, self._write_buffer)

    @property
    def poses(self) -> np.ndarray:
        """``(K, 2, 3)`` robot poses ``(x, y, theta)`` in map coordinates (read-only; copy to change)."""
        return self._poses

    @property
    def velocities(self) -> np.ndarray:
        """``(K, 2, 3)`` robot velocities ``(vx, vy, omega)``."""
        return self._state[self._robot_rows][..., 3:6].copy()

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
        for g, pose in zip(games.tolist(), poses, strict=True):
            self._build_robots(g, pose)
        self._index_rows()
        self._read()
        self.steps[games] = 0

    def _set_anchor(self, radius: np.ndarray) -> None:
        """Put each pivot's control-side anchor at the robot's offset from its turning centre."""
        games, agents = np.nonzero(self._anchor_radius != radius)
        for g, agent in zip(games.tolist(), agents.tolist(), strict=True):
            r = float(radius[g, agent])
            _lib.cpPivotJointSetAnchorA(self.pivots[g][agent]._constraint, (0.0, -r))
            self._anchor_radius[g, agent] = r

    # ------------------------------------------------------------------ dynamics

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Apply one action per robot for one time unit; return the new ``(K, 2, 3)`` poses.

        Args:
            actions: ``(K, 2)`` integer actions (see :class:`~pursuit_physics.constants.Action`).
        """
        actions = np.asarray(actions)
        if actions.shape != (self.n_games, 2):
            raise ValueError(f"actions must have shape ({self.n_games}, 2), got {actions.shape}")
        if actions.dtype.kind not in "iu" or actions.min() < 0 or actions.max() >= N_ACTIONS:
            raise ValueError(f"actions must be integers in [0, {N_ACTIONS}), got {actions!r}")
        robot = self._state[self._robot_rows]  # (K, 2, 6): angle, x, y, vx, vy, w
        theta = robot[..., 0]
        lin, ang, r, straight = (self._action_table[i][actions] for i in range(4))
        cos, sin = np.cos(theta), np.sin(theta)
        control = robot  # a fresh copy (fancy indexing): fill it in place
        # The turning centre, r to the left of the robot (the robot itself when r = 0).
        control[..., 1] += r * -sin
        control[..., 2] += r * cos
        control[..., 3] = np.where(straight, lin * cos, 0.0)
        control[..., 4] = np.where(straight, lin * sin, 0.0)
        control[..., 5] = np.where(straight, 0.0, ang)
        self._state[self._control_rows] = control
        self._write()
        self._set_anchor(r)
        # pymunk's Space.step wraps the native step with bookkeeping for callbacks and deferred
        # removals, which this world never uses; the native call is the same physics, a third cheaper.
        native, dt = self._native_step, self.dt
        for _ in range(self.substeps):
            native(self._space_ptr, dt)
        self._read()
        self.steps += 1
        return self.poses

    # ------------------------------------------------------------------ queries

    def line_of_sight(self, games: np.ndarray, agents: np.ndarray) -> np.ndarray:
        """Whether the segment from robot ``agents[i]`` to the other robot of game ``games[i]`` is free of walls.

        Casts against the same pymunk wall shapes that collide.
        """
        games = np.asarray(games, dtype=np.int64)
        agents = np.asarray(agents, dtype=np.int64)
        rows = self._state[self._robot_rows]
        clear = np.ones(len(games), dtype=bool)
        for i, (g, a) in enumerate(zip(games.tolist(), agents.tolist(), strict=True)):
            start = rows[g, a, 1:3]
            end = rows[g, 1 - a, 1:3]
            hit = self.space.segment_query_first(tuple(start), tuple(end), 0.0, WALL_QUERY)
            clear[i] = hit is None
        return clear
