"""Compiled loops of the tabular learners (numba).

These functions are the learners' update rule: there is no second numpy copy. Their loops
run in a fixed order with no fast-math, so a seed gives the same tables bit for bit on any
x86-64 CPU (numpy's SIMD kernels, which dispatch per CPU, are not used for the arithmetic).
``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python, for debugging.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..draws import bounded, uniform

__all__ = ["epsilon_greedy", "greedy_rows", "greedy_states", "td_update"]


@njit(cache=True, nogil=True, inline="always")
def _row(obs: np.ndarray, i: int, strides: np.ndarray) -> int:
    """The flat table row of observation ``obs[i]`` ``(x, y, heading, z)``."""
    row = 0
    for d in range(strides.shape[0]):
        row += obs[i, d] * strides[d]
    return row


@njit(cache=True, nogil=True, inline="always")
def _row_max(values: np.ndarray, row: int, n_actions: int) -> float:
    """The largest of table row ``row``'s ``n_actions`` values (the first of equals)."""
    best = values[row]
    for a in range(1, n_actions):
        if values[row + a] > best:
            best = values[row + a]
    return best


@njit(cache=True, nogil=True)
def td_update(
    values: np.ndarray,
    n_actions: int,
    strides: np.ndarray,
    obs: np.ndarray,
    actions: np.ndarray,
    rewards: np.ndarray,
    next_obs: np.ndarray,
    terminal: np.ndarray,
    next_actions: np.ndarray,
    lr: float,
    gamma: float,
) -> None:
    """One batch of temporal-difference updates of a flat table ``values`` (states x actions), from
    ``(n, 4)`` observations and the next ones (their rows through ``strides``, see ``state_strides``).

    Every target ``r + gamma * V(s')`` is computed from the table as it was before the batch
    (no bootstrap where ``terminal``). ``V(s')`` is ``Q(s', a')`` where ``next_actions[i] >= 0``
    (SARSA's next action) and ``max_a' Q(s', a')`` otherwise (Q-learning passes all -1). Then
    ``Q[s, a] += lr * (target - Q[s, a])`` is applied transition by transition in batch order,
    so several updates of one entry compose as if made one after another; with one transition
    per batch this is the paper's sequential update.
    """
    n = obs.shape[0]
    targets = np.empty(n)
    for i in range(n):
        target = rewards[i]
        if not terminal[i]:
            row = _row(next_obs, i, strides) * n_actions
            if next_actions[i] >= 0:
                bootstrap = values[row + next_actions[i]]
            else:
                bootstrap = _row_max(values, row, n_actions)
            target += gamma * bootstrap
        targets[i] = target
    for i in range(n):
        entry = _row(obs, i, strides) * n_actions + actions[i]
        values[entry] += lr * (targets[i] - values[entry])


@njit(cache=True, nogil=True)
def greedy_rows(values: np.ndarray, n_actions: int, states: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The best action of each table row ``states[i]`` of a flat table ``values``, ties broken by the
    largest of ``keys[i]`` (uniform draws, one per action) among the tied actions, the first one
    where the keys tie too: the draws come from the caller's generator."""
    n = len(states)
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        row = states[i] * n_actions
        best = _row_max(values, row, n_actions)
        pick, top = 0, -1.0
        for a in range(n_actions):
            key = keys[i, a] if values[row + a] == best else 0.0
            if key > top:
                pick, top = a, key
        out[i] = pick
    return out


@njit(cache=True, nogil=True, inline="always")
def _greedy_pick(values: np.ndarray, row: int, n_actions: int, handle: np.ndarray) -> int:
    """The best action of table row ``row``, ties broken by ``n_actions`` uniform keys drawn from the
    generator of ``handle`` (the rule of :func:`greedy_rows`, its keys drawn here)."""
    best = _row_max(values, row, n_actions)
    pick, top = 0, -1.0
    for a in range(n_actions):
        draw = uniform(handle)  # one key per action, tied or not, as rng.random((n, n_actions)) draws
        key = draw if values[row + a] == best else 0.0
        if key > top:
            pick, top = a, key
    return pick


@njit(cache=True, nogil=True)
def greedy_states(
    values: np.ndarray, n_actions: int, strides: np.ndarray, obs: np.ndarray, handle: np.ndarray
) -> np.ndarray:
    """The greedy action of each ``(n, 4)`` observation, ties broken at random: the draws of
    ``rng.random((n, n_actions))`` from the generator of ``handle`` (see :mod:`pursuit_physics.draws`)."""
    n = obs.shape[0]
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        out[i] = _greedy_pick(values, _row(obs, i, strides) * n_actions, n_actions, handle)
    return out


@njit(cache=True, nogil=True)
def epsilon_greedy(
    values: np.ndarray,
    n_actions: int,
    strides: np.ndarray,
    obs: np.ndarray,
    epsilons: np.ndarray,
    handle: np.ndarray,
) -> np.ndarray:
    """Epsilon-greedy actions of ``(n, 4)`` observations with ``epsilons`` ``(n,)`` (or one for all),
    drawing as numpy would in this order: the greedy actions' tie keys (:func:`greedy_states`),
    ``rng.random(n) < epsilons``, then ``rng.integers(n_actions, size=explorers)`` for the rows
    that explore, in row order."""
    n = obs.shape[0]
    out = greedy_states(values, n_actions, strides, obs, handle)
    explore = np.empty(n, dtype=np.bool_)
    one = epsilons.shape[0] == 1
    for i in range(n):
        explore[i] = uniform(handle) < epsilons[0 if one else i]
    for i in range(n):
        if explore[i]:
            out[i] = bounded(handle, n_actions)
    return out
