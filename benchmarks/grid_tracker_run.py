"""The paper's game on a plain grid (no physics), as ``grid_paper_run.py`` plays it, with an optional
histogram tracker on both sides: what the physics costs once the state has memory.

The game and the learning are ``grid_paper_run.py``'s (20 x 20 cells, four 5 x 5 blocks, the
paper's rewards, lr 0.01, gamma 0.9, epsilon linear 1.0 -> 0.05 over the first half, random greedy
tie-breaks, no bootstrap from capture), compiled with numba. With ``--tracker histogram`` each
agent's state gains the package's histogram reading of its opponent (8 values: the bearing sector
of the belief's mode relative to the heading, of 4, and a confidence bit), from an exact Bayes
filter on the grid: an opponent moves to its own cell or one of the four next to it that is free,
each equally likely (what the grid's moves allow); seen, it is in a cell of the field of view (within
5 cells, not behind), not seen, in none of them; confident when the cells within 1.5 of the mode
hold at least half the belief. Prints one JSON line of the training figures, as ``grid_paper_run.py``.

    python -m benchmarks.grid_tracker_run SEED [--episodes 100000] [--tracker none|histogram]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from numba import njit

from benchmarks.grid_game import DIRS, H, W, blocks
from benchmarks.grid_game import move as _move

SECTORS = 4


@njit(cache=True)
def _in_view(x: int, y: int, o: int, cx: int, cy: int) -> bool:
    """The grid game's binary sensor: the cell is within 5 cells and not behind (grid_paper_run's sense)."""
    dx, dy = cx - x, cy - y
    if math.hypot(dx, dy) > 5:
        return False
    return dx * DIRS[o, 0] + dy * DIRS[o, 1] >= 0


@njit(cache=True)
def _reset_belief(belief: np.ndarray, grid: np.ndarray) -> None:
    free = 0
    for cx in range(W):
        for cy in range(H):
            free += not grid[cx, cy]
    for cx in range(W):
        for cy in range(H):
            belief[cx, cy] = 0.0 if grid[cx, cy] else 1.0 / free


@njit(cache=True)
def _degrees(grid: np.ndarray) -> np.ndarray:
    """Each free cell's number of equally likely next cells: its own and the free ones next to it."""
    out = np.zeros((W, H))
    for cx in range(W):
        for cy in range(H):
            if not grid[cx, cy]:
                out[cx, cy] = 1
                for d in range(4):
                    nx, ny = cx + DIRS[d, 0], cy + DIRS[d, 1]
                    if 0 <= nx < W and 0 <= ny < H and not grid[nx, ny]:
                        out[cx, cy] += 1
    return out


@njit(cache=True)
def _views() -> np.ndarray:
    """``(W, H, 4, W, H)`` whether each cell is in view of each pose."""
    out = np.zeros((W, H, 4, W, H), dtype=np.bool_)
    for x in range(W):
        for y in range(H):
            for o in range(4):
                for cx in range(W):
                    for cy in range(H):
                        out[x, y, o, cx, cy] = _in_view(x, y, o, cx, cy)
    return out


@njit(cache=True)
def _predict(belief: np.ndarray, scratch: np.ndarray, grid: np.ndarray, degrees: np.ndarray) -> None:
    """The opponent moves to its own cell or a free cell next to it, each equally likely."""
    scratch[:] = 0.0
    for cx in range(W):
        for cy in range(H):
            mass = belief[cx, cy]
            if mass == 0.0:
                continue
            share = mass / degrees[cx, cy]
            scratch[cx, cy] += share
            for d in range(4):
                nx, ny = cx + DIRS[d, 0], cy + DIRS[d, 1]
                if 0 <= nx < W and 0 <= ny < H and not grid[nx, ny]:
                    scratch[nx, ny] += share
    belief[:] = scratch


@njit(cache=True)
def _measure(belief: np.ndarray, view: np.ndarray, x: int, y: int, o: int, seen: bool, grid: np.ndarray) -> int:
    """Fold in the sensor's reading (``view``: the cells in view of the pose); return the tracker's
    reading ``sector * 2 + confident``."""
    total = 0.0
    for cx in range(W):
        for cy in range(H):
            if view[cx, cy] != seen:
                belief[cx, cy] = 0.0
            total += belief[cx, cy]
    if total <= 0.0:  # cannot happen with the exact model; start over rather than divide by zero
        _reset_belief(belief, grid)
        total = 1.0
    best, mx, my = -1.0, 0, 0
    for cx in range(W):
        for cy in range(H):
            belief[cx, cy] /= total
            if belief[cx, cy] > best:
                best, mx, my = belief[cx, cy], cx, cy
    near = 0.0
    for cx in range(max(mx - 1, 0), min(mx + 2, W)):
        for cy in range(max(my - 1, 0), min(my + 2, H)):
            near += belief[cx, cy]  # the 3 x 3 cells around the mode: those within 1.5 of it
    width = 2 * math.pi / SECTORS
    bearing = math.atan2(my - y, mx - x) - math.atan2(DIRS[o, 1], DIRS[o, 0])
    sector = int(math.floor(((bearing + width / 2) % (2 * math.pi)) / width)) % SECTORS
    return sector * 2 + (1 if near >= 0.5 else 0)


