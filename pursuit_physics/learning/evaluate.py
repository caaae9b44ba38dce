"""Evaluation without learning: every pairing of pursuer and evader team policies, with bootstrap intervals."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..constants import EVADER, N_ACTIONS, PURSUER, TEAMS
from ..env.config import GameConfig
from ..env.core import Game
from ..env.rollout import Rollout, RolloutStep
from ..files import safe_name
from ..world import resolve_workers
from . import runs
from .baselines import (
    EVADER_POLICIES,
    PURSUER_POLICIES,
    Choice,
    Policy,
    action_buffer,
    chase_policy,
    flee_policy,
    learned_policy,
    random_policy,
    team_actions,
)
from .config import EvalConfig, TrainConfig, teams_of
from .learner import Learner, seat_layout
from .qlearning import QLearner
from .registry import make_learner

__all__ = ["Episodes", "evaluate_run", "make_policies", "play_episodes", "run_learners", "summarize", "team_learners"]

log = logging.getLogger(__name__)


@dataclass
class Episodes:
    """Outcomes of played episodes, one entry per episode in finishing order."""

    steps: np.ndarray
    captured: np.ndarray
    """every evader was captured"""
    returns: np.ndarray
    """``(n, R)`` every agent's return"""
    evaders_captured: np.ndarray
    teams: np.ndarray
    """``(R,)`` team of each agent"""


def team_learners(game: GameConfig, learners: dict[str, Learner], team: int) -> list[Learner]:
    """The learners a team's members play by, in member order: each agent's own, or the team's. A
    member beyond the trained team (a game with more robots than the run) plays by the learner
    of the team's last trained member."""
    name = TEAMS[team]
    if f"{name}s" in learners:
        return [learners[f"{name}s"]] * len(game.team_agents(team))
    trained = sorted(int(k.rsplit("_", 1)[1]) for k in learners if k.startswith(f"{name}_"))
    return [learners[f"{name}_{min(i, trained[-1])}"] for i in range(len(game.team_agents(team)))]


def as_learners(learners: Mapping[str, Learner | np.ndarray]) -> dict[str, Learner]:
    """Learners by name; a bare table becomes the Q-learner holding it."""
    return {k: QLearner.from_table(v) if isinstance(v, np.ndarray) else v for k, v in learners.items()}


def make_policies(
    game: GameConfig,
    learners: Mapping[str, Learner | np.ndarray] | None,
    epsilon: float = 0.0,
    on_choice: Mapping[int, Choice] | None = None,
) -> dict[str, dict[str, Policy]]:
    """The available policies per team (``learned`` only when ``learners`` (or their tables), by
    name, are given; epsilon-greedy with ``epsilon``); ``on_choice[team]`` sees the choices of a
    team's learned policy (see :func:`~pursuit_physics.learning.baselines.learned_policy`)."""
    pursuers, evaders = game.team_agents(PURSUER), game.team_agents(EVADER)
    pursuer: dict[str, Policy] = {"random": random_policy, "chase": chase_policy(game.map, pursuers, evaders)}
    evader: dict[str, Policy] = {"random": random_policy, "flee": flee_policy(game.map, evaders, pursuers)}
    if learners is not None:
        learners = as_learners(learners)
        check_inputs(game, learners)
        for team, policies in ((PURSUER, pursuer), (EVADER, evader)):
            if any(_is_team(name, team) for name in learners):  # a side frozen as a baseline has none
                watch = None if on_choice is None else on_choice.get(team)
                policies["learned"] = learned_policy(team_learners(game, learners, team), epsilon, watch)
    return {"pursuer": pursuer, "evader": evader}


def check_inputs(game: GameConfig, learners: Mapping[str, Learner]) -> None:
    """A learner that reads the lidar must read as many numbers as this game's observation holds (the
    lidar rays, the opponents and a tracker set its length): else a one-line RunError."""
    for name, learner in learners.items():
        if getattr(learner, "continuous", False) and not game.continuous_actions:
            raise runs.RunError(
                f"{name} plays continuous commands: play it in a game with continuous actions (--continuous-actions)"
            )
        wanted = getattr(learner, "n_inputs", None)
        if getattr(learner, "observes", "grid") == "lidar" and wanted is not None and wanted != game.vector_size:
            raise runs.RunError(
                f"{name} reads lidar observations of {wanted} numbers, this game's have {game.vector_size}: "
                "play it with the lidar rays, opponents and tracker it was trained with"
            )


