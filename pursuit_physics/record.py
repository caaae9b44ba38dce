"""Recording episodes to video: a run's greedy policies (or the baselines) played and drawn headless."""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .constants import EVADER, PURSUER, TEAMS
from .env.config import GameConfig
from .env.core import Game
from .env.rollout import Rollout
from .learning import runs
from .learning.baselines import Choice, Policy, action_buffer, team_actions
from .learning.config import PICKS, EpisodePicks, RenderConfig, teams_of
from .learning.evaluate import as_learners, make_policies, run_learners, team_learners
from .learning.learner import Learner
from .plugins import PluginError, call_plugin, is_bundled
from .render import Renderer, VideoWriter, contact_sheet, write_png

__all__ = ["PICKS", "Picked", "RenderConfig", "RenderError", "action_values", "pick_episodes", "record_run"]


PROBE_EPISODES = 50
"""Episodes played, not drawn, to learn what a typical capture of the policies looks like."""
TRIES_PER_VIDEO = 50
"""Episodes played at most for each video that must meet a condition."""
BATCH_GAMES = 25
"""Games played at once while looking for the episodes to draw."""


class RenderError(RuntimeError):
    """Fewer episodes than asked meet the render's conditions (a one-line reason)."""


log = logging.getLogger(__name__)


def _suffix(fmt: str) -> str:
    return "" if fmt == "png" else f".{fmt}"


@dataclass
class Picked:
    """The episodes a job picked of a run's policies, and who played them."""

    game_config: GameConfig
    episodes: list[_Episode]
    policies: dict[str, str]
    """the policy each team played (``learned``, ``random``, ...), by team name"""
    learners: dict[int, Learner]
    """the learner of each agent that played a learned policy, by agent index"""


def pick_episodes(run_dir: Path, config: EpisodePicks, progress: bool = True, trace: bool = False) -> Picked:
    """Play ``run_dir``'s policies (or the baselines) as ``config`` asks and pick the episodes to show;
    with ``trace`` each episode also keeps what every agent observed and chose, and the learned
    agents' action values (see :class:`_Episode`)."""
    config.validate()
    saved = runs.read_config(run_dir)
    game_config = runs.run_game(run_dir, saved)
    needs_tables = "learned" in (config.pursuer, config.evader)
    learners = run_learners(run_dir, game_config, saved["config"]) if needs_tables else None
    game_config = teams_of(config, game_config)
    tracer = _Tracer(game_config) if trace else None
    policies = make_policies(game_config, learners, config.epsilon, tracer.watchers if tracer else None)
    chosen, names, by_agent = {}, {}, {}
    for team, name in (("pursuer", config.pursuer), ("evader", config.evader)):
        played = saved["config"].policy_of(team)
        if name == "learned" and "learned" not in policies[team]:
            # the run's side was frozen as a baseline: "learned" is what it played
            log.info("the run's %ss played %s (frozen): playing them so", team, played)
            name = played
        chosen[team], names[team] = policies[team][name], name
        if name == "learned" and learners is not None:
            side = TEAMS.index(team)
            members = game_config.team_agents(side)
            by_agent.update(zip(members.tolist(), team_learners(game_config, as_learners(learners), side), strict=True))
    if tracer is not None:
        tracer.learners = by_agent
    pick = "capture" if config.until_capture else config.pick
    episodes = _choose(game_config, chosen["pursuer"], chosen["evader"], config, pick, progress, tracer)
    return Picked(game_config, episodes, names, by_agent)


def record_run(run_dir: Path, out_dir: Path, config: RenderConfig, progress: bool = True) -> list[Path]:
    """Play episodes of ``run_dir``'s policies and write one video per episode into ``out_dir``.

    Files are named ``episode_003_captured_96.mp4`` (index, outcome, steps).
    """
    picked = pick_episodes(run_dir, config, progress)
    game_config, chosen_episodes = picked.game_config, picked.episodes
    renderer = Renderer(
        game_config.map,
        field_of_view=game_config.field_of_view,
        size=config.size,
        robot_radius=game_config.robot_radius,
        bgr=True,
        sensor=game_config.sensor_model,
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(chosen_episodes), unit="video", desc="render", dynamic_ncols=True)
    for index, episode in enumerate(chosen_episodes):
        partial = out_dir / f".episode_{index:03d}.part{_suffix(config.format)}"
        writer = VideoWriter(partial, config.format, config.fps)
        frames: list[np.ndarray] = []
        for frame in episode.frames(renderer, index, game_config):
            writer.write(frame, bgr=True)
            if config.sheet_every:
                frames.append(frame[..., ::-1])
        writer.close()
        label = "captured" if episode.captured else "escaped"
        final = out_dir / f"episode_{index:03d}_{label}_{episode.steps}{_suffix(config.format)}"
        _remove(final)
        os.replace(partial, final)
        if config.sheet_every:
            labels = [f"step {i}" for i in range(len(frames))]
            sheet = contact_sheet(frames, config.sheet_every, labels=labels)
            write_png(final.with_name(final.name.split(".")[0] + "_sheet.png"), sheet)
        written.append(final)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(final.name)
    if bar is not None:
        bar.close()
    return written


