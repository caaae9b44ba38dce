"""A documented hook into the physics' internals, for benchmarks and probes, not for simulations.

The benchmarks (``benchmarks/``) time the native pymunk steps, drive bare native loops and try
other drive constructions; they reach the world's internals only through these functions. What
they return (the internal space objects and their attributes) may change with any release.
Every patch is undone when its ``with`` block ends.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from typing import Any

from . import _pymunk, _step
from . import space as _space_module
from . import threads as _threads

__all__ = ["local_spaces", "native_spaces", "native_step", "native_timer", "patch_spaces", "physics_threads"]


def native_step(space: Any, dt: float) -> None:
    """One native ``cpSpaceStep`` of a native space pointer (see :func:`native_spaces`)."""
    _pymunk.native_step(space, dt)


@contextlib.contextmanager
def native_timer() -> Iterator[list[float]]:
    """Time the native steps of every space that any world in this process steps while the block
    runs; yields a one-item list that holds the seconds spent in them so far.

    Inside the block a space's step is its three compiled parts called one by one (the commands,
    the substeps, the read), with the same results; only the substeps are timed. The seconds of
    spaces stepped in several threads at once add up, as CPU-seconds do.
    """
    spent = [0.0]
    lock = threading.Lock()  # the spaces of a world step in several threads

    def timed_run(self: Any, arguments: _step.StepArguments) -> Any:
        _step.drive(*arguments.drive_arguments())
        start = time.perf_counter()
        _step.substeps(arguments.functions, arguments.space, arguments.count, arguments.dt)
        took = time.perf_counter() - start
        with lock:
            spent[0] += took
        return _step.read_poses(*self._read_arguments())  # the poses the call was prepared from, as then

    with patch_spaces(run=timed_run):
        yield spent


def physics_threads() -> int:
    """The most physics threads this process has run: its physics pool's, the calling thread
    included, or a compiled call's (1 while no world has asked for more)."""
    pool = _threads._pool.size if _threads._pool is not None else 1
    return max(pool, _threads._compiled_most)


def local_spaces(world: Any) -> list[Any]:
    """The internal space objects of a world."""
    return list(world._spaces.spaces)


def native_spaces(world: Any) -> list[Any]:
    """The native space pointers of a world, for bare loops of :func:`native_step`."""
    return [space._pointer for space in local_spaces(world)]


@contextlib.contextmanager
def patch_spaces(wall_radius: float | None = None, **methods: Any) -> Iterator[type]:
    """Replace methods of the internal space class (``__init__``, ``_build_robots``, ``step``, ...) and,
    with ``wall_radius``, the walls' half-thickness, for worlds built inside the block. Yields the
    class, whose original methods the replacements may call."""
    cls = _space_module._Space
    saved = {name: getattr(cls, name) for name in methods}
    radius = _space_module.WALL_RADIUS
    try:
        for name, method in methods.items():
            setattr(cls, name, method)
        if wall_radius is not None:
            _space_module.WALL_RADIUS = wall_radius
        yield cls
    finally:
        for name, method in saved.items():
            setattr(cls, name, method)
        _space_module.WALL_RADIUS = radius
