"""The map model: a validated :class:`Map`, its errors and the limits every format keeps."""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import ROBOT_RADIUS, TEAMS, WALL_RADIUS
from .geometry import occupancy_grid

__all__ = [
    "MAX_CELLS",
    "MAX_FILE_BYTES",
    "MAX_IMAGE_BYTES",
    "MAX_IMAGE_PIXELS",
    "Map",
    "MapError",
    "MapWarning",
    "one_line",
]

MAX_CELLS = 1000
"""Cells per side at most: a tabular Q-table over more cells is not what this is for."""
MAX_FILE_BYTES = 8 * 1024 * 1024
"""Largest map file (ASCII or YAML) read; a 1000 x 1000 ASCII map is 1 MB."""
MAX_IMAGE_BYTES = 64 * 1024 * 1024
"""Largest image file of a ROS map."""
MAX_IMAGE_PIXELS = 25_000_000
"""Largest image of a ROS map, in pixels (checked from its header, before decoding)."""


def one_line(text: str) -> str:
    """``text`` with control characters (newlines included) escaped, so that it prints as one line."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)


class MapError(ValueError):
    """A map file is missing or malformed; the message starts with the file's path and is one line."""

    def __init__(self, message: str) -> None:
        super().__init__(one_line(message))


class MapWarning(UserWarning):
    """Something in a map was accepted but changed (for example, dropped pockets)."""


@dataclass(frozen=True, eq=False)
class Map:
    """A validated map. Cells are indexed ``[x, y]`` with y growing upwards.

    Attributes:
        name: short name (the file's stem, or the ``name`` key).
        source: the file it was read from (None for maps built in code).
        width: cells along x.
        height: cells along y.
        walls: ``(N, 2, 2)`` float array of wall segment endpoints in cell units,
            the outer border included.
        solid: ``(width, height)`` bool array, cells that lie inside walls.
        occupancy: ``(width, height)`` bool array, True where a cell is a wall:
            solid, or a robot of radius ``clearance`` at its centre would touch a wall.
        spawn: ``{"pursuer": [(x, y), ...], "evader": [...]}``, free cells.
        clearance: the robot radius used to compute ``occupancy`` (walls add
            their half-thickness ``WALL_RADIUS`` to it).
        meta: format-specific extras (for ROS maps: resolution and origin).
    """

    name: str
    source: Path | None
    width: int
    height: int
    walls: np.ndarray
    solid: np.ndarray
    occupancy: np.ndarray
    spawn: dict[str, list[tuple[int, int]]]
    clearance: float = ROBOT_RADIUS
    explicit_spawn: bool = False
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def free_cells(self) -> int:
        """Number of free cells."""
        return int((~self.occupancy).sum())

    def content_hash(self) -> str:
        """SHA-256 of the map's geometry and spawn cells (not of its file)."""
        h = hashlib.sha256()
        h.update(np.array([self.width, self.height], dtype=np.int64).tobytes())
        h.update(np.ascontiguousarray(self.walls, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(self.occupancy).tobytes())
        for agent in TEAMS:
            h.update(np.array(self.spawn[agent], dtype=np.int64).tobytes())
        return h.hexdigest()

    def summary(self) -> str:
        """One line: name, size, free cells, wall segments, spawn cells."""
        return (
            f"{self.name}: {self.width}x{self.height} cells, {self.free_cells} free, "
            f"{len(self.walls)} wall segments, spawn cells: "
            f"{len(self.spawn['pursuer'])} pursuer / {len(self.spawn['evader'])} evader"
        )

    def with_clearance(self, robot_radius: float) -> Map:
        """The same map with occupancy recomputed for another robot radius."""
        if math.isclose(robot_radius, self.clearance):
            return self
        where = str(self.source) if self.source else self.name
        occupancy = occupancy_grid(self.solid, self.walls, robot_radius + WALL_RADIUS)
        spawn = {a: [c for c in cells if not occupancy[c]] for a, cells in self.spawn.items()}
        for agent in TEAMS:
            if not spawn[agent]:
                raise MapError(f"{where}: no {agent} spawn cell is free for a robot of radius {robot_radius:g}")
        return Map(
            name=self.name,
            source=self.source,
            width=self.width,
            height=self.height,
            walls=self.walls,
            solid=self.solid,
            occupancy=occupancy,
            spawn=spawn,
            clearance=robot_radius,
            explicit_spawn=self.explicit_spawn,
            meta=dict(self.meta),
        )
