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

from .._ccall import call_pd, call_ppp, store_f64
from .._jit import njit, prange

__all__ = [
    "SpacesRecord",
    "drive",
    "read_poses",
    "set_anchors",
    "step_space",
    "step_spaces",
    "substeps",
    "write_bodies",
]

_STEP, _EACH_BODY, _GET, _SET = range(4)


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
    bounds: np.ndarray
    anchor_offset: int


_TWO_PI = 2 * math.pi


@njit(cache=True, nogil=True)
def _each_body(functions: np.ndarray, space: int, iterator: int, data: np.ndarray, floats: np.ndarray) -> None:
    floats[0] = 0  # the batch iterators read or write from the array's count on
    call_ppp(functions[_EACH_BODY], space, iterator, data.ctypes.data)


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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
    # element by element: a slice assignment has numba compile its shape-error message (seconds)
    for i in range(end - start):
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


@njit(cache=True, nogil=True)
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
