"""A :class:`Map` from a format's cells and walls: occupancy at the robots' clearance and spawn cells."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import TEAMS, WALL_RADIUS
from .geometry import free_regions, occupancy_grid
from .model import Map, MapError, MapWarning, one_line

__all__ = ["build_map"]


def build_map(
    path: Path,
    name: str,
    width: int,
    height: int,
    solid: np.ndarray,
    segments: list[np.ndarray],
    explicit: dict[str, list[tuple[int, int]] | None],
    robot_radius: float,
    meta: dict[str, Any],
) -> Map:
    """The Map of a file: ``segments`` are its walls (border included), ``explicit`` its spawn cells
    per team (None: every free cell of the largest region), checked for two robots to fit and meet."""
    walls = np.concatenate([np.asarray(s, dtype=np.float64).reshape(-1, 2, 2) for s in segments])
    occupancy = occupancy_grid(solid, walls, robot_radius + WALL_RADIUS)
    free = ~occupancy
    if free.sum() < 2:
        raise MapError(f"{path}: only {int(free.sum())} free cell(s); two robots need at least 2")
    labels = free_regions(free)
    spawn: dict[str, list[tuple[int, int]]] = {}
    has_explicit = any(cells is not None for cells in explicit.values())
    if has_explicit:
        chosen: dict[str, np.ndarray] = {}
        for agent in TEAMS:
            given = explicit[agent]
            cells = np.argwhere(free) if given is None else np.array(given, dtype=np.int64).reshape(-1, 2)
            cells = cells[free[cells[:, 0], cells[:, 1]]]
            if not len(cells):
                raise MapError(f"{path}: spawn.{agent}: none of its cells is free")
            chosen[agent] = cells
        region = {agent: labels[cells[:, 0], cells[:, 1]] for agent, cells in chosen.items()}
        shared = np.intersect1d(region["pursuer"], region["evader"])
        if not len(shared):
            p, e = (tuple(chosen[a][0].tolist()) for a in TEAMS)
            raise MapError(
                f"{path}: spawn: pursuer cells (e.g. {p}) and evader cells (e.g. {e}) cannot reach each other"
            )
        for agent in TEAMS:
            kept = chosen[agent][np.isin(region[agent], shared)]
            spawn[agent] = [(x, y) for x, y in kept.tolist()]
    else:
        sizes = np.bincount(labels[labels >= 0])
        largest = int(np.argmax(sizes))
        cells = [(x, y) for x, y in np.argwhere(labels == largest).tolist()]
        if len(sizes) > 1:
            dropped = int(sizes.sum() - sizes[largest])
            warnings.warn(
                f"{one_line(str(path))}: {len(sizes) - 1} free pocket(s) of {dropped} cell(s) not connected to "
                f"the largest region ({int(sizes[largest])} cells); robots spawn only in the largest",
                MapWarning,
                stacklevel=4,  # build_map, the format's reader, load_map: the caller of load_map
            )
        if len(cells) < 2:
            raise MapError(f"{path}: the largest free region has only {len(cells)} cell; two robots need 2")
        spawn = {agent: list(cells) for agent in TEAMS}
    return Map(
        name=name,
        source=path,
        width=width,
        height=height,
        walls=walls,
        solid=solid,
        occupancy=occupancy,
        spawn=spawn,
        clearance=robot_radius,
        explicit_spawn=has_explicit,
        meta=meta,
    )
