"""Benchmark: map loading time and peak memory against map size, and what a large map costs downstream.

Each load runs in a fresh Python process, so its peak memory (``ru_maxrss``, less
the process's size after the imports) is the load's own:

    python -m benchmarks.bench_maps [--sizes 20,50,100,200,500] [--large 100] [--json]

Maps: a random ASCII map (30% wall cells: the worst case for wall segments), and
a YAML map of the same size with one polyline of 4 x side points wandering
across it (diagonal walls). With ``--large N`` it also builds an N x N floor plan (rooms and
doors) and measures the world, one batched step and a short training run on it and, for
comparison, on the paper's 20 x 20 map, in the same process.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.measures import provenance
from pursuit_physics.analysis.bench_tables import map_downstream_table, map_loads_table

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


def measure_downstream(map_name: str | Path, folder: Path) -> dict:
    """World build, one batched step and a short training run on a map, K = 64 games."""
    import time

    from pursuit_physics.env.core import Game
    from pursuit_physics.learning import TrainConfig, train
    from pursuit_physics.maps import load_map

    game_map = load_map(map_name)
    start = time.perf_counter()
    game = Game(game_map, n_games=64)
    build = time.perf_counter() - start
    rng = np.random.default_rng(0)
    game.reset(rng)
    start = time.perf_counter()
    for _ in range(50):
        game.step(rng.integers(6, size=(64, 2)))
    step_us = (time.perf_counter() - start) / 50 / 64 * 1e6
    # one round, so the world is built once (its build time is the figure above)
    config = TrainConfig.make(map=str(map_name), episodes=256, envs=64, max_steps=300, checkpoint_every=256, lr=0.1)
    result = train(config, folder / f"run-{game_map.name}", progress=False)
    w, h = game_map.width, game_map.height
    return {
        "map": game_map.name,
        "size": [w, h],
        "segments": len(game_map.walls),
        "world_build_s_k64": build,
        "step_us_per_game_k64": step_us,
        "train_env_steps_per_s": result.env_steps / result.seconds,
        "table_mb_each": w * h * 4 * 2 * 6 * 8 / 1e6,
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
        large = []
        if args.large:
            plan = folder / f"plan{args.large}.txt"
            plan.write_text(floor_plan(args.large))
            measure_downstream("small", folder)  # compiles the kernels (or loads them) before any clock
            large = [measure_downstream("paper", folder), measure_downstream(plan, folder)]
    figures = {"loads": rows, "large": large}
    if args.json:
        print(json.dumps({**figures, "measured": provenance()}, indent=2))
        return
    print(map_loads_table(figures))
    if large:
        print()
        print(map_downstream_table(figures))


if __name__ == "__main__":
    main()
