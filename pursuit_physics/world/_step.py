"""The compiled step of one pymunk space: commands in, substeps, poses out, in one nogil call.

A space's whole step runs here without the GIL, so threads that each step their own spaces run the
physics on every core (see :class:`~pursuit_physics.world.space._Spaces`). Chipmunk is called
through the addresses in :data:`~pursuit_physics.world._pymunk.NATIVE_FUNCTIONS` and the bodies are
read and written through pymunk's batch iterators (:class:`~pursuit_physics.world._pymunk.NativeBodies`),
the same native calls, in the same order, as pymunk's Python API would make.

Arguments shared by the kernels:

* ``functions``: :data:`NATIVE_FUNCTIONS`; ``space``: the ``cpSpace *``;
* ``data``, ``floats``, ``state``: a :class:`NativeBodies`' call data and its ``(bodies, 6)`` rows
  (angle, x, y, vx, vy, angular velocity);
* ``robot_rows``, ``control_rows``: for each robot in the space (``live[j]`` in the game-major
  numbering), the rows of its body and of its control body;
* ``previous``: every robot's ``(x, y, theta)`` in world coordinates after the last read, which the
  robots out of the space keep; ``robot_offsets``: each robot's game origin as ``(x, y, 0)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._ccall import call_pd, call_pp, call_ppp, store_f64
from .._jit import njit, prange

__all__ = [
    "SpacesRecord",
    "StepArguments",
    "drive",
    "park_games",
    "read_poses",
    "rebuild_games",
    "set_anchors",
    "step_space",
    "step_spaces",
    "substeps",
    "write_bodies",
]

# NATIVE_FUNCTIONS' order
_STEP, _EACH_BODY, _GET, _SET = range(4)
_REMOVE_BODY, _REMOVE_SHAPE, _REMOVE_CONSTRAINT, _ADD_BODY, _ADD_SHAPE, _ADD_CONSTRAINT = range(4, 10)
_CONTROL, _BODY, _SHAPE = range(3)  # a robot's parts in SpacesRecord.parts


class SpacesRecord(NamedTuple):
    """Every space of a world as :func:`step_spaces` takes them: the arrays of a
    :class:`~.space.SpaceArrays` (row ``s`` is space ``s``), by name."""

    pointers: np.ndarray
    data: np.ndarray
    floats: np.ndarray
    state: np.ndarray
    bodies: np.ndarray
    n_live: np.ndarray
    live: np.ndarray
    robot_rows: np.ndarray
    control_rows: np.ndarray
    anchor_radius: np.ndarray
    pivots: np.ndarray
    parts: np.ndarray
    bounds: np.ndarray
    anchor_offset: int
    impulse_offset: int
    bias_offset: int


class StepArguments(NamedTuple):
    """The arguments of :func:`step_space`, by name and in its order (a test holds the two alike):
    made by keyword (:meth:`~.space._Space.step_arguments`), passed as ``step_space(*arguments)``,
    so that no argument can take another's place. Those before ``count`` are :func:`drive`'s."""

    functions: np.ndarray
    space: np.uint64
    data: np.ndarray
    floats: np.ndarray
    state: np.ndarray
    robot_rows: np.ndarray
    control_rows: np.ndarray
    live: np.ndarray
    table: np.ndarray
    choice: np.ndarray
    anchor_radius: np.ndarray
    pivots: np.ndarray
    anchor_offset: int
    count: int
    """substeps per time unit"""
    dt: float
    """each substep's length"""
    previous: np.ndarray
    robot_offsets: np.ndarray

    def drive_arguments(self) -> tuple:
        """The arguments of :func:`drive`: those before ``count``."""
        return tuple(self)[: self._fields.index("count")]


_TWO_PI = 2 * math.pi


@njit(cache=True, nogil=True, inline="always")
def _each_body(functions: np.ndarray, space: int, iterator: int, data: np.ndarray, floats: np.ndarray) -> None:
    floats[0] = 0  # the batch iterators read or write from the array's count on
    call_ppp(functions[_EACH_BODY], space, iterator, data.ctypes.data)


@njit(cache=True, nogil=True, inline="always")
def write_bodies(functions: np.ndarray, space: int, data: np.ndarray, floats: np.ndarray) -> None:
    """Set every body of the space from the rows its ``data`` points at."""
    _each_body(functions, space, functions[_SET], data, floats)


