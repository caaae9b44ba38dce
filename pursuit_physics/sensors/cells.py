"""Where a robot's centre can be on a map, cell by cell, and where it can get to in one step:
the support and the motion model of the trackers' beliefs.

Both are conservative, so that a belief built on them never rules out the cell the robot is in:
a cell counts as reachable when some point of it is clear of the walls by less than the physics
guarantees (the robot radius minus a margin), and a move between cells counts when some pair of
their points is within a step's reach by a path that crosses no wall's centre line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit
from ..maps import Map

__all__ = ["CellMoves", "cell_moves", "segment_distance"]

CLEARANCE_MARGIN = 0.1
"""How much closer than its radius a robot's centre is taken to get to a wall's centre line (the
physics keeps it within 0.05; the margin doubles that)."""
SAMPLES = 5
"""Sample points per cell side for the reachability tests."""


@dataclass(frozen=True)
class CellMoves:
    """The support and one-step moves of a robot on a map (arrays read-only).

    Attributes:
        width, height: the map's size in cells.
        support: ``(W, H)`` a robot's centre can be in the cell.
        cells: ``(C, 2)`` the support's cells, in ``(x, y)`` order of ``np.nonzero``.
        index: ``(W, H)`` each support cell's row in ``cells`` (-1 off the support).
        neighbours: ``(C, N)`` the cells reachable in one step from each cell (itself included),
            padded with -1; the relation is symmetric.
        degree: ``(C,)`` how many cells each reaches.
    """

    width: int
    height: int
    support: np.ndarray
    cells: np.ndarray
    index: np.ndarray
    neighbours: np.ndarray
    degree: np.ndarray


def cell_moves(game_map: Map, robot_radius: float, max_speed: float) -> CellMoves:
    """The :class:`CellMoves` of a robot of ``robot_radius`` moving at most ``max_speed`` cells a step
    (cached per map content, radius and speed)."""
    key = (game_map.content_hash(), round(float(robot_radius), 9), round(float(max_speed), 9))
    moves = _CACHE.get(key)
    if moves is None:
        if len(_CACHE) >= 16:
            _CACHE.pop(next(iter(_CACHE)))
        moves = _CACHE[key] = _build(game_map, key[1], key[2])
    return moves


_CACHE: dict[tuple[str, float, float], CellMoves] = {}


def _build(game_map: Map, radius: float, speed: float) -> CellMoves:
    walls = np.ascontiguousarray(np.asarray(game_map.walls, dtype=np.float64).reshape(-1, 4))
    solid = np.ascontiguousarray(game_map.solid, dtype=np.bool_)
    support = _support(walls, solid, max(radius - CLEARANCE_MARGIN, 0.0), SAMPLES)
    if not support.any():  # a map no robot fits in is refused before; keep the arrays sane
        support = ~solid
    cells = np.argwhere(support).astype(np.int64)
    index = np.full(support.shape, -1, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    reach = max(1, math.ceil(speed - 1e-9))
    neighbours = _neighbours(walls, cells, index, reach, speed + 0.05, SAMPLES)
    degree = (neighbours >= 0).sum(axis=1).astype(np.int64)
    for array in (support, cells, index, neighbours, degree):
        array.flags.writeable = False
    return CellMoves(game_map.width, game_map.height, support, cells, index, neighbours, degree)


@njit(cache=True)
def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    ex, ey = bx - ax, by - ay
    length2 = ex * ex + ey * ey
    t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((px - ax) * ex + (py - ay) * ey) / length2))
    dx, dy = px - (ax + t * ex), py - (ay + t * ey)
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _crosses(px: float, py: float, qx: float, qy: float, ax: float, ay: float, bx: float, by: float) -> bool:
    """The segments pq and ab intersect (touching counts)."""
    d1 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    d2 = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)
    d3 = (qx - px) * (ay - py) - (qy - py) * (ax - px)
    d4 = (qx - px) * (by - py) - (qy - py) * (bx - px)
    if ((d1 > 0 and d2 < 0) or (d1 < 0 and d2 > 0)) and ((d3 > 0 and d4 < 0) or (d3 < 0 and d4 > 0)):
        return True
    eps = 1e-12
    return (
        (abs(d1) < eps and _point_segment(px, py, ax, ay, bx, by) < 1e-9)
        or (abs(d2) < eps and _point_segment(qx, qy, ax, ay, bx, by) < 1e-9)
        or (abs(d3) < eps and _point_segment(ax, ay, px, py, qx, qy) < 1e-9)
        or (abs(d4) < eps and _point_segment(bx, by, px, py, qx, qy) < 1e-9)
    )


@njit(cache=True)
def segment_distance(px: float, py: float, qx: float, qy: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Shortest distance between the segments pq and ab (0 where they cross or touch)."""
    if _crosses(px, py, qx, qy, ax, ay, bx, by):
        return 0.0
    best = _point_segment(px, py, ax, ay, bx, by)
    best = min(best, _point_segment(qx, qy, ax, ay, bx, by))
    best = min(best, _point_segment(ax, ay, px, py, qx, qy))
    return min(best, _point_segment(bx, by, px, py, qx, qy))


