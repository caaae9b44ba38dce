"""Benchmark: map loading time and peak memory against map size, and what a large map costs downstream.

Each load runs in a fresh Python process, so its peak memory (``ru_maxrss``, less
the process's size after the imports) is the load's own:

    python scripts/bench_maps.py [--sizes 20,50,100,200,500] [--large 100] [--json]

Maps: a random ASCII map (30% wall cells: the worst case for wall segments), and
a YAML map of the same size with one polyline of 4 x side points wandering
across it (diagonal walls). With ``--large N`` it also builds an N x N floor plan (rooms and
doors) and measures the world, one environment step and a short training run on it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

_MEASURE = """
import json, resource, sys, time, warnings
from pursuit_physics.maps import load_map
warnings.simplefilter("ignore")
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
start = time.perf_counter()
m = load_map(sys.argv[1])
seconds = time.perf_counter() - start
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
print(json.dumps({"seconds": seconds, "peak_mb": peak / 1024, "segments": len(m.walls), "free": m.free_cells}))
"""


def random_ascii(n: int, rng: np.random.Generator) -> str:
    grid = rng.choice(np.array(list("#.")), size=(n, n), p=[0.3, 0.7])
    return "\n".join("".join(row) for row in grid) + "\n"


def polyline_yaml(n: int, rng: np.random.Generator) -> str:
    """One polyline of 4 n points wandering across the map in steps of up to 3 cells each way."""
    steps = rng.uniform(-3, 3, size=(4 * n, 2))
    pts = np.clip(n / 2 + np.cumsum(steps, axis=0), 0, n).round(3).tolist()
    return f"size: [{n}, {n}]\nwalls: [{pts}]\n"


def floor_plan(n: int) -> str:
    """Rooms of 10 x 10 cells with a two-cell door in each inner wall."""
    grid = np.full((n, n), ".")
    for k in range(10, n, 10):
        grid[k, :] = "#"
        grid[:, k] = "#"
    for a in range(10, n, 10):
        for b in range(5, n, 10):
            grid[a, b : b + 2] = "."
            grid[b : b + 2, a] = "."
    return "\n".join("".join(row) for row in grid) + "\n"


def measure_load(path: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", _MEASURE, str(path)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def measure_large(n: int, folder: Path) -> dict:
    import time

    from pursuit_physics.env.core import Game
    from pursuit_physics.learning import TrainConfig, train
    from pursuit_physics.maps import load_map

    path = folder / f"plan{n}.txt"
    path.write_text(floor_plan(n))
    game_map = load_map(path)
    start = time.perf_counter()
    game = Game.from_settings(game_map, n_games=64)
    build = time.perf_counter() - start
    rng = np.random.default_rng(0)
    game.reset(rng)
    actions = np.ones((64, 2), dtype=np.int64)
    start = time.perf_counter()
    for _ in range(50):
        game.step(actions)
    step_us = (time.perf_counter() - start) / 50 / 64 * 1e6
    # one round, so the world is built once (its build time is the figure above)
    config = TrainConfig(map=str(path), episodes=256, envs=64, max_steps=300, checkpoint_every=256, lr=0.1)
    result = train(config, folder / "run", progress=False)
    table_mb = n * n * 4 * 2 * 6 * 8 / 1e6
    return {
        "size": n,
        "segments": len(game_map.walls),
        "world_build_s_k64": build,
        "step_us_per_game_k64": step_us,
        "train_env_steps_per_s": result.env_steps / result.seconds,
        "table_mb_each": table_mb,
        "table_shape": [n, n, 4, 2, 6],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="20,50,100,200,500", help="cells per side, comma-separated")
    parser.add_argument(
        "--large", type=int, default=100, help="side of the floor plan for the downstream costs (0: skip)"
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in (int(s) for s in args.sizes.split(",")):
            for kind, text in (("ascii", random_ascii(n, rng)), ("yaml polyline", polyline_yaml(n, rng))):
                path = folder / f"m{n}.{'txt' if kind == 'ascii' else 'yaml'}"
                path.write_text(text)
                rows.append({"size": n, "kind": kind, **measure_load(path)})
        large = measure_large(args.large, folder) if args.large else None
    if args.json:
        print(json.dumps({"loads": rows, "large": large}, indent=2))
        return
    print("| map | cells | wall segments | load time | peak memory |")
    print("|---|---:|---:|---:|---:|")
    for r in rows:
        n = r["size"]
        print(
            f"| {r['kind']} | {n} x {n} | {r['segments']:,} | {r['seconds'] * 1000:,.0f} ms | {r['peak_mb']:.0f} MB |"
        )
    if large:
        n = large["size"]
        print(f"\n{n} x {n} floor plan ({large['segments']} segments), K=64 games:")
        print(f"  world build {large['world_build_s_k64']:.2f} s, step {large['step_us_per_game_k64']:.1f} us/game")
        speed, size = large["train_env_steps_per_s"], large["table_mb_each"]
        print(f"  training {speed:,.0f} env-steps/s (world build included), {size:.1f} MB per Q-table")


if __name__ == "__main__":
    main()
