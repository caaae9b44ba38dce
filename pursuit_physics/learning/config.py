"""The settings of the learning jobs, one typed dataclass per job."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from ..config import ConfigError, check_float, check_int, check_workers, from_flat, parse_workers, to_flat
from ..constants import (
    DISCOUNT,
    EPISODES,
    LEARNING_RATE,
    MAX_TEAM,
    RENDER_FPS,
    TEAMS,
)
from ..env.config import GameConfig, GameSettings, check_game_settings
from ..maps import Map
from .qlearning import EpsilonSchedule
from .registry import is_deep, is_learner, unknown_learner

__all__ = [
    "check_teams",
    "teams_of",
    "LATER_SETTINGS",
    "MAX_EPISODES",
    "MAX_EPISODE_STEPS",
    "MAX_SEED",
    "TRAIN_GROUPS",
    "applicable_settings",
    "DeepSettings",
    "EvalConfig",
    "ExploitConfig",
    "PICKS",
    "EpisodePicks",
    "MAX_REPLAY_EPISODES",
    "RenderConfig",
    "ReplayConfig",
    "SweepConfig",
    "TrainConfig",
    "parse_seeds",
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
    "snapshot_every": 0,
    "init_from": "",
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
    init_from: str = ""
    """start the learners from run RUN's final learners of the same names instead of from zero (empty: from
    zero; a tabular learner's)"""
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
    """threads that step the physics, or auto: one per idle core, at most one per 32 games (results do not depend
    on it)"""
    epsilon_start: float = 1.0
    """exploration rate of the first episode"""
    epsilon_end: float = 0.05
    """exploration rate after the decay"""
    epsilon_decay: float = 0.5
    """fraction of the episodes over which epsilon falls linearly from start to end"""
    checkpoint_every: int = 1000
    """episodes between checkpoints; a killed run resumes from the last one (a deep learner checkpoints after
    every update)"""
    snapshot_every: int = 0
    """episodes between snapshots of the learners, kept as run folders RUN/snapshots/episode_N that eval, render
    and exploit read (0: none; a multiple of checkpoint_every; a tabular learner's)"""
    deep: DeepSettings = field(default_factory=DeepSettings)
    """a deep learner's budget and hyperparameters (flags --steps, --ppo-lr, ...)"""

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field (the map itself is checked when loaded)."""
        check_int(self, "episodes", 1, MAX_EPISODES)
        check_int(self, "seed", 0, MAX_SEED)
        check_int(self, "envs", 1, 4096)
        check_workers(self)
        check_int(self, "checkpoint_every", 1, MAX_EPISODES)
        check_int(self, "snapshot_every", 0, MAX_EPISODES)
        if self.snapshot_every % self.checkpoint_every:
            raise ConfigError(
                "snapshot_every",
                f"snapshots are taken between rounds: {self.snapshot_every} is not a multiple of "
                f"checkpoint_every={self.checkpoint_every}",
            )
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
        if not isinstance(self.init_from, str):
            raise ConfigError("init_from", f"expected a run folder, got {self.init_from!r}")
        if not isinstance(self.deep, DeepSettings):
            raise ConfigError("deep", f"expected DeepSettings, got {type(self.deep).__name__}")
        self.deep.validate()
        if is_deep(self.learner):
            if self.init_from:
                raise ConfigError("init_from", f"the {self.learner} learner starts afresh (warm starts are tabular)")
            if self.snapshot_every:
                raise ConfigError(
                    "snapshot_every", f"the {self.learner} learner keeps no snapshots (it checkpoints every update)"
                )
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

    def epsilon_schedule(self) -> EpsilonSchedule:
        """The exploration rate by episode that training follows (and the capture-rate plot draws)."""
        return EpsilonSchedule(self.epsilon_start, self.epsilon_end, int(round(self.epsilon_decay * self.episodes)))

    def is_the_papers_game(self) -> bool:
        """Whether the run plays the paper's game: its map and episode limit, one pursuer against one
        evader, both learning (the paper's logged run is then the figure to compare with)."""
        from pathlib import Path

        from ..constants import MAX_STEPS

        game = self.game
        both_learn = self.pursuer_policy == self.evader_policy == "learn"
        one_on_one = game.pursuers == game.evaders == 1
        return Path(str(game.map)).stem == "paper" and game.max_steps == MAX_STEPS and one_on_one and both_learn

    def policy_of(self, team: str) -> str:
        """How a team plays in this run (``learn`` or a frozen policy)."""
        return getattr(self, f"{team}_policy")

    def game_config(self, game_map: Map | None = None) -> GameConfig:
        """The game these settings play, on ``game_map`` when given (else the map they name)."""
        return self.game.config(game_map)


TRAIN_GROUPS: dict[str, tuple[str, ...]] = {
    "map and game": tuple(f.name for f in dataclasses.fields(GameSettings)),
    "learner": (
        "learner",
        "pursuer_policy",
        "evader_policy",
        "frozen_epsilon",
        "init_from",
        "share_tables",
        "lr",
        "gamma",
        "epsilon_start",
        "epsilon_end",
        "epsilon_decay",
    ),
    "PPO (--learner ppo)": tuple(f.name for f in dataclasses.fields(DeepSettings)),
    "run": ("episodes", "seed", "envs", "workers", "checkpoint_every", "snapshot_every"),
}
"""The train settings by what they are about, in the order ``train --help`` and the report show them
(every flat setting of :class:`TrainConfig` in one group; a test holds them to it)."""
TABULAR_ONLY = (
    "share_tables",
    "lr",
    "gamma",
    "epsilon_start",
    "epsilon_end",
    "epsilon_decay",
    "episodes",
    "snapshot_every",
    "init_from",
)
"""Settings a deep learner does not read (it trains for ``steps``, with its own rates)."""


def applicable_settings(config: TrainConfig) -> dict[str, dict[str, Any]]:
    """The run's settings by group (:data:`TRAIN_GROUPS`), only those that apply to it: a tabular
    run leaves out PPO's, a deep run the tabular learners', the lidar's count only with the lidar
    observation, ``frozen_epsilon`` only with a side frozen as learned:RUN, and ``init_from`` only when set."""
    flat = config.flat()
    deep = is_deep(config.learner)
    unused = set(TABULAR_ONLY) if deep else set()
    if config.game.observation != "lidar":
        unused |= {"lidar_rays", "lidar_range"}
    if not any(config.policy_of(team).startswith("learned:") for team in ("pursuer", "evader")):
        unused.add("frozen_epsilon")
    if not config.init_from:
        unused.add("init_from")
    out: dict[str, dict[str, Any]] = {}
    for group, names in TRAIN_GROUPS.items():
        if group.startswith("PPO") and not deep:
            continue
        kept = {name: flat[name] for name in names if name not in unused}
        if kept:
            out[group] = kept
    return out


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
    """threads that step the physics, or auto (results do not depend on it)"""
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


# --------------------------------------------------------------------------- the jobs on runs


BACKENDS = ("local", "ray")


@dataclass
class SweepConfig:
    """Settings of ``pursuit-physics sweep`` besides the grid of train settings."""

    seeds: str = "0-4"
    """seeds of every setting: a range 0-4, a list 0,3,7 or both 0-2,9"""
    eval_episodes: int = 200
    """episodes per eval pairing of each trial"""
    parallel: int = 2
    """trials run at once"""
    backend: str = "local"
    """local (a pool of processes here) or ray (Ray Tune; pip install 'pursuit_physics[ray]')"""
    ray_address: str = ""
    """address of a running Ray cluster (ray backend; default: a local Ray instance)"""
    exploit_episodes: int = 0
    """episodes of the best response each trial trains against each of its learning sides, as exploit does
    (0: no exploitability); evaluated over --eval-episodes"""
    exploit_warm: bool = False
    """also train each of those best responses warm, from the trial's own side (as exploit --warm does)"""

    def validate(self) -> None:
        parse_seeds(self.seeds)
        check_int(self, "eval_episodes", 1, 10_000_000)
        check_int(self, "exploit_episodes", 0, MAX_EPISODES)
        if self.exploit_warm and not self.exploit_episodes:
            raise ConfigError("exploit_warm", "warm best responses need a budget: give --exploit-episodes")
        if self.exploit_episodes and self.eval_episodes < 2:
            raise ConfigError("eval_episodes", "exploitability is evaluated over at least 2 episodes")
        check_int(self, "parallel", 1, 1024)
        if self.backend not in BACKENDS:
            raise ConfigError("backend", f"must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.ray_address and self.backend != "ray":
            raise ConfigError("ray_address", "only the ray backend takes a cluster address")


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> ``[0, 1, 2, 3, 4]``; ``"0,3,7"``; ``"0-2,9"``. Distinct, in the order given."""
    seeds: list[int] = []
    try:
        for part in str(text).split(","):
            lo, _, hi = part.strip().partition("-")
            first, last = int(lo), int(hi) if hi else int(lo)
            if last < first or last - first > 10_000:
                raise ValueError
            seeds += [s for s in range(first, last + 1) if s not in seeds]
    except ValueError:
        raise ConfigError("seeds", f"expected a range like 0-4 or a list like 0,3,7, got {text!r}") from None
    if not seeds or min(seeds) < 0 or max(seeds) > MAX_SEED:
        raise ConfigError("seeds", f"seeds must be in [0, {MAX_SEED}], got {text!r}")
    return seeds


@dataclass
class ExploitConfig:
    """Settings of ``pursuit-physics exploit``; its result is written to ``RUN/exploit_<against>.json``."""

    against: str = "evader"
    """the side to freeze and exploit: pursuer or evader"""
    episodes: int = 20_000
    """episodes to train the best response (the run's other settings)"""
    steps: int = 0
    """env-steps to train the best response of a deep learner's run (0: the run's --steps)"""
    eval_episodes: int = 500
    """episodes to evaluate the best response and the run's own agents against the frozen side"""
    seed: int = 0
    """seed of the best response's training and of the evaluation's start states"""
    epsilon: float = 0.0
    """the frozen side explores with this probability (0: greedy)"""
    envs: int = 32
    """games played at once while evaluating"""
    workers: int | str = field(default="auto", metadata={"parse": parse_workers})
    """threads that step the physics, or auto (results do not depend on it)"""
    bootstrap: int = 2000
    """bootstrap resamples for the 95% interval of the median steps"""
    tracker: str = ""
    """tracker of the best response's training and of the evaluation (empty: the run's), one that reads as many
    values as the run's"""
    warm: bool = False
    """the best response starts from the run's own learners of its side and learns on at the run's final
    exploration rate (a stronger best response for the budget; written to RUN/exploit_<against>_warm.json)"""

    def validate(self) -> None:
        if self.tracker:
            check_game_settings({"tracker": self.tracker})
        if self.against not in TEAMS:
            raise ConfigError("against", f"must be pursuer or evader, got {self.against!r}")
        check_int(self, "episodes", 1, MAX_EPISODES)
        check_int(self, "steps", 0, MAX_STEPS_BUDGET)
        check_int(self, "eval_episodes", 2, 10_000_000)
        check_int(self, "seed", 0, MAX_SEED)
        check_float(self, "epsilon", 0.0, 1.0)
        check_int(self, "envs", 1, 4096)
        check_workers(self)
        check_int(self, "bootstrap", 100, 1_000_000)
        if not isinstance(self.warm, bool):
            raise ConfigError("warm", f"must be true or false, got {self.warm!r}")

    def result_path(self, run_dir: Path) -> Path:
        """Where this best response's result is kept in ``run_dir`` (its run folder: the same without ``.json``)."""
        return run_dir / f"exploit_{self.against}{'_warm' if self.warm else ''}.json"


PICKS = ("typical", "capture", "any")


@dataclass
class EpisodePicks(TeamOverrides):
    """The episodes a job plays of a run's policies and picks to show (``render``, ``replay``)."""

    episodes: int = 5
    """episodes to write"""
    seed: int = 0
    """seed of the episodes' start states and policies"""
    pursuer: str = "learned"
    """pursuer policy: learned (the run's greedy policy), random or chase"""
    evader: str = "learned"
    """evader policy: learned, random or flee"""
    epsilon: float = 0.0
    """the learned policies explore with this probability (0: greedy; training ends at --epsilon-end, 0.05)"""
    pick: str = "typical"
    """which episodes to write: typical (captures within a factor 2 of the median capture length of the first 50
    episodes played), capture (any capture) or any; falls back to any capture, then to any episode, with a note"""
    until_capture: bool = False
    """the same as --pick capture"""
    min_steps: int = 0
    """skip episodes shorter than this many steps"""
    belief: bool = True
    """with a tracker, draw pursuer_0's belief of its first opponent as a heat map (and a Kalman tracker's ellipse)"""

    max_episodes: ClassVar[int] = 10_000

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field."""
        from .baselines import EVADER_POLICIES, PURSUER_POLICIES

        check_teams(self)
        check_int(self, "episodes", 1, self.max_episodes)
        check_int(self, "seed", 0, MAX_SEED)
        if self.pursuer not in PURSUER_POLICIES:
            raise ConfigError("pursuer", f"must be one of {', '.join(PURSUER_POLICIES)}, got {self.pursuer!r}")
        if self.evader not in EVADER_POLICIES:
            raise ConfigError("evader", f"must be one of {', '.join(EVADER_POLICIES)}, got {self.evader!r}")
        check_float(self, "epsilon", 0.0, 1.0)
        if self.pick not in PICKS:
            raise ConfigError("pick", f"must be one of {', '.join(PICKS)}, got {self.pick!r}")
        check_int(self, "min_steps", 0, 1_000_000)


@dataclass
class RenderConfig(EpisodePicks):
    """Settings of ``pursuit-physics render``."""

    episodes: int = 5
    """episodes to write, one file each"""
    format: str = "mp4"
    """mp4 (OpenCV mp4v), webm (VP9 or VP8), gif, or png (a folder of frames)"""
    fps: float = float(RENDER_FPS)
    """frames per second of the videos"""
    size: int = 640
    """pixels along the longer side of the map"""
    sheet_every: int = 0
    """also write a contact sheet PNG of every n-th frame per episode (0: none)"""

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field."""
        from ..render import FORMATS, MAX_IMAGE_SIDE  # the renderer (OpenCV) only when a render is checked

        super().validate()
        if self.format not in FORMATS:
            raise ConfigError("format", f"must be one of {', '.join(FORMATS)}, got {self.format!r}")
        check_float(self, "fps", 0.0, 1000.0, low_open=True)
        check_int(self, "size", 64, MAX_IMAGE_SIDE)
        check_int(self, "sheet_every", 0, 100_000)


MAX_REPLAY_EPISODES = 50
"""Most episodes one replay page holds (each is kept whole in the page)."""


@dataclass
class ReplayConfig(EpisodePicks):
    """Settings of ``pursuit-physics replay``: the episodes are picked as ``render`` picks them."""

    episodes: int = 1
    """episodes in the page (at most 50), picked from the episode list at its top"""

    max_episodes: ClassVar[int] = MAX_REPLAY_EPISODES