@dataclass
class _Episode:
    """One played episode of game 0..K-1, kept to be drawn: the state after its start and every step."""

    poses: list[np.ndarray]
    """``(R, 3)`` per frame (the start, then each step)."""
    sensed: list[np.ndarray]
    in_play: list[np.ndarray]
    rewards: list[np.ndarray]
    """``(R,)`` per step (one fewer than frames)."""
    captured: bool = False
    steps: int = 0
    order: int = 0
    """its place in the seed's sequence of finished episodes"""
    beliefs: list[np.ndarray] = field(default_factory=list)
    """pursuer_0's belief of its first opponent per frame, as ``uint8`` shares of its largest cell
    (empty without a tracker)"""
    estimates: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    """a Gaussian tracker's ``(mean, cov)`` per frame (empty for others)"""
    # Kept only when the episodes are traced (``replay``):
    observed: list[np.ndarray] = field(default_factory=list)
    """every agent's discrete observation ``(R, D)`` per frame, as its learner read it (the last
    frame's is the episode's final state, which no one acts on)"""
    actions: list[np.ndarray] = field(default_factory=list)
    """the step's actions ``(R,)`` (or commands ``(R, 2)``) per step"""
    explored: list[np.ndarray] = field(default_factory=list)
    """``(R,)`` per step: a learned policy drew the agent's action at random, not the greedy one"""
    values: list[dict[int, np.ndarray]] = field(default_factory=list)
    """per step, the action values each learned agent chose by, by agent index (empty for a learner
    without ``action_values``)"""
    agent_beliefs: list[np.ndarray] = field(default_factory=list)
    """``(R, W, H)`` per frame: every robot's belief of its first opponent, as ``uint8`` shares"""

    def frames(self, renderer: Renderer, index: int, game_config: GameConfig) -> Iterator[np.ndarray]:
        """Every frame of the episode, the start and one per step."""
        renderer.reset()
        teams = game_config.teams
        pursuers = teams == PURSUER
        returns = np.zeros(len(teams))
        for t, (poses, sensed, in_play) in enumerate(zip(self.poses, self.sensed, self.in_play, strict=True)):
            marks = ~in_play
            if t:
                returns += self.rewards[t - 1]
                if t == len(self.poses) - 1 and self.captured:
                    marks = marks | pursuers
            # the last frame's belief is the one before it (its game restarted in the same step)
            belief = self.beliefs[min(t, len(self.beliefs) - 1)] if self.beliefs else None
            estimate = self.estimates[min(t, len(self.estimates) - 1)] if self.estimates else None
            yield renderer.draw(
                poses, sensed, marks, t, returns, episode=index, teams=teams, belief=belief, estimate=estimate
            )


class _Tracer:
    """What the learned policies read and chose in one step of K games (see ``on_choice`` of
    :func:`~pursuit_physics.learning.baselines.learned_policy`), and the learned agents' values."""

    def __init__(self, game_config: GameConfig) -> None:
        self.members = {team: game_config.team_agents(team) for team in (PURSUER, EVADER)}
        self.n_agents = game_config.n_agents
        self.learners: dict[int, Learner] = {}
        self.watchers: dict[int, Choice] = {team: self._watcher(team) for team in (PURSUER, EVADER)}
        self.explored = np.zeros((0, self.n_agents), dtype=bool)
        self.values: dict[int, np.ndarray] = {}

    def begin(self, n_games: int) -> None:
        """Forget the last step's choices."""
        self.explored = np.zeros((n_games, self.n_agents), dtype=bool)
        self.values = {}

    def _watcher(self, team: int) -> Choice:
        def watch(member: int, obs: np.ndarray, actions: np.ndarray, explored: np.ndarray) -> None:
            agent = int(self.members[team][member])
            self.explored[:, agent] = explored
            learner = self.learners.get(agent)
            if learner is not None and hasattr(learner, "action_values"):
                self.values[agent] = action_values(learner, obs, TEAMS[team])

        return watch