@njit(cache=True)
def _act(q: np.ndarray, x: int, y: int, o: int, z: int, t: int, eps: float) -> int:
    if np.random.random() < eps:
        return np.random.randint(6)
    row = q[x, y, o, z, t]
    best = row.max()
    ties = np.flatnonzero(row == best)
    return ties[0] if len(ties) == 1 else ties[np.random.randint(len(ties))]


@njit(cache=True)
def train(seed: int, episodes: int, tracked: bool, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both sides learning for ``episodes``; each episode's steps and whether it ended in capture."""
    np.random.seed(seed)
    values = 8 if tracked else 1
    qp = np.zeros((W, H, 4, 2, values, 6))
    qe = np.zeros((W, H, 4, 2, values, 6))
    lr, gamma = 0.01, 0.9
    free = np.argwhere(~grid)
    steps_log = np.zeros(episodes, dtype=np.int64)
    cap_log = np.zeros(episodes, dtype=np.bool_)
    bp, be, scratch = np.zeros((W, H)), np.zeros((W, H)), np.zeros((W, H))
    degrees = _degrees(grid)
    views = _views() if tracked else np.zeros((1, 1, 1, W, H), dtype=np.bool_)
    for ep in range(episodes):
        eps = max(0.05, 1.0 - (1.0 - 0.05) * ep / (0.5 * episodes))
        while True:
            i, j = np.random.randint(len(free)), np.random.randint(len(free))
            px, py, po = free[i, 0], free[i, 1], np.random.randint(4)
            ex, ey, eo = free[j, 0], free[j, 1], np.random.randint(4)
            if math.hypot(px - ex, py - ey) > 1.5:
                break
        zp = 0 if _in_view(px, py, po, ex, ey) else 1  # 0: seen, as grid_paper_run's sense
        ze = 0 if _in_view(ex, ey, eo, px, py) else 1
        tp = te = 0
        if tracked:
            _reset_belief(bp, grid)
            _reset_belief(be, grid)
            tp = _measure(bp, views[px, py, po], px, py, po, zp == 0, grid)
            te = _measure(be, views[ex, ey, eo], ex, ey, eo, ze == 0, grid)
        done = False
        t = 0
        for t in range(999):  # noqa: B007 - its last value is the episode length
            ap, ae = _act(qp, px, py, po, zp, tp, eps), _act(qe, ex, ey, eo, ze, te, eps)
            npx, npy, npo = _move(px, py, po, ap, grid)
            nex, ney, neo = _move(ex, ey, eo, ae, grid)
            nzp = 0 if _in_view(npx, npy, npo, nex, ney) else 1
            nze = 0 if _in_view(nex, ney, neo, npx, npy) else 1
            ntp = nte = 0
            if tracked:
                _predict(bp, scratch, grid, degrees)
                _predict(be, scratch, grid, degrees)
                ntp = _measure(bp, views[npx, npy, npo], npx, npy, npo, nzp == 0, grid)
                nte = _measure(be, views[nex, ney, neo], nex, ney, neo, nze == 0, grid)
            done = math.hypot(npx - nex, npy - ney) <= 1.5
            rp = 100.0 if done else (-1.0 + (2.0 if nzp == 0 else 0.0))
            re = -100.0 if done else (1.0 - (2.0 if nze == 0 else 0.0))
            target_p = rp if done else rp + gamma * qp[npx, npy, npo, nzp, ntp].max()
            target_e = re if done else re + gamma * qe[nex, ney, neo, nze, nte].max()
            qp[px, py, po, zp, tp, ap] += lr * (target_p - qp[px, py, po, zp, tp, ap])
            qe[ex, ey, eo, ze, te, ae] += lr * (target_e - qe[ex, ey, eo, ze, te, ae])
            px, py, po, zp, tp = npx, npy, npo, nzp, ntp
            ex, ey, eo, ze, te = nex, ney, neo, nze, nte
            if done:
                break
        steps_log[ep], cap_log[ep] = t + 1, done
    return steps_log, cap_log


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("seed", type=int)
    parser.add_argument("--episodes", type=int, default=100_000)
    parser.add_argument("--tracker", choices=("none", "histogram"), default="histogram")
    args = parser.parse_args()
    start = time.time()
    steps, captured = train(args.seed, args.episodes, args.tracker == "histogram", blocks())
    cut = int(0.4 * args.episodes)
    print(
        json.dumps(
            {
                "seed": args.seed,
                "episodes": args.episodes,
                "tracker": args.tracker,
                "wall_s": round(time.time() - start),
                "median_steps_early": float(np.median(steps[:cut])),
                "median_steps_late": float(np.median(steps[cut:])),
                "capture_early": round(float(captured[:cut].mean()), 3),
                "capture_late": round(float(captured[cut:].mean()), 3),
            }
        )
    )


if __name__ == "__main__":
    main()
