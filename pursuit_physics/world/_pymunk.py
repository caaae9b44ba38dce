"""The one place that reaches into pymunk's internals: its native step, the batch body buffers,
the pivot anchor setter and the segment query, with the Python API used everywhere else.

Why: pymunk's public ``Space.step`` wraps the native step with bookkeeping for callbacks and
deferred removals that our worlds never use, and ``pymunk.batch.get/set_space_bodies`` build
their native call data anew at every call; calling the same native functions directly is the
same physics at a third less cost. Everything here is pymunk 7.x (checked by the suite with
the oldest supported release, 7.4).
"""

from __future__ import annotations

from collections import deque
from itertools import repeat
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pmb
from pymunk._chipmunk_cffi import ffi as _ffi
from pymunk._chipmunk_cffi import lib as _lib

__all__ = [
    "BODY_FLOATS",
    "BodyBatch",
    "PivotAnchors",
    "constraint_pointer",
    "native_step",
    "remove",
    "segments_clear",
    "space_pointer",
    "untrack_new_bodies",
]

_BODY_FIELDS = (
    pmb.BodyFields.ANGLE | pmb.BodyFields.POSITION | pmb.BodyFields.VELOCITY | pmb.BodyFields.ANGULAR_VELOCITY
)
BODY_FLOATS = pmb.get_body_layout(_BODY_FIELDS).float_stride
"""Floats per body in a :class:`BodyBatch` row: angle, x, y, vx, vy, angular velocity."""

native_step = _lib.cpSpaceStep
"""``native_step(space_pointer, dt)``: one Chipmunk step, without Space.step's Python bookkeeping."""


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
    """The native ``cpConstraint*`` of a joint, for :class:`PivotAnchors`."""
    return constraint._constraint


_CACHED_ANCHORS = 64
"""Distinct anchor values a :class:`PivotAnchors` keeps converted: the discrete drive has a few;
continuous commands give a new one at almost every step, which are passed as they come."""


class PivotAnchors:
    """Sets pivot joints' first anchor to ``(0, y)`` by native calls with prebuilt arguments.

    pymunk has no batch setter for joints, so this is one native call per joint; the anchors
    of the discrete drive take a few distinct values (one per kind of move), each converted to a
    ``cpVect`` once. Continuous commands' values, all different, are converted at each call
    rather than kept (keeping them grew the memory by 0.5 KB a step).
    """

    def __init__(self) -> None:
        self._set = _lib.cpPivotJointSetAnchorA
        self._owners: dict[float, Any] = {}  # keeps each cpVect's memory alive
        self._values: dict[float, Any] = {}

    def set(self, pointers: list[Any], ys: list[float]) -> None:
        """Anchor ``(0, ys[i])`` on the joint at ``pointers[i]`` (from :func:`constraint_pointer`)."""
        values = self._values
        try:
            vectors = list(map(values.__getitem__, ys))
        except KeyError:  # a value not met before: build its cpVect once, while there is room
            for y in set(ys).difference(values):
                if len(values) >= _CACHED_ANCHORS:
                    break
                self._owners[y] = owner = _ffi.new("cpVect *", (0.0, y))
                values[y] = owner[0]
            vectors = [values[y] if y in values else (0.0, y) for y in ys]  # cffi converts a tuple
        # map() runs the loop without a Python frame per joint; deque(maxlen=0) drains it.
        deque(map(self._set, pointers, vectors), maxlen=0)


class BodyBatch:
    """Reads and writes every body of a space at once, as rows of :data:`BODY_FLOATS` floats in
    pymunk's body iteration order (what ``pymunk.batch`` does, with its call data built once).

    pymunk.batch.Buffer never frees its native arrays, so one batch keeps its buffers for the
    space's lifetime.
    """

    def __init__(self, space: pymunk.Space) -> None:
        self.space = space
        self._pointer = space._space
        self._read_buffer = pmb.Buffer()
        self._write_buffer = pmb.Buffer()
        self._id_buffer = pmb.Buffer()
        self._read_data = self._call_data(self._read_buffer)
        self._write_data = self._call_data(self._write_buffer)
        self._each_body = _lib.cpSpaceEachBody
        self._get = _ffi.addressof(_lib, "pmSpaceBodyGetIteratorFuncBatched")
        self._set = _ffi.addressof(_lib, "pmSpaceBodySetIteratorFuncBatched")

    @staticmethod
    def _call_data(buffer: pmb.Buffer) -> Any:
        data = _ffi.new("pmBatchedData *")
        data.fields = _BODY_FIELDS.value
        data.floatArray = buffer._float_arr
        data.intArray = buffer._int_arr
        return data

    def body_ids(self) -> np.ndarray:
        """The ``Body.id`` of every body, in iteration order."""
        self._id_buffer.clear()
        pmb.get_space_bodies(self.space, pmb.BodyFields.BODY_ID, self._id_buffer)
        return np.frombuffer(self._id_buffer.int_buf(), dtype=np.uintp).copy()

    def read(self, n_bodies: int) -> np.ndarray:
        """``(n_bodies, BODY_FLOATS)``: a fresh array of every body's state."""
        self._read_buffer.clear()
        self._each_body(self._pointer, self._get, self._read_data)
        return np.frombuffer(self._read_buffer.float_buf(), dtype=np.float64).reshape(n_bodies, BODY_FLOATS).copy()

    def write(self, state: np.ndarray) -> None:
        """Set every body's state from ``state`` (C-contiguous, as :meth:`read` returns it)."""
        self._write_buffer.set_float_buf(state.ravel())  # points at the array: nothing is copied
        floats = self._write_buffer._float_arr
        count, floats.num = floats.num, 0  # the setter walks the array from its start
        self._each_body(self._pointer, self._set, self._write_data)
        floats.num = count
