"""Recording episodes to video: a run's greedy policies (or the baselines) played and drawn headless."""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import ConfigError, check_float, check_int
from .constants import EVADER, PURSUER
from .env.config import GameConfig
from .env.core import Game, Rollout, StepResult
from .env.parallel import RENDER_FPS
from .learning import runs
from .learning.baselines import EVADER_POLICIES, PURSUER_POLICIES, Policy
from .learning.config import MAX_SEED, check_teams, teams_of
from .learning.evaluate import make_policies, play_episodes, run_learners
from .render import FORMATS, MAX_IMAGE_SIDE, Renderer, VideoWriter, contact_sheet, write_png

__all__ = ["PICKS", "RenderConfig", "record_run"]

PICKS = ("typical", "capture", "any")
PROBE_EPISODES = 50
"""Episodes played, not drawn, to learn what a typical capture of the policies looks like."""
TRIES_PER_VIDEO = 50
"""Episodes played at most for each video that must meet a condition."""

log = logging.getLogger(__name__)


@dataclass
class RenderConfig:
    """Settings of ``pursuit-physics render``."""

    episodes: int = 5
    """episodes to write, one file each"""
    format: str = "mp4"
    """mp4 (OpenCV mp4v), webm (VP9 or VP8), gif, or png (a folder of frames)"""
    seed: int = 0
    """seed of the episodes' start states and policies"""
    pursuer: str = "learned"
    """pursuer policy: learned (the run's greedy policy), random or chase"""
    evader: str = "learned"
    """evader policy: learned, random or flee"""
    pick: str = "typical"
    """which episodes to write: typical (captures within a factor 2 of the median capture length of 50 probe
    episodes of the same policies), capture (any capture) or any"""
    until_capture: bool = False
    """the same as --pick capture"""
    min_steps: int = 0
    """skip episodes shorter than this many steps"""
    fps: float = float(RENDER_FPS)
    """frames per second of the videos"""
    size: int = 640
    """pixels along the longer side of the map"""
    sheet_every: int = 0
    """also write a contact sheet PNG of every n-th frame per episode (0: none)"""
    pursuers: int = 0
    """pursuers in the recorded games (0: the run's); a learned pursuer beyond the trained team plays by the
    table of its last trained member"""
    evaders: int = 0
    """evaders in the recorded games (0: the run's), as --pursuers"""

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field."""
        check_teams(self)
        check_int(self, "episodes", 1, 10_000)
        check_int(self, "seed", 0, MAX_SEED)
        if self.format not in FORMATS:
            raise ConfigError("format", f"must be one of {', '.join(FORMATS)}, got {self.format!r}")
        if self.pursuer not in PURSUER_POLICIES:
            raise ConfigError("pursuer", f"must be one of {', '.join(PURSUER_POLICIES)}, got {self.pursuer!r}")
        if self.evader not in EVADER_POLICIES:
            raise ConfigError("evader", f"must be one of {', '.join(EVADER_POLICIES)}, got {self.evader!r}")
        check_float(self, "fps", 0.0, 1000.0, low_open=True)
        check_int(self, "size", 64, MAX_IMAGE_SIDE)
        check_int(self, "sheet_every", 0, 100_000)
        if self.pick not in PICKS:
            raise ConfigError("pick", f"must be one of {', '.join(PICKS)}, got {self.pick!r}")
        check_int(self, "min_steps", 0, 1_000_000)


def _suffix(fmt: str) -> str:
    return "" if fmt == "png" else f".{fmt}"


def record_run(run_dir: Path, out_dir: Path, config: RenderConfig, progress: bool = True) -> list[Path]:
    """Play episodes of ``run_dir``'s policies and write one video per episode into ``out_dir``.

    Files are named ``episode_003_captured_96.mp4`` (index, outcome, steps).
    """
    config.validate()
    saved = runs.read_config(run_dir)
    game_config = runs.run_game(run_dir, saved)
    needs_tables = "learned" in (config.pursuer, config.evader)
    learners = run_learners(run_dir, game_config, saved["config"]) if needs_tables else None
    game_config = teams_of(config, game_config)
    policies = make_policies(game_config, learners)
    chosen = {}
    for team, name in (("pursuer", config.pursuer), ("evader", config.evader)):
        played = saved["config"].policy_of(team)
        if name == "learned" and "learned" not in policies[team]:
            # the run's side was frozen as a baseline: "learned" is what it played
            log.info("the run's %ss played %s (frozen): rendering them so", team, played)
            name = played
        chosen[team] = policies[team][name]
    pursuer, evader = chosen["pursuer"], chosen["evader"]
    game = Game(game_config, 1)
    renderer = Renderer(
        game_config.map, sensor=game.sensor, size=config.size, robot_radius=game_config.robot_radius, bgr=True
    )
    rngs = tuple(np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(3))
    pick = "capture" if config.until_capture else config.pick
    shortest, longest = config.min_steps, math.inf
    if pick == "typical":
        typical = _typical_capture(game_config, pursuer, evader, config.seed)
        if typical is None:
            log.warning("no capture in %d probe episodes: writing episodes as they come", PROBE_EPISODES)
            pick = "any"
        else:
            shortest, longest = max(shortest, math.ceil(typical / 2)), max(shortest, 2 * typical)
            log.info(
                "typical capture: %g steps (median of the probe); writing captures of %d-%d steps",
                typical,
                shortest,
                longest,
            )
    choosy = pick != "any" or shortest > 0

    def wanted(captured: bool, steps: int) -> bool:
        return (pick == "any" or captured) and shortest <= steps <= longest

    out_dir.mkdir(parents=True, exist_ok=True)
    attempts_left = config.episodes * TRIES_PER_VIDEO if choosy else config.episodes
    written: list[Path] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.episodes, unit="video", desc="render", dynamic_ncols=True)
    index = 0
    while len(written) < config.episodes and attempts_left > 0:
        attempts_left -= 1
        outcome: dict[str, bool] = {}
        if choosy:  # play it first without drawing; draw only an episode that is wanted, replayed exactly
            start = [rng.bit_generator.state for rng in rngs]
            for _ in _episode_frames(game, None, pursuer, evader, rngs, index, outcome):
                pass
            if not wanted(outcome["captured"], int(game.steps[0])):
                continue
            for rng, state in zip(rngs, start, strict=True):
                rng.bit_generator.state = state
        partial = out_dir / f".episode_{index:03d}.part{_suffix(config.format)}"
        writer = VideoWriter(partial, config.format, config.fps)
        frames: list[np.ndarray] = []
        for frame in _episode_frames(game, renderer, pursuer, evader, rngs, index, outcome):
            writer.write(frame, bgr=True)
            if config.sheet_every:
                frames.append(frame[..., ::-1])
        writer.close()
        captured, steps = outcome["captured"], int(game.steps[0])
        label = "captured" if captured else "escaped"
        final = out_dir / f"episode_{index:03d}_{label}_{steps}{_suffix(config.format)}"
        _remove(final)
        os.replace(partial, final)
        if config.sheet_every:
            labels = [f"step {i}" for i in range(len(frames))]
            sheet = contact_sheet(frames, config.sheet_every, labels=labels)
            write_png(final.with_name(final.name.split(".")[0] + "_sheet.png"), sheet)
        written.append(final)
        index += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(final.name)
    if bar is not None:
        bar.close()
    if len(written) < config.episodes:
        log.warning(
            "only %d of %d episodes were %s%s within %d tries",
            len(written),
            config.episodes,
            "captures" if pick != "any" else "episodes",
            f" of {shortest}-{longest:g} steps" if choosy else "",
            config.episodes * TRIES_PER_VIDEO,
        )
    return written


def _typical_capture(game_config: GameConfig, pursuer: Policy, evader: Policy, seed: int) -> float | None:
    """The median length of the captures in :data:`PROBE_EPISODES` episodes of the policies (None
    if none ends in capture)."""
    probe = Game(game_config, min(25, PROBE_EPISODES))
    try:
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 1])))
        episodes = play_episodes(probe, pursuer, evader, PROBE_EPISODES, rng)
    finally:
        probe.close()
    captured = episodes.steps[episodes.captured]
    return float(np.median(captured)) if len(captured) else None


def _episode_frames(
    game: Game,
    renderer: Renderer | None,
    pursuer: Policy,
    evader: Policy,
    rngs: tuple[np.random.Generator, np.random.Generator, np.random.Generator],
    episode: int,
    outcome: dict[str, bool],
) -> Iterator[np.ndarray]:
    """Play one episode in game 0 and yield a frame of the start and of every step.

    Sets ``outcome["captured"]`` when the episode ends.
    """
    env_rng, p_rng, e_rng = rngs
    rollout = Rollout(game, env_rng, 1)
    if renderer is None:  # a dry run: play the episode, draw nothing
        while not rollout.all_finished:
            _act(game, rollout, pursuer, evader, p_rng, e_rng)
        outcome["captured"] = not game.in_play[0][game.teams == 1].any()
        return
    renderer.reset()
    teams = game.teams
    pursuers = game.config.team_agents(PURSUER)
    _, sensed, _ = game.observe()
    returns = np.zeros(len(teams))
    no_one = np.zeros(len(teams), dtype=bool)
    yield renderer.draw(game.poses[0], sensed[0], no_one, 0, returns, episode=episode, teams=teams)
    while not rollout.all_finished:
        result = _act(game, rollout, pursuer, evader, p_rng, e_rng)
        returns += result.rewards[0]
        captured = ~result.in_play[0]
        if result.captured[0]:
            captured[pursuers] = True
        yield renderer.draw(
            game.poses[0], result.sensed[0], captured, int(game.steps[0]), returns, episode=episode, teams=teams
        )
        if result.captured[0] or result.truncated[0]:
            outcome["captured"] = bool(result.captured[0])
            return


def _act(
    game: Game,
    rollout: Rollout,
    pursuer: Policy,
    evader: Policy,
    p_rng: np.random.Generator,
    e_rng: np.random.Generator,
) -> StepResult:
    """One step of game 0: each team's policy picks, the rollout steps."""
    pursuers, evaders = game.config.team_agents(PURSUER), game.config.team_agents(EVADER)
    obs, poses, in_play = rollout.obs, game.poses, game.in_play
    actions = np.zeros((1, game.config.n_agents), dtype=np.int64)
    actions[:, pursuers] = pursuer(obs[:, pursuers], poses, in_play, p_rng)
    actions[:, evaders] = evader(obs[:, evaders], poses, in_play, e_rng)
    return rollout.step(actions).result


def _remove(path: Path) -> None:
    if path.is_dir():
        for child in path.iterdir():
            child.unlink()
        path.rmdir()
    else:
        path.unlink(missing_ok=True)
