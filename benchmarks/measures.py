"""The measurements that more than one benchmark takes, in one place: each script imports these,
never another script's module (``lint-imports`` checks it)."""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from pursuit_physics import PursuitEvasionEnv
from pursuit_physics.constants import ROBOT_RADIUS, Action
from pursuit_physics.env.core import Game
from pursuit_physics.learning import TrainConfig, Trainer, runs
from pursuit_physics.maps import Map, bundled_maps, load_map, wall_distance
from pursuit_physics.world import Drive, World, testing, wrap_angle

R = ROBOT_RADIUS


def provenance() -> dict[str, object]:
    """When, from which commit and on what a measurement ran, and the command that ran it: what a
    benchmark's figures are published with (the docs' tables name them)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    try:
        root = Path(__file__).resolve().parent.parent
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        commit += " (with uncommitted changes)" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).date().isoformat(),
        "commit": commit,
        "cpu": cpu,
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "command": " ".join(["python", "-m", f"benchmarks.{Path(sys.argv[0]).stem}", *sys.argv[1:]]),
    }


def pettingzoo_env(map_name: str, seconds: float, **settings: object) -> float:
    """Microseconds per step of one env through the PettingZoo parallel API (random actions; game
    ``settings`` as the env takes them)."""
    env = PursuitEvasionEnv(map=map_name, **settings)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):  # compiled (or loaded from the cache) before the clock starts
        if not env.agents:
            env.reset()
        env.step({a: int(rng.integers(6)) for a in env.agents})
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        if not env.agents:
            env.reset()
        env.step({a: int(rng.integers(6)) for a in env.agents})
        steps += 1
    return (time.perf_counter() - start) / steps * 1e6


def trainer(map_name: str, k: int, seconds: float, workers: int | str = 1, tracker: str = "none") -> float:
    """Env-steps per second of the batched trainer (both agents learning) with K games.

    Each round plays 4 K episodes (at least 64), so the round's tail, where finished games
    wait for the longest episode, weighs as in a real run of 1000-episode rounds at K = 64-256.
    Early training (epsilon near 1) is the costly phase: robots bump into walls the most.
    """
    config = TrainConfig.make(
        map=map_name, episodes=10**9, envs=k, checkpoint_every=10**9, workers=workers, tracker=tracker
    )
    with Trainer(config) as t:
        t.run_round(k)  # starts the workers, if any: not part of the steady state
        steps = t.env_steps
        start = time.perf_counter()
        while True:
            t.run_round(max(4 * k, 64))
            if time.perf_counter() - start >= seconds:
                break
        return (t.env_steps - steps) / (time.perf_counter() - start)


TRACKERS = ("histogram", "kalman", "oracle")


def tracker_us_per_game_step(map_name: str, tracker: str, k: int, seconds: float) -> float:
    """Microseconds per game-step of the tracker's predict and measure, on views of random play."""
    game = Game(map_name, k, tracker=tracker)
    rng = np.random.default_rng(0)
    game.reset(rng)
    views = []
    for _ in range(64):  # a spread of real views, replayed
        result = game.step(rng.integers(6, size=(k, game.config.n_agents)))
        views.append(game.view)
        done = np.flatnonzero(result.captured | result.truncated)
        if len(done):
            game.reset(rng, done)
    own = game.tracker
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for view in views:
            own.predict()
            own.measure(view)
        steps += len(views)
    return (time.perf_counter() - start) / (steps * k) * 1e6


def trainer_with(map_name: str, tracker: str, k: int, seconds: float) -> float:
    """Env-steps/s of the batched trainer (both sides learning) with ``tracker``."""
    return trainer(map_name, k, seconds, 1, tracker=tracker)


def tracking_figures(map_name: str, seconds: float, rounds: int = 1) -> dict:
    """The figures, each the median of ``rounds`` rounds in which every setting is measured once in
    turn (interleaved, so a machine whose speed swings weighs on all alike)."""
    names = ("none", *TRACKERS)
    speeds: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(rounds):
        for name in names:
            speeds[name].append(trainer_with(map_name, name, 64, seconds))
    median = {n: statistics.median(v) for n, v in speeds.items()}
    plain = median["none"]
    rows = []
    for name in TRACKERS:
        rows.append(
            {
                "tracker": name,
                "us_per_game_step_k1": round(tracker_us_per_game_step(map_name, name, 1, seconds), 2),
                "us_per_game_step_k64": round(tracker_us_per_game_step(map_name, name, 64, seconds), 2),
                "trainer_k64_steps_per_s": round(median[name]),
                "trainer_k64_over_no_tracker": round(median[name] / plain, 2),
            }
        )
    return {"map": map_name, "rounds": rounds, "trainer_k64_no_tracker_steps_per_s": round(plain), "trackers": rows}


