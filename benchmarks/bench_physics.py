"""Benchmark: what each physics setting costs, and how much margin it leaves on every tested invariant.

For each setting (solver iterations x substeps), in one process:

* cost: microseconds per game-action of ``World.step`` at K = 256 on the paper map, random
  actions, and its ratio to the first setting measured in the same run;
* forward: the largest error of one ``forward`` in free space (limit 0.02 cells), from rest
  and while moving, over 8 headings;
* turn: the largest error of a quarter turn (limit 1 degree);
* arc: the largest distance of a move-and-turn's end from the ideal arc's end (limit 0.02);
* wall: the smallest distance from a robot's centre to a wall's centre line, minus the robot
  radius (limit -0.05), over a soak of random and wall-seeking actions on every bundled map;
  ``passed`` counts robots whose centre entered a solid cell (must be 0);
* robots: the closest approach of two robots' centres, minus their diameter (limit -0.2).

    python -m benchmarks.bench_physics [--soak-steps 300] [--settings 20x10,10x10,5x10,5x8] [--json]

``--soak-steps`` is per map and policy at K = 64; the physics page's table used the default.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from pursuit_physics.constants import ROBOT_RADIUS, Action
from pursuit_physics.env.core import Game
from pursuit_physics.maps import bundled_maps, load_map, wall_distance
from pursuit_physics.world import Drive, World, wrap_angle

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--settings", default="20x10,10x10,5x10,3x10,5x8,5x5", help="ITERATIONSxSUBSTEPS, comma-separated"
    )
    parser.add_argument("--soak-steps", type=int, default=300, help="steps per map and policy, K = 64")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = []
    for iterations, substeps in parse_settings(args.settings):
        row = {"iterations": iterations, "substeps": substeps, "us_per_game_action": cost_us(iterations, substeps)}
        row.update(motion_errors(iterations, substeps))
        row.update(soak_margins(iterations, substeps, args.soak_steps))
        rows.append(row)
    base = rows[0]["us_per_game_action"]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(
        "| iterations x substeps | cost per game-action | ratio | forward err (<= 0.02) | turn err (<= 1 deg) "
        "| arc err (<= 0.02) | wall margin (>= -0.05) | passed walls | robots (>= -0.2) |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['iterations']} x {r['substeps']} | {r['us_per_game_action']:.1f} us | "
            f"{r['us_per_game_action'] / base:.2f} | {r['forward']:.4f} | {r['turn_deg']:.3f} | {r['arc']:.4f} | "
            f"{r['wall']:+.3f} | {r['passed']} | {r['robots']:+.3f} |"
        )
    print(f"\nsoak: {rows[0]['soak_game_steps']:,} game-steps per setting over {len(bundled_maps())} maps")


if __name__ == "__main__":
    main()
