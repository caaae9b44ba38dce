"""What a tracker costs per step: its predict and measure alone, and the trainer with it.

For each tracker, at K = 1 and 64 games on the map: microseconds per game-step of the tracker's
own work (its ``predict`` and ``measure`` on the step's view, as the game calls them), and the
batched trainer's env-steps/s at K = 64 with the tracker over the same trainer without one, all
measured in this one command.

    python -m benchmarks.bench_tracking [--map paper] [--seconds 3] [--rounds 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from benchmarks.bench import trainer
from pursuit_physics.env.core import Game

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="paper")
    parser.add_argument("--seconds", type=float, default=3.0, help="measuring time per figure")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the trainer figures (medians)")
    parser.add_argument("--json", action="store_true", help="print machine-readable figures")
    args = parser.parse_args()
    figures = tracking_figures(args.map, args.seconds, args.rounds)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"map {args.map}, {args.seconds:g} s per figure, all in one command\n")
    print("| what | figure | ratio |\n|---|---:|---:|")
    print_rows(figures)


if __name__ == "__main__":
    main()