@njit(cache=True, nogil=True)
def read_poses(
    functions: np.ndarray,
    space: int,
    data: np.ndarray,
    floats: np.ndarray,
    state: np.ndarray,
    robot_rows: np.ndarray,
    live: np.ndarray,
    previous: np.ndarray,
    robot_offsets: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Read every body into ``state``; return new ``(robots, 3)`` poses in world coordinates (theta
    wrapped into [-pi, pi)) and in map coordinates."""
    _each_body(functions, space, functions[_GET], data, floats)
    flat = previous.copy()
    for j in range(len(live)):
        row, robot = robot_rows[j], live[j]
        flat[robot, 0] = state[row, 1]
        flat[robot, 1] = state[row, 2]
        theta = state[row, 0] + math.pi
        flat[robot, 2] = (theta % _TWO_PI) - math.pi
    local = np.empty_like(flat)
    for robot in range(flat.shape[0]):  # a loop, not an array expression: numba compiles it in a fraction
        for column in range(3):
            local[robot, column] = flat[robot, column] - robot_offsets[robot, column]
    return flat, local


@njit(cache=True, nogil=True, inline="always")
def set_anchors(
    live: np.ndarray, radius: np.ndarray, anchor_radius: np.ndarray, pivots: np.ndarray, anchor_offset: int
) -> None:
    """Put the pivot of robot ``live[j]``'s control-side anchor at ``(0, -radius[j])``, where it has changed:
    the robot's offset from its turning centre."""
    for j in range(len(live)):
        robot = live[j]
        if anchor_radius[robot] != radius[j]:
            anchor_radius[robot] = radius[j]
            store_f64(pivots[robot] + anchor_offset, 0.0)
            store_f64(pivots[robot] + anchor_offset + 8, -radius[j])


@njit(cache=True, nogil=True, inline="always")
def drive(
    functions: np.ndarray,
    space: int,
    data: np.ndarray,
    floats: np.ndarray,
    state: np.ndarray,
    robot_rows: np.ndarray,
    control_rows: np.ndarray,
    live: np.ndarray,
    table: np.ndarray,
    choice: np.ndarray,
    anchor_radius: np.ndarray,
    pivots: np.ndarray,
    anchor_offset: int,
) -> None:
    """Set the control bodies, robots' turn rates and pivot anchors for the next time unit: robot
    ``live[j]`` follows the control row ``table[choice[live[j]]]`` (see ``space._action_table``)."""
    radius = np.empty(len(live))
    for j in range(len(live)):
        robot, body, control = live[j], robot_rows[j], control_rows[j]
        row = table[choice[robot]]
        theta = state[body, 0]
        cos, sin = math.cos(theta), math.sin(theta)
        # The turning centre, r to the left of the robot (the robot itself when r = 0); a straight
        # move slides the control body, a turn or an arc spins it about the turning centre:
        #   control = (angle, x, y, 0, 0, 0) + (0, r, r, lin, lin, w) * (0, -sin, cos, cos, sin, 1),
        # every product and sum written out as the numpy expression it replaced computed them.
        state[control, 0] = state[body, 0] * 1.0 + row[0] * 0.0
        state[control, 1] = state[body, 1] * 1.0 + row[1] * -sin
        state[control, 2] = state[body, 2] * 1.0 + row[2] * cos
        state[control, 3] = state[body, 3] * 0.0 + row[3] * cos
        state[control, 4] = state[body, 4] * 0.0 + row[4] * sin
        state[control, 5] = state[body, 5] * 0.0 + row[5] * 1.0
        state[body, 5] = row[5]  # the robot turns at the commanded rate, as its control body
        radius[j] = row[1]
    write_bodies(functions, space, data, floats)
    set_anchors(live, radius, anchor_radius, pivots, anchor_offset)


@njit(cache=True, nogil=True, inline="always")
def substeps(functions: np.ndarray, space: int, count: int, dt: float) -> None:
    """``count`` native steps of ``dt``."""
    for _ in range(count):
        call_pd(functions[_STEP], space, dt)


@njit(cache=True, nogil=True)
def step_space(
    functions: np.ndarray,
    space: int,
    data: np.ndarray,
    floats: np.ndarray,
    state: np.ndarray,
    robot_rows: np.ndarray,
    control_rows: np.ndarray,
    live: np.ndarray,
    table: np.ndarray,
    choice: np.ndarray,
    anchor_radius: np.ndarray,
    pivots: np.ndarray,
    anchor_offset: int,
    count: int,
    dt: float,
    previous: np.ndarray,
    robot_offsets: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One time unit of the space: :func:`drive`, ``count`` substeps of ``dt``, then the new poses as
    :func:`read_poses` returns them."""
    drive(
        functions, space, data, floats, state, robot_rows, control_rows, live, table, choice,
        anchor_radius, pivots, anchor_offset,
    )  # fmt: skip
    substeps(functions, space, count, dt)
    return read_poses(functions, space, data, floats, state, robot_rows, live, previous, robot_offsets)


@njit(cache=True, nogil=True, inline="always")
def _step_one_space(
    functions: np.ndarray,
    spaces: SpacesRecord,
    s: int,
    table: np.ndarray,
    choice: np.ndarray,
    count: int,
    dt: float,
    flat: np.ndarray,
    robot_offsets: np.ndarray,
    local: np.ndarray,
) -> None:
    """:func:`step_space` of space ``s`` of :func:`step_spaces`' arguments, its poses written back."""
    start, end = spaces.bounds[s], spaces.bounds[s + 1]
    m, n_bodies = spaces.n_live[s], spaces.bodies[s]
    new, mapped = step_space(
        functions, spaces.pointers[s], spaces.data[s], spaces.floats[s], spaces.state[s, :n_bodies],
        spaces.robot_rows[s, :m], spaces.control_rows[s, :m], spaces.live[s, :m], table,
        choice[start:end], spaces.anchor_radius[s], spaces.pivots[s], spaces.anchor_offset,
        count, dt, flat[start:end], robot_offsets[start:end],
    )  # fmt: skip
    _write_poses(flat, local, start, new, mapped)


@njit(cache=True, nogil=True, inline="always")
def _write_poses(flat: np.ndarray, local: np.ndarray, start: int, new: np.ndarray, mapped: np.ndarray) -> None:
    """A space's poses read (world coordinates ``new``, map coordinates ``mapped``) into its rows of
    ``flat`` and ``local`` from ``start`` on, element by element: a slice assignment has numba
    compile its shape-error message (seconds)."""
    for i in range(new.shape[0]):
        for j in range(3):
            flat[start + i, j] = new[i, j]
            local[start + i, j] = mapped[i, j]


@njit(cache=True, nogil=True, parallel=True)
def _step_spaces_threaded(
    functions: np.ndarray,
    spaces: SpacesRecord,
    table: np.ndarray,
    choice: np.ndarray,
    count: int,
    dt: float,
    flat: np.ndarray,
    robot_offsets: np.ndarray,
    local: np.ndarray,
    moving: np.ndarray,
) -> None:
    """:func:`step_spaces` with the spaces shared out between numba's threads (each space's rows and
    poses are its own, so the threads never write the same memory)."""
    for s in prange(spaces.pointers.shape[0]):
        if moving[s]:
            _step_one_space(functions, spaces, s, table, choice, count, dt, flat, robot_offsets, local)


@njit(cache=True, nogil=True, inline="always")
def step_spaces(
    functions: np.ndarray,
    spaces: SpacesRecord,
    table: np.ndarray,
    choice: np.ndarray,
    count: int,
    dt: float,
    flat: np.ndarray,
    robot_offsets: np.ndarray,
    local: np.ndarray,
    moving: np.ndarray,
    threaded: bool = False,
) -> None:
    """One time unit of every space of a world (:class:`~.space.SpaceArrays` as a :class:`SpacesRecord`),
    one after the other: :func:`step_space` of each, robot ``i`` of the world (game-major) following
    ``table[choice[i]]``. ``flat`` ``(K * R, 3)``, the poses in world coordinates after the last read,
    is updated in place, and ``local`` ``(K * R, 3)`` receives them in map coordinates. Only the
    spaces where ``moving[s]`` step; the others' rows of ``flat`` and ``local`` are left as they are.

    With ``threaded``, numba's threads (as many as ``numba.set_num_threads`` allows) step the spaces
    at once: a game depends only on its own space, so the results are the same."""
    if threaded and spaces.pointers.shape[0] > 1:
        _step_spaces_threaded(functions, spaces, table, choice, count, dt, flat, robot_offsets, local, moving)
        return
    for s in range(spaces.pointers.shape[0]):
        if moving[s]:
            _step_one_space(functions, spaces, s, table, choice, count, dt, flat, robot_offsets, local)


@njit(cache=True, nogil=True)
def _owners(live: np.ndarray, robot_rows: np.ndarray, control_rows: np.ndarray) -> np.ndarray:
    """Chipmunk's array of a space's moving bodies, as rows: each row's owner is ``robot * 2`` (the
    robot's body) or ``robot * 2 + 1`` (its control body); the static bodies come after them."""
    owners = np.empty(2 * len(live), dtype=np.int64)
    for j in range(len(live)):
        owners[robot_rows[j]] = 2 * live[j]
        owners[control_rows[j]] = 2 * live[j] + 1
    return owners


@njit(cache=True, nogil=True)
def _places(live: np.ndarray, n_robots: int) -> np.ndarray:
    """``(n_robots,)`` each robot's place among a space's ``live`` robots (-1: not in the space)."""
    slot = np.empty(n_robots, dtype=np.int64)
    for i in range(n_robots):
        slot[i] = -1
    for j in range(len(live)):
        slot[live[j]] = j
    return slot


@njit(cache=True, nogil=True)
def _remove_robot(
    functions: np.ndarray, pointer: int, parts: np.ndarray, pivots: np.ndarray, robot: int, owners: np.ndarray,
    n_rows: int,
) -> int:  # fmt: skip
    """Take robot ``robot``'s parts out of the space as ``Space.remove`` does (control body, body,
    shape, pivot); returns the moving-body rows left."""
    call_pp(functions[_REMOVE_BODY], pointer, parts[robot, _CONTROL])
    n_rows = _take_out(owners, n_rows, 2 * robot + 1)
    call_pp(functions[_REMOVE_BODY], pointer, parts[robot, _BODY])
    n_rows = _take_out(owners, n_rows, 2 * robot)
    call_pp(functions[_REMOVE_SHAPE], pointer, parts[robot, _SHAPE])
    call_pp(functions[_REMOVE_CONSTRAINT], pointer, pivots[robot])
    return n_rows


@njit(cache=True, nogil=True)
def _read_rows(
    functions: np.ndarray,
    spaces: SpacesRecord,
    s: int,
    owners: np.ndarray,
    n_rows: int,
    flat: np.ndarray,
    robot_offsets: np.ndarray,
    local: np.ndarray,
) -> None:
    """Each live robot's body rows from the rows' ``owners``, then the space's poses read into
    ``flat`` and ``local`` (the absent robots keep theirs), as a placement or removal reads them."""
    start, end, m = spaces.bounds[s], spaces.bounds[s + 1], spaces.n_live[s]
    live, robot_rows, control_rows = spaces.live[s, :m], spaces.robot_rows[s, :m], spaces.control_rows[s, :m]
    slot = _places(live, end - start)
    for row in range(n_rows):
        if owners[row] % 2 == 0:
            robot_rows[slot[owners[row] // 2]] = row
        else:
            control_rows[slot[owners[row] // 2]] = row
    new, mapped = read_poses(
        functions, spaces.pointers[s], spaces.data[s], spaces.floats[s], spaces.state[s, : spaces.bodies[s]],
        robot_rows, live, flat[start:end], robot_offsets[start:end],
    )  # fmt: skip
    _write_poses(flat, local, start, new, mapped)


@njit(cache=True, nogil=True, inline="always")
def _take_out(owners: np.ndarray, n_rows: int, owner: int) -> int:
    """Chipmunk's ``cpArrayDeleteObj`` on the space's body rows: the last row moves into the one
    that ``owner`` leaves. Returns the rows left."""
    for row in range(n_rows):
        if owners[row] == owner:
            owners[row] = owners[n_rows - 1]
            return n_rows - 1
    raise RuntimeError("a robot's body is not among its space's body rows")


@njit(cache=True, nogil=True, inline="always")
def rebuild_games(
    functions: np.ndarray,
    spaces: SpacesRecord,
    s: int,
    games: np.ndarray,
    poses: np.ndarray,
    flat: np.ndarray,
    robot_offsets: np.ndarray,
    local: np.ndarray,
) -> None:
    """Start games ``games`` of space ``s`` (their numbers in the space, ascending, every robot of
    them in it) afresh, their robots at rest at ``poses`` ``(n, R, 3)`` (map coordinates): what
    ``_Space.set_poses`` does with new bodies, shapes and joints, done with the same ones, so that
    Chipmunk sees the same calls in the same order and gives the same bytes (tested).

    Each robot's bodies are set to the new pose with no velocity before its parts leave the space
    (a shape put back takes its bounding box, and the index its margin, from its body then), their
    bias velocities (what the last contacts left for the next step to spend) and the joint's
    accumulated impulse and anchor are cleared (new parts have none), and the parts leave
    and come back in the order of ``Space.remove`` and ``Space.add``: every robot's control body,
    body, shape and pivot, then the bodies, then the shapes and pivots. Chipmunk then gives the
    shapes the same new hash ids and its arrays the same order as new parts would get; the body
    rows follow that order (``cpArrayDeleteObj`` moves the last row into the one left). The
    space's poses are then read, as a placement reads them: ``flat`` and ``local`` receive them."""
    n_robots = poses.shape[1]
    start, end = spaces.bounds[s], spaces.bounds[s + 1]
    m, n_bodies = spaces.n_live[s], spaces.bodies[s]
    pointer, state = spaces.pointers[s], spaces.state[s, :n_bodies]
    live, robot_rows, control_rows = spaces.live[s, :m], spaces.robot_rows[s, :m], spaces.control_rows[s, :m]
    slot = _places(live, end - start)
    for i in range(len(games)):
        for agent in range(n_robots):
            robot = games[i] * n_robots + agent
            if slot[robot] < 0:
                raise RuntimeError("rebuild_games needs every robot of its games in the space")
            x = poses[i, agent, 0] + robot_offsets[start + robot, 0]
            y = poses[i, agent, 1] + robot_offsets[start + robot, 1]
            for row in (robot_rows[slot[robot]], control_rows[slot[robot]]):
                state[row, 0], state[row, 1], state[row, 2] = poses[i, agent, 2], x, y
                state[row, 3], state[row, 4], state[row, 5] = 0.0, 0.0, 0.0
    write_bodies(functions, pointer, spaces.data[s], spaces.floats[s])
    owners, n_rows = _owners(live, robot_rows, control_rows), 2 * m
    parts, pivots = spaces.parts[s], spaces.pivots[s]
    for i in range(len(games)):
        first = games[i] * n_robots
        for robot in range(first, first + n_robots):
            for body in (parts[robot, _CONTROL], parts[robot, _BODY]):
                for k in range(3):  # v_bias (x, y) and w_bias
                    store_f64(body + spaces.bias_offset + 8 * k, 0.0)
            n_rows = _remove_robot(functions, pointer, parts, pivots, robot, owners, n_rows)
        for robot in range(first, first + n_robots):
            call_pp(functions[_ADD_BODY], pointer, parts[robot, _CONTROL])
            owners[n_rows] = 2 * robot + 1
            call_pp(functions[_ADD_BODY], pointer, parts[robot, _BODY])
            owners[n_rows + 1] = 2 * robot
            n_rows += 2
        for robot in range(first, first + n_robots):
            for offset in (spaces.anchor_offset, spaces.impulse_offset):
                store_f64(pivots[robot] + offset, 0.0)
                store_f64(pivots[robot] + offset + 8, 0.0)
            spaces.anchor_radius[s, robot] = 0.0
            call_pp(functions[_ADD_SHAPE], pointer, parts[robot, _SHAPE])
            call_pp(functions[_ADD_CONSTRAINT], pointer, pivots[robot])
    _read_rows(functions, spaces, s, owners, n_rows, flat, robot_offsets, local)


@njit(cache=True, nogil=True)
def park_games(
    functions: np.ndarray,
    spaces: SpacesRecord,
    s: int,
    games: np.ndarray,
    n_robots: int,
    flat: np.ndarray,
    robot_offsets: np.ndarray,
    local: np.ndarray,
) -> None:
    """Take every robot (``n_robots`` a game) of games ``games`` of space ``s`` (their numbers in the space, ascending,
    every robot of them in it) out of the space: what ``_Space.remove`` does for a parked game,
    through the same Chipmunk calls in the same order (each robot's control body, body, shape and
    pivot). The live robots, their body rows and the space's body count follow, and the poses are
    read, the parked robots keeping theirs (``flat`` and ``local`` receive them)."""
    start, end = spaces.bounds[s], spaces.bounds[s + 1]
    m, n_bodies = spaces.n_live[s], spaces.bodies[s]
    pointer = spaces.pointers[s]
    live, robot_rows, control_rows = spaces.live[s, :m], spaces.robot_rows[s, :m], spaces.control_rows[s, :m]
    owners, n_rows = _owners(live, robot_rows, control_rows), 2 * m
    gone = np.empty(end - start, dtype=np.bool_)
    for i in range(end - start):
        gone[i] = False
    parts, pivots = spaces.parts[s], spaces.pivots[s]
    for i in range(len(games)):
        for robot in range(games[i] * n_robots, (games[i] + 1) * n_robots):
            n_rows = _remove_robot(functions, pointer, parts, pivots, robot, owners, n_rows)
            gone[robot] = True
    kept = 0
    for j in range(m):
        if not gone[live[j]]:
            spaces.live[s, kept] = live[j]
            kept += 1
    spaces.n_live[s] = kept
    spaces.bodies[s] = n_bodies - (2 * m - n_rows)
    _read_rows(functions, spaces, s, owners, n_rows, flat, robot_offsets, local)
