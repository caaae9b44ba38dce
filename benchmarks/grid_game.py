"""The paper's game on a plain grid, as the grid controls play it (``grid_paper_run.py``,
``grid_tracker_run.py``): 20 x 20 cells, four 5 x 5 blocks, and the six actions' moves."""

from __future__ import annotations

import numpy as np
from numba import njit

W = H = 20
ACTIONS = np.array([(0, 0), (1, 0), (0, 1), (0, -1), (1, 1), (1, -1)], dtype=np.int64)  # (forward, turn)
DIRS = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int64)


def blocks() -> np.ndarray:
    """The paper's map: four 5 x 5 blocks of a 20 x 20 grid."""
    grid = np.zeros((W, H), dtype=np.bool_)
    for bx in (0, 10):
        for by in (0, 10):
            grid[bx : bx + 5, by : by + 5] = True
    return grid


@njit(cache=True)
def move(x: int, y: int, o: int, a: int, grid: np.ndarray) -> tuple[int, int, int]:
    """The pose after action ``a``: turn, then a step forward unless it leaves the grid or enters a block."""
    o2 = (o + ACTIONS[a, 1]) % 4
    nx, ny = x + ACTIONS[a, 0] * DIRS[o2, 0], y + ACTIONS[a, 0] * DIRS[o2, 1]
    if nx < 0 or ny < 0 or nx >= W or ny >= H or grid[nx, ny]:
        return x, y, o2
    return nx, ny, o2