def play_episodes(
    game: Game,
    pursuer: Policy,
    evader: Policy,
    episodes: int,
    rng: np.random.Generator,
    on_step: Callable[[RolloutStep], None] | None = None,
) -> Episodes:
    """Play ``episodes`` episodes over the game's K games, the pursuers by one policy and the evaders
    by another; ``on_step(step)`` sees every step."""
    env_rng, pursuer_rng, evader_rng = (np.random.default_rng(s) for s in rng.bit_generator.seed_seq.spawn(3))
    rollout = Rollout(game, env_rng, episodes)
    pursuers, evaders = game.config.team_agents(PURSUER), game.config.team_agents(EVADER)
    finished = []
    actions = action_buffer(game.config, game.n_games)
    teams = ((pursuers, pursuer, pursuer_rng), (evaders, evader, evader_rng))
    while not rollout.all_finished:
        team_actions(game, rollout.obs, teams, actions)
        actions[~rollout.slots.active] = 0
        step = rollout.step(actions)
        if on_step is not None:
            on_step(step)
        if len(step.finished.games):
            finished.append(step.finished)

    def column(name: str) -> np.ndarray:
        return np.concatenate([getattr(f, name) for f in finished])

    return Episodes(
        column("steps").astype(np.int64),
        column("captured").astype(bool),
        column("returns").reshape(-1, game.config.n_agents),
        column("evaders_captured").astype(np.int64),
        game.teams,
    )


def summarize(ep: Episodes, rng: np.random.Generator, bootstrap: int = 2000) -> dict[str, Any]:
    """Capture rate (episodes in which every evader was captured), median steps (others count as
    their full length) with a 95% bootstrap interval, mean returns (of a team: its members' mean)
    and the mean number of evaders captured."""
    steps = ep.steps.astype(np.float64)
    samples = rng.choice(steps, size=(bootstrap, len(steps)), replace=True)
    medians = np.median(samples, axis=1)
    lo, hi = np.percentile(medians, [2.5, 97.5])
    return {
        "episodes": len(steps),
        "capture_rate": float(ep.captured.mean()),
        "median_steps": float(np.median(steps)),
        "median_steps_ci": [float(lo), float(hi)],
        "pursuer_return_mean": float(ep.returns[:, ep.teams == PURSUER].mean(axis=1).mean()),
        "evader_return_mean": float(ep.returns[:, ep.teams == EVADER].mean(axis=1).mean()),
        "pursuers": int((ep.teams == PURSUER).sum()),
        "evaders": int((ep.teams == EVADER).sum()),
        "evaders_captured_mean": float(ep.evaders_captured.mean()),
    }


def evaluate(
    game_config: GameConfig,
    learners: Mapping[str, Learner | np.ndarray] | None,
    eval_config: EvalConfig,
    pairings: list[tuple[str, str]] | None = None,
) -> list[dict[str, Any]]:
    """Play every pairing of team policies (or the given ones) on the same start states; return one
    result per pairing."""
    eval_config.validate()
    policies = make_policies(game_config, learners, eval_config.epsilon)
    if pairings is None:
        pairings = [
            (p, e)
            for p in PURSUER_POLICIES
            for e in EVADER_POLICIES
            if p in policies["pursuer"] and e in policies["evader"]
        ]
    k = min(eval_config.envs, eval_config.episodes)
    game = Game(game_config, k, workers=resolve_workers(eval_config.workers, k))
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


def frozen_team(
    game: GameConfig, team: int, spec: str, epsilon: float = 0.0
) -> tuple[Policy, dict[str, dict[str, np.ndarray]], dict[str, str]]:
    """The policy of a team that does not learn (``random``, ``chase``, ``flee`` or ``learned:RUN``),
    the learner states it plays by and their kinds (those of RUN, for ``learned:RUN``; none for the
    baselines)."""
    if spec.startswith("learned:"):
        source = Path(spec[len("learned:") :])
        saved = runs.read_config(source)
        source_game = runs.run_game(source, saved)
        learners, loaded = _load_learners(source, source_game, saved["config"])
        if not any(_is_team(name, team) for name in learners):
            raise runs.RunError(f"{source / runs.QTABLES}: holds no learned {TEAMS[team]} (a frozen side there)")
        learners = {k: v for k, v in learners.items() if _is_team(k, team)}
        if source_game.map.content_hash() != game.map.content_hash() or source_game.shape != game.shape:
            raise runs.RunError(
                f"{source}: its {TEAMS[team]}s were trained on map {source_game.map.name} with state shape "
                f"{source_game.shape}, this game is {game.map.name} with {game.shape}"
            )
        check_inputs(game, learners)
        states = {k: loaded["states"][k] for k in learners}
        kinds = {k: loaded["kinds"].get(k, saved["config"].learner) for k in learners}
        return learned_policy(team_learners(game, learners, team), epsilon), states, kinds
    policies = make_policies(game, None)[TEAMS[team]]
    if spec not in policies:
        raise ConfigError(f"{TEAMS[team]}_policy", f"no {spec!r} policy for the {TEAMS[team]}s")
    return policies[spec], {}, {}


