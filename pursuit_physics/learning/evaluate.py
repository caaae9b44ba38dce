"""Evaluation without learning: every pairing of pursuer and evader policies, with bootstrap intervals."""

from __future__ import annotations

import csv
import io
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import AGENTS, EVADER, PURSUER
from ..env.core import EpisodeSlots, Game, StepResult
from ..maps import Map
from ..world import PhysicsWorkers, resolve_workers
from . import runs
from .baselines import (
    EVADER_POLICIES,
    PURSUER_POLICIES,
    Policy,
    chase_policy,
    flee_policy,
    greedy_policy,
    random_policy,
)
from .config import EvalConfig, TrainConfig

__all__ = ["Episodes", "evaluate_run", "make_game", "make_policies", "play_episodes", "summarize"]

log = logging.getLogger(__name__)


@dataclass
class Episodes:
    """Outcomes of played episodes, one entry per episode in finishing order."""

    steps: np.ndarray
    captured: np.ndarray
    returns: np.ndarray  # (n, 2)


def make_game(config: TrainConfig, game_map: Map, n_games: int, workers: int | PhysicsWorkers = 1) -> Game:
    """A batched game with a run's physical and sensor settings (see :class:`Game` for ``workers``)."""
    c = config
    return Game.from_settings(
        game_map,
        n_games,
        c.robot_radius,
        c.substeps,
        c.max_steps,
        c.capture_distance,
        c.sensor,
        c.occlusion,
        workers=workers,
    )


def make_policies(game_map: Map, tables: dict[str, np.ndarray] | None) -> dict[str, dict[str, Policy]]:
    """The available policies per role (``learned`` only when ``tables`` are given)."""
    pursuer: dict[str, Policy] = {"random": random_policy, "chase": chase_policy(game_map)}
    evader: dict[str, Policy] = {"random": random_policy, "flee": flee_policy(game_map)}
    if tables is not None:
        pursuer["learned"] = greedy_policy(tables["pursuer"])
        evader["learned"] = greedy_policy(tables["evader"])
    return {"pursuer": pursuer, "evader": evader}


def play_episodes(
    game: Game,
    pursuer: Policy,
    evader: Policy,
    episodes: int,
    rng: np.random.Generator,
    on_step: Callable[[Game, StepResult | None, np.ndarray], None] | None = None,
) -> Episodes:
    """Play ``episodes`` episodes over the game's K games; ``on_step(game, result, returns)`` sees every step
    (``result`` is None right after a reset of all games)."""
    env_rng, pursuer_rng, evader_rng = (np.random.default_rng(s) for s in rng.bit_generator.seed_seq.spawn(3))
    obs = game.reset(env_rng)
    slots = EpisodeSlots(game.n_games, episodes)
    out_steps, out_captured, out_returns = [], [], []
    actions = np.zeros((game.n_games, 2), dtype=np.int64)
    if on_step is not None:
        on_step(game, None, slots.returns)
    while not slots.all_finished:
        poses = game.poses
        actions[:, PURSUER] = pursuer(obs[:, PURSUER], poses, pursuer_rng)
        actions[:, EVADER] = evader(obs[:, EVADER], poses, evader_rng)
        actions[~slots.active] = 0
        result = game.step(actions, slots.active)
        done = slots.record(result)
        if on_step is not None:
            on_step(game, result, slots.returns)
        obs = result.obs
        for g in done.tolist():
            out_steps.append(int(game.steps[g]))
            out_captured.append(bool(result.captured[g]))
            out_returns.append(slots.returns[g].copy())
        restart = slots.release(done)
        if len(restart):
            obs = obs.copy()
            obs[restart] = game.reset(env_rng, restart)[restart]
    return Episodes(np.array(out_steps), np.array(out_captured), np.array(out_returns).reshape(-1, 2))


def summarize(ep: Episodes, rng: np.random.Generator, bootstrap: int = 2000) -> dict[str, Any]:
    """Capture rate, median steps (uncaptured episodes count as their full length) with a 95% bootstrap
    interval, and mean returns."""
    steps = ep.steps.astype(np.float64)
    samples = rng.choice(steps, size=(bootstrap, len(steps)), replace=True)
    medians = np.median(samples, axis=1)
    lo, hi = np.percentile(medians, [2.5, 97.5])
    return {
        "episodes": len(steps),
        "capture_rate": float(ep.captured.mean()),
        "median_steps": float(np.median(steps)),
        "median_steps_ci": [float(lo), float(hi)],
        "pursuer_return_mean": float(ep.returns[:, PURSUER].mean()),
        "evader_return_mean": float(ep.returns[:, EVADER].mean()),
    }


