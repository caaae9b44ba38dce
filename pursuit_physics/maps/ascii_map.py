"""The ASCII map format (``.txt``): one line per row, the first line the top row (highest y).

``#`` wall, ``.`` free, ``P``/``E`` pursuer/evader spawn cells. Errors name ``line:column``.
"""

from __future__ import annotations

import numpy as np

from .build import build_map
from .geometry import border, raster_edges
from .model import MAX_CELLS, Map, MapError, one_line
from .registry import MapSource, register_map_format

__all__ = ["read_ascii"]

_ASCII_CELLS = {"#": "wall", ".": "free", "P": "pursuer", "E": "evader"}


def read_ascii(source: MapSource, robot_radius: float) -> Map:
    """The Map of an ASCII file."""
    path, text = source.path, source.text
    lines = text.splitlines()
    # Trailing blank lines are tolerated; blank lines inside are ragged rows.
    while lines and not lines[-1].strip():
        lines.pop()
    rows = [line.rstrip() for line in lines]
    width = len(rows[0])
    height = len(rows)
    if width == 0:
        raise MapError(f"{path}:1:1: empty first row")
    if width > MAX_CELLS or height > MAX_CELLS:
        raise MapError(f"{path}: map of {width}x{height} cells exceeds {MAX_CELLS} per side")
    for line_no, row in enumerate(rows, start=1):
        if len(row) != width:
            raise MapError(
                f"{path}:{line_no}:{min(len(row), width) + 1}: ragged row: {len(row)} cells, the first row has {width}"
            )
    # One code point per cell, rows top first: every check below is one array operation.
    grid = np.frombuffer("".join(rows).encode("utf-32-le"), dtype=np.uint32).reshape(height, width)
    known = np.isin(grid, [ord(c) for c in _ASCII_CELLS])
    if not known.all():
        line, col = np.argwhere(~known)[0].tolist()
        char = chr(int(grid[line, col]))
        raise MapError(f"{path}:{line + 1}:{col + 1}: unknown cell character {char!r} (expected '#', '.', 'P', 'E')")
    cells = grid[::-1].T  # [x, y] with y growing upwards
    solid = np.ascontiguousarray(cells == ord("#"))
    explicit: dict[str, list[tuple[int, int]] | None] = {}
    for agent, char in (("pursuer", "P"), ("evader", "E")):
        # in file order: rows from the top, cells from the left
        at = np.argwhere(grid == ord(char))
        found = list(zip(at[:, 1].tolist(), (height - 1 - at[:, 0]).tolist(), strict=True))
        explicit[agent] = found or None
    walls = [border(width, height), raster_edges(solid)]
    return build_map(path, one_line(path.stem), width, height, solid, walls, explicit, robot_radius, {})


register_map_format("ascii", (".txt",), read_ascii)