def _is_team(learner_name: str, team: int) -> bool:
    return learner_name.startswith(f"{TEAMS[team]}_") or learner_name == f"{TEAMS[team]}s"


def run_learners(run_dir: Path, game: GameConfig, config: TrainConfig) -> dict[str, Learner]:
    """A run folder's final learners, rebuilt through the learner registry from their kinds and
    states (checked by each learner, and against the game it was trained in)."""
    return _load_learners(run_dir, game, config)[0]


def _load_learners(run_dir: Path, game: GameConfig, config: TrainConfig) -> tuple[dict[str, Learner], dict[str, Any]]:
    """:func:`run_learners` and the :func:`~pursuit_physics.learning.runs.load_qtables` they came from."""
    loaded = runs.load_qtables(run_dir)
    game_map = game.map
    if loaded["grid"] != (game_map.width, game_map.height) or (
        loaded["map_sha256"] and loaded["map_sha256"] != game_map.content_hash()
    ):
        raise runs.RunError(f"{run_dir / runs.QTABLES}: trained on another map than {config.game.map!r} is now")
    expected = [
        seat.name for seat in seat_layout(game, config.share_tables) if config.policy_of(TEAMS[seat.team]) == "learn"
    ]
    # a side frozen as learned:RUN keeps RUN's tables as they were: any names of that team
    frozen = [
        k for k in loaded["states"] if any(_is_team(k, t) and config.policy_of(TEAMS[t]) != "learn" for t in (0, 1))
    ]
    if sorted(set(loaded["states"]) - set(frozen)) != sorted(expected):
        raise runs.RunError(
            f"{run_dir / runs.QTABLES}: holds learners {sorted(loaded['states'])}, the run's settings need {expected}"
        )
    learners = {}
    for name, state in loaded["states"].items():
        kind = loaded["kinds"].get(name, config.learner)
        learner = make_learner(kind, game.shape, N_ACTIONS, config.lr, config.gamma, np.random.default_rng())
        try:
            learner.load_state(state)
        except (ValueError, KeyError, TypeError) as exc:
            raise runs.RunError(f"{run_dir / runs.QTABLES}: {name}: {exc}") from None
        learners[name] = learner
    return learners, loaded


EVAL_FILE = "eval.json"
"""The run's evaluation with the default settings; ``eval.csv`` beside it holds its table."""
EVALS_FOLDER = "evals"
"""Evaluations with other settings, each ``evals/<settings>.json`` (and ``.csv``), named by what differs."""


def evaluate_run(run_dir: Path, eval_config: EvalConfig) -> list[dict[str, Any]]:
    """Evaluate a run folder's tables against the baselines and write the results beside the run's
    other evaluations: ``eval.json`` and ``eval.csv`` for the default settings, ``evals/<settings>.json``
    and ``.csv`` for others (:func:`evaluation_path`). An evaluation replaces only one made with the
    same settings, never another."""
    saved = runs.read_config(run_dir)
    config: TrainConfig = saved["config"]
    game = runs.run_game(run_dir, saved)
    learners = run_learners(run_dir, game, config)
    game = teams_of(eval_config, game)
    results = evaluate(game, learners, eval_config)
    payload = {
        "run": str(run_dir),
        "seed": eval_config.seed,
        "epsilon": eval_config.epsilon,
        "settings": eval_settings(eval_config),
        "results": results,
    }
    path = evaluation_path(run_dir, eval_config)
    if path.name == EVAL_FILE:
        _keep_other_default_file(run_dir)
    path.parent.mkdir(exist_ok=True)
    runs.atomic_write(path, (json.dumps(payload, indent=2) + "\n").encode())
    runs.atomic_write(path.with_suffix(".csv"), results_csv(results).encode())
    return results


def eval_settings(eval_config: EvalConfig) -> dict[str, Any]:
    """The settings an evaluation's results depend on (all but the worker count)."""
    return {k: v for k, v in dataclasses.asdict(eval_config).items() if k != "workers"}


def settings_label(settings: dict[str, Any]) -> str:
    """What sets ``settings`` apart from the default evaluation's, as a name: ``episodes-20_epsilon-0.2``
    (``default`` for the default settings)."""
    default = eval_settings(EvalConfig())
    parts = [f"{name}-{value}" for name, value in settings.items() if default.get(name) != value]
    return safe_name("_".join(parts)) if parts else "default"


