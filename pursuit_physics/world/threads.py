"""The threads that step a world's spaces on every core, and how many a world gets.

A space's step is one compiled call that holds no GIL (:mod:`._step`), so threads in this process
run the physics on as many cores: no pickling, no sockets and no worker processes. Every world
shares one pool per process; a step hands each of its threads a block of spaces and steps the first
block itself, so the pool never waits on itself and several worlds can step at once.
"""

from __future__ import annotations

import math
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

from ..constants import GAMES_PER_SPACE

__all__ = ["auto_workers", "idle_cores", "physics_pool", "resolve_workers", "usable_cores"]


def usable_cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def auto_workers(n_games: int, games_per_space: int = GAMES_PER_SPACE) -> int:
    """The physics thread count ``workers="auto"`` means for ``n_games`` games: one per usable core
    that other work leaves idle, at most one per space. A thread whose core another program wants
    holds up every step of the others, so a busy machine gets fewer (the cores are sampled for a
    tenth of a second, only when the world has more than one space)."""
    spaces = math.ceil(n_games / games_per_space)
    if spaces < 2:
        return 1
    cores = usable_cores()
    idle = int(min(float(cores), idle_cores()) + 0.5)
    return max(1, min(cores, spaces, idle))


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
    """A workers setting (a positive count or ``"auto"``) as a physics thread count."""
    return auto_workers(n_games) if setting == "auto" else int(setting)


_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def physics_pool(threads: int) -> ThreadPoolExecutor:
    """The process's pool of physics threads, with at least ``threads`` threads. A larger request
    makes a larger pool for the worlds built from then on; a pool goes away with its last world."""
    global _pool
    with _pool_lock:
        if _pool is None or _pool._max_workers < threads:
            _pool = ThreadPoolExecutor(threads, "pursuit-physics")
        return _pool