def evaluate(
    config: TrainConfig,
    game_map: Map,
    tables: dict[str, np.ndarray] | None,
    eval_config: EvalConfig,
    pairings: list[tuple[str, str]] | None = None,
) -> list[dict[str, Any]]:
    """Play every pairing (or the given ones) on the same start states; return one result per pairing."""
    eval_config.validate()
    policies = make_policies(game_map, tables)
    if pairings is None:
        pairings = [(p, e) for p in PURSUER_POLICIES for e in EVADER_POLICIES]
    k = min(eval_config.envs, eval_config.episodes)
    game = make_game(config, game_map, k, resolve_workers(eval_config.workers, k))
    try:
        return _play_pairings(game, policies, pairings, eval_config)
    finally:
        game.close()


def _play_pairings(
    game: Game, policies: dict[str, dict[str, Policy]], pairings: list[tuple[str, str]], eval_config: EvalConfig
) -> list[dict[str, Any]]:
    results = []
    for p_name, e_name in pairings:
        # The same seed for every pairing: each plays from the same start states.
        seed = np.random.SeedSequence(eval_config.seed)
        episodes = play_episodes(
            game,
            policies["pursuer"][p_name],
            policies["evader"][e_name],
            eval_config.episodes,
            np.random.Generator(np.random.PCG64(seed)),
        )
        summary = summarize(episodes, np.random.default_rng(eval_config.seed), eval_config.bootstrap)
        results.append({"pursuer": p_name, "evader": e_name, **summary})
        log.debug("%s vs %s: %s", p_name, e_name, summary)
    return results


def evaluate_run(run_dir: Path, eval_config: EvalConfig) -> list[dict[str, Any]]:
    """Evaluate a run folder's tables against the baselines; write ``eval.csv`` and ``eval.json`` into it."""
    saved = runs.read_config(run_dir)
    config: TrainConfig = saved["config"]
    tables = runs.load_qtables(run_dir)
    game_map = runs.run_map(run_dir, saved)
    if tables["grid"] != (game_map.width, game_map.height) or (
        tables["map_sha256"] and tables["map_sha256"] != game_map.content_hash()
    ):
        raise runs.RunError(f"{run_dir / runs.QTABLES}: trained on another map than {config.map!r} is now")
    results = evaluate(config, game_map, {a: tables[a] for a in AGENTS}, eval_config)
    payload = {"run": str(run_dir), "seed": eval_config.seed, "results": results}
    runs.atomic_write(run_dir / "eval.json", (json.dumps(payload, indent=2) + "\n").encode())
    runs.atomic_write(run_dir / "eval.csv", results_csv(results).encode())
    return results


def results_csv(results: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        [
            "pursuer",
            "evader",
            "episodes",
            "capture_rate",
            "median_steps",
            "median_steps_ci_low",
            "median_steps_ci_high",
            "pursuer_return_mean",
            "evader_return_mean",
        ]
    )
    for r in results:
        writer.writerow(
            [
                r["pursuer"],
                r["evader"],
                r["episodes"],
                f"{r['capture_rate']:.4f}",
                r["median_steps"],
                r["median_steps_ci"][0],
                r["median_steps_ci"][1],
                f"{r['pursuer_return_mean']:.2f}",
                f"{r['evader_return_mean']:.2f}",
            ]
        )
    return buffer.getvalue()


def results_table(results: list[dict[str, Any]]) -> str:
    """A plain-text (Markdown) table of eval results."""
    lines = [
        "| pursuer | evader | episodes | capture rate | median steps (95% CI) | pursuer return | evader return |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lo, hi = r["median_steps_ci"]
        lines.append(
            f"| {r['pursuer']} | {r['evader']} | {r['episodes']} | {r['capture_rate']:.0%} | "
            f"{r['median_steps']:.0f} ({lo:.0f}-{hi:.0f}) | {r['pursuer_return_mean']:.1f} | "
            f"{r['evader_return_mean']:.1f} |"
        )
    return "\n".join(lines)
