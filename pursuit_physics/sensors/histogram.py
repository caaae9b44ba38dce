"""A histogram (discrete Bayes) filter on the map's cells: where each robot believes each opponent is.

Predict: the opponent moves at most its top speed in a step and never through a wall: a step later
it is in one of the cells it can reach, its own included (:mod:`~pursuit_physics.sensors.cells`),
each equally likely (:attr:`HistogramTracker.stay` sets another share for its own cell); with a small
probability (:data:`LEAK`) it went two steps' worth, so that the rare physics overshoot of a
step's reach never rules its cell out. Update: the field of view's likelihood, 0 or 1 per cell.
Seen, the opponent is in no cell wholly outside the field (nor, with a sensor that reads the
distance, such as ``range``, wholly outside the distance bin read); not seen, in no cell wholly
inside it (negative information), with walls blocking the view when occlusion is on. "Wholly" is decided
conservatively from the cell's corners (the field is convex for a field of view up to 180
degrees) and, for occlusion, from nine sample points whose sight lines keep clear of the walls by
the sampling gap, so a cell the opponent may be in is never emptied.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..config import ConfigError
from ..constants import WALL_RADIUS
from .base import SensorView
from .cells import CellMoves, cell_moves, segment_distance
from .tracker import (
    CONFIDENT_RADIUS,
    HISTOGRAM,
    Tracker,
    TrackerRecord,
    bearing_readings,
    opponent_pairs,
    tracker_record,
    usable_pairs,
)

__all__ = ["HistogramTracker"]

MAX_BELIEF_BYTES = 4 * 2**30
"""The most memory the beliefs of one batch may take."""
LEAK = 0.02
"""Probability that the opponent moved two steps' reach in one step (covers overshoot)."""
MARGIN = 0.02
"""Cells are tested against the field of view with this slack, in cells (float error, sensor edges)."""
SIGHT_SLACK = 0.36
"""Every point of a unit cell is within this of one of its nine sample points (corners, edge
midpoints, centre): a sight line to a sample that keeps this much farther from the walls than the
physics' sight test proves the sight lines to the whole cell clear."""


class HistogramTracker(Tracker):
    """A discrete Bayes filter over the map's cells, per robot and opponent, batched over the games.

    ``belief()`` is the filter's distribution; the reading is the bearing sector of its mode
    (the most likely cell) and whether the opponent is within :data:`CONFIDENT_RADIUS` of it with
    probability at least a half.
    """

    compiled_kind = HISTOGRAM
    stay: float | None = None
    """The motion model: the probability that the opponent stays in its cell in a step, the rest
    shared equally among the other cells it can reach; ``None`` (the default, measured better):
    every reachable cell, its own included, equally likely. A subclass sets it."""

    def __init__(self) -> None:
        self._moves: CellMoves | None = None
        self._prior = np.zeros((0, 0, 0))
        self._post = np.zeros((0, 0, 0))
        self._mode = np.zeros((0, 0, 2))
        self._confident = np.zeros((0, 0), dtype=bool)
        self._record: TrackerRecord | None = None
        """what :meth:`compiled` gives, made once for the arrays of the last allocation"""

    def reset(self, view: SensorView, games: np.ndarray) -> None:
        if self._moves is None or self._post.shape[0] != view.poses.shape[0]:
            self._moves = cell_moves(view.map, view.robot_radius, view.max_speed)
            self.pairs = opponent_pairs(view.teams)
            self._walls = np.ascontiguousarray(np.asarray(view.map.walls, dtype=np.float64).reshape(-1, 4))
            self._field, self._resolution = view.field_of_view, float(view.range_resolution)
            shape = (view.poses.shape[0], len(self.pairs), len(self._moves.cells))
            need = 16 * shape[0] * shape[1] * shape[2]  # the prior and the posterior, float64
            if need > MAX_BELIEF_BYTES:
                raise ConfigError(
                    "tracker",
                    f"the histogram tracker's beliefs of {shape[0]} games x {shape[1]} robot pairs x {shape[2]} cells "
                    f"need {need / 2**30:.1f} GiB (at most {MAX_BELIEF_BYTES / 2**30:.0f}): play fewer games at once",
                )
            self._prior = np.zeros(shape)
            self._post = np.zeros(shape)
            self._mode = np.zeros((*shape[:2], 2))
            self._confident = np.zeros(shape[:2], dtype=bool)
            degree = self._moves.degree.astype(np.float64)
            if self.stay is None:
                # each reachable cell equally likely: the share kept and the share given are the same
                self._move = 1.0 / degree
                self._stay = self._move.copy()
            else:
                try:
                    stay = float(self.stay)
                except (TypeError, ValueError):
                    stay = math.nan
                if not 0.0 <= stay <= 1.0:
                    raise ValueError(f"{type(self).__name__}.stay is {self.stay!r}: a probability in [0, 1]")
                self._stay = np.full(len(degree), stay)
                self._move = np.where(degree > 1, (1.0 - stay) / np.maximum(degree - 1.0, 1.0), 0.0)
                self._stay[degree <= 1] = 1.0  # a cell that reaches no other keeps its mass
            self._record = None  # made for these arrays on first use
            games = np.arange(shape[0])
        self._prior[games] = 1.0 / self._prior.shape[2]

    def predict(self) -> None:
        moves = self._moves
        k, p, c = self._post.shape
        _predict(
            self._post.reshape(k * p, c), moves.neighbours, self._move, self._stay, LEAK, self._prior.reshape(k * p, c)
        )

    def measure(self, view: SensorView) -> np.ndarray:
        field = view.field_of_view
        usable = usable_pairs(view.in_play, self.pairs)
        _update(
            self._prior,
            self._post,
            np.ascontiguousarray(view.poses, dtype=np.float64),
            self.pairs,
            np.ascontiguousarray(view.seen, dtype=np.bool_),
            usable,
            np.ascontiguousarray(view.distance, dtype=np.float64),
            view.range_resolution,
            self._moves.cells,
            self._walls,
            field.sensor_range,
            field.fov,
            field.occlusion,
            WALL_RADIUS + SIGHT_SLACK,
            MARGIN,
            CONFIDENT_RADIUS,
            self._mode,
            self._confident,
            np.arange(self._post.shape[0], dtype=np.int64),
        )
        return bearing_readings(view.poses, self.pairs, self._mode, self._confident, usable, self.sectors)

    def compiled(self) -> TrackerRecord:
        moves = self._moves
        if moves is None:
            raise RuntimeError("the histogram tracker has no beliefs before its first reset")
        if self._record is None:
            self._record = self._make_record(moves)
        return self._record

    def _make_record(self, moves: CellMoves) -> TrackerRecord:
        field = self._field
        return tracker_record(
            HISTOGRAM, self.n_values, self.sectors, self.pairs, self._mode, self._confident, self._prior,
            self._post, moves.neighbours, self._move, self._stay, moves.cells, self._walls, LEAK,
            1.0 / self._prior.shape[2], self._resolution, field.sensor_range, field.fov, field.occlusion,
            WALL_RADIUS + SIGHT_SLACK, MARGIN, CONFIDENT_RADIUS,
        )  # fmt: skip

    def point_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        return self._mode, self._confident

    def belief(self) -> np.ndarray:
        moves = self._moves
        k, p, _ = self._post.shape
        out = np.zeros((k, p, moves.width, moves.height))
        out[:, :, moves.cells[:, 0], moves.cells[:, 1]] = self._post
        return out


