"""Benchmark: how much of the trainer's time goes to the native physics steps themselves.

Times every native step call inside one training round (one process), so the share is of the
work the trainer really does: the games as they are trained, with their wall contacts and the
round's idle tail (games that finished their last episode of the round wait, in spaces that
still step, for the longest one), which a bare loop of driving robots does not have. With
``--run`` the round continues a run's checkpoint from episode ``--at``: the late phase of a
long run, where episodes are shorter and exploration rare.

    python -m benchmarks.native_share [--envs 64] [--episodes 1000] [--run RUN_DIR --at 70000]

The round is played by the trainer's Python loop (the compiled round steps the spaces inside its
own call, where they cannot be timed apart): 1 minus the native share is the Python and numpy
work that the compiled round takes into its call.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from benchmarks.measures import trainer_native_share
from pursuit_physics.learning import TrainConfig, runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="paper")
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--run", type=Path, help="continue this run's checkpoint (its tables)")
    parser.add_argument("--at", type=int, default=0, help="the episode the round starts at (with --run)")
    args = parser.parse_args()
    config = TrainConfig.make(map=args.map, envs=args.envs, workers=1)
    game_map = None
    if args.run is not None:
        saved = runs.read_config(args.run)
        config = dataclasses.replace(saved["config"], envs=args.envs, workers=1)
        game_map = runs.run_map(args.run, saved)
    speed, share = trainer_native_share(config, args.episodes, args.run, args.at, game_map)
    print(
        f"K={args.envs}, {args.episodes} episodes from episode {args.at}: {speed:,.0f} env-steps/s, "
        f"native steps {share:.0%} of the time ({1 / share:.2f} x), Python and numpy {1 - share:.0%}"
    )


if __name__ == "__main__":
    main()
