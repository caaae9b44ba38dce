"""A training run's lifecycle, the same for every trainer: the claim on its folder (the lock),
its start (the folder written beside the old one and renamed into place), the graceful stop on
Ctrl-C, the progress bar, and the final write of its learners and record."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import signal
import tempfile
import threading
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..env.config import GameConfig
from ..files import StorageError, current_umask, storage_error
from ..maps import Map
from . import runs
from .config import LATER_SETTINGS, TrainConfig

__all__ = [
    "EXECUTION_SETTINGS",
    "GracefulStop",
    "RecentEpisodes",
    "RunClaim",
    "TrainResult",
    "config_hash",
    "progress_bar",
    "start_run",
    "write_final",
]

log = logging.getLogger(__name__)


EXECUTION_SETTINGS = ("workers", "snapshot_every")
"""Settings that change how fast a run goes, never its results: a run may resume with other values."""


def config_hash(config: TrainConfig) -> str:
    """A short hash of every setting that shapes the results; a checkpoint only resumes the run it came from."""
    settings = {k: v for k, v in config.flat().items() if k not in EXECUTION_SETTINGS}
    for name, default in LATER_SETTINGS.items():
        if settings.get(name) == default:
            del settings[name]
    blob = json.dumps(settings, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


@dataclass
class TrainResult:
    run_dir: Path
    episodes: int
    seconds: float
    env_steps: int


class RunClaim:
    """The lock on the run folder a process trains into (see :data:`runs.LOCK`), released on exit."""

    def __init__(self, run_dir: Path, resume: bool) -> None:
        self.fd: int | None = None
        if resume and runs.is_run(run_dir):
            self.fd = runs.lock_run(run_dir)

    def __enter__(self) -> RunClaim:
        return self

    def __exit__(self, *exc: object) -> None:
        runs.unlock_run(self.fd)
        self.fd = None


def start_run(
    run_dir: Path, config: TrainConfig, game: GameConfig, fields: tuple[str, ...], force: bool, claim: RunClaim
) -> None:
    """Create the run folder with its config and metrics header, and ``claim`` its lock. The new
    folder is written beside ``run_dir`` first and renamed into place, so ``--force`` replaces an
    old run only once the new one has started (and never one another process is training), and a
    failure (a full disk, a read-only file system) leaves the old one whole."""
    if run_dir.exists() and not run_dir.is_dir():
        raise runs.RunError(f"{run_dir}: exists and is not a folder")
    if run_dir.is_dir() and any(run_dir.iterdir()):
        if not force:
            raise runs.RunError(
                f"{run_dir}: folder exists and is not empty (use --resume to continue it, --force to replace it)"
            )
        if not runs.is_run(run_dir):
            raise runs.RunError(f"{run_dir}: --force replaces only run folders, and this is not one")
    parent = run_dir.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=parent, prefix=f".{run_dir.name}.new-"))
    except OSError as exc:
        raise storage_error(run_dir, exc, "cannot create the run folder") from None
    try:
        os.chmod(staging, 0o777 & ~current_umask())  # mkdtemp makes 0700 folders
        runs.write_config(staging, config, game)
        runs.write_metrics_header(staging, fields)
        claim.fd = runs.lock_run(staging)  # the lock goes with the folder when it is renamed
        if run_dir.is_dir():  # an old run (with --force) or an empty folder
            held = runs.lock_run(run_dir, create=False)  # refused while another process trains it
            try:
                old = Path(tempfile.mkdtemp(dir=parent, prefix=f".{run_dir.name}.old-"))
                os.replace(run_dir, old)
                os.replace(staging, run_dir)
            finally:
                runs.unlock_run(held)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, run_dir)
    except OSError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise storage_error(run_dir, exc, "cannot create the run folder") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


class RecentEpisodes:
    """The capture rate and median steps of the latest episodes, shown on a progress bar."""

    def __init__(self, bar: Any, count: bool, window: int = 500) -> None:
        self.bar, self.count = bar, count
        self.steps: deque[float] = deque(maxlen=window)
        self.captured: deque[float] = deque(maxlen=window)

    def add(self, rows: np.ndarray) -> None:
        """Take metrics rows (and, with ``count``, advance the bar by one per episode)."""
        self.steps.extend(rows[:, -4].tolist())
        self.captured.extend(rows[:, -3].tolist())
        if self.bar is not None:
            if self.count:
                self.bar.update(len(rows))
            self.bar.set_postfix(
                capture=f"{np.mean(self.captured):.0%}", median_steps=f"{np.median(self.steps):.0f}", refresh=False
            )

    def summary(self) -> str:
        if not self.steps:
            return "no episode yet"
        return f"capture {np.mean(self.captured):.0%}, median steps {np.median(self.steps):.0f}"


def write_final(
    run_dir: Path,
    config: TrainConfig,
    game_map: Map,
    states: dict[str, dict[str, np.ndarray]],
    kinds: dict[str, str],
    hash_: str,
    done: tuple[float, int, int, bool],
    files: dict[str, bytes] | None = None,
) -> None:
    """Write a finished run's learners (``qtables.npz``), any other ``files`` and ``training.json`` (``done``:
    this invocation's seconds and env-steps, the run's episodes, and whether it resumed); a failed
    write is a StorageError that says how to finish the run."""
    try:
        for name, data in (files or {}).items():
            runs.atomic_write(run_dir / name, data)
        runs.write_qtables(run_dir, states, kinds, game_map, config.game.sensor, hash_)
        runs.write_training_record(run_dir, *done)
    except OSError as exc:
        raise StorageError(
            f"{storage_error(run_dir, exc)}; the training is checkpointed: make room, then write "
            f"the learners with: pursuit-physics train --resume {run_dir}"
        ) from None


class GracefulStop:
    """The first Ctrl-C asks training to stop after the current round, once its checkpoint is saved
    (a checkpoint inside a round could not resume exactly); a second Ctrl-C stops at once."""

    def __init__(self, unit: str = "round") -> None:
        self.requested = False
        self.unit = unit
        self._previous: Any = None

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        log.warning("stopping after this %s, once its checkpoint is saved (Ctrl-C again to stop now)", self.unit)

    def __enter__(self) -> GracefulStop:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def progress_bar(total: int, done: int, enabled: bool, unit: str = "ep", desc: str = "train"):  # noqa: ANN202
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit=unit, dynamic_ncols=True, desc=desc)
