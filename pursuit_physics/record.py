"""Recording episodes to video: a run's greedy policies (or the baselines) played and drawn headless."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import ConfigError, check_float, check_int
from .constants import AGENTS, EVADER, PURSUER
from .env.core import Game
from .env.parallel import RENDER_FPS
from .learning import runs
from .learning.baselines import EVADER_POLICIES, PURSUER_POLICIES, Policy
from .learning.config import MAX_SEED
from .learning.evaluate import make_game, make_policies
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

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field."""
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
    train_config = saved["config"]
    game_map = runs.run_map(run_dir, saved)
    needs_tables = "learned" in (config.pursuer, config.evader)
    tables = None
    if needs_tables:
        loaded = runs.load_qtables(run_dir)
        if loaded["grid"] != (game_map.width, game_map.height):
            raise runs.RunError(f"{run_dir / runs.QTABLES}: grid {loaded['grid']} does not match the map")
        tables = {a: loaded[a] for a in AGENTS}
    policies = make_policies(game_map, tables)
    pursuer, evader = policies["pursuer"][config.pursuer], policies["evader"][config.evader]
    game = make_game(train_config, game_map, 1)
    renderer = Renderer(
        game_map, sensor=game.sensor, size=config.size, robot_radius=train_config.robot_radius, bgr=True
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
    obs = game.reset(env_rng)
    renderer.reset()
    _, sensed, _ = game.observe()
    returns = np.zeros(2)
    yield renderer.draw(game.poses[0], sensed[0], False, 0, returns, episode=episode)
    actions = np.zeros((1, 2), dtype=np.int64)
    while True:
        poses = game.poses
        actions[:, PURSUER] = pursuer(obs[:, PURSUER], poses, p_rng)
        actions[:, EVADER] = evader(obs[:, EVADER], poses, e_rng)
        result = game.step(actions)
        obs = result.obs
        returns += result.rewards[0]
        captured = bool(result.captured[0])
        yield renderer.draw(game.poses[0], result.sensed[0], captured, int(game.steps[0]), returns, episode=episode)
        if captured or result.truncated[0]:
            outcome["captured"] = captured
            return


def _remove(path: Path) -> None:
    if path.is_dir():
        for child in path.iterdir():
            child.unlink()
        path.rmdir()
    else:
        path.unlink(missing_ok=True)
