"""A tracker the package does not have, in one file: the histogram filter read out in 8 bearing
sectors instead of 4.

    python examples/custom_tracker.py [--episodes 300]

Importing this file registers the tracker as ``histogram8``; from then on every env, ``train``,
``eval``, ``render``, ``exploit`` and ``sweep`` takes ``tracker="histogram8"``. From the command
line, name the file as a plugin:

    pursuit-physics --plugin examples/custom_tracker.py train --map small --tracker histogram8 --episodes 300

The environments page compares it with the 4-sector ``histogram`` over five seeds. Run as a
script, it checks the env with PettingZoo's own API test, shows one step's belief and readings,
trains a pursuer with the tracker against a random evader on the small map and prints the
evaluation of the saved run.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from pettingzoo.test import parallel_api_test

import pursuit_physics as pp
from pursuit_physics.learning import EvalConfig, TrainConfig, evaluate_run, results_table, train
from pursuit_physics.sensors import HistogramTracker


class Histogram8(HistogramTracker):
    """The histogram filter, its estimate's bearing read in 8 sectors of 45 degrees."""

    sectors = 8
    n_values = 2 * 8


pp.register_tracker("histogram8", Histogram8, replace=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--out", type=Path, help="run folder (default: a temporary one)")
    args = parser.parse_args()

    env = pp.PursuitEvasionEnv(map="small", tracker="histogram8")
    parallel_api_test(env, num_cycles=200)
    print("parallel_api_test passed with tracker='histogram8'")
    obs, infos = env.reset(seed=0)
    belief = infos["pursuer_0"]["belief"]
    print(f"pursuer_0 observes {obs['pursuer_0']}, its belief of evader_0: {belief.shape}, sums to {belief.sum():.3f}")

    with tempfile.TemporaryDirectory() as tmp:
        run = args.out or Path(tmp) / "histogram8"
        config = TrainConfig.make(
            map="small", tracker="histogram8", evader_policy="random", episodes=args.episodes, lr=0.1
        )
        config.envs = 16
        train(config, run, progress=False)
        print(f"trained {args.episodes} episodes with the tracker into {run}")
        print(results_table(evaluate_run(run, EvalConfig(episodes=100, seed=0))))


if __name__ == "__main__":
    main()
