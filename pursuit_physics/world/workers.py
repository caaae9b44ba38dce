"""Worker processes that step a world's pymunk spaces in parallel, and the calls they serve."""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from ..constants import GAMES_PER_SPACE
from .space import SpaceSpec, _in_ranges, _Spaces

__all__ = [
    "AUTO_WORKERS_MIN_GAMES",
    "PhysicsWorkers",
    "WorkerError",
    "auto_workers",
    "idle_cores",
    "resolve_workers",
    "usable_cores",
]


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
    if command == "remove":
        return spaces, spaces.remove(*args)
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

    def remove(self, games: np.ndarray, robots: np.ndarray, current: np.ndarray) -> np.ndarray:
        """Take robots out; only the workers that hold some of the games are asked."""
        masks = _in_ranges(games, self.bounds)
        chosen = [i for i, m in enumerate(masks) if m.any()]
        args = [(games[masks[i]] - self.slots[i][1], robots[masks[i]]) for i in chosen]
        parts = dict(zip(chosen, self.call_all("remove", args, chosen), strict=True))
        return np.concatenate([parts[i] if i in parts else current[a:b] for i, (_, a, b) in enumerate(self.slots)])

    def line_of_sight(self, games: np.ndarray, observers: np.ndarray, targets: np.ndarray) -> np.ndarray:
        masks = _in_ranges(games, self.bounds)
        args = [(games[m] - a, observers[m], targets[m]) for m, (_, a, _) in zip(masks, self.slots, strict=True)]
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
            code = f"from pursuit_physics.world.workers import _serve_socket; _serve_socket({theirs.fileno()}, {cpu})"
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

    def _host(self, specs: list[SpaceSpec]) -> tuple[_Hosted, np.ndarray]:
        """Spread the spaces ``specs`` over the processes in contiguous blocks and build them there;
        return where they are and the games' (placeholder) poses."""
        self._generation += 1
        blocks = [b for b in np.array_split(np.arange(len(specs)), self.n) if len(b)]
        sizes = np.array([len(spec.offsets) for spec in specs])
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
