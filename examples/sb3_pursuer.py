"""Your own Stable-Baselines3 code on the Gymnasium env: a PPO pursuer on the lidar with continuous
actions, trained and evaluated in a dozen lines.

    pip install ".[deep]"
    python examples/sb3_pursuer.py [--steps 60000] [--map small]

``train --learner ppo`` does the same through the command line, into a run folder that ``eval``,
``render``, ``exploit`` and ``sweep`` read (see the deep learners' page); this is the way in for
code of one's own: another algorithm, another policy network, callbacks, a logger.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

import pursuit_physics  # noqa: F401 - registers pursuit_physics/Pursuer-v0


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=60_000)
    parser.add_argument("--map", default="small")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=20)
    args = parser.parse_args(argv)
    settings = {"map": args.map, "observation": "lidar", "continuous_actions": True}
    # the opponent is a random evader by default (SingleAgentEnv's opponent=...)
    env = make_vec_env("pursuit_physics/Pursuer-v0", n_envs=4, seed=args.seed, env_kwargs=settings)
    model = PPO("MlpPolicy", env, batch_size=256, seed=args.seed, device="cpu", verbose=0)
    model.learn(args.steps)
    test = Monitor(gym.make("pursuit_physics/Pursuer-v0", **settings))
    test.reset(seed=args.seed)  # seeds the evaluation's start states and evader
    rewards, lengths = evaluate_policy(model, test, n_eval_episodes=args.eval_episodes, return_episode_rewards=True)
    result = {"mean_return": float(np.mean(rewards)), "median_steps": float(np.median(lengths))}
    print(f"after {args.steps} env-steps: mean return {result['mean_return']:.1f}, "
          f"median episode length {result['median_steps']:.0f} steps over {args.eval_episodes} episodes")  # fmt: skip
    return result


if __name__ == "__main__":
    main()
