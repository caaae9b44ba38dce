"""The YAML map format (``.yaml``/``.yml``): ``size``, ``walls`` (polylines), ``blocks`` (rectangles),
optional ``spawn`` rectangles per team, optional ``name``. Errors name the key path.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import TEAMS
from .build import build_map
from .checks import check_keys, describe, fmt, list_of, map_name, numbers, size
from .geometry import border, raster_edges
from .model import Map, MapError
from .registry import MapSource, register_map_format

__all__ = ["read_yaml", "spawn_cells"]

_YAML_KEYS = ("size", "walls", "blocks", "spawn", "name")


def read_yaml(source: MapSource, robot_radius: float) -> Map:
    """The Map of a YAML map file."""
    path, data = source.path, source.mapping()
    check_keys(path, "", data, _YAML_KEYS, required=("size",))
    width, height = size(path, data["size"])
    solid = np.zeros((width, height), dtype=bool)
    extra_segments: list[tuple[tuple[float, float], tuple[float, float]]] = []
    blocks = list_of(path, "blocks", data.get("blocks", []))
    for i, block in enumerate(blocks):
        x, y, w, h = numbers(path, f"blocks[{i}]", block, 4)
        if w <= 0 or h <= 0:
            raise MapError(f"{path}: blocks[{i}]: width and height must be positive, got {w}, {h}")
        if x < 0 or y < 0 or x + w > width or y + h > height:
            raise MapError(
                f"{path}: blocks[{i}]: block [{fmt(x)}, {fmt(y)}, {fmt(w)}, {fmt(h)}] "
                f"lies outside the {width}x{height} map"
            )
        if all(float(v).is_integer() for v in (x, y, w, h)):
            solid[int(x) : int(x + w), int(y) : int(y + h)] = True
        else:
            # Off-grid blocks: their outline is the wall; cells whose centre is inside are solid.
            corners = [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]
            extra_segments += [(corners[k], corners[(k + 1) % 4]) for k in range(4)]
            # only the cells under the block are looked at: cost in its area, not the map's
            x0, x1 = int(math.floor(x)), int(math.ceil(x + w))
            y0, y1 = int(math.floor(y)), int(math.ceil(y + h))
            cx = np.arange(x0, x1)[:, None] + 0.5
            cy = np.arange(y0, y1)[None, :] + 0.5
            solid[x0:x1, y0:y1] |= (cx > x) & (cx < x + w) & (cy > y) & (cy < y + h)
    polylines = list_of(path, "walls", data.get("walls", []))
    for i, line in enumerate(polylines):
        points = list_of(path, f"walls[{i}]", line)
        if len(points) < 2:
            raise MapError(f"{path}: walls[{i}]: a polyline needs at least 2 points, got {len(points)}")
        pts = [numbers(path, f"walls[{i}][{j}]", p, 2) for j, p in enumerate(points)]
        for j, (px, py) in enumerate(pts):
            if not (0 <= px <= width and 0 <= py <= height):
                raise MapError(
                    f"{path}: walls[{i}][{j}]: point [{fmt(px)}, {fmt(py)}] lies outside the {width}x{height} map"
                )
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            if a != b:
                extra_segments.append((tuple(a), tuple(b)))
    walls = [border(width, height), raster_edges(solid), np.array(extra_segments).reshape(-1, 2, 2)]
    explicit = spawn_cells(path, data.get("spawn"), width, height)
    name = map_name(path, data)
    return build_map(path, name, width, height, solid, walls, explicit, robot_radius, {})


def spawn_cells(path: Path, spawn: Any, width: int, height: int) -> dict[str, list[tuple[int, int]] | None]:
    """The ``spawn`` key's cells per team (None for a team it does not name), from whole-cell rectangles."""
    explicit: dict[str, list[tuple[int, int]] | None] = {a: None for a in TEAMS}
    if spawn is None:
        return explicit
    if not isinstance(spawn, dict):
        raise MapError(f"{path}: spawn: expected a mapping with 'pursuer' and 'evader', got {describe(spawn)}")
    check_keys(path, "spawn.", spawn, TEAMS)
    for agent, rects in spawn.items():
        mask = np.zeros((width, height), dtype=bool)  # overlapping rectangles cost their area once
        for i, rect in enumerate(list_of(path, f"spawn.{agent}", rects)):
            x, y, w, h = numbers(path, f"spawn.{agent}[{i}]", rect, 4)
            if not all(float(v).is_integer() for v in (x, y, w, h)) or w <= 0 or h <= 0:
                raise MapError(
                    f"{path}: spawn.{agent}[{i}]: expected whole cells [x, y, width, height] "
                    "with positive width and height"
                )
            if x < 0 or y < 0 or x + w > width or y + h > height:
                raise MapError(f"{path}: spawn.{agent}[{i}]: rectangle lies outside the {width}x{height} map")
            mask[int(x) : int(x + w), int(y) : int(y + h)] = True
        explicit[agent] = [(int(cx), int(cy)) for cx, cy in np.argwhere(mask).tolist()]  # sorted by (x, y)
    return explicit


register_map_format("yaml", (".yaml", ".yml"), read_yaml)
