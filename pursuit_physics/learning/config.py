"""The settings of the learning jobs, one typed dataclass per job."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ..config import ConfigError, check_float, check_int, check_workers, from_flat, parse_workers, to_flat
from ..constants import (
    DISCOUNT,
    EPISODES,
    LEARNING_RATE,
    MAX_TEAM,
)
from ..env.config import GameConfig, GameSettings, check_game_settings
from ..maps import Map
from .registry import is_deep, is_learner, unknown_learner

__all__ = [
    "check_teams",
    "teams_of",
    "LATER_SETTINGS",
    "MAX_EPISODES",
    "MAX_EPISODE_STEPS",
    "MAX_SEED",
    "DeepSettings",
    "EvalConfig",
    "TrainConfig",
]

MAX_EPISODES = 1_000_000_000
"""Most episodes a run trains (the paper: 100,000)."""
MAX_EPISODE_STEPS = 1_000_000
"""Longest episode (the paper: 999 steps)."""
MAX_SEED = 2**63 - 1


MAX_STEPS_BUDGET = 10_000_000_000


@dataclass
class DeepSettings:
    """The settings of a deep learner's training (``--learner ppo``), flat among the job's on the command
    line and in ``config.json`` (``--steps``, ``--ppo-lr``); the tabular learners ignore them."""

    steps: int = 200_000
    """env-steps a deep learner trains for (the tabular learners train --episodes instead)"""
    ppo_lr: float = 3e-4
    """PPO's Adam learning rate"""
    ppo_gamma: float = 0.99
    """PPO's discount factor"""
    ppo_rollout: int = 2048
    """env-steps per PPO update, over all games played at once (--envs)"""
    ppo_batch: int = 256
    """PPO's minibatch size"""
    ppo_epochs: int = 10
    """passes over each rollout"""
    ppo_ent: float = 0.0
    """PPO's entropy bonus"""
    ppo_hidden: str = "64,64"
    """widths of the hidden layers of the policy and value networks (tanh)"""
    phases: int = 10
    """when both sides learn with a deep learner: alternating phases, each side training against the other's
    latest policy, frozen"""

    def validate(self) -> None:
        check_int(self, "steps", 1, MAX_STEPS_BUDGET)
        check_float(self, "ppo_lr", 0.0, 1.0, low_open=True)
        check_float(self, "ppo_gamma", 0.0, 1.0)
        check_int(self, "ppo_rollout", 2, 10_000_000)
        check_int(self, "ppo_batch", 2, 10_000_000)
        check_int(self, "ppo_epochs", 1, 1000)
        check_float(self, "ppo_ent", 0.0, 1.0)
        check_int(self, "phases", 1, 100_000)
        self.hidden_sizes()

    def hidden_sizes(self) -> list[int]:
        """:attr:`ppo_hidden` as layer widths; a ConfigError if it is not comma-separated widths."""
        text = self.ppo_hidden
        try:
            sizes = [int(part) for part in str(text).split(",")] if str(text).strip() else []
        except ValueError:
            sizes = [0]
        if not isinstance(text, str) or not sizes or not all(1 <= n <= 4096 for n in sizes) or len(sizes) > 8:
            raise ConfigError("ppo_hidden", f"expected 1 to 8 comma-separated widths in [1, 4096], got {text!r}")
        return sizes


LATER_SETTINGS: dict[str, Any] = {
    **{
        f.name: f.default
        for f in dataclasses.fields(GameSettings)
        if f.name in ("tracker", "observation", "lidar_rays", "lidar_range", "continuous_actions")
    },
    **{f.name: f.default for f in dataclasses.fields(DeepSettings)},
}
"""Settings added after run folders existed: a run's hash leaves them out at their default (older runs
keep their hash and resume), and a ``config.json`` without them reads them as their default."""


