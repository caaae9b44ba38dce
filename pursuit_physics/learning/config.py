"""The settings of the learning jobs, one typed dataclass per job."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..config import ConfigError, check_float, check_int, check_workers, parse_workers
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
from ..maps import MAX_CELLS

__all__ = ["MAX_EPISODES", "MAX_EPISODE_STEPS", "MAX_SEED", "EvalConfig", "TrainConfig"]

MAX_EPISODES = 1_000_000_000
"""Most episodes a run trains (the paper: 100,000)."""
MAX_EPISODE_STEPS = 1_000_000
"""Longest episode (the paper: 999 steps)."""
MAX_SEED = 2**63 - 1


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
    workers: int | str = field(default="auto", metadata={"parse": parse_workers})
    """processes that step the physics, this one included, or auto: one per idle core from 128 games on (results
    do not depend on it)"""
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
        """Raise :class:`ConfigError` naming the first bad field (the map itself is checked when loaded)."""
        check_int(self, "episodes", 1, MAX_EPISODES)
        check_int(self, "seed", 0, MAX_SEED)
        check_int(self, "envs", 1, 4096)
        check_workers(self)
        check_int(self, "max_steps", 1, MAX_EPISODE_STEPS)
        check_int(self, "substeps", 2, 1000)
        check_int(self, "checkpoint_every", 1, MAX_EPISODES)
        if not isinstance(self.map, str) or not self.map or not self.map.isprintable():
            raise ConfigError("map", f"expected a map name or path, got {self.map!r}")
        check_float(self, "lr", 0.0, 1.0, low_open=True)
        check_float(self, "gamma", 0.0, 1.0)
        check_float(self, "epsilon_start", 0.0, 1.0)
        check_float(self, "epsilon_end", 0.0, 1.0)
        check_float(self, "epsilon_decay", 0.0, 1.0)
        check_float(self, "robot_radius", 0.05, 0.5 - 1e-9)
        # more than the robots' diameter (else they would touch before capture); the map bounds it further
        check_float(self, "capture_distance", 2 * float(self.robot_radius), MAX_CELLS * math.sqrt(2), low_open=True)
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
    workers: int | str = field(default="auto", metadata={"parse": parse_workers})
    """processes that step the physics, or auto (results do not depend on it)"""
    bootstrap: int = 2000
    """bootstrap resamples for the 95% interval of the median steps"""

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field."""
        check_int(self, "episodes", 1, 10_000_000)
        check_int(self, "seed", 0, MAX_SEED)
        check_int(self, "envs", 1, 4096)
        check_workers(self)
        check_int(self, "bootstrap", 100, 1_000_000)