def _learner_name(learner: Learner) -> str:
    """A plugin learner's registered name (its checked wrapper keeps it), else its class's name."""
    return getattr(learner, "_name", None) or learner.__class__.__name__


def action_values(learner: Learner, obs: np.ndarray, who: str) -> np.ndarray:
    """``learner.action_values(obs)``, checked: ``(n, A)`` finite numbers, one row per observation; a
    plugin's that breaks this is a one-line PluginError naming it."""
    if is_bundled(learner):
        values = learner.action_values(obs)  # type: ignore[attr-defined]
    else:
        what = f"learner {_learner_name(learner)!r} of the {who}s: action_values"
        values = call_plugin(what, learner.action_values, obs)  # type: ignore[attr-defined]
    try:
        values = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        values = np.full(0, np.nan)
    if values.ndim != 2 or len(values) != len(obs) or not 1 <= values.shape[1] <= 64 or not np.isfinite(values).all():
        shape = getattr(values, "shape", None)
        raise PluginError(
            f"learner {_learner_name(learner)!r} of the {who}s: action_values returned {shape}, expected "
            f"({len(obs)}, n_actions) finite numbers"
        )
    return values


def _choose(
    game_config: GameConfig,
    pursuer: Policy,
    evader: Policy,
    config: EpisodePicks,
    pick: str,
    progress: bool,
    tracer: _Tracer | None = None,
) -> list[_Episode]:
    """The episodes to draw, in the order they were played.

    Candidates are played in batches of :data:`PROBE_EPISODES` (K games at once, every step kept).
    The first batch is also the probe: its median capture length defines a typical capture (within a
    factor 2 of it). More batches are played, up to :data:`TRIES_PER_VIDEO` episodes per video asked,
    until enough episodes are wanted. Where still too few are, the pick falls back from typical to
    any capture and then to any episode (``min_steps`` holds throughout), each with a one-line note;
    a :class:`RenderError` says why when even that is too few.
    """
    wanted_n = config.episodes
    choosy = pick != "any" or config.min_steps > 0
    budget = max(PROBE_EPISODES, wanted_n * TRIES_PER_VIDEO) if choosy else wanted_n
    batch = min(budget, max(PROBE_EPISODES, wanted_n) if choosy else wanted_n)
    game = Game(game_config, min(BATCH_GAMES, batch))
    rngs = tuple(np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(3))
    shortest, longest = config.min_steps, math.inf
    tiers: dict[str, list[_Episode]] = {"typical": [], "capture": [], "any": []}
    played = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=budget, unit="ep", desc="play", dynamic_ncols=True, leave=False)
    try:
        while played < budget:
            episodes = _play(game, pursuer, evader, rngs, min(batch, budget - played), played, config.belief, tracer)
            if bar is not None:
                bar.update(len(episodes))
            if played == 0 and pick == "typical":
                lengths = [e.steps for e in episodes if e.captured]
                if lengths:
                    typical = float(np.median(lengths))
                    shortest, longest = max(shortest, math.ceil(typical / 2)), max(shortest, 2 * typical)
                    log.info(
                        "typical capture: %g steps (median of %d probe episodes); writing captures of %d-%g steps",
                        typical,
                        len(episodes),
                        shortest,
                        longest,
                    )
                else:
                    log.warning("no capture in %d probe episodes: writing any episodes", len(episodes))
                    pick = "any"
            played += len(episodes)
            for episode in episodes:
                if episode.steps < config.min_steps:
                    continue
                if pick == "any" or not episode.captured:
                    tier = "any"
                elif pick == "typical" and shortest <= episode.steps <= longest:
                    tier = "typical"
                else:
                    tier = "capture"
                if len(tiers[tier]) < wanted_n:
                    tiers[tier].append(episode)
            if len(tiers[pick]) >= wanted_n:
                break
    finally:
        game.close()
        if bar is not None:
            bar.close()
    order = PICKS[PICKS.index(pick) :]  # the pick, then its fallbacks
    chosen: list[_Episode] = []
    for tier in order:
        take = tiers[tier][: wanted_n - len(chosen)]
        if take and tier != pick:
            log.warning(
                "%d of %d videos are %s (%d episodes played); the rest: %s",
                len(chosen),
                wanted_n,
                _DESCRIBE[pick].format(lo=shortest, hi=longest),
                played,
                _FALLBACK[tier],
            )
        chosen += take
    if len(chosen) < wanted_n:
        raise RenderError(
            f"only {len(chosen)} of {wanted_n} episodes were at least {config.min_steps} steps long in {played} "
            "played: ask for fewer episodes or a smaller --min-steps"
        )
    # in the order they were played, so that the files follow the seed's sequence of episodes
    return sorted(chosen, key=lambda e: e.order)


