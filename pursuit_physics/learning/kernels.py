"""Compiled loops of the tabular learners (numba).

These functions are the learners' update rule: there is no second numpy copy. Their loops
run in a fixed order with no fast-math, so a seed gives the same tables bit for bit on any
x86-64 CPU (numpy's SIMD kernels, which dispatch per CPU, are not used for the arithmetic).
``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python, for debugging.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["greedy_rows", "td_update"]


@njit(cache=True, nogil=True)
def td_update(
    values: np.ndarray,
    n_actions: int,
    states: np.ndarray,
    actions: np.ndarray,
    rewards: np.ndarray,
    next_states: np.ndarray,
    terminal: np.ndarray,
    next_actions: np.ndarray,
    lr: float,
    gamma: float,
) -> None:
    """One batch of temporal-difference updates of a flat table ``values`` (states x actions).

    Every target ``r + gamma * V(s')`` is computed from the table as it was before the batch
    (no bootstrap where ``terminal``). ``V(s')`` is ``Q(s', a')`` where ``next_actions[i] >= 0``
    (SARSA's next action) and ``max_a' Q(s', a')`` otherwise (Q-learning passes all -1). Then
    ``Q[s, a] += lr * (target - Q[s, a])`` is applied transition by transition in batch order,
    so several updates of one entry compose as if made one after another; with one transition
    per batch this is the paper's sequential update.
    """
    n = states.shape[0]
    targets = np.empty(n)
    for i in range(n):
        target = rewards[i]
        if not terminal[i]:
            row = next_states[i] * n_actions
            if next_actions[i] >= 0:
                bootstrap = values[row + next_actions[i]]
            else:
                bootstrap = values[row]
                for a in range(1, n_actions):
                    if values[row + a] > bootstrap:
                        bootstrap = values[row + a]
            target += gamma * bootstrap
        targets[i] = target
    for i in range(n):
        entry = states[i] * n_actions + actions[i]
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
        best = values[row]
        for a in range(1, n_actions):
            if values[row + a] > best:
                best = values[row + a]
        pick, top = 0, -1.0
        for a in range(n_actions):
            key = keys[i, a] if values[row + a] == best else 0.0
            if key > top:
                pick, top = a, key
        out[i] = pick
    return out