@dataclass
class TrainConfig:
    """Settings of ``pursuit-physics train``; stored in the run folder as ``config.json``.

    The game's settings are one :class:`~pursuit_physics.env.config.GameSettings` (``game``); on the
    command line and in ``config.json`` they stand flat beside the job's own (``--map``,
    ``--max-steps``). :meth:`make` takes them flat too."""

    game: GameSettings = field(default_factory=GameSettings)
    """the game: map, teams, robots, sensor and rules (flags --map, --pursuers, --max-steps, ...)"""
    share_tables: bool = False
    """one Q-table per team, learning from all its members, instead of one per agent"""
    learner: str = "q"
    """the learning rule: q (Q-learning, the paper's), sarsa, ppo (Stable-Baselines3 PPO on the lidar observation,
    trained for --steps; needs pursuit_physics[deep]) or a registered plugin's (see --plugin)"""
    pursuer_policy: str = "learn"
    """how the pursuers play: learn, or frozen as random, chase or learned:RUN (the final pursuers of run RUN)"""
    evader_policy: str = "learn"
    """how the evaders play: learn, or frozen as random, flee or learned:RUN"""
    frozen_epsilon: float = 0.0
    """exploration rate of a frozen learned:RUN side (0: greedy)"""
    episodes: int = EPISODES
    """episodes to train (the paper: 100,000)"""
    lr: float = LEARNING_RATE
    """learning rate, in (0, 1] (the paper: 0.01)"""
    gamma: float = DISCOUNT
    """discount factor, in [0, 1] (the paper: 0.9)"""
    seed: int = 0
    """seed of every random generator of the run"""
    envs: int = 1
    """games played at once in one physics world; 1 keeps the paper's sequential updates, and is the
    slowest (64 plays about ten times the env-steps per second)"""
    workers: int | str = field(default="auto", metadata={"parse": parse_workers})
    """processes that step the physics, this one included, or auto: one per idle core from 128 games on (results
    do not depend on it)"""
    epsilon_start: float = 1.0
    """exploration rate of the first episode"""
    epsilon_end: float = 0.05
    """exploration rate after the decay"""
    epsilon_decay: float = 0.5
    """fraction of the episodes over which epsilon falls linearly from start to end"""
    checkpoint_every: int = 1000
    """episodes between checkpoints; a killed run resumes from the last one (a deep learner checkpoints after
    every update)"""
    deep: DeepSettings = field(default_factory=DeepSettings)
    """a deep learner's budget and hyperparameters (flags --steps, --ppo-lr, ...)"""

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field (the map itself is checked when loaded)."""
        check_int(self, "episodes", 1, MAX_EPISODES)
        check_int(self, "seed", 0, MAX_SEED)
        check_int(self, "envs", 1, 4096)
        check_workers(self)
        check_int(self, "checkpoint_every", 1, MAX_EPISODES)
        if not isinstance(self.game, GameSettings):
            raise ConfigError("game", f"expected GameSettings, got {type(self.game).__name__}")
        check_float(self, "lr", 0.0, 1.0, low_open=True)
        check_float(self, "gamma", 0.0, 1.0)
        check_float(self, "epsilon_start", 0.0, 1.0)
        check_float(self, "epsilon_end", 0.0, 1.0)
        check_float(self, "epsilon_decay", 0.0, 1.0)
        if not is_learner(self.learner):
            raise ConfigError("learner", unknown_learner(self.learner))
        for team, baseline in (("pursuer", "chase"), ("evader", "flee")):
            name = f"{team}_policy"
            value = getattr(self, name)
            if not isinstance(value, str) or not (
                value in ("learn", "random", baseline) or (value.startswith("learned:") and len(value) > 8)
            ):
                raise ConfigError(name, f"must be learn, random, {baseline} or learned:RUN, got {value!r}")
        if self.pursuer_policy != "learn" and self.evader_policy != "learn":
            raise ConfigError("evader_policy", "one side must learn (--pursuer-policy and --evader-policy are frozen)")
        check_float(self, "frozen_epsilon", 0.0, 1.0)
        if not isinstance(self.deep, DeepSettings):
            raise ConfigError("deep", f"expected DeepSettings, got {type(self.deep).__name__}")
        self.deep.validate()
        if is_deep(self.learner):
            if self.game.observation != "lidar":
                raise ConfigError(
                    "observation", f"the {self.learner} learner reads the lidar observation: add --observation lidar"
                )
            if self.share_tables:
                raise ConfigError("share_tables", f"the {self.learner} learner plays one robot per side")
            for team in ("pursuer", "evader"):
                if self.policy_of(team) == "learn" and getattr(self.game, f"{team}s") != 1:
                    raise ConfigError(
                        f"{team}s", f"the {self.learner} learner plays one robot per side: a learning team of 1"
                    )
            both = self.pursuer_policy == self.evader_policy == "learn"
            if both and self.deep.steps < self.deep.phases * self.deep.ppo_rollout:
                raise ConfigError(
                    "phases",
                    f"{self.deep.phases} phases of {self.deep.steps} env-steps are shorter than one PPO update "
                    f"of {self.deep.ppo_rollout} (--ppo-rollout): give more --steps or fewer --phases",
                )
        elif (self.game.observation != "grid" or self.game.continuous_actions) and not any(
            self.policy_of(team).startswith("learned:") for team in ("pursuer", "evader")
        ):
            # a frozen learned:RUN side of a deep run needs them (its game's), the tabular side reads the grid
            name = "observation" if self.game.observation != "grid" else "continuous_actions"
            raise ConfigError(
                name,
                "the tabular learners learn on the grid observation with the paper's 6 actions; "
                "lidar observations and continuous actions are for the envs and deep learners (--learner ppo)",
            )
        if not isinstance(self.share_tables, bool):
            raise ConfigError("share_tables", f"must be true or false, got {self.share_tables!r}")
        # the game checked its own settings when it was built (the map is checked when loaded)
        if self.game.max_steps > MAX_EPISODE_STEPS:
            raise ConfigError("max_steps", f"must be in [1, {MAX_EPISODE_STEPS}], got {self.game.max_steps}")

    @classmethod
    def make(cls, **settings: Any) -> TrainConfig:
        """A config from flat settings, the game's among the job's (``map="small", max_steps=60, lr=0.1``);
        an unknown setting is a ConfigError naming it."""
        return from_flat(cls, settings)

    def flat(self) -> dict[str, Any]:
        """Every setting flat, the game's among the job's: what ``config.json`` stores."""
        return to_flat(self)

    def policy_of(self, team: str) -> str:
        """How a team plays in this run (``learn`` or a frozen policy)."""
        return getattr(self, f"{team}_policy")

    def game_config(self, game_map: Map | None = None) -> GameConfig:
        """The game these settings play, on ``game_map`` when given (else the map they name)."""
        return self.game.config(game_map)


@dataclass
class TeamOverrides:
    """Team sizes a job plays a run's policies in, instead of the run's (eval, render)."""

    pursuers: int = 0
    """pursuers in the games played (0: the run's); a learned pursuer beyond the trained team plays by the
    learner of its last trained member"""
    evaders: int = 0
    """evaders in the games played (0: the run's), as --pursuers"""
    tracker: str = ""
    """tracker in the games played (empty: the run's): none, histogram, kalman, oracle or a plugin's, one that
    reads as many values as the run's (the bundled trackers all do: a histogram run plays with the oracle's bearing)"""


@dataclass
class EvalConfig(TeamOverrides):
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
    epsilon: float = 0.0
    """learned policies explore with this probability (0: greedy; the paper trains at 0.05)"""

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field."""
        check_teams(self)
        check_int(self, "episodes", 1, 10_000_000)
        check_int(self, "seed", 0, MAX_SEED)
        check_int(self, "envs", 1, 4096)
        check_workers(self)
        check_int(self, "bootstrap", 100, 1_000_000)
        check_float(self, "epsilon", 0.0, 1.0)


def check_teams(cfg: object) -> None:
    """Team-size and tracker overrides of a job on a run: 0 or empty (the run's), a team size, a tracker."""
    tracker = getattr(cfg, "tracker", "")
    if tracker:
        check_game_settings({"tracker": tracker})
    check_int(cfg, "pursuers", 0, MAX_TEAM)
    check_int(cfg, "evaders", 0, MAX_TEAM)


def teams_of(cfg: object, game: GameConfig) -> GameConfig:
    """``game`` with the job's team-size and tracker overrides, if any (a tracker must read as many
    values as the run's, else the run's tables do not fit: a ConfigError says so)."""
    changes = {name: getattr(cfg, name) for name in ("pursuers", "evaders") if getattr(cfg, name, 0)}
    tracker = getattr(cfg, "tracker", "")
    if tracker and tracker != game.tracker:
        changed = game.replace(tracker=tracker)
        if changed.tracker_values != game.tracker_values:
            raise ConfigError(
                "tracker",
                f"{tracker} reads {changed.tracker_values} values, the run's tracker {game.tracker} "
                f"{game.tracker_values}: the run's tables do not fit it",
            )
        changes["tracker"] = tracker
    return game.replace(**changes) if changes else game
