"""Independent tabular Q-learning, vectorized over K games, and its epsilon schedule."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import DISCOUNT, LEARNING_RATE, N_ACTIONS
from ..draws import generator_handle
from .kernels import epsilon_greedy, greedy_rows, greedy_states, td_update

__all__ = ["EpsilonSchedule", "QLearner", "SarsaLearner", "greedy_actions", "state_strides"]


def state_strides(state_shape: tuple[int, ...]) -> np.ndarray:
    """Multipliers that turn a state ``(x, y, heading, z)`` into a flat table row."""
    return np.array([math.prod(state_shape[i + 1 :]) for i in range(len(state_shape))], dtype=np.int64)


def greedy_actions(q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The best action of each row of ``q`` ``(K, A)``, ties broken uniformly at random by ``rng``."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    # A random key per action; the largest key among the tied actions wins: uniform among the ties.
    keys = rng.random(q.shape)
    return greedy_rows(q.reshape(-1), q.shape[1], np.arange(len(q), dtype=np.int64), keys)


@dataclass(frozen=True)
class EpsilonSchedule:
    """Exploration rate by episode: linear from ``start`` to ``end`` over ``decay_episodes``, then ``end``.

    The paper's public code computes its epsilon as a value that evaluates to
    infinity, so it never exploits; this schedule is the documented replacement.
    """

    start: float = 1.0
    end: float = 0.05
    decay_episodes: int = 50_000

    def __post_init__(self) -> None:
        for name in ("start", "end"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"epsilon {name} must be in [0, 1], got {value}")
        if self.decay_episodes < 0:
            raise ValueError(f"epsilon decay_episodes must be >= 0, got {self.decay_episodes}")

    def __call__(self, episode: np.ndarray | int) -> np.ndarray:
        """Epsilon for 0-based episode indices."""
        episode = np.asarray(episode, dtype=np.float64)
        if self.decay_episodes == 0:
            return np.full(episode.shape, self.end)
        frac = np.minimum(np.maximum(episode / self.decay_episodes, 0.0), 1.0)  # np.clip, for less
        return self.start + (self.end - self.start) * frac


def _kernel_array(values: np.ndarray, dtype: type) -> np.ndarray:
    """``values`` as the kernels take them: C-contiguous and writable, so that each kernel compiles
    once. numba types an array by its layout and its read-only flag, and the trainer's columns of
    ``(K, R)`` arrays are strided for K > 1 but contiguous for K = 1; the copy is of K values."""
    out = np.ascontiguousarray(values, dtype=dtype)
    return out if out.flags.writeable else out.copy()


class QLearner:
    """One agent's (or a team's) Q-table over its discrete state ``(x, y, heading, z)`` and 6 actions.

    Implements :class:`~pursuit_physics.learning.learner.Learner` (off-policy).

    Args:
        state_shape: ``(W, H, 4, n_z)``.
        lr: learning rate (the paper: 0.01).
        gamma: discount (the paper: 0.9).
        rng: this learner's own generator (exploration and greedy tie-breaks).
        n_actions: number of actions.
    """

    on_policy = False

    def __init__(
        self,
        state_shape: tuple[int, ...],
        lr: float = LEARNING_RATE,
        gamma: float = DISCOUNT,
        rng: np.random.Generator | None = None,
        n_actions: int = N_ACTIONS,
    ) -> None:
        if not 0.0 < lr <= 1.0:
            raise ValueError(f"lr must be in (0, 1], got {lr}")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        self.state_shape = tuple(int(s) for s in state_shape)
        self.n_actions = n_actions
        self.lr = float(lr)
        self.gamma = float(gamma)
        self.rng = rng if rng is not None else np.random.default_rng()
        self.table = np.zeros(self.state_shape + (n_actions,), dtype=np.float64)
        self._values = self.table.reshape(-1)  # a view: the compiled update writes through it
        self._strides = state_strides(self.state_shape)
        self._minus_ones = np.zeros(0, dtype=np.int64)
        self._handles: dict[int, tuple[np.random.BitGenerator, np.ndarray]] = {}

    def state_index(self, obs: np.ndarray) -> np.ndarray:
        """Flat state indices of ``(K, 4)`` observations."""
        return np.asarray(obs, dtype=np.int64) @ self._strides

    def _handle(self, rng: np.random.Generator) -> np.ndarray:
        """The compiled kernels' handle on ``rng``'s bit generator (see :mod:`pursuit_physics.draws`),
        made once per bit generator, which it keeps alive while its addresses are in use."""
        bits = rng.bit_generator
        held = self._handles.get(id(bits))
        if held is None or held[0] is not bits:
            if len(self._handles) > 8:  # generators handed in by callers, one after another
                self._handles.clear()
            held = self._handles[id(bits)] = (bits, generator_handle(rng))
        return held[1]

    def _obs(self, obs: np.ndarray) -> np.ndarray:
        """``(K, 4)`` int64 observations, checked against the table, as :func:`_kernel_array` hands them."""
        obs = _kernel_array(obs, np.int64)
        if obs.ndim != 2 or obs.shape[1] != len(self.state_shape):
            raise ValueError(f"expected observations of shape (K, {len(self.state_shape)}), got {obs.shape}")
        return obs

    def greedy(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Greedy actions ``(K,)``; ties are broken uniformly at random by ``rng`` (default: this
        learner's generator), drawn as :func:`greedy_actions` draws them."""
        handle = self._handle(self.rng if rng is None else rng)
        return greedy_states(self._values, self.n_actions, self._strides, self._obs(obs), handle)

    def action_values(self, obs: np.ndarray) -> np.ndarray:
        """The table's rows ``(K, n_actions)`` at ``(K, 4)`` observations (a copy)."""
        return self._values.reshape(-1, self.n_actions)[self.state_index(self._obs(obs))]

    @classmethod
    def from_table(cls, table: np.ndarray, rng: np.random.Generator | None = None) -> QLearner:
        """A learner holding ``table`` (``state shape x actions``), e.g. a run's final one."""
        learner = cls(table.shape[:-1], rng=rng, n_actions=table.shape[-1])
        learner.load_state({"table": table})
        return learner

    def act(self, obs: np.ndarray, epsilon: np.ndarray | float) -> np.ndarray:
        """Epsilon-greedy actions ``(K,)`` for ``(K, 4)`` observations: the greedy actions (ties
        broken at random), then ``rng.random(K) < epsilon`` (a scalar or one per row) picks the rows
        that take ``rng.integers(n_actions)`` instead, all drawn from this learner's generator in
        that order (:func:`~pursuit_physics.learning.kernels.epsilon_greedy`)."""
        obs = self._obs(obs)
        epsilons = _kernel_array(np.reshape(epsilon, -1), np.float64)
        if len(epsilons) != 1 and len(epsilons) != len(obs):
            raise ValueError(f"expected one epsilon or one per observation ({len(obs)}), got {len(epsilons)}")
        return epsilon_greedy(self._values, self.n_actions, self._strides, obs, epsilons, self._handle(self.rng))

    def state(self) -> dict[str, np.ndarray]:
        return {"table": self.table}

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        """Put back a :meth:`state`; ValueError (naming what is wrong) for a table of another shape or
        with non-finite values."""
        if set(state) != {"table"}:
            raise ValueError(f"expected one array, table, got {', '.join(sorted(state)) or 'none'}")
        table = state["table"]
        if not isinstance(table, np.ndarray) or table.dtype.kind != "f" or table.shape != self.table.shape:
            got = f"{table.dtype} of shape {table.shape}" if isinstance(table, np.ndarray) else type(table).__name__
            raise ValueError(f"expected floats of shape {self.table.shape}, got {got}")
        if not np.isfinite(table).all():
            raise ValueError("holds non-finite values")
        self.table[...] = table

    def update(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminal: np.ndarray,
        next_actions: np.ndarray | None = None,
    ) -> None:
        """``Q[s, a] += lr * (target - Q[s, a])`` for a batch of K transitions, with
        ``target = r + gamma * max_a' Q(s', a')`` (no bootstrap where ``terminal``, a capture).

        Targets are computed from the table as it was before the batch; the updates are then
        applied one after another in batch order, so several that hit the same ``(s, a)``
        compose sequentially. With one transition per batch (K = 1) this is the paper's
        sequential update. The arithmetic is :func:`~pursuit_physics.learning.kernels.td_update`.
        """
        self._update(obs, actions, rewards, next_obs, terminal, self._no_next_actions(len(obs)))

    def _no_next_actions(self, n: int) -> np.ndarray:
        if len(self._minus_ones) < n:
            self._minus_ones = np.full(n, -1, dtype=np.int64)
        return self._minus_ones[:n]

    def _update(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminal: np.ndarray,
        next_actions: np.ndarray,
    ) -> None:
        td_update(
            self._values,
            self.n_actions,
            self._strides,
            self._obs(obs),
            _kernel_array(actions, np.int64),
            _kernel_array(rewards, np.float64),
            self._obs(next_obs),
            _kernel_array(terminal, np.bool_),
            _kernel_array(next_actions, np.int64),
            self.lr,
            self.gamma,
        )


class SarsaLearner(QLearner):
    """On-policy tabular SARSA: the target bootstraps from the action the agent takes next,
    ``r + gamma * Q(s', a')``; where the episode ended by truncation (no next action, ``-1``)
    it bootstraps from ``max_a' Q(s', a')``. Otherwise as :class:`QLearner`."""

    on_policy = True

    def update(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminal: np.ndarray,
        next_actions: np.ndarray | None = None,
    ) -> None:
        """As :meth:`QLearner.update`, bootstrapping from ``Q(s', next_actions)`` where an action
        is given (``>= 0``) and from ``max_a' Q(s', a')`` where it is -1."""
        if next_actions is None:
            raise ValueError("SARSA needs the next actions")
        self._update(obs, actions, rewards, next_obs, terminal, next_actions)
