"""Benchmark: what each physics setting costs, and how much margin it leaves on every tested invariant.

For each setting (solver iterations x substeps), in one process:

* cost: microseconds per game-action of ``World.step`` at K = 256 on the paper map, random
  actions (the median of ``--rounds`` interleaved rounds), and its ratio to the first setting's;
* forward: the largest error of one ``forward`` in free space (limit 0.02 cells), from rest
  and while moving, over 8 headings;
* turn: the largest error of a quarter turn (limit 1 degree);
* arc: the largest distance of a move-and-turn's end from the ideal arc's end (limit 0.02);
* wall: the smallest distance from a robot's centre to a wall's centre line, minus the robot
  radius (limit -0.05), over a soak of random and wall-seeking actions on every bundled map;
  ``passed`` counts robots whose centre entered a solid cell (must be 0);
* robots: the closest approach of two robots' centres, minus their diameter (limit -0.2).

    python -m benchmarks.bench_physics [--soak-steps 300] [--settings 20x10,10x10,5x10,5x8] [--rounds 3] [--json]

``--soak-steps`` is per map and policy at K = 64; the physics page's table used the default.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from benchmarks.measures import motion_errors, provenance, soak_margins
from pursuit_physics.analysis.bench_tables import physics_table
from pursuit_physics.constants import ROBOT_RADIUS
from pursuit_physics.env.core import Game
from pursuit_physics.maps import bundled_maps, load_map
from pursuit_physics.world import World

R = ROBOT_RADIUS


def parse_settings(text: str) -> list[tuple[int, int]]:
    return [tuple(int(v) for v in item.split("x")) for item in text.split(",")]  # type: ignore[misc]


def cost_us(iterations: int, substeps: int, k: int = 256, steps: int = 40) -> float:
    game_map = load_map("paper")
    world = World(game_map, k, substeps=substeps, iterations=iterations)
    rng = np.random.default_rng(0)
    world.set_poses(Game(game_map).spawn_poses(rng, k))
    for _ in range(5):
        world.step(rng.integers(6, size=(k, 2)))
    actions = [rng.integers(6, size=(k, 2)) for _ in range(steps)]
    start = time.perf_counter()
    for a in actions:
        world.step(a)
    return (time.perf_counter() - start) / steps / k * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--settings", default="20x10,10x10,5x10,3x10,5x8,5x5", help="ITERATIONSxSUBSTEPS, comma-separated"
    )
    parser.add_argument("--soak-steps", type=int, default=300, help="steps per map and policy, K = 64")
    parser.add_argument("--rounds", type=int, default=3, help="cost: the median of this many interleaved rounds")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    settings = parse_settings(args.settings)
    costs: dict[tuple[int, int], list[float]] = {setting: [] for setting in settings}
    for _ in range(args.rounds):  # rounds interleave the settings, so a busy spell spreads over them
        for setting in settings:
            costs[setting].append(cost_us(*setting))
    rows = []
    for iterations, substeps in settings:
        cost = statistics.median(costs[iterations, substeps])
        row = {"iterations": iterations, "substeps": substeps, "us_per_game_action": cost}
        row.update(motion_errors(iterations, substeps))
        row.update(soak_margins(iterations, substeps, args.soak_steps))
        rows.append(row)
    if args.json:
        print(json.dumps({"rounds": args.rounds, "settings": rows, "measured": provenance()}, indent=2))
        return
    print(physics_table(rows))
    print(f"\nsoak: {rows[0]['soak_game_steps']:,} game-steps per setting over {len(bundled_maps())} maps")


if __name__ == "__main__":
    main()
