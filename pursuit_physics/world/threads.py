"""The threads that step a world's spaces on every core, and how many a world gets.

A space's step is one compiled call that holds no GIL (:mod:`._step`), so threads in this process
run the physics on as many cores: no pickling, no sockets and no worker processes. Every world
shares one pool per process; a step hands each helper thread a block of spaces and steps the first
block itself.

Why the helpers sleep between steps rather than poll for the next block: on the 2-vCPU machines
measured, a polling helper slowed the stepping thread's own work as much as it saved (the vCPUs
share a core's resources), so a step with two threads was no faster than with one.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

from ..constants import GAMES_PER_SPACE

log = logging.getLogger(__name__)

__all__ = [
    "IdleGauge",
    "PhysicsThreads",
    "compiled_threads",
    "auto_workers",
    "idle_cores",
    "idle_share",
    "physics_pool",
    "resolve_workers",
    "usable_cores",
]


def usable_cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def auto_workers(n_games: int, games_per_space: int = GAMES_PER_SPACE) -> int:
    """The physics thread count ``workers="auto"`` means for ``n_games`` games: one per usable core
    that other programs leave idle, at most one per space. A thread whose core another program wants
    holds up every step of the others, so a busy machine gets fewer (the cores are sampled for a
    tenth of a second, only when the world has more than one space; this process's own threads,
    a compiler or BLAS helper among them, do not count as load)."""
    spaces = math.ceil(n_games / games_per_space)
    if spaces < 2:
        return 1
    cores = usable_cores()
    idle = int(min(float(cores), idle_cores()) + 0.5)
    return max(1, min(cores, spaces, idle))


def _machine_ticks() -> tuple[int, int]:
    """``(idle, total)`` clock ticks of all cores since boot (``/proc/stat``: idle + iowait, and all
    but guest time, which user time already holds)."""
    with open("/proc/stat", encoding="ascii") as f:
        fields = [int(v) for v in f.readline().split()[1:]]
    return fields[3] + fields[4], sum(fields[:8])


def _own_ticks() -> int:
    """Clock ticks this process's threads have run (user + system, ``/proc/self/stat``)."""
    with open("/proc/self/stat", encoding="ascii") as f:
        fields = f.read().rsplit(")", 1)[1].split()  # after the command name, which may hold spaces
    return int(fields[11]) + int(fields[12])  # utime, stime: fields 14 and 15 of proc(5)


def idle_share(before: tuple[int, int, int], after: tuple[int, int, int], cores: int) -> float:
    """How many of ``cores`` other processes left idle between two ``(idle, total, own)`` tick
    samples: the idle ticks plus those this process ran, over all ticks, in cores."""
    idle = (after[0] - before[0]) + (after[2] - before[2])
    total = after[1] - before[1]
    if total <= 0:
        return float(cores)
    return min(float(cores), cores * idle / total)


def _tick_sample() -> tuple[int, int, int]:
    """``(idle, total, own)`` clock ticks now (see :func:`idle_share`)."""
    own = _own_ticks()
    idle, total = _machine_ticks()
    return idle, total, own


def idle_cores(seconds: float = 0.1) -> float:
    """How many cores other processes left idle over the next ``seconds`` (from ``/proc/stat``, less
    this process's own load; elsewhere from the one-minute load average, which lags and counts
    this process too)."""
    try:
        before = _tick_sample()
        time.sleep(seconds)
        after = _tick_sample()
    except (OSError, ValueError, IndexError):
        return _idle_from_load()
    return idle_share(before, after, os.cpu_count() or 1)


def _idle_from_load() -> float:
    busy = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    return max(0.0, (os.cpu_count() or 1) - busy)


class IdleGauge:
    """The threads a run of compiled calls should use now: one per core that other processes left
    idle since the last reading (about the last call's length), at most ``most``. What ``"auto"``
    means call by call, so that a run whose machine gets busy, or idle, follows it: a parallel
    region waits for its slowest thread, and a thread whose core another program holds slows
    every step. A reading is two small file reads, no waiting; the first one is the
    ``first`` given (the count chosen when the run started).

    Args:
        most: the most threads to give (the cores usable, at most one per space).
        first: the threads the first reading gives.
    """

    def __init__(self, most: int, first: int) -> None:
        self.most = max(1, int(most))
        self._first = max(1, min(self.most, int(first)))
        self._last: tuple[int, int, int] | None = None

    def threads(self) -> int:
        """The threads for the next call (see the class)."""
        try:
            now = _tick_sample()
        except (OSError, ValueError, IndexError):
            return max(1, min(self.most, int(_idle_from_load() + 0.5)))
        last, self._last = self._last, now
        if last is None or now[1] <= last[1]:  # the first reading, or no tick yet: the count so far
            return self._first
        self._first = max(1, min(self.most, int(idle_share(last, now, os.cpu_count() or 1) + 0.5)))
        return self._first


