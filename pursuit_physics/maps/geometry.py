"""Geometry of maps: borders, wall segments from cells, distances, occupancy and free regions.

Pure array functions; their cost is linear in the map's area and the length of its walls.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["border", "free_regions", "occupancy_grid", "raster_edges", "wall_distance"]


def border(width: float, height: float) -> np.ndarray:
    """The four sides of the map, ``(4, 2, 2)``."""
    corners = np.array([(0.0, 0.0), (float(width), 0.0), (float(width), float(height)), (0.0, float(height))])
    return np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)


def raster_edges(solid: np.ndarray) -> np.ndarray:
    """Edges between solid and free cells, merged into the fewest straight segments, ``(N, 2, 2)``:
    first the horizontal ones, line by line upwards, then the vertical ones, left to right."""
    # Horizontal edges on the line y = j (row j - 1 of the transposed comparison), between cells (i, j-1) and (i, j).
    line, start, stop = _runs(solid[:, :-1].T != solid[:, 1:].T)
    horizontal = np.stack([start, line + 1, stop, line + 1], axis=1)
    # Vertical edges on the line x = i, between cells (i-1, j) and (i, j).
    line, start, stop = _runs(solid[:-1, :] != solid[1:, :])
    vertical = np.stack([line + 1, start, line + 1, stop], axis=1)
    return np.concatenate([horizontal, vertical]).astype(np.float64).reshape(-1, 2, 2)


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The runs of True along each row of ``mask``: ``(row, start, stop)`` arrays, ``[start, stop)``,
    in row order, then start order."""
    padded = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    row, col = np.nonzero(np.diff(padded, axis=1))  # alternately a run's start and its stop
    return row[::2], col[::2], col[1::2]


def wall_distance(points: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Distance from each point ``(..., 2)`` to the nearest of the segments ``(N, 2, 2)``.

    Exact and simple, for tests and small inputs: it costs points x segments.
    """
    points = np.asarray(points, dtype=np.float64)
    flat = points.reshape(-1, 2)
    out = np.empty(len(flat))
    a = walls[:, 0, :]
    d = walls[:, 1, :] - a
    length2 = np.maximum((d * d).sum(axis=1), 1e-12)
    step = max(1, 2**20 // max(1, len(walls)))  # bounded memory on large maps
    for start in range(0, len(flat), step):
        p = flat[start : start + step, None, :]
        t = np.clip(((p - a) * d).sum(axis=2) / length2, 0.0, 1.0)
        closest = a + t[..., None] * d
        out[start : start + step] = np.sqrt(((p - closest) ** 2).sum(axis=2).min(axis=1))
    return out.reshape(points.shape[:-1])


_SAMPLE = 0.5
"""Spacing, in cells, of the points sampled along a wall segment to find the cells near it."""


def occupancy_grid(solid: np.ndarray, walls: np.ndarray, clearance: float) -> np.ndarray:
    """Solid cells, plus cells whose centre is closer than ``clearance`` to a wall segment.

    Only the cells around each segment are measured: points every ``_SAMPLE`` cells along
    it, and the cells within reach of each point. A cell centre closer than ``clearance``
    to the segment is closer than ``clearance + _SAMPLE / 2`` to one of those points, so no
    cell is missed, and the cost is the walls' total length, not cells x segments.
    """
    width, height = solid.shape
    near = np.zeros((width, height), dtype=bool)
    if len(walls) == 0:
        return solid.copy()
    a_all = walls[:, 0, :]
    d_all = walls[:, 1, :] - a_all
    length2_all = np.maximum((d_all * d_all).sum(axis=1), 1e-12)
    samples = np.ceil(np.sqrt((d_all * d_all).sum(axis=1)) / _SAMPLE).astype(np.int64) + 1
    reach = int(math.floor(clearance + _SAMPLE / 2 + 0.5))
    offsets = np.arange(-reach, reach + 1)
    ox, oy = (o.ravel() for o in np.meshgrid(offsets, offsets, indexing="ij"))
    budget = max(1, 2**18 // len(ox))  # sample points per chunk: bounded memory
    start = 0
    ends = np.cumsum(samples)
    while start < len(walls):
        done_before = ends[start - 1] if start else 0
        stop = max(start + 1, int(np.searchsorted(ends, done_before + budget, side="right")))
        seg = np.repeat(np.arange(start, stop), samples[start:stop])
        first = np.repeat(np.cumsum(samples[start:stop]) - samples[start:stop], samples[start:stop])
        t = (np.arange(len(seg)) - first) / np.maximum(samples[seg] - 1, 1)
        points = a_all[seg] + t[:, None] * d_all[seg]
        base = np.floor(points).astype(np.int64)
        cx = (base[:, 0:1] + ox).ravel()
        cy = (base[:, 1:2] + oy).ravel()
        pair = np.repeat(seg, len(ox))
        inside = (cx >= 0) & (cx < width) & (cy >= 0) & (cy < height)
        cx, cy, pair = cx[inside], cy[inside], pair[inside]
        # the same arithmetic as wall_distance, per (cell, segment) pair
        p = np.stack([cx + 0.5, cy + 0.5], axis=1)
        a, d = a_all[pair], d_all[pair]
        tt = np.clip(((p - a) * d).sum(axis=1) / length2_all[pair], 0.0, 1.0)
        closest = a + tt[:, None] * d
        hit = np.sqrt(((p - closest) ** 2).sum(axis=1)) < clearance - 1e-9
        near[cx[hit], cy[hit]] = True
        start = stop
    return solid | near


def free_regions(free: np.ndarray) -> np.ndarray:
    """Label the 4-connected regions of free cells (-1 for walls), numbered in the order of their
    first cell in x-major order."""
    import cv2

    count, raw = cv2.connectedComponents(free.astype(np.uint8), connectivity=4, ltype=cv2.CV_32S)
    flat = raw.ravel()  # C order of a (W, H) array is x-major
    found, first = np.unique(flat, return_index=True)
    order = np.argsort(first[found > 0], kind="stable")
    relabel = np.full(count, -1, dtype=np.int64)
    relabel[found[found > 0][order]] = np.arange(len(order))
    return relabel[raw]
