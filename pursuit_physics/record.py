"""Recording episodes to video: a run's greedy policies (or the baselines) played and drawn headless."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import ConfigError, check_float, check_int
from .constants import EVADER, PURSUER
from .env.core import Game, Rollout
from .env.parallel import RENDER_FPS
from .learning import runs
from .learning.baselines import EVADER_POLICIES, PURSUER_POLICIES, Policy
from .learning.config import MAX_SEED, check_teams, teams_of
from .learning.evaluate import make_policies, run_tables
from .render import FORMATS, MAX_IMAGE_SIDE, Renderer, VideoWriter, contact_sheet, write_png

__all__ = ["RenderConfig", "record_run"]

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
    until_capture: bool = False
    """keep only episodes that end in capture (tries up to 50 times as many)"""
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
    tables = run_tables(run_dir, game_config, saved["config"]) if needs_tables else None
    game_config = teams_of(config, game_config)
    policies = make_policies(game_config, tables)
    pursuer, evader = policies["pursuer"][config.pursuer], policies["evader"][config.evader]
    game = Game(game_config, 1)
    renderer = Renderer(
        game_config.map, sensor=game.sensor, size=config.size, robot_radius=game_config.robot_radius, bgr=True
    )
    env_rng, p_rng, e_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(3))
    out_dir.mkdir(parents=True, exist_ok=True)
    attempts_left = config.episodes * 50 if config.until_capture else config.episodes
    written: list[Path] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.episodes, unit="video", desc="render", dynamic_ncols=True)
    index = 0
    while len(written) < config.episodes and attempts_left > 0:
        attempts_left -= 1
        partial = out_dir / f".episode_{index:03d}.part{_suffix(config.format)}"
        writer = VideoWriter(partial, config.format, config.fps)
        frames: list[np.ndarray] = []
        outcome: dict[str, bool] = {}
        for frame in _episode_frames(game, renderer, pursuer, evader, (env_rng, p_rng, e_rng), index, outcome):
            writer.write(frame, bgr=True)
            if config.sheet_every:
                frames.append(frame[..., ::-1])
        writer.close()
        captured, steps = outcome["captured"], int(game.steps[0])
        if config.until_capture and not captured:
            _remove(partial)
            continue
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
            "only %d of %d episodes ended in capture within %d tries",
            len(written),
            config.episodes,
            config.episodes * 50,
        )
    return written


def _episode_frames(
    game: Game,
    renderer: Renderer,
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
    renderer.reset()
    teams = game.teams
    pursuers, evaders = game.config.team_agents(PURSUER), game.config.team_agents(EVADER)
    _, sensed, _ = game.observe()
    returns = np.zeros(len(teams))
    no_one = np.zeros(len(teams), dtype=bool)
    yield renderer.draw(game.poses[0], sensed[0], no_one, 0, returns, episode=episode, teams=teams)
    actions = np.zeros((1, len(teams)), dtype=np.int64)
    while not rollout.all_finished:
        obs, poses, in_play = rollout.obs, game.poses, game.in_play
        actions[:, pursuers] = pursuer(obs[:, pursuers], poses, in_play, p_rng)
        actions[:, evaders] = evader(obs[:, evaders], poses, in_play, e_rng)
        result = rollout.step(actions).result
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


def _remove(path: Path) -> None:
    if path.is_dir():
        for child in path.iterdir():
            child.unlink()
        path.rmdir()
    else:
        path.unlink(missing_ok=True)
