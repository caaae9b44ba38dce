"""``train``: the one place that chooses a run's trainer, the tabular one or the deep one (Stable-Baselines3)."""

from __future__ import annotations

from pathlib import Path

from .config import TrainConfig
from .lifecycle import TrainResult
from .registry import is_deep

__all__ = ["train"]


def train(
    config: TrainConfig,
    run_dir: Path,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
) -> TrainResult:
    """Train (or resume) the run in ``run_dir``: metrics, checkpoints and the final learners.

    A tabular learner (``q``, ``sarsa``, a plugin's) trains on the batched game
    (:func:`~pursuit_physics.learning.trainer.train_tabular`); a deep one (``ppo``) through
    Stable-Baselines3 (:func:`~pursuit_physics.learning.deep.train_deep`), into the same run folders.

    Raises:
        RunError: the run folder cannot be used (exists, corrupt, foreign).
        ConfigError: a bad setting.
    """
    config.validate()
    if is_deep(config.learner):
        from .deep import train_deep  # imports torch and Stable-Baselines3 only when a run needs them

        return train_deep(config, run_dir, resume, force, progress)
    from .trainer import train_tabular

    return train_tabular(config, run_dir, resume, force, progress)
