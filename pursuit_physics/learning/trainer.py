"""Training: both agents learn at once, by independent Q-learning, over K batched games.

Training runs in *rounds* of ``checkpoint_every`` episodes. Each round starts
from a freshly built physics world and ends when all of its episodes have
finished; the checkpoint is written between rounds. Because the round
structure does not depend on whether a checkpoint was written or read, a run
that is killed and resumed ends with exactly the tables and metrics of an
uninterrupted run with the same seed (for a given number of games K).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import shutil
import signal
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import AGENTS, EVADER, PURSUER, Action
from ..discrete import Sensor
from ..env.core import EpisodeSlots, check_rules, resolve_map
from ..files import StorageError, current_umask, storage_error
from ..maps import Map
from ..world import PhysicsWorkers, resolve_workers
from . import runs
from .config import TrainConfig
from .evaluate import make_game
from .qlearning import EpsilonSchedule, QLearner

__all__ = ["TrainResult", "Trainer", "config_hash", "train"]

log = logging.getLogger(__name__)


EXECUTION_SETTINGS = ("workers",)
"""Settings that change how fast a run goes, never its results: a run may resume with other values."""


def config_hash(config: TrainConfig) -> str:
    """A short hash of every setting that shapes the results; a checkpoint only resumes the run it came from."""
    settings = {k: v for k, v in dataclasses.asdict(config).items() if k not in EXECUTION_SETTINGS}
    blob = json.dumps(settings, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


@dataclass
class TrainResult:
    run_dir: Path
    episodes: int
    seconds: float
    env_steps: int


class Trainer:
    """Independent Q-learners for the pursuer and the evader, trained on a batched :class:`Game`.

    Args:
        config: the run's settings.
        game_map: the map (resolved from ``config.map`` when not given).
    """

    def __init__(self, config: TrainConfig, game_map: Map | None = None) -> None:
        config.validate()
        self.config = config
        game_map = game_map if game_map is not None else resolve_map(config.map, config.robot_radius)
        # every rule checked here, before a run folder is touched (the games are built per round)
        self.map = check_rules(game_map, config.robot_radius, config.max_steps, config.capture_distance)
        self.sensor = Sensor(config.sensor, config.occlusion)
        self.schedule = EpsilonSchedule(
            config.epsilon_start, config.epsilon_end, int(round(config.epsilon_decay * config.episodes))
        )
        env_seed, pursuer_seed, evader_seed = np.random.SeedSequence(config.seed).spawn(3)
        self.env_rng = np.random.default_rng(env_seed)
        shape = (self.map.width, self.map.height, 4, self.sensor.n_values)
        self.learners = {
            "pursuer": QLearner(shape, config.lr, config.gamma, np.random.default_rng(pursuer_seed)),
            "evader": QLearner(shape, config.lr, config.gamma, np.random.default_rng(evader_seed)),
        }
        self.state_shape = shape
        self.episodes_done = 0
        self.env_steps = 0
        self.hash = config_hash(config)
        self._n_workers = resolve_workers(config.workers, config.envs)
        self._workers: PhysicsWorkers | None = None  # started by the first round that needs them

    def close(self) -> None:
        """Stop the physics worker processes, if any were started."""
        if self._workers is not None:
            self._workers.close()
            self._workers = None

    def __enter__(self) -> Trainer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ state

    def checkpoint(self) -> runs.Checkpoint:
        return runs.Checkpoint(
            episodes_done=self.episodes_done,
            tables={a: self.learners[a].table for a in AGENTS},
            rng_states={
                "env": self.env_rng.bit_generator.state,
                **{a: self.learners[a].rng.bit_generator.state for a in AGENTS},
            },
            config_hash=self.hash,
        )

    def restore(self, checkpoint: runs.Checkpoint) -> None:
        for agent in AGENTS:
            self.learners[agent].table[...] = checkpoint.tables[agent]
            self.learners[agent].rng.bit_generator.state = checkpoint.rng_states[agent]
        self.env_rng.bit_generator.state = checkpoint.rng_states["env"]
        self.episodes_done = checkpoint.episodes_done

    # ------------------------------------------------------------------ training

    def run_round(self, n_episodes: int, on_episodes: Callable[[np.ndarray], None] | None = None) -> np.ndarray:
        """Play and learn from ``n_episodes`` episodes in a fresh world; return their metric rows.

        ``on_episodes(rows)`` is called with the rows of the episodes that finish at each step.
        """
        k = min(self.config.envs, n_episodes)
        if self._workers is None and self._n_workers > 1:
            self._workers = PhysicsWorkers(self._n_workers)
        game = make_game(self.config, self.map, k, self._workers or 1)
        slots = EpisodeSlots(k, n_episodes, first=self.episodes_done)
        obs = game.reset(self.env_rng)
        rows = np.zeros((n_episodes, len(runs.METRICS_FIELDS)))
        pursuer, evader = self.learners["pursuer"], self.learners["evader"]
        actions = np.zeros((k, 2), dtype=np.int64)
        while not slots.all_finished:
            idx = np.flatnonzero(slots.active)
            epsilon = self.schedule(slots.episode_of[idx])
            actions[:] = Action.STOP
            actions[idx, PURSUER] = pursuer.act(obs[idx, PURSUER], epsilon)
            actions[idx, EVADER] = evader.act(obs[idx, EVADER], epsilon)
            result = game.step(actions, slots.active)
            terminal = result.captured[idx]
            for agent, learner in ((PURSUER, pursuer), (EVADER, evader)):
                learner.update(
                    obs[idx, agent], actions[idx, agent], result.rewards[idx, agent], result.obs[idx, agent], terminal
                )
            self.env_steps += len(idx)
            obs = result.obs
            done = slots.record(result)
            if len(done):
                first_row = slots.finished
                for i, g in enumerate(done.tolist()):
                    row = first_row + i
                    rows[row] = (
                        self.episodes_done + row,
                        slots.returns[g, PURSUER],
                        slots.returns[g, EVADER],
                        game.steps[g],
                        result.captured[g],
                        self.schedule(slots.episode_of[g]),
                    )
                if on_episodes is not None:
                    on_episodes(rows[first_row : first_row + len(done)])
                restart = slots.release(done)
                if len(restart):
                    obs = obs.copy()
                    obs[restart] = game.reset(self.env_rng, restart)[restart]
        self.episodes_done += n_episodes
        return rows


def _start_run(run_dir: Path, config: TrainConfig, game_map: Map, force: bool) -> None:
    """Create the run folder with its config and metrics header. The new folder is written beside
    ``run_dir`` first and renamed into place, so ``--force`` replaces an old run only once the new
    one has started, and a failure (a full disk, a read-only file system) leaves the old one whole."""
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
        runs.write_config(staging, config, game_map)
        runs.write_metrics_header(staging)
        if run_dir.is_dir():  # an old run (with --force) or an empty folder
            old = Path(tempfile.mkdtemp(dir=parent, prefix=f".{run_dir.name}.old-"))
            os.replace(run_dir, old)
            os.replace(staging, run_dir)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, run_dir)
    except OSError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise storage_error(run_dir, exc, "cannot create the run folder") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def train(
    config: TrainConfig,
    run_dir: Path,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
) -> TrainResult:
    """Train (or resume) the run in ``run_dir``; write metrics, checkpoints and final Q-tables.

    Raises:
        RunError: the run folder cannot be used (exists, corrupt, foreign).
        ConfigError: a bad setting.
    """
    config.validate()
    saved = runs.read_config(run_dir) if resume else None
    trainer = Trainer(config, runs.run_map(run_dir, saved) if saved else None)
    with trainer:  # stops the physics workers however training ends
        if resume:
            if (run_dir / runs.CHECKPOINT).exists():
                checkpoint = runs.read_checkpoint(run_dir, trainer.state_shape, config)
                if checkpoint.config_hash != trainer.hash:
                    raise runs.RunError(f"{run_dir / runs.CHECKPOINT}: belongs to other settings than {runs.CONFIG}")
                trainer.restore(checkpoint)
            runs.truncate_metrics(run_dir, trainer.episodes_done, config.max_steps)
            if trainer.episodes_done >= config.episodes and (run_dir / runs.QTABLES).exists():
                log.info("%s: already complete (%d episodes)", run_dir, trainer.episodes_done)
                return TrainResult(run_dir, trainer.episodes_done, 0.0, 0)
            log.info("resuming %s at episode %d of %d", run_dir, trainer.episodes_done, config.episodes)
        else:
            _start_run(run_dir, config, trainer.map, force)
            log.info(
                "training %s on %s: %d episodes, %d game(s) at once",
                run_dir,
                trainer.map.name,
                config.episodes,
                config.envs,
            )
        bar = _progress(config.episodes, trainer.episodes_done, progress)
        recent_steps: deque[float] = deque(maxlen=500)
        recent_capture: deque[float] = deque(maxlen=500)
        start = time.perf_counter()
        start_steps = trainer.env_steps

        def show(rows: np.ndarray) -> None:
            recent_steps.extend(rows[:, 3].tolist())
            recent_capture.extend(rows[:, 4].tolist())
            if bar is not None:
                bar.update(len(rows))
                bar.set_postfix(
                    capture=f"{np.mean(recent_capture):.0%}",
                    median_steps=f"{np.median(recent_steps):.0f}",
                    refresh=False,
                )

        stop = _GracefulStop()
        try:
            with stop:
                while trainer.episodes_done < config.episodes:
                    rows = trainer.run_round(
                        min(config.checkpoint_every, config.episodes - trainer.episodes_done), show
                    )
                    saved = trainer.episodes_done - len(rows)
                    try:
                        runs.append_metrics(run_dir, rows)
                        runs.write_checkpoint(run_dir, trainer.checkpoint())
                    except OSError as exc:
                        # the checkpoint is written atomically: the last good one is still there
                        raise StorageError(
                            f"{storage_error(run_dir, exc)}; the checkpoint at episode {saved} is kept: "
                            f"make room, then continue with: pursuit-physics train --resume {run_dir}"
                        ) from None
                    log.debug(
                        "checkpoint at episode %d: capture %.0f%%, median steps %.0f",
                        trainer.episodes_done,
                        100 * np.mean(recent_capture),
                        np.median(recent_steps),
                    )
                    if stop.requested:
                        raise KeyboardInterrupt
        except StorageError:
            if bar is not None:
                bar.close()  # the error line then stands on its own line
            raise
        except KeyboardInterrupt:
            if bar is not None:
                bar.close()
            log.warning(
                "interrupted: checkpoint at episode %d is saved; continue with: pursuit-physics train --resume %s",
                trainer.episodes_done,
                run_dir,
            )
            raise
        if bar is not None:
            bar.close()
        try:
            runs.write_qtables(
                run_dir, {a: trainer.learners[a].table for a in AGENTS}, trainer.map, config.sensor, trainer.hash
            )
        except OSError as exc:
            raise StorageError(
                f"{storage_error(run_dir, exc)}; every episode is checkpointed: make room, then write "
                f"the tables with: pursuit-physics train --resume {run_dir}"
            ) from None
        seconds = time.perf_counter() - start
        steps = trainer.env_steps - start_steps
        log.info(
            "done: %d episodes in %.1f s (%.0f env-steps/s); tables in %s",
            trainer.episodes_done,
            seconds,
            steps / max(seconds, 1e-9),
            run_dir / runs.QTABLES,
        )
        return TrainResult(run_dir, trainer.episodes_done, seconds, steps)


class _GracefulStop:
    """The first Ctrl-C asks training to stop after the current round, once its checkpoint is saved
    (a checkpoint inside a round could not resume exactly); a second Ctrl-C stops at once."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        log.warning("stopping after this round, once its checkpoint is saved (Ctrl-C again to stop now)")

    def __enter__(self) -> _GracefulStop:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def _progress(total: int, done: int, enabled: bool):  # noqa: ANN202
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="ep", dynamic_ncols=True, desc="train")
