"""Where an episode starts: the robots' random start poses, drawn by one compiled kernel that both
:meth:`Game.reset <pursuit_physics.env.core.Game.reset>` and the compiled round's restarts call.

The draws are numpy's own (:mod:`pursuit_physics.draws`), in the order of the numpy code this
replaced: each robot's cells for every game still to place (``rng.integers(cells, size=games)``),
then every game's headings (``rng.integers(4, size=(games, robots))``), then the games that break
a rule are drawn again.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..constants import N_HEADINGS, QUARTER_TURN
from ..draws import bounded

__all__ = ["spawn_cells", "spawn_poses"]


def spawn_cells(cells: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's spawn cells (centres, ``(n_r, 2)``) as one ``(R, most, 2)`` array and the counts."""
    most = max(len(c) for c in cells)
    table = np.zeros((len(cells), most, 2))
    for robot, robot_cells in enumerate(cells):
        table[robot, : len(robot_cells)] = robot_cells
    return table, np.array([len(c) for c in cells], dtype=np.int64)


@njit(cache=True, nogil=True)
def spawn_poses(
    handle: np.ndarray,
    cells: np.ndarray,
    n_cells: np.ndarray,
    pursuers: np.ndarray,
    evaders: np.ndarray,
    capture_distance: float,
    tries: int,
    n: int,
) -> tuple[np.ndarray, bool]:
    """``(n, R, 3)`` random start poses drawn from the generator at ``handle``: the centre of one of
    ``cells[r]`` for each robot ``r`` (the first ``n_cells[r]``), one of the 4 headings, every
    robot in a cell of its own and no pursuer within ``capture_distance`` of an evader; and whether
    ``tries`` rounds of draws were enough (the poses are not all valid when they were not)."""
    n_robots = cells.shape[0]
    poses = np.empty((n, n_robots, 3))  # every value is drawn in the first round
    todo = np.empty(n, dtype=np.int64)
    for g in range(n):
        todo[g] = g
    for _ in range(tries):
        if len(todo) == 0:
            return poses, True
        for robot in range(n_robots):
            for g in todo:
                cell = bounded(handle, n_cells[robot])
                poses[g, robot, 0] = cells[robot, cell, 0]
                poses[g, robot, 1] = cells[robot, cell, 1]
        headings = np.int64(N_HEADINGS)  # not a literal: bounded's one compiled signature
        for g in todo:
            for robot in range(n_robots):
                poses[g, robot, 2] = bounded(handle, headings) * QUARTER_TURN
        bad = np.empty(len(todo), dtype=np.bool_)
        for i in range(len(todo)):
            g = todo[i]
            bad[i] = False
            for p in pursuers:
                for e in evaders:
                    dx = poses[g, p, 0] - poses[g, e, 0]
                    dy = poses[g, p, 1] - poses[g, e, 1]
                    bad[i] = bad[i] or math.sqrt(dx * dx + dy * dy) <= capture_distance
            if n_robots > 2:  # two robots in one cell (a pursuer and an evader there are caught already)
                for a in range(n_robots):
                    for b in range(a + 1, n_robots):
                        same = poses[g, a, 0] == poses[g, b, 0] and poses[g, a, 1] == poses[g, b, 1]
                        bad[i] = bad[i] or same
        todo = todo[bad]
    return poses, len(todo) == 0
