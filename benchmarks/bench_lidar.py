"""What the lidar observation costs: an env step with ``observation="lidar"`` over the same step
with the paper's grid observation, at K = 1 (the PettingZoo env) and K = 64 (the vector env),
measured in this one command, the two interleaved over several rounds (medians).

    python -m benchmarks.bench_lidar [--map paper] [--rounds 7] [--seconds 1] [--rays 16] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from benchmarks.measures import pettingzoo_env, provenance
from pursuit_physics.analysis.bench_tables import lidar_table
from pursuit_physics.env.vector import PursuitEvasionVectorEnv


def pettingzoo_step_us(map_name: str, observation: str, rays: int, seconds: float) -> float:
    """Microseconds per PettingZoo step (random actions; resets included)."""
    return pettingzoo_env(map_name, seconds, observation=observation, lidar_rays=rays)


def vector_step_us(map_name: str, observation: str, rays: int, k: int, seconds: float) -> float:
    """Microseconds per vector-env step of ``k`` games (random actions, autoreset)."""
    env = PursuitEvasionVectorEnv(num_envs=k, map=map_name, observation=observation, lidar_rays=rays)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(rng.integers(6, size=k))
        steps += 1
    env.close()
    return (time.perf_counter() - start) / steps * 1e6


def lidar_figures(map_name: str, rounds: int, seconds: float, rays: int) -> dict:
    pettingzoo_step_us(map_name, "lidar", rays, 0.2)  # compiled before timing
    vector_step_us(map_name, "lidar", rays, 64, 0.2)
    samples: dict[str, list[float]] = {k: [] for k in ("grid_k1", "lidar_k1", "grid_k64", "lidar_k64")}
    for _ in range(rounds):
        samples["grid_k1"].append(pettingzoo_step_us(map_name, "grid", rays, seconds))
        samples["lidar_k1"].append(pettingzoo_step_us(map_name, "lidar", rays, seconds))
        samples["grid_k64"].append(vector_step_us(map_name, "grid", rays, 64, seconds))
        samples["lidar_k64"].append(vector_step_us(map_name, "lidar", rays, 64, seconds))
    median = {k: statistics.median(v) for k, v in samples.items()}
    return {
        "map": map_name,
        "rays": rays,
        "rounds": rounds,
        "us_per_step": {k: round(v, 1) for k, v in median.items()},
        "lidar_over_grid_k1": round(median["lidar_k1"] / median["grid_k1"], 2),
        "lidar_over_grid_k64": round(median["lidar_k64"] / median["grid_k64"], 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="paper")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--seconds", type=float, default=1.0, help="measuring time per sample")
    parser.add_argument("--rays", type=int, default=16)
    parser.add_argument("--json", action="store_true", help="print machine-readable figures")
    args = parser.parse_args()
    figures = lidar_figures(args.map, args.rounds, args.seconds, args.rays)
    if args.json:
        print(json.dumps({**figures, "measured": provenance()}, indent=2))
        return
    print(f"map {args.map}, {args.rays} rays, medians of {args.rounds} interleaved rounds\n")
    print(lidar_table(figures))


if __name__ == "__main__":
    main()
