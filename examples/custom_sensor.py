"""A sensor the package does not have, in one file: a bumper that reads 1 while a wall is within
half a cell of the robot's front, 0 otherwise.

    python examples/custom_sensor.py [--episodes 300] [--out DIR]

Importing this file registers the sensor as ``bumper``; from then on every env, ``train``,
``eval`` and ``render`` takes ``sensor="bumper"``, and a run folder trained with it records it.
From the command line, name the file as a plugin:

    pursuit-physics --plugin examples/custom_sensor.py train --map small --sensor bumper --episodes 300
    pursuit-physics --plugin examples/custom_sensor.py eval runs/...

Run as a script, it checks the env with PettingZoo's own API test, trains a pursuer with the
bumper against a random evader on the small map and prints the evaluation of the saved run.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np
from pettingzoo.test import parallel_api_test

import pursuit_physics as pp
from pursuit_physics.learning import EvalConfig, TrainConfig, evaluate_run, results_table, train

REACH = 0.5
"""How far beyond its front the bumper feels a wall, in cells."""


class Bumper(pp.Sensor):
    """1 while a wall's surface is within ``REACH`` of the robot's front along its heading, else 0."""

    n_values = 2

    def measure(self, view: pp.SensorView) -> np.ndarray:
        poses = view.poses
        reach = view.robot_radius + REACH
        distance = pp.cast_rays(view.map.walls, poses[..., :2], poses[..., 2], max_range=reach)
        return (distance < reach).astype(np.int64)

    def render(self, frame, to_pixels, poses) -> None:
        # a short whisker ahead of each robot, the length the bumper feels
        for x, y, theta in poses:
            ahead = np.array([np.cos(theta), np.sin(theta)])
            start = to_pixels(np.array([x, y]) + 0.3 * ahead)
            end = to_pixels(np.array([x, y]) + (0.3 + REACH) * ahead)
            cv2.line(frame, tuple(int(v) for v in start), tuple(int(v) for v in end), (40, 40, 40), 2, cv2.LINE_AA)


pp.register_sensor("bumper", Bumper, replace=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--out", type=Path, help="run folder (default: a temporary one)")
    args = parser.parse_args()

    parallel_api_test(pp.PursuitEvasionEnv(map="small", sensor="bumper"), num_cycles=200)
    print("parallel_api_test passed with sensor='bumper'")

    with tempfile.TemporaryDirectory() as tmp:
        run = args.out or Path(tmp) / "bumper"
        config = TrainConfig.make(map="small", sensor="bumper", evader_policy="random", episodes=args.episodes, lr=0.1)
        config.envs = 16
        train(config, run, progress=False)
        print(f"trained {args.episodes} episodes with the bumper into {run}")
        print(results_table(evaluate_run(run, EvalConfig(episodes=100, seed=0))))


if __name__ == "__main__":
    main()