@njit(cache=True)
def _support(walls: np.ndarray, solid: np.ndarray, clearance: float, samples: int) -> np.ndarray:
    width, height = solid.shape
    out = np.zeros((width, height), dtype=np.bool_)
    for x in range(width):
        for y in range(height):
            if solid[x, y]:
                continue
            # only walls near the cell can be too close to it
            near = np.empty(walls.shape[0], dtype=np.int64)
            n = 0
            for k in range(walls.shape[0]):
                ax, ay, bx, by = walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]
                if (
                    min(ax, bx) <= x + 1 + clearance
                    and max(ax, bx) >= x - clearance
                    and min(ay, by) <= y + 1 + clearance
                    and max(ay, by) >= y - clearance
                ):
                    near[n] = k
                    n += 1
            for i in range(samples):
                px = x + (i + 0.5) / samples
                for j in range(samples):
                    py = y + (j + 0.5) / samples
                    clear = True
                    for m in range(n):
                        k = near[m]
                        if _point_segment(px, py, walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]) < clearance:
                            clear = False
                            break
                    if clear:
                        out[x, y] = True
                        break
                if out[x, y]:
                    break
    return out


@njit(cache=True)
def _move_possible(walls: np.ndarray, ax: int, ay: int, bx: int, by: int, reach: float, samples: int) -> bool:
    """Some point of cell a and some point of cell b are within ``reach`` by a segment that crosses
    no wall (cell points sampled on a grid that includes the cells' borders)."""
    lo_x, hi_x = min(ax, bx), max(ax, bx) + 1
    lo_y, hi_y = min(ay, by), max(ay, by) + 1
    near = np.empty(walls.shape[0], dtype=np.int64)
    n = 0
    for k in range(walls.shape[0]):
        if (
            min(walls[k, 0], walls[k, 2]) <= hi_x
            and max(walls[k, 0], walls[k, 2]) >= lo_x
            and min(walls[k, 1], walls[k, 3]) <= hi_y
            and max(walls[k, 1], walls[k, 3]) >= lo_y
        ):
            near[n] = k
            n += 1
    # the nearest points of the two cells are within reach (checked by the caller); with no wall
    # near, that is enough
    if n == 0:
        return True
    # sample spacing slack: a true path between unsampled points has a sampled one this close
    slack = math.sqrt(2.0) / (samples - 1)
    for i in range(samples):
        px = ax + i / (samples - 1)
        for j in range(samples):
            py = ay + j / (samples - 1)
            for u in range(samples):
                qx = bx + u / (samples - 1)
                for v in range(samples):
                    qy = by + v / (samples - 1)
                    dx, dy = qx - px, qy - py
                    if dx * dx + dy * dy > (reach + slack) * (reach + slack):
                        continue
                    clear = True
                    for m in range(n):
                        k = near[m]
                        if _crosses(px, py, qx, qy, walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]):
                            clear = False
                            break
                    if clear:
                        return True
    return False


@njit(cache=True)
def _neighbours(
    walls: np.ndarray, cells: np.ndarray, index: np.ndarray, reach: int, speed: float, samples: int
) -> np.ndarray:
    width, height = index.shape
    side = 2 * reach + 1
    out = np.full((cells.shape[0], side * side), -1, dtype=np.int64)
    for c in range(cells.shape[0]):
        x, y = cells[c, 0], cells[c, 1]
        n = 0
        for dx in range(-reach, reach + 1):
            for dy in range(-reach, reach + 1):
                nx, ny = x + dx, y + dy
                if nx < 0 or ny < 0 or nx >= width or ny >= height or index[nx, ny] < 0:
                    continue
                # the gap between the two cells' nearest points
                gx, gy = max(abs(dx) - 1, 0), max(abs(dy) - 1, 0)
                if gx * gx + gy * gy > speed * speed:
                    continue
                if (dx == 0 and dy == 0) or _move_possible(walls, x, y, nx, ny, speed, samples):
                    out[c, n] = index[nx, ny]
                    n += 1
    return out