def print_rows(figures: dict) -> None:
    plain = figures["trainer_k64_no_tracker_steps_per_s"]
    print(f"| (f) trainer, K=64, no tracker | {plain:,} steps/s | 1.00 |")
    for r in figures["trackers"]:
        print(
            f"| (f) {r['tracker']} tracker: predict + measure | {r['us_per_game_step_k1']:.1f} us/game-step at K=1, "
            f"{r['us_per_game_step_k64']:.2f} at K=64 | |"
        )
        print(
            f"| (f) trainer, K=64, {r['tracker']} tracker | {r['trainer_k64_steps_per_s']:,} steps/s | "
            f"{r['trainer_k64_over_no_tracker']:.2f} x no tracker |"
        )


@contextlib.contextmanager
def _python_steps() -> Iterator[None]:
    """Games step through the world's Python step (whose spaces a native timer times), not in one
    compiled call, while the block runs."""
    compiled = Game.compiled_step
    Game.compiled_step = False
    try:
        yield
    finally:
        Game.compiled_step = compiled


def trainer_native_share(
    config: TrainConfig, episodes: int, run: Path | None = None, at: int = 0, game_map: Map | None = None
) -> tuple[float, float]:
    """Env-steps per second of one round of ``episodes`` episodes of the trainer's Python loop and
    the share of its wall time spent inside the native steps (from ``run``'s checkpoint at episode
    ``at`` when given). The compiled round steps the spaces inside its own call, where they cannot
    be timed apart, so this measures the loop it replaces: what is left outside the physics."""
    config = dataclasses.replace(config, episodes=max(10**9, at + episodes), checkpoint_every=10**9)
    with Trainer(config, game_map) as trainer, _python_steps():
        trainer.compiled_round = False
        if run is not None:
            trainer.restore(runs.read_checkpoint(run))
            trainer.episodes_done = at  # the exploration rate of that phase
        with testing.native_timer() as spent:
            start = time.perf_counter()
            trainer.run_round(episodes)
            total = time.perf_counter() - start
        return trainer.env_steps / total, spent[0] / total


def motion_errors(iterations: int, substeps: int) -> dict[str, float]:
    game_map = load_map("open")
    forward = turn = arc = 0.0
    for heading in np.linspace(-math.pi, math.pi, 8, endpoint=False):
        world = World(game_map, 1, substeps=substeps, iterations=iterations)
        world.set_poses(np.array([[[8.5, 8.5, heading], [15.5, 15.5, 0.0]]]))
        for _ in range(3):  # from rest, then while moving
            before = world.poses[0, 0].copy()
            after = world.step(np.array([[Action.FORWARD, Action.STOP]]))[0, 0]
            forward = max(forward, abs(float(np.hypot(*(after[:2] - before[:2]))) - 1.0))
        for action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            before = world.poses[0, 0].copy()
            after = world.step(np.array([[action, Action.STOP]]))[0, 0]
            turned = math.degrees(float(wrap_angle(after[2] - before[2])))
            turn = max(turn, abs(abs(turned) - 90.0))
        for action, side in ((Action.MOVE_TURN_LEFT, 1), (Action.MOVE_TURN_RIGHT, -1)):
            before = world.poses[0, 0].copy()
            after = world.step(np.array([[action, Action.STOP]]))[0, 0]
            lin, ang = Drive().body_velocities()[action]
            radius = lin / abs(ang)
            theta = before[2]
            centre = before[:2] + side * radius * np.array([-math.sin(theta), math.cos(theta)])
            end_angle = theta - side * math.pi / 2 + side * abs(ang)
            ideal = centre + radius * np.array([math.cos(end_angle), math.sin(end_angle)])
            arc = max(arc, float(np.linalg.norm(after[:2] - ideal)))
    return {"forward": forward, "turn_deg": turn, "arc": arc}


def soak_margins(iterations: int, substeps: int, steps: int, k: int = 64) -> dict[str, float]:
    wall, robots, passed, game_steps = math.inf, math.inf, 0, 0
    for map_name in bundled_maps():
        game_map = load_map(map_name)
        for policy in ("random", "wall_seeker"):
            world = World(game_map, k, substeps=substeps, iterations=iterations)
            rng = np.random.default_rng(7)
            world.set_poses(Game(game_map).spawn_poses(rng, k))
            for _ in range(steps):
                if policy == "random":
                    actions = rng.integers(6, size=(k, 2))
                else:  # mostly forward: robots keep driving into walls
                    actions = rng.choice(6, size=(k, 2), p=[0.02, 0.7, 0.06, 0.06, 0.08, 0.08])
                xy = world.step(actions)[..., :2]
                wall = min(wall, float(wall_distance(xy, game_map.walls).min()) - R)
                robots = min(robots, float(np.linalg.norm(xy[:, 0] - xy[:, 1], axis=1).min()) - 2 * R)
                cells = np.floor(xy).astype(int).clip(0, [game_map.width - 1, game_map.height - 1])
                passed += int(game_map.solid[cells[..., 0], cells[..., 1]].sum())
                game_steps += k
    return {"wall": wall, "robots": robots, "passed": passed, "soak_game_steps": game_steps}
