"""A learning rule the package does not have, in one file: double Q-learning (van Hasselt, 2010).

    python examples/custom_learner.py [--episodes 3000] [--out DIR]

Two tables, A and B. Actions are epsilon-greedy on A + B. Each transition updates one of them,
chosen by a coin flip: A towards ``r + gamma * B(s', argmax_a A(s', a))``, or the mirror for B,
which removes Q-learning's overestimation from the max. Importing this file registers the rule
as ``double_q``; from then on ``train --learner double_q`` trains it and ``eval``, ``render``,
``exploit`` and ``sweep`` rebuild it from a run folder, which keeps both tables:

    pursuit-physics --plugin examples/custom_learner.py train --map small --learner double_q --episodes 3000
    pursuit-physics --plugin examples/custom_learner.py eval runs/...
    pursuit-physics --plugin examples/custom_learner.py replay runs/...   # shows A + B per action

Run as a script, it trains a pursuer against a random evader on the small map, saves the run,
and evaluates the saved run in a fresh process, as a user would.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import pursuit_physics as pp
from pursuit_physics.learning import TrainConfig, greedy_actions, state_strides, train


class DoubleQLearner:
    """Double Q-learning over a discrete state ``(x, y, heading, z)``: implements ``pp.Learner``."""

    on_policy = False

    def __init__(self, state_shape, n_actions=6, lr=0.01, gamma=0.9, rng=None) -> None:
        self.rng = rng if rng is not None else np.random.default_rng()
        self.lr, self.gamma, self.n_actions = lr, gamma, n_actions
        self.a = np.zeros((*state_shape, n_actions))
        self.b = np.zeros((*state_shape, n_actions))
        self._strides = state_strides(state_shape)

    def _rows(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs, dtype=np.int64) @ self._strides

    def greedy(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        rows = self._rows(obs)
        q = self.a.reshape(-1, self.n_actions)[rows] + self.b.reshape(-1, self.n_actions)[rows]
        return greedy_actions(q, self.rng if rng is None else rng)

    values_label = "A + B"  # what replay names the values it shows

    def action_values(self, obs: np.ndarray) -> np.ndarray:
        """Optional (``replay``): the values the greedy choice maximizes, one row per observation."""
        rows = self._rows(obs)
        return self.a.reshape(-1, self.n_actions)[rows] + self.b.reshape(-1, self.n_actions)[rows]

    def act(self, obs: np.ndarray, epsilon) -> np.ndarray:
        actions = self.greedy(obs)
        explore = self.rng.random(len(actions)) < epsilon
        actions[explore] = self.rng.integers(self.n_actions, size=int(explore.sum()))
        return actions

    def update(self, obs, actions, rewards, next_obs, terminal, next_actions=None) -> None:
        a, b = self.a.reshape(-1, self.n_actions), self.b.reshape(-1, self.n_actions)
        rows, next_rows = self._rows(obs), self._rows(next_obs)
        update_a = self.rng.random(len(rows)) < 0.5
        # targets from the tables as they were before the batch: the updated table picks, the other values
        everywhere = np.arange(len(rows))
        value_from_b = b[next_rows, a[next_rows].argmax(axis=1)]
        value_from_a = a[next_rows, b[next_rows].argmax(axis=1)]
        bootstrap = np.where(update_a, value_from_b, value_from_a)
        targets = np.asarray(rewards, dtype=np.float64) + np.where(terminal, 0.0, self.gamma * bootstrap)
        # one after another in batch order, as the bundled learners compose repeated entries
        for i in everywhere:
            table = a if update_a[i] else b
            table[rows[i], actions[i]] += self.lr * (targets[i] - table[rows[i], actions[i]])

    def state(self) -> dict[str, np.ndarray]:
        return {"table_a": self.a, "table_b": self.b}

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        if set(state) != {"table_a", "table_b"}:
            raise ValueError(f"expected table_a and table_b, got {', '.join(sorted(state))}")
        for key, table in state.items():
            if table.shape != self.a.shape:
                raise ValueError(f"{key}: expected shape {self.a.shape}, got {table.shape}")
        self.a[...], self.b[...] = state["table_a"], state["table_b"]


pp.register_learner("double_q", DoubleQLearner, replace=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3000)
    parser.add_argument("--out", type=Path, help="run folder (default: a temporary one)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = args.out or Path(tmp) / "double_q"
        config = TrainConfig.make(
            map="small", learner="double_q", evader_policy="random", episodes=args.episodes, lr=0.1, envs=64
        )
        train(config, run, progress=False)
        print(f"trained {args.episodes} episodes of double Q-learning into {run}")
        # a fresh process, as a user would: the plugin registers the learner there too
        command = [
            sys.executable,
            "-m",
            "pursuit_physics.cli",
            "--plugin",
            __file__,
            "eval",
            str(run),
            "--episodes",
            "100",
        ]
        subprocess.run(command, check=True)


if __name__ == "__main__":
    main()
