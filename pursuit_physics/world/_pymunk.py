"""The one place that reaches into pymunk's internals: the addresses of its native functions, the
call data of its batch body iterators, where a pivot joint keeps its anchor, and the segment query,
with the Python API used everywhere else.

Why: pymunk's public ``Space.step`` wraps the native step with bookkeeping for callbacks and
deferred removals that our worlds never use, and a step made of Python calls holds the GIL. The
compiled step (:mod:`._step`) calls the same native functions from numba, with no Python in
between, so threads step spaces on every core. Everything here is pymunk 7.x (checked by the
suite with the oldest supported release, 7.4).
"""

from __future__ import annotations

import math
import struct
from itertools import repeat
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pmb
from pymunk._chipmunk_cffi import ffi as _ffi
from pymunk._chipmunk_cffi import lib as _lib

__all__ = [
    "ANCHOR_A_OFFSET",
    "BIAS_OFFSET",
    "BODY_FLOATS",
    "IMPULSE_OFFSET",
    "NATIVE_FUNCTIONS",
    "NativeBodies",
    "address",
    "body_pointer",
    "constraint_pointer",
    "native_step",
    "remove",
    "segments_clear",
    "shape_pointer",
    "space_pointer",
    "untrack_new_bodies",
]

_BODY_FIELDS = (
    pmb.BodyFields.ANGLE | pmb.BodyFields.POSITION | pmb.BodyFields.VELOCITY | pmb.BodyFields.ANGULAR_VELOCITY
)
BODY_FLOATS = pmb.get_body_layout(_BODY_FIELDS).float_stride
"""Floats per body in a :class:`NativeBodies` row: angle, x, y, vx, vy, angular velocity."""

native_step = _lib.cpSpaceStep
"""``native_step(space_pointer, dt)``: one Chipmunk step, without Space.step's Python bookkeeping."""


def address(pointer: Any) -> int:
    """A cffi pointer's address, as compiled code takes it."""
    return int(_ffi.cast("uintptr_t", pointer))


def _function_address(name: str) -> int:
    return address(_ffi.addressof(_lib, name))


NATIVE_FUNCTIONS = np.array(
    [
        _function_address(name)
        for name in (
            "cpSpaceStep",
            "cpSpaceEachBody",
            "pmSpaceBodyGetIteratorFuncBatched",
            "pmSpaceBodySetIteratorFuncBatched",
            "cpSpaceRemoveBody",
            "cpSpaceRemoveShape",
            "cpSpaceRemoveConstraint",
            "cpSpaceAddBody",
            "cpSpaceAddShape",
            "cpSpaceAddConstraint",
        )
    ],
    dtype=np.uintp,
)
"""Addresses of the native functions the compiled step calls, in this order: ``cpSpaceStep(space,
dt)``, ``cpSpaceEachBody(space, iterator, data)``, pymunk's batch getter and setter iterators,
and ``cpSpace{Remove,Add}{Body,Shape,Constraint}(space, part)``, the calls ``Space.remove`` and
``Space.add`` make."""


