"""Regenerate the bundled maps in ``maps/`` (run from the repository root).

The maps are small text files and are committed; this script documents how they
were made and remakes them identically (the maze uses a fixed seed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent.parent / "maps"


def write_ascii(name: str, solid: np.ndarray, marks: dict[tuple[int, int], str] | None = None) -> None:
    """Write a ``(width, height)`` bool grid as ASCII, top row first."""
    width, height = solid.shape
    marks = marks or {}
    lines = []
    for y in range(height - 1, -1, -1):
        lines.append("".join(marks.get((x, y), "#" if solid[x, y] else ".") for x in range(width)))
    (OUT / f"{name}.txt").write_text("\n".join(lines) + "\n")


def paper() -> np.ndarray:
    solid = np.zeros((20, 20), dtype=bool)
    for x0 in (0, 10):
        for y0 in (0, 10):
            solid[x0 : x0 + 5, y0 : y0 + 5] = True
    return solid


def rooms() -> np.ndarray:
    """Four rooms of a 20 x 20 square, joined by two-cell doorways."""
    solid = np.zeros((20, 20), dtype=bool)
    solid[9:11, :] = True
    solid[:, 9:11] = True
    for y in (4, 5, 14, 15):  # doorways through the vertical wall
        solid[9:11, y] = False
    for x in (4, 5, 14, 15):  # doorways through the horizontal wall
        solid[x, 9:11] = False
    return solid


def maze(width: int = 21, height: int = 21, seed: int = 7) -> np.ndarray:
    """A perfect maze with one-cell corridors (depth-first carving)."""
    rng = np.random.default_rng(seed)
    solid = np.ones((width, height), dtype=bool)
    stack = [(1, 1)]
    solid[1, 1] = False
    while stack:
        x, y = stack[-1]
        options = [
            (dx, dy)
            for dx, dy in ((2, 0), (-2, 0), (0, 2), (0, -2))
            if 0 < x + dx < width - 1 and 0 < y + dy < height - 1 and solid[x + dx, y + dy]
        ]
        if not options:
            stack.pop()
            continue
        dx, dy = options[rng.integers(len(options))]
        solid[x + dx // 2, y + dy // 2] = False
        solid[x + dx, y + dy] = False
        stack.append((x + dx, y + dy))
    # The outer ring of the grid is solid; drop it, the map's border is a wall anyway.
    return solid[1:-1, 1:-1]


def floorplan() -> None:
    """A ROS map_server floor plan: 200 x 160 px at 5 cm, two rooms and a hall."""
    rows, cols = 160, 200
    img = np.full((rows, cols), 254, dtype=np.uint8)  # free
    img[:, :3] = img[:, -3:] = 0
    img[:3, :] = img[-3:, :] = 0
    img[:90, 97:103] = 0  # wall between the two rooms
    img[40:60, 97:103] = 254  # door
    img[87:93, :] = 0  # wall between rooms and hall
    img[87:93, 30:50] = 254  # doors
    img[87:93, 150:170] = 254
    img[120:140, 60:80] = 0  # a cabinet in the hall
    img[130:160, 180:200] = 205  # unknown corner (unmapped)
    header = f"P5\n# pursuit_physics floorplan\n{cols} {rows}\n255\n".encode()
    (OUT / "floorplan.pgm").write_bytes(header + img.tobytes())
    (OUT / "floorplan.yaml").write_text(
        "# ROS map_server map: two rooms above a hall, 10 m x 8 m at 5 cm per pixel.\n"
        "image: floorplan.pgm\n"
        "resolution: 0.05\n"
        "origin: [0.0, 0.0, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
    )


def main() -> None:
    OUT.mkdir(exist_ok=True)
    write_ascii("paper", paper())
    (OUT / "paper.yaml").write_text(
        "# The paper's map: four solid 5 x 5 blocks in a closed 20 x 20 square.\n"
        "size: [20, 20]\n"
        "blocks:\n"
        "  - [0, 0, 5, 5]\n"
        "  - [0, 10, 5, 5]\n"
        "  - [10, 0, 5, 5]\n"
        "  - [10, 10, 5, 5]\n"
    )
    (OUT / "open.yaml").write_text("# An open 20 x 20 field: only the border.\nsize: [20, 20]\n")
    write_ascii("rooms", rooms())
    write_ascii("maze", maze())
    small = np.zeros((10, 10), dtype=bool)
    small[3:7, 4:6] = True
    write_ascii("small", small, {(0, 0): "P", (1, 0): "P", (9, 9): "E", (8, 9): "E"})
    floorplan()


if __name__ == "__main__":
    main()