def resolve_workers(setting: int | str, n_games: int) -> int:
    """A workers setting (a positive count or ``"auto"``) as a physics thread count."""
    return auto_workers(n_games) if setting == "auto" else int(setting)


class PhysicsThreads:
    """Threads that run one step's blocks of spaces at once with the calling thread."""

    def __init__(self, helpers: int) -> None:
        self._executor = ThreadPoolExecutor(helpers, "pursuit-physics") if helpers else None
        self._helpers = helpers
        self._lock = threading.Lock()
        self._pid = os.getpid()  # a forked child has none of these threads

    @property
    def size(self) -> int:
        """Threads a step can use: the helpers and the calling thread."""
        return self._helpers + 1

    def run(self, tasks: list[Callable[[], None]]) -> None:
        """Run ``tasks[0]`` in this thread and the others in the helpers, all at once; raise the first
        error once all are done. While another thread's step holds the helpers (or in a forked child,
        which has none of them), this one runs its tasks itself, one after the other: the same
        results, and no thread waits for another."""
        if (
            len(tasks) == 1
            or len(tasks) > self.size
            or os.getpid() != self._pid
            or not self._lock.acquire(blocking=False)
        ):
            for task in tasks:
                task()
            return
        try:
            assert self._executor is not None
            others = [self._executor.submit(task) for task in tasks[1:]]
            error: BaseException | None = None
            try:
                tasks[0]()
            except BaseException as exc:  # noqa: BLE001 - raised once the helpers are done
                error = exc
            for future in others:
                try:
                    future.result()
                except BaseException as exc:  # noqa: BLE001
                    error = error or exc
            if error is not None:
                raise error
        finally:
            self._lock.release()


_pool: PhysicsThreads | None = None
_pool_lock = threading.Lock()


def physics_pool(threads: int) -> PhysicsThreads:
    """The process's physics threads, at least ``threads`` of them with the calling thread. A larger
    request makes a larger pool for the worlds built from then on."""
    global _pool
    with _pool_lock:
        if _pool is None or _pool.size < threads or _pool._pid != os.getpid():
            _pool = PhysicsThreads(threads - 1)
        return _pool


_FAST_LAYERS = ("omp", "tbb")
"""numba's threading layers whose fork-join costs a few microseconds (measured: OpenMP 2.2 us); its
own ``workqueue`` costs 37-62 us a step and lost to one thread (../shared/bench/prange_probe.py)."""
_slow_layer: str | None = None


_runtime_launched = False


def launch_compiled_runtime() -> None:
    """Start numba's parallel runtime (its threading layer) if it is not running: a cached kernel
    that calls a ``parallel=True`` one does not start it when it loads from the cache, and would
    crash on its first call (numba issue 8578). Cheap after the first call."""
    global _runtime_launched
    if _runtime_launched:
        return
    from numba import config

    if not config.DISABLE_JIT:
        from numba.np.ufunc import parallel

        parallel._launch_threads()
    _runtime_launched = True


_compiled_most = 1
"""the most threads a compiled call of this process has been given (for the benchmarks)"""


def compiled_threads(threads: int) -> int:
    """Threads for the spaces of a compiled call (numba's ``prange``), given ``threads`` wanted: set
    with ``numba.set_num_threads`` for this thread's calls. One where numba cannot run threads
    (``NUMBA_DISABLE_JIT``), or where its threading layer turned out to be one that costs more
    than it saves (said once, in one line)."""
    from numba import config, set_num_threads

    if threads <= 1 or config.DISABLE_JIT or _slow_layer is not None:
        return 1
    global _compiled_most
    threads = min(threads, config.NUMBA_NUM_THREADS)
    set_num_threads(threads)
    _compiled_most = max(_compiled_most, threads)
    return threads


_layer_checked = False


def check_threading_layer() -> bool:
    """After a compiled call has run threads: whether numba's threading layer is a fast one; if not,
    say so once and let :func:`compiled_threads` give one thread from then on. The layer is the
    process's, so it is looked at after the first such call only."""
    global _slow_layer, _layer_checked
    if _layer_checked:
        return _slow_layer is None
    import numba

    try:
        layer = numba.threading_layer()
    except ValueError:  # no threads were launched
        return True
    _layer_checked = True
    if layer in _FAST_LAYERS:
        return True
    if _slow_layer is None:
        _slow_layer = layer
        log.warning(
            "the physics runs on one core: numba's threading layer here is %r, which costs more than "
            "it saves; install libgomp (OpenMP) or tbb for one thread per core",
            layer,
        )
    return False