def _anchor_a_offset() -> int:
    """Where a pivot joint keeps its first anchor, in bytes from the joint's start.

    ``cpPivotJointSetAnchorA`` takes a ``cpVect`` by value, which compiled code cannot pass through
    ctypes; writing the two doubles there is what the setter does (it also wakes the joint's bodies,
    which matters only to spaces that let bodies sleep, and ours never do). The offset is found by
    setting a pattern through pymunk and looking for it, then checked by reading it back.
    """
    joint = pymunk.PivotJoint(pymunk.Body(body_type=pymunk.Body.KINEMATIC), pymunk.Body(1.0, 1.0), (0, 0), (0, 0))
    pattern = (1.2345678901234567e-7, -3.456789012345678e5)
    joint.anchor_a = pattern
    memory = bytes(_ffi.buffer(_ffi.cast("char *", joint._constraint), 160))
    offset = memory.find(struct.pack("=dd", *pattern))
    if offset < 0 or memory.count(struct.pack("=dd", *pattern)) != 1:
        raise RuntimeError("pursuit_physics cannot find where this pymunk keeps a pivot joint's anchor")
    _ffi.cast("double *", joint._constraint)[offset // 8 : offset // 8 + 2] = [0.25, -0.75]
    if tuple(joint.anchor_a) != (0.25, -0.75):
        raise RuntimeError("pursuit_physics cannot set a pivot joint's anchor in this pymunk")
    return offset


ANCHOR_A_OFFSET = _anchor_a_offset()
"""Bytes from a pivot joint's start to its first anchor's two doubles (see :func:`_anchor_a_offset`)."""


def _impulse_offset() -> int:
    """Where a pivot joint keeps its accumulated impulse (``jAcc``), in bytes from its start.

    A fresh joint starts from no impulse, and the solver warm-starts each step from the last one's;
    a joint reused for a new episode (:func:`~._step.rebuild_games`) must start from none too, and
    Chipmunk has no setter for it. Chipmunk's ``cpPivotJoint`` keeps, after its two anchors, the
    solver's ``r1``, ``r2`` and ``k`` (a 2 x 2 matrix), then ``jAcc``: 96 bytes after the first
    anchor. Checked here on a joint that has pulled a body: the impulse pymunk reports is the
    length of the two doubles there, and is zero once they are.
    """
    space = pymunk.Space()
    control, body = pymunk.Body(body_type=pymunk.Body.KINEMATIC), pymunk.Body(1.0, math.inf)
    body.position = (0.3, 0.1)
    joint = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
    joint.error_bias = 0.0
    space.add(control, body, joint)
    control.velocity = (1.0, 0.5)
    space.step(0.1)
    offset = ANCHOR_A_OFFSET + 96
    doubles = _ffi.cast("double *", joint._constraint)
    x, y = doubles[offset // 8], doubles[offset // 8 + 1]
    found = joint.impulse > 0.0 and math.hypot(x, y) == joint.impulse
    doubles[offset // 8], doubles[offset // 8 + 1] = 0.0, 0.0
    if not found or joint.impulse != 0.0:
        raise RuntimeError("pursuit_physics cannot find where this pymunk keeps a pivot joint's impulse")
    return offset


IMPULSE_OFFSET = _impulse_offset()
"""Bytes from a pivot joint's start to its accumulated impulse's two doubles (see :func:`_impulse_offset`)."""


def _bias_offset() -> int:
    """Where a body keeps its bias velocity (``v_bias``, then ``w_bias``), in bytes from its start.

    The solver pushes bodies out of contacts through a bias velocity that the next step's
    position update spends and clears, so between steps a body that touched something carries
    one; a new body has none, and a body reused for a new episode (:func:`~._step.rebuild_games`)
    must not either, and Chipmunk has no setter for it. ``cpBody`` keeps, after its torque, the
    transform (6 doubles) and the user data pointer, then ``v_bias``: 64 bytes after the torque,
    whose place a pattern finds. Checked here on a body pushed out of a wall: the doubles there
    are not zero after the contact, and with them cleared the next step moves the body by its
    velocity alone.
    """

    def pushed_body() -> tuple[pymunk.Space, pymunk.Segment, pymunk.Body]:
        space = pymunk.Space()
        wall = pymunk.Segment(space.static_body, (-5, 0), (5, 0), 0.05)
        body = pymunk.Body(1.0, math.inf)
        body.position = (0.0, 0.2)
        space.add(wall, body, pymunk.Circle(body, 0.3))
        space.step(0.1)
        return space, wall, body

    probe = pymunk.Body(1.0, math.inf)
    pattern = 3.0517578125e-7
    probe.torque = pattern
    memory = bytes(_ffi.buffer(_ffi.cast("char *", probe._body), 256))
    torque = memory.find(struct.pack("=d", pattern))
    offset = torque + 64
    space, wall, body = pushed_body()
    doubles = _ffi.cast("double *", body._body)
    carried = torque >= 0 and memory.count(struct.pack("=d", pattern)) == 1 and doubles[offset // 8 + 1] != 0.0
    doubles[offset // 8], doubles[offset // 8 + 1], doubles[offset // 8 + 2] = 0.0, 0.0, 0.0
    space.remove(wall)
    before = body.position
    space.step(0.1)
    if not carried or body.position != before + body.velocity * 0.1:
        raise RuntimeError("pursuit_physics cannot find where this pymunk keeps a body's bias velocity")
    return offset


BIAS_OFFSET = _bias_offset()
"""Bytes from a body's start to its bias velocity's three doubles (see :func:`_bias_offset`)."""


class NativeBodies:
    """A space's bodies as compiled code reads and writes them: one row of :data:`BODY_FLOATS`
    floats per body in pymunk's iteration order, at the start of ``rows``, and the call data of pymunk's batch iterators
    pointed at it, so that ``cpSpaceEachBody(space, getter or setter, data)`` fills or applies it.

    The call data are numpy arrays laid out as pymunk's ``pmFloatArray`` (``int num, max; double
    *arr``) and ``pmBatchedData`` (``pmIntArray *, pmFloatArray *, int fields``); the compiled code
    sets ``num`` to 0 before each call, since the iterators walk the array from ``num`` on. The
    getter grows the array only when it is nearly full, which ``max`` never lets happen.
    """

    def __init__(
        self,
        space: pymunk.Space,
        floats: np.ndarray | None = None,
        data: np.ndarray | None = None,
        rows: np.ndarray | None = None,
    ) -> None:
        if floats is None or data is None or rows is None:  # arrays of its own
            floats, data = np.zeros(4, dtype=np.int32), np.zeros(3, dtype=np.uintp)
            rows = np.zeros((2 * len(space.bodies) + 64, BODY_FLOATS))
        self.space = address(space._space)
        self.floats = floats  # pmFloatArray: num, max, arr (as two int32): (4,) int32
        self.data = data  # pmBatchedData: intArray (unused), floatArray, fields: (3,) uintp
        self.data[1] = self.floats.ctypes.data
        self.data.view(np.int32)[4] = _BODY_FIELDS.value
        self.rows = rows
        """``(capacity, BODY_FLOATS)``: the memory :attr:`state` always lies at the start of, so that
        the iterators' array never moves and compiled code can hold it for many steps."""
        self.floats[1] = rows.size + 3  # room that the getter never fills, so it never reallocates
        self.floats.view(np.uintp)[1] = rows.ctypes.data
        self.resize(0)  # sets state
        self._space = space
        self._ids = pmb.Buffer()  # pymunk.batch.Buffer never frees its native arrays: one, kept

    def body_ids(self) -> np.ndarray:
        """The ``Body.id`` of every body, in iteration order (the order of :attr:`state`'s rows)."""
        self._ids.clear()
        pmb.get_space_bodies(self._space, pmb.BodyFields.BODY_ID, self._ids)
        return np.frombuffer(self._ids.int_buf(), dtype=np.uintp).copy()

    def resize(self, n_bodies: int) -> None:
        """Make :attr:`state` hold ``n_bodies`` rows (its values are then zeros until read)."""
        if n_bodies > len(self.rows):
            raise RuntimeError(f"a space of {n_bodies} bodies outgrew its {len(self.rows)} rows")
        self.state = self.rows[:n_bodies]
        self.state[:] = 0.0


def space_pointer(space: pymunk.Space) -> Any:
    """The native ``cpSpace*`` of a space, for :data:`native_step`."""
    return space._space


def untrack_new_bodies(space: pymunk.Space) -> None:
    """Forget the bodies ``Space.add`` queued for a mass check in the next ``Space.step``: the native
    step never runs that check, so without this every body ever added stays referenced."""
    space._bodies_to_check.clear()


def remove(space: pymunk.Space, *parts: Any) -> None:
    """``Space.remove(*parts)``, then drop the references it keeps to the removed shapes for
    ``Space.step`` to clear (alive through its callbacks): the native step never does, so without
    this every robot ever removed, with its body, stays in memory (about 1.8 KB per game reset)."""
    space.remove(*parts)
    space._removed_shapes.clear()


def segments_clear(space: Any, starts: list[list[float]], ends: list[list[float]], shape_filter: Any) -> list[bool]:
    """For each segment ``starts[i]`` to ``ends[i]``, whether no shape that ``shape_filter`` admits
    touches it: Chipmunk's first-hit segment query, called for every segment from ``map`` (no
    Python frame and no query-info object per segment, as ``Space.segment_query_first`` has)."""
    n = len(starts)
    hits = map(
        _lib.cpSpaceSegmentQueryFirst,
        repeat(space, n),
        starts,
        ends,
        repeat(0.0),
        repeat(shape_filter),
        repeat(_ffi.NULL),
    )
    return list(map(_ffi.NULL.__eq__, hits))


def constraint_pointer(constraint: pymunk.Constraint) -> Any:
    """The native ``cpConstraint*`` of a joint (its :func:`address` is what the compiled step takes)."""
    return constraint._constraint


def body_pointer(body: pymunk.Body) -> Any:
    """The native ``cpBody*`` of a body."""
    return body._body


def shape_pointer(shape: pymunk.Shape) -> Any:
    """The native ``cpShape*`` of a shape."""
    return shape._shape
