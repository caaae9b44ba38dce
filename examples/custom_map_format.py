"""A map format the package does not read, in one file: an occupancy grid as CSV.

    python examples/custom_map_format.py [FILE.csv]

Each line is a row of the map, the first line the top row; ``1`` is a wall cell, ``0`` a free
one. Importing this file registers the format for ``.csv`` files, so ``load_map``, every env
and every command read them:

    pursuit-physics --plugin examples/custom_map_format.py map check my_map.csv
    pursuit-physics --plugin examples/custom_map_format.py train --map my_map.csv --episodes 300

Run as a script, it writes a small CSV map (or reads FILE.csv), loads it and prints its summary.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from pursuit_physics.maps import (
    Map,
    MapError,
    MapSource,
    border,
    build_map,
    load_map,
    raster_edges,
    register_map_format,
)


def read_csv_grid(source: MapSource, robot_radius: float) -> Map:
    """The Map of a CSV occupancy grid; a bad cell is a MapError naming its line and column."""
    rows = [line.strip() for line in source.text.splitlines() if line.strip()]
    cells = [row.split(",") for row in rows]
    width, height = len(cells[0]), len(cells)
    for line, row in enumerate(cells, start=1):
        if len(row) != width:
            raise MapError(f"{source.path}:{line}: {len(row)} cells, the first row has {width}")
        for column, value in enumerate(row, start=1):
            if value.strip() not in ("0", "1"):
                raise MapError(f"{source.path}:{line}:{column}: expected 0 or 1, got {value.strip()!r}")
    grid = np.array([[value.strip() == "1" for value in row] for row in cells])
    solid = np.ascontiguousarray(grid[::-1].T)  # cells [x, y], y growing upwards
    walls = [border(width, height), raster_edges(solid)]
    no_spawn = {"pursuer": None, "evader": None}  # robots start anywhere in the largest free region
    return build_map(source.path, source.path.stem, width, height, solid, walls, no_spawn, robot_radius, {})


register_map_format("csv_grid", (".csv",), read_csv_grid)

SAMPLE = """\
0,0,0,0,0,0,0,0
0,0,0,0,0,0,0,0
0,0,1,1,0,0,0,0
0,0,1,1,0,0,1,0
0,0,0,0,0,0,1,0
0,0,0,0,0,0,0,0
"""


def main() -> None:
    if len(sys.argv) > 1:
        print(load_map(sys.argv[1]).summary())
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "blocks.csv"
        path.write_text(SAMPLE)
        print(load_map(path).summary())


if __name__ == "__main__":
    main()