def evaluation_path(run_dir: Path, eval_config: EvalConfig) -> Path:
    """Where the evaluation with ``eval_config``'s settings is kept: ``eval.json`` for the default
    settings, else ``evals/<settings_label>.json``."""
    label = settings_label(eval_settings(eval_config))
    return run_dir / EVAL_FILE if label == "default" else run_dir / EVALS_FOLDER / f"{label}.json"


def _keep_other_default_file(run_dir: Path) -> None:
    """Before a default evaluation is written to ``eval.json``: a file there made with other settings
    (written before evaluations were kept apart) moves to its own place under ``evals/``."""
    current = run_dir / EVAL_FILE
    data = _read_evaluation(current)
    if data is None:
        return
    settings = data.get("settings")
    label = settings_label(settings) if isinstance(settings, dict) else "unrecorded-settings"
    if label == "default":
        return
    target = run_dir / EVALS_FOLDER / f"{label}.json"
    if target.exists():
        return  # the same settings were evaluated again since: that one is kept
    target.parent.mkdir(exist_ok=True)
    os.replace(current, target)
    if current.with_suffix(".csv").is_file():
        os.replace(current.with_suffix(".csv"), target.with_suffix(".csv"))


def _read_evaluation(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _holds(data: dict[str, Any], eval_config: EvalConfig) -> bool:
    """Whether an evaluation file's contents were made with ``eval_config``'s settings. Files from
    before the settings were recorded are judged by their seed, epsilon and episodes."""
    if "settings" in data:
        return data["settings"] == eval_settings(eval_config)
    rows = data.get("results") or [{}]
    return (
        data.get("seed") == eval_config.seed
        and data.get("epsilon", 0.0) == eval_config.epsilon
        and all(isinstance(r, dict) and r.get("episodes") == eval_config.episodes for r in rows)
    )


def find_evaluation(run_dir: Path, eval_config: EvalConfig) -> Path | None:
    """The file of ``run_dir``'s evaluation made with ``eval_config``'s settings, or None: its own
    place (:func:`evaluation_path`), or ``eval.json`` where a run evaluated before evaluations were
    kept apart holds it. A sweep reads its trials' evaluations through this."""
    for path in dict.fromkeys((evaluation_path(run_dir, eval_config), run_dir / EVAL_FILE)):
        data = _read_evaluation(path)
        if data is not None and _holds(data, eval_config):
            return path
    return None


def evaluations(run_dir: Path) -> list[tuple[str, dict[str, Any]]]:
    """Every evaluation kept in ``run_dir`` as ``(label, contents)``: the default one first, then
    the others by name (unreadable files are left out)."""
    found = []
    for path in [run_dir / EVAL_FILE, *sorted((run_dir / EVALS_FOLDER).glob("*.json"))]:
        data = _read_evaluation(path)
        if data is not None:
            settings = data.get("settings")
            found.append((settings_label(settings) if isinstance(settings, dict) else path.stem, data))
    return found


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
            "pursuers",
            "evaders",
            "evaders_captured_mean",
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
                r["pursuers"],
                r["evaders"],
                f"{r['evaders_captured_mean']:.3f}",
            ]
        )
    return buffer.getvalue()


RESULT_COLUMNS = ("pursuer", "evader", "episodes", "capture rate", "median steps (95% CI)", "pursuer return",
                  "evader return")  # fmt: skip
"""The columns of an evaluation's table, as ``eval`` prints it and the report shows it."""


def result_cells(result: dict[str, Any]) -> tuple[str, ...]:
    """One eval result as the cells of :data:`RESULT_COLUMNS`: the CLI's and the report's formats."""
    lo, hi = result["median_steps_ci"]
    return (
        str(result["pursuer"]),
        str(result["evader"]),
        str(result["episodes"]),
        f"{result['capture_rate']:.0%}",
        f"{result['median_steps']:.0f} ({lo:.0f}-{hi:.0f})",
        f"{result['pursuer_return_mean']:.1f}",
        f"{result['evader_return_mean']:.1f}",
    )


def results_table(results: list[dict[str, Any]]) -> str:
    """A plain-text (Markdown) table of eval results."""
    lines = ["| " + " | ".join(RESULT_COLUMNS) + " |", "|---|---|---:|---:|---:|---:|---:|"]
    lines += ["| " + " | ".join(result_cells(r)) + " |" for r in results]
    return "\n".join(lines)
