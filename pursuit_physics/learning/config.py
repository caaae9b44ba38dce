"""The settings of the learning jobs, one typed dataclass per job."""

from __future__ import annotations

from dataclasses import dataclass

from ..config import ConfigError
from ..constants import (
    CAPTURE_DISTANCE,
    DEFAULT_MAP,
    DISCOUNT,
    EPISODES,
    LEARNING_RATE,
    MAX_STEPS,
    ROBOT_RADIUS,
    SUBSTEPS,
)
from ..discrete import SENSOR_MODELS

__all__ = ["EvalConfig", "TrainConfig"]


@dataclass
class TrainConfig:
    """Settings of ``pursuit-physics train``; stored in the run folder as ``config.json``."""

    map: str = DEFAULT_MAP
    """bundled map name or path to a map file"""
    episodes: int = EPISODES
    """episodes to train (the paper: 100,000)"""
    lr: float = LEARNING_RATE
    """learning rate, in (0, 1] (the paper: 0.01)"""
    gamma: float = DISCOUNT
    """discount factor, in [0, 1] (the paper: 0.9)"""
    seed: int = 0
    """seed of every random generator of the run"""
    sensor: str = "binary"
    """sensor model: binary (the paper's) or range (distance in 5 bins)"""
    occlusion: bool = False
    """walls block the sensor (the paper: they do not)"""
    envs: int = 1
    """games played at once in one physics world; 1 keeps the paper's sequential updates"""
    workers: int = 1
    """processes that step the physics, this one included (results do not depend on it; 2 on 2 cores: 1.25-1.6x)"""
    max_steps: int = MAX_STEPS
    """steps after which an episode is truncated (the paper: 999)"""
    capture_distance: float = CAPTURE_DISTANCE
    """capture when the robots' centres are this close, in cells (the paper's code: 1.5)"""
    robot_radius: float = ROBOT_RADIUS
    """robot radius in cells"""
    substeps: int = SUBSTEPS
    """physics steps per action"""
    epsilon_start: float = 1.0
    """exploration rate of the first episode"""
    epsilon_end: float = 0.05
    """exploration rate after the decay"""
    epsilon_decay: float = 0.5
    """fraction of the episodes over which epsilon falls linearly from start to end"""
    checkpoint_every: int = 1000
    """episodes between checkpoints; a killed run resumes from the last one"""

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field."""
        _int(self, "episodes", 1)
        _int(self, "seed", 0)
        _int(self, "envs", 1, 4096)
        _int(self, "workers", 1, 256)
        _int(self, "max_steps", 1)
        _int(self, "substeps", 2, 1000)
        _int(self, "checkpoint_every", 1)
        if not isinstance(self.map, str) or not self.map:
            raise ConfigError("map", f"expected a map name or path, got {self.map!r}")
        _float(self, "lr", lambda v: 0.0 < v <= 1.0, "must be in (0, 1]")
        _float(self, "gamma", lambda v: 0.0 <= v <= 1.0, "must be in [0, 1]")
        _float(self, "epsilon_start", lambda v: 0.0 <= v <= 1.0, "must be in [0, 1]")
        _float(self, "epsilon_end", lambda v: 0.0 <= v <= 1.0, "must be in [0, 1]")
        _float(self, "epsilon_decay", lambda v: 0.0 <= v <= 1.0, "must be in [0, 1]")
        _float(self, "robot_radius", lambda v: 0.05 <= v < 0.5, "must be in [0.05, 0.5)")
        _float(self, "capture_distance", lambda v: v > 0, "must be positive")
        if self.sensor not in SENSOR_MODELS:
            raise ConfigError("sensor", f"must be one of {', '.join(SENSOR_MODELS)}, got {self.sensor!r}")
        if not isinstance(self.occlusion, bool):
            raise ConfigError("occlusion", f"must be true or false, got {self.occlusion!r}")


@dataclass
class EvalConfig:
    """Settings of ``pursuit-physics eval``."""

    episodes: int = 200
    """episodes per pairing of pursuer and evader policies"""
    seed: int = 0
    """seed of the evaluation's generators"""
    envs: int = 32
    """games played at once"""
    workers: int = 1
    """processes that step the physics (results do not depend on it)"""
    bootstrap: int = 2000
    """bootstrap resamples for the 95% interval of the median steps"""

    def validate(self) -> None:
        _int(self, "episodes", 1)
        _int(self, "seed", 0)
        _int(self, "envs", 1, 4096)
        _int(self, "workers", 1, 256)
        _int(self, "bootstrap", 100)


def _int(cfg: object, name: str, low: int, high: int | None = None) -> None:
    value = getattr(cfg, name)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(name, f"expected a whole number, got {value!r}")
    if value < low or (high is not None and value > high):
        bound = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ConfigError(name, f"must be {bound}, got {value}")


def _float(cfg: object, name: str, ok, message: str) -> None:  # noqa: ANN001
    value = getattr(cfg, name)
    if isinstance(value, bool) or not isinstance(value, int | float) or value != value:
        raise ConfigError(name, f"expected a number, got {value!r}")
    if not ok(float(value)):
        raise ConfigError(name, f"{message}, got {value}")