@njit(cache=True, nogil=True)
def _predict(
    post: np.ndarray, neighbours: np.ndarray, move: np.ndarray, stay: np.ndarray, leak: float, out: np.ndarray
) -> None:
    """``out = (1 - leak) T post + leak T T post`` row by row, ``T`` keeping ``stay[c]`` of a cell's
    mass and giving ``move[c]`` to each other cell it reaches (a symmetric relation, so gathered
    from the same lists)."""
    rows, cells = post.shape
    width = neighbours.shape[1]
    once = np.empty(cells)
    given = np.empty(cells)
    for g in range(rows):
        for c in range(cells):
            given[c] = post[g, c] * move[c]
        for n in range(cells):
            s = post[g, n] * stay[n] - given[n]  # the gather below adds n's own share back
            for m in range(width):
                c = neighbours[n, m]
                if c < 0:
                    break
                s += given[c]
            once[n] = s
        for c in range(cells):
            given[c] = once[c] * move[c]
        for n in range(cells):
            s = once[n] * stay[n] - given[n]
            for m in range(width):
                c = neighbours[n, m]
                if c < 0:
                    break
                s += given[c]
            out[g, n] = (1.0 - leak) * once[n] + leak * s


@njit(cache=True, nogil=True)
def _update(
    prior: np.ndarray,
    post: np.ndarray,
    poses: np.ndarray,
    pairs: np.ndarray,
    seen: np.ndarray,
    usable: np.ndarray,
    distance: np.ndarray,
    resolution: float,
    cells: np.ndarray,
    walls: np.ndarray,
    sensor_range: float,
    fov: float,
    occlusion: bool,
    sight_clearance: float,
    margin: float,
    confident_radius: float,
    mode: np.ndarray,
    confident: np.ndarray,
    games: np.ndarray,
) -> None:
    """``post = prior * likelihood``, normalized, for each of ``games`` and every pair; also each
    belief's mode (a cell centre) and whether its mass within ``confident_radius`` of the mode
    reaches a half. ``poses`` ``(K, R, 3)``, ``seen`` and ``distance`` ``(K, R, R)`` are the
    step's view, ``usable`` ``(K, P)`` which pairs count."""
    n_pairs, n_cells = prior.shape[1], prior.shape[2]
    whole_circle = fov >= 2.0 * math.pi - 1e-9
    convex = fov <= math.pi + 1e-9
    near = np.empty(walls.shape[0], dtype=np.int64)
    kept = np.empty(n_cells, dtype=np.bool_)
    for k in games:
        for p in range(n_pairs):
            observer, target = pairs[p, 0], pairs[p, 1]
            if not usable[k, p]:  # an opponent out of the game: nothing to learn, nothing to read
                for c in range(n_cells):
                    post[k, p, c] = prior[k, p, c]
                confident[k, p] = False
                continue
            ox, oy, theta = poses[k, observer, 0], poses[k, observer, 1], poses[k, observer, 2]
            # the field's two edges: inside is left of the right edge and right of the left edge
            ax_, ay_ = math.cos(theta + fov / 2), math.sin(theta + fov / 2)
            bx_, by_ = math.cos(theta - fov / 2), math.sin(theta - fov / 2)
            is_seen = seen[k, observer, target]
            # the distance bin the sensor reads (all of its range when it reads none)
            low, high = 0.0, sensor_range
            if is_seen and resolution > 0.0:
                b = math.floor(distance[k, observer, target] / resolution)
                low, high = b * resolution, (b + 1) * resolution
            n_near = 0
            if occlusion and not is_seen:
                reach = sensor_range + 2.0
                for w in range(walls.shape[0]):
                    if (
                        min(walls[w, 0], walls[w, 2]) <= ox + reach
                        and max(walls[w, 0], walls[w, 2]) >= ox - reach
                        and min(walls[w, 1], walls[w, 3]) <= oy + reach
                        and max(walls[w, 1], walls[w, 3]) >= oy - reach
                    ):
                        near[n_near] = w
                        n_near += 1
            total = 0.0
            for c in range(n_cells):
                x0, y0 = float(cells[c, 0]), float(cells[c, 1])
                gx = max(x0 - ox, 0.0, ox - (x0 + 1.0))
                gy = max(y0 - oy, 0.0, oy - (y0 + 1.0))
                nearest = math.sqrt(gx * gx + gy * gy)
                if nearest > high + margin:  # beyond the range (or the bin read): only "seen" says much
                    keep = not is_seen
                elif is_seen and nearest > sensor_range + margin:
                    keep = False
                else:
                    fx = max(abs(x0 - ox), abs(x0 + 1.0 - ox))
                    fy = max(abs(y0 - oy), abs(y0 + 1.0 - oy))
                    farthest = math.sqrt(fx * fx + fy * fy)
                    # corners against the field's two edges
                    in_right = 0  # corners inside the right edge's half-plane (with margin)
                    in_left = 0
                    out_right = 0
                    out_left = 0
                    for corner in range(4):
                        vx = x0 + (corner & 1) - ox
                        vy = y0 + (corner >> 1) - oy
                        right = bx_ * vy - by_ * vx  # >= 0: left of the right edge
                        left = ax_ * vy - ay_ * vx  # <= 0: right of the left edge
                        if right >= margin:
                            in_right += 1
                        elif right <= -margin:
                            out_right += 1
                        if left <= -margin:
                            in_left += 1
                        elif left >= margin:
                            out_left += 1
                    if is_seen:
                        # emptied if certainly outside the field or the distance bin read
                        outside = farthest < low - margin
                        if not outside and not whole_circle:
                            if convex:
                                outside = out_right == 4 or out_left == 4
                            else:
                                outside = out_right == 4 and out_left == 4
                        keep = not outside
                    else:
                        # emptied if certainly inside the field (and in sight)
                        inside = farthest <= sensor_range - margin
                        if inside and not whole_circle:
                            if convex:
                                inside = in_right == 4 and in_left == 4
                            else:
                                inside = in_right == 4 or in_left == 4
                        if inside and occlusion:
                            for s in range(9):
                                sx = x0 + 0.5 * (s % 3)
                                sy = y0 + 0.5 * (s // 3)
                                for m in range(n_near):
                                    w = near[m]
                                    d = segment_distance(
                                        ox, oy, sx, sy, walls[w, 0], walls[w, 1], walls[w, 2], walls[w, 3]
                                    )
                                    if d < sight_clearance:
                                        inside = False
                                        break
                                if not inside:
                                    break
                        keep = not inside
                kept[c] = keep
                value = prior[k, p, c] if keep else 0.0
                post[k, p, c] = value
                total += value
            if total <= 1e-300:
                # nothing left (the conservative model should not let this happen): start over
                # from what this step's view allows, or from anywhere
                total = 0.0
                for c in range(n_cells):
                    post[k, p, c] = 1.0 if kept[c] else 0.0
                    total += post[k, p, c]
                if total == 0.0:
                    for c in range(n_cells):
                        post[k, p, c] = 1.0
                    total = float(n_cells)
            best = 0
            for c in range(n_cells):
                post[k, p, c] /= total
                if post[k, p, c] > post[k, p, best]:
                    best = c
            mx, my = cells[best, 0] + 0.5, cells[best, 1] + 0.5
            mode[k, p, 0] = mx
            mode[k, p, 1] = my
            mass = 0.0
            for c in range(n_cells):
                dx = cells[c, 0] + 0.5 - mx
                dy = cells[c, 1] + 0.5 - my
                if dx * dx + dy * dy <= confident_radius * confident_radius:
                    mass += post[k, p, c]
            confident[k, p] = mass >= 0.5