_DESCRIBE = {"typical": "captures of {lo}-{hi:g} steps", "capture": "captures", "any": "episodes"}
_FALLBACK = {"capture": "any capture", "any": "any episode"}


def _play(
    game: Game,
    pursuer: Policy,
    evader: Policy,
    rngs: tuple[np.random.Generator, np.random.Generator, np.random.Generator],
    n_episodes: int,
    first: int,
    beliefs: bool = True,
    tracer: _Tracer | None = None,
) -> list[_Episode]:
    """Play ``n_episodes`` episodes over the game's K games and keep each one's frames' states (with
    ``beliefs``, the tracker's too, if the game has one; with a ``tracer``, what the agents observed
    and chose), in the order they finished (numbered from ``first``)."""
    env_rng, p_rng, e_rng = rngs
    rollout = Rollout(game, env_rng, n_episodes)
    pursuers, evaders = game.config.team_agents(PURSUER), game.config.team_agents(EVADER)
    actions = action_buffer(game.config, game.n_games)
    teams = ((pursuers, pursuer, p_rng), (evaders, evader, e_rng))
    sensed = game.view.sensed  # the start's, observed by the rollout's reset
    current = [_Episode([p], [s], [i], []) for p, s, i in zip(game.poses, sensed, game.in_play, strict=True)]
    if tracer is not None:
        for g, episode in enumerate(current):
            episode.observed.append(rollout.obs[g].copy())
    done: list[_Episode] = []
    tracked = beliefs and game.tracker is not None
    observers = range(game.config.n_agents) if tracer is not None else range(1)
    while not rollout.all_finished:
        if tracked:  # the belief at each active game's latest frame
            shares = []
            for observer in observers:
                belief, seen = game.drawn_belief(observer)
                if observer == 0:
                    estimate = seen  # pursuer_0's Gaussian estimate, if its tracker keeps one
                top = np.maximum(belief.max(axis=(1, 2), keepdims=True), 1e-300)
                shares.append(np.rint(belief / top * 255).astype(np.uint8))
            for g in np.flatnonzero(rollout.slots.active):
                current[g].beliefs.append(shares[0][g])
                if tracer is not None:
                    current[g].agent_beliefs.append(np.stack([share[g] for share in shares]))
                if estimate is not None:
                    current[g].estimates.append((estimate[0][g].copy(), estimate[1][g].copy()))
        if tracer is not None:
            tracer.begin(game.n_games)
        team_actions(game, rollout.obs, teams, actions)
        active = rollout.slots.active.copy()
        step = rollout.step(actions)
        result = step.result
        for g in np.flatnonzero(active):
            episode = current[g]
            episode.poses.append(result.poses[g].copy())
            episode.sensed.append(result.sensed[g].copy())
            episode.in_play.append(result.in_play[g].copy())
            episode.rewards.append(result.rewards[g].copy())
            if tracer is not None:
                episode.observed.append(result.obs[g].copy())  # the next state, before any restart
                episode.actions.append(actions[g].copy())
                episode.explored.append(tracer.explored[g].copy())
                episode.values.append({agent: values[g].copy() for agent, values in tracer.values.items()})
        if len(step.finished.games):
            sensed = game.view.sensed  # the restarted games' start, observed by their reset
            for g, steps, captured in zip(
                step.finished.games, step.finished.steps, step.finished.captured, strict=True
            ):
                episode = current[g]
                episode.steps, episode.captured, episode.order = int(steps), bool(captured), first + len(done)
                done.append(episode)
                current[g] = _Episode([game.poses[g]], [sensed[g]], [game.in_play[g]], [])
                if tracer is not None:
                    current[g].observed.append(rollout.obs[g].copy())
    return done


def _remove(path: Path) -> None:
    if path.is_dir():
        for child in path.iterdir():
            child.unlink()
        path.rmdir()
    else:
        path.unlink(missing_ok=True)
