"""Policies for evaluation and videos: learned (greedy), random, and scripted chase and flee.

Every policy maps the batched state of K games to ``(K,)`` actions:
``policy(obs, poses, rng)`` with ``obs`` the agent's ``(K, 4)`` observations and
``poses`` the ``(K, 2, 3)`` true poses (only the scripted baselines look at them).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np

from ..constants import EVADER, N_ACTIONS, PURSUER, Action
from ..discrete import cells, heading_bins
from ..maps import Map
from .qlearning import greedy_actions, state_strides

__all__ = [
    "EVADER_POLICIES",
    "PURSUER_POLICIES",
    "GridPaths",
    "Policy",
    "chase_policy",
    "flee_policy",
    "greedy_policy",
    "random_policy",
]

Policy = Callable[[np.ndarray, np.ndarray, np.random.Generator], np.ndarray]

PURSUER_POLICIES = ("learned", "random", "chase")
EVADER_POLICIES = ("learned", "random", "flee")

# Heading bin of each grid move: +x, +y, -x, -y.
_MOVES = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])


class GridPaths:
    """Shortest 4-connected paths over a map's free cells (breadth-first, cached per source cell)."""

    def __init__(self, game_map: Map) -> None:
        self.map = game_map
        self.free = ~game_map.occupancy
        self._cache: dict[tuple[int, int], np.ndarray] = {}

    def distances(self, source: tuple[int, int]) -> np.ndarray:
        """Path lengths ``(W, H)`` from ``source`` to every cell (-1 where unreachable)."""
        key = (int(source[0]), int(source[1]))
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        w, h = self.free.shape
        dist = np.full((w, h), -1, dtype=np.int64)
        if self.free[key]:
            dist[key] = 0
            queue = deque([key])
            while queue:
                x, y = queue.popleft()
                for dx, dy in _MOVES.tolist():
                    nx, ny = x + dx, y + dy
                    if 0 <= nx < w and 0 <= ny < h and self.free[nx, ny] and dist[nx, ny] < 0:
                        dist[nx, ny] = dist[x, y] + 1
                        queue.append((nx, ny))
        self._cache[key] = dist
        return dist

    def step_towards(self, cell: tuple[int, int], dist_to_goal: np.ndarray) -> int | None:
        """The heading bin of a neighbour one step closer to the goal (None if at it or cut off)."""
        here = dist_to_goal[cell]
        w, h = dist_to_goal.shape
        if here <= 0:
            return None
        for heading, (dx, dy) in enumerate(_MOVES.tolist()):
            nx, ny = cell[0] + dx, cell[1] + dy
            if 0 <= nx < w and 0 <= ny < h and dist_to_goal[nx, ny] == here - 1:
                return heading
        return None


def _drive(current: np.ndarray, wanted: int | None) -> int:
    """The action that turns a robot with heading bin ``current`` towards ``wanted``, or drives on."""
    if wanted is None:
        return int(Action.STOP)
    turn = (wanted - int(current)) % 4
    if turn == 0:
        return int(Action.FORWARD)
    if turn == 1:
        return int(Action.TURN_LEFT)
    if turn == 3:
        return int(Action.TURN_RIGHT)
    return int(Action.TURN_LEFT)  # a half turn: start it to the left


def random_policy(obs: np.ndarray, poses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Uniformly random actions."""
    return rng.integers(N_ACTIONS, size=len(obs))


def greedy_policy(table: np.ndarray) -> Policy:
    """The greedy policy of a Q-table; ties broken by the caller's generator."""

    flat = table.reshape(-1, table.shape[-1])
    strides = state_strides(table.shape[:-1])

    def policy(obs: np.ndarray, poses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return greedy_actions(flat[np.asarray(obs, dtype=np.int64) @ strides], rng)

    return policy


def _path_policy(game_map: Map, me: int, goal: Callable[[GridPaths, tuple, tuple], np.ndarray]) -> Policy:
    """A scripted policy for robot ``me`` that follows the shortest grid path to a goal.

    ``goal(paths, my_cell, other_cell)`` gives the path lengths to the goal from every cell.
    """
    paths = GridPaths(game_map)

    def policy(obs: np.ndarray, poses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        mine = cells(poses[:, me, :2], game_map.width, game_map.height)
        other = cells(poses[:, 1 - me, :2], game_map.width, game_map.height)
        headings = heading_bins(poses[:, me, 2])
        out = np.empty(len(poses), dtype=np.int64)
        for g in range(len(poses)):
            here = tuple(mine[g])
            dist = goal(paths, here, tuple(other[g]))
            wanted = paths.step_towards(here, dist)
            if wanted is None and dist[here] == 0 and me == PURSUER:
                wanted = int(headings[g])  # in the evader's cell: drive at it
            out[g] = _drive(headings[g], wanted)
        return out

    return policy


def chase_policy(game_map: Map) -> Policy:
    """A pursuer that knows where the evader is and follows the shortest grid path to it
    (the Greedy policy of Kim et al., cited by the paper)."""
    return _path_policy(game_map, PURSUER, lambda paths, here, evader: paths.distances(evader))


def flee_policy(game_map: Map) -> Policy:
    """An evader that heads for the reachable cell farthest by path from the pursuer."""

    def farthest(paths: GridPaths, here: tuple, pursuer: tuple) -> np.ndarray:
        score = np.where(paths.distances(here) >= 0, paths.distances(pursuer), -1)
        return paths.distances(np.unravel_index(int(np.argmax(score)), score.shape))

    return _path_policy(game_map, EVADER, farthest)
