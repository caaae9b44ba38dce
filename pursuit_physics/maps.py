"""Maps: files to a validated :class:`Map` (size, wall segments, occupancy, spawn cells).

One world unit is one grid cell, as in the paper. Three formats are read:

* ASCII ``.txt``: one line per row, the first line is the top row (highest y);
  ``#`` wall, ``.`` free, ``P``/``E`` pursuer/evader spawn cells.
* YAML ``.yaml``/``.yml``: ``size``, ``walls`` (polylines), ``blocks``
  (rectangles), optional ``spawn`` rectangles per agent.
* ROS map_server YAML (a YAML file with an ``image`` key): a PGM or PNG image
  with ``resolution``, ``origin``, ``negate``, ``occupied_thresh`` and
  ``free_thresh``, turned into a grid of square cells.

Every fault raises :class:`MapError` whose message starts with the file's path
and says where: ``line:column`` for ASCII, the key path for YAML.

Loading is bounded for any bytes at any path: only regular files are read, files
and maps have size limits (``MAX_FILE_BYTES``, ``MAX_IMAGE_BYTES``,
``MAX_IMAGE_PIXELS``, ``MAX_CELLS``), YAML may not use tags and is bounded in
nesting and in nodes after alias expansion, and every step costs time and
memory linear in the map's area and the length of its walls.
"""

from __future__ import annotations

import difflib
import hashlib
import io
import math
import os
import reprlib
import stat
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .constants import ROBOT_RADIUS, TEAMS, WALL_RADIUS

__all__ = [
    "MAX_CELLS",
    "MAX_FILE_BYTES",
    "MAX_IMAGE_BYTES",
    "MAX_IMAGE_PIXELS",
    "Map",
    "MapError",
    "MapWarning",
    "bundled_maps",
    "load_map",
    "maps_dir",
    "wall_distance",
]

_MAP_SUFFIXES = (".txt", ".yaml", ".yml")
_ASCII_CELLS = {"#": "wall", ".": "free", "P": "pursuer", "E": "evader"}
_YAML_KEYS = ("size", "walls", "blocks", "spawn", "name")
_ROS_KEYS = (
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
    "grid",
    "spawn",
    "name",
)
MAX_CELLS = 1000
"""Cells per side at most: a tabular Q-table over more cells is not what this is for."""
MAX_FILE_BYTES = 8 * 1024 * 1024
"""Largest map file (ASCII or YAML) read; a 1000 x 1000 ASCII map is 1 MB."""
MAX_IMAGE_BYTES = 64 * 1024 * 1024
"""Largest image file of a ROS map."""
MAX_IMAGE_PIXELS = 25_000_000
"""Largest image of a ROS map, in pixels (checked from its header, before decoding)."""
_YAML_MAX_DEPTH = 16
"""Nesting of YAML collections, aliases expanded (a map file needs 3)."""
_YAML_MAX_NODES = 2_000_000
"""YAML nodes after alias expansion (a billion-laughs document expands far past this)."""
_MAX_NUMBER = 2.0**53
"""Numbers in map files beyond this magnitude are refused (no arbitrary-precision integers reach floats)."""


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
        occupancy = _occupancy(self.solid, self.walls, robot_radius + WALL_RADIUS)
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


# --------------------------------------------------------------------------- lookup


def maps_dir() -> Path:
    """The folder of bundled maps (inside the installed package, or the checkout's ``maps/``)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "bundled_maps", here.parent / "maps"):
        if candidate.is_dir():
            return candidate
    return here / "bundled_maps"


def bundled_maps() -> list[str]:
    """Names of the bundled maps, sorted."""
    folder = maps_dir()
    if not folder.is_dir():
        return []
    return sorted({p.stem for p in folder.iterdir() if p.suffix in _MAP_SUFFIXES})


def _resolve(path_or_name: str | Path) -> Path:
    path = Path(path_or_name)
    if path.suffix in _MAP_SUFFIXES or path.exists() or len(path.parts) > 1:
        try:
            info = path.stat()  # follows links: what is read is what counts
        except FileNotFoundError:
            raise MapError(f"{path}: no such map file") from None
        except OSError as exc:
            raise MapError(f"{path}: cannot read: {exc.strerror or exc}") from None
        if stat.S_ISDIR(info.st_mode):
            raise MapError(f"{path}: is a folder, not a map file")
        if path.suffix not in _MAP_SUFFIXES:
            raise MapError(f"{path}: unknown map format {path.suffix!r} (expected .txt, .yaml or .yml)")
        return path
    name = str(path_or_name)
    folder = maps_dir()
    for suffix in (".txt", ".yaml", ".yml"):
        candidate = folder / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    names = bundled_maps()
    hint = difflib.get_close_matches(name, names, n=1)
    more = f"; did you mean '{hint[0]}'?" if hint else ""
    raise MapError(f"{name}: no such map file or bundled map (bundled: {', '.join(names)}){more}")


def load_map(path_or_name: str | Path, robot_radius: float = ROBOT_RADIUS) -> Map:
    """Load a map from a file path or a bundled map name.

    Args:
        path_or_name: a ``.txt`` or ``.yaml``/``.yml`` file, or the name of a bundled map.
        robot_radius: the clearance a free cell must have from every wall.

    Raises:
        MapError: the file is missing, not a regular file, too large or malformed; the
            one-line message names the file and the place.
    """
    path = _resolve(path_or_name)
    text = _read_text(path)
    if path.suffix == ".txt":
        return _parse_ascii(path, text, robot_radius)
    return _parse_yaml(path, text, robot_radius)


_FILE_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a named pipe"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _read_file(path: Path, limit: int, what: str) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; anything else is a MapError.

    The type is checked before the file is opened (a named pipe would block the open, a
    device would never end) and again on the open file, and no more than ``limit + 1``
    bytes are ever read.
    """

    def check(info: os.stat_result) -> None:
        if not stat.S_ISREG(info.st_mode):
            kind = next((name for test, name in _FILE_KINDS if test(info.st_mode)), "not a regular file")
            raise MapError(f"{path}: is {kind}, not a {what}")
        if info.st_size > limit:
            raise MapError(f"{path}: {info.st_size} bytes, more than the {what} limit of {limit} bytes")

    try:
        check(path.stat())
        with open(path, "rb") as f:
            check(os.fstat(f.fileno()))
            raw = f.read(limit + 1)
    except OSError as exc:
        raise MapError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > limit:  # it grew while being read
        raise MapError(f"{path}: more than the {what} limit of {limit} bytes")
    return raw


def _read_text(path: Path) -> str:
    raw = _read_file(path, MAX_FILE_BYTES, "map file")
    if b"\x00" in raw:
        raise MapError(f"{path}: binary content (a NUL byte), not a text map")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    text = text.removeprefix("\ufeff")  # a byte-order mark is not content
    if not text.strip():
        raise MapError(f"{path}: empty map file")
    return text


# --------------------------------------------------------------------------- ASCII


def _parse_ascii(path: Path, text: str, robot_radius: float) -> Map:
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
    walls = [_border(width, height), _raster_edges(solid)]
    return _finish(path, one_line(path.stem), width, height, solid, walls, explicit, robot_radius, {})


def _border(width: float, height: float) -> np.ndarray:
    """The four sides of the map, ``(4, 2, 2)``."""
    corners = np.array([(0.0, 0.0), (float(width), 0.0), (float(width), float(height)), (0.0, float(height))])
    return np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)


def _raster_edges(solid: np.ndarray) -> np.ndarray:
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


# --------------------------------------------------------------------------- YAML


def _load_yaml(path: Path, text: str) -> Any:
    """Parse YAML into plain data, refusing what a map never needs and a hostile file uses.

    A first pass over the parser's events (iterative, so any nesting is safe to scan)
    refuses tags (``!!int``, ``!!timestamp``, ``!custom``) and collections nested deeper
    than ``_YAML_MAX_DEPTH``; the composed node graph is then measured with its aliases
    expanded, so an alias bomb is refused before anything is built from it.
    """
    import yaml

    loader_class = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

    def at(mark: Any) -> str:
        return f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)

    try:
        depth = events = 0
        for event in yaml.parse(text, Loader=loader_class):
            events += 1
            if events > _YAML_MAX_NODES:
                raise MapError(f"{at(event.start_mark)}: more than {_YAML_MAX_NODES} YAML nodes")
            if getattr(event, "tag", None) is not None:
                raise MapError(f"{at(event.start_mark)}: YAML tags such as {event.tag!r} are not allowed in maps")
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > _YAML_MAX_DEPTH:
                    raise MapError(f"{at(event.start_mark)}: YAML nested deeper than {_YAML_MAX_DEPTH} levels")
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        loader = loader_class(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _check_yaml_size(path, node)
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise MapError(f"{at(mark)}: YAML syntax error: {problem}") from None
    except (ValueError, TypeError, OverflowError, RecursionError) as exc:
        if isinstance(exc, MapError):
            raise
        # a value PyYAML accepted but cannot build (a 5,000-digit integer, a 13th month)
        detail = str(exc).split(";")[0][:100]
        raise MapError(f"{path}: unreadable YAML value ({detail})") from None


def _check_yaml_size(path: Path, root: Any) -> None:
    """Refuse a node graph that expands (aliases followed) past the node or depth limit, or loops."""
    import yaml

    def children(node: Any) -> list[Any]:
        if isinstance(node, yaml.SequenceNode):
            return list(node.value)
        if isinstance(node, yaml.MappingNode):
            return [part for pair in node.value for part in pair]
        return []

    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[Any, bool]] = [(root, False)]
    while stack:  # iterative post-order walk: memoized, so shared (aliased) nodes cost once
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            kids = children(node)
            size[key] = 1 + sum(size[id(c)] for c in kids)
            depth[key] = 1 + max((depth[id(c)] for c in kids), default=0)
            if size[key] > _YAML_MAX_NODES:
                raise MapError(f"{path}: YAML aliases expand to more than {_YAML_MAX_NODES} nodes")
            if depth[key] > _YAML_MAX_DEPTH + 1:
                raise MapError(f"{path}: YAML aliases nest deeper than {_YAML_MAX_DEPTH} levels")
            continue
        if key in size:
            continue
        if key in on_path:
            raise MapError(f"{path}: a YAML alias refers to a collection that contains it")
        on_path.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children(node) if id(c) not in size)


def _parse_yaml(path: Path, text: str, robot_radius: float) -> Map:
    data = _load_yaml(path, text)
    if not isinstance(data, dict):
        raise MapError(f"{path}: expected a mapping of keys at the top level, got {_kind(data)}")
    if "image" in data:
        return _parse_ros(path, data, robot_radius)
    _check_keys(path, "", data, _YAML_KEYS, required=("size",))
    width, height = _size(path, data["size"])
    solid = np.zeros((width, height), dtype=bool)
    extra_segments: list[tuple[tuple[float, float], tuple[float, float]]] = []
    blocks = _list(path, "blocks", data.get("blocks", []))
    for i, block in enumerate(blocks):
        x, y, w, h = _numbers(path, f"blocks[{i}]", block, 4)
        if w <= 0 or h <= 0:
            raise MapError(f"{path}: blocks[{i}]: width and height must be positive, got {w}, {h}")
        if x < 0 or y < 0 or x + w > width or y + h > height:
            raise MapError(
                f"{path}: blocks[{i}]: block [{_fmt(x)}, {_fmt(y)}, {_fmt(w)}, {_fmt(h)}] "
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
    polylines = _list(path, "walls", data.get("walls", []))
    for i, line in enumerate(polylines):
        points = _list(path, f"walls[{i}]", line)
        if len(points) < 2:
            raise MapError(f"{path}: walls[{i}]: a polyline needs at least 2 points, got {len(points)}")
        pts = [_numbers(path, f"walls[{i}][{j}]", p, 2) for j, p in enumerate(points)]
        for j, (px, py) in enumerate(pts):
            if not (0 <= px <= width and 0 <= py <= height):
                raise MapError(
                    f"{path}: walls[{i}][{j}]: point [{_fmt(px)}, {_fmt(py)}] lies outside the {width}x{height} map"
                )
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            if a != b:
                extra_segments.append((tuple(a), tuple(b)))
    walls = [_border(width, height), _raster_edges(solid), np.array(extra_segments).reshape(-1, 2, 2)]
    explicit = _yaml_spawn(path, data.get("spawn"), width, height)
    name = _name(path, data)
    return _finish(path, name, width, height, solid, walls, explicit, robot_radius, {})


def _yaml_spawn(path: Path, spawn: Any, width: int, height: int) -> dict[str, list[tuple[int, int]] | None]:
    explicit: dict[str, list[tuple[int, int]] | None] = {a: None for a in TEAMS}
    if spawn is None:
        return explicit
    if not isinstance(spawn, dict):
        raise MapError(f"{path}: spawn: expected a mapping with 'pursuer' and 'evader', got {_kind(spawn)}")
    _check_keys(path, "spawn.", spawn, TEAMS)
    for agent, rects in spawn.items():
        mask = np.zeros((width, height), dtype=bool)  # overlapping rectangles cost their area once
        for i, rect in enumerate(_list(path, f"spawn.{agent}", rects)):
            x, y, w, h = _numbers(path, f"spawn.{agent}[{i}]", rect, 4)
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


def _parse_ros(path: Path, data: dict[str, Any], robot_radius: float) -> Map:
    _check_keys(path, "", data, _ROS_KEYS, required=("image", "resolution", "origin"))
    image_name = data["image"]
    if not isinstance(image_name, str) or not image_name:
        raise MapError(f"{path}: image: expected a file name, got {_kind(image_name)}")
    image_path = (path.parent / image_name) if not Path(image_name).is_absolute() else Path(image_name)
    if not image_path.exists():
        raise MapError(f"{path}: image: no such image file {image_path}")
    resolution = _number(path, "resolution", data["resolution"])
    if resolution <= 0:
        raise MapError(f"{path}: resolution: must be positive, got {_fmt(resolution)}")
    origin = _numbers(path, "origin", data["origin"], 3)
    negate = data.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{path}: negate: expected 0 or 1, got {negate!r}")
    occupied = _number(path, "occupied_thresh", data.get("occupied_thresh", 0.65))
    free = _number(path, "free_thresh", data.get("free_thresh", 0.196))
    if not (0.0 <= free < occupied <= 1.0):
        raise MapError(
            f"{path}: free_thresh/occupied_thresh: need 0 <= free_thresh < occupied_thresh <= 1, "
            f"got {_fmt(free)} and {_fmt(occupied)}"
        )
    mode = data.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise MapError(f"{path}: mode: expected 'trinary', 'scale' or 'raw', got {mode!r}")
    try:
        image = _read_image(image_path)
    except MapError as exc:
        raise MapError(f"{path}: image: {exc}") from None
    rows, cols = image.shape
    if "grid" in data:
        width, height = _size(path, data["grid"], key="grid")
    else:
        cells_per_px = 20.0 / max(rows, cols)
        width = max(1, round(cols * cells_per_px))
        height = max(1, round(rows * cells_per_px))
    if width > cols or height > rows:
        raise MapError(f"{path}: grid: {width}x{height} cells exceed the {cols}x{rows} pixel image")
    value = image.astype(np.float64) / 255.0
    p_occupied = value if negate else 1.0 - value
    # A cell is a wall when any of its pixels is occupied or unknown (not clearly free).
    blocked = p_occupied >= free
    col_cell = np.minimum((np.arange(cols) * width) // cols, width - 1)
    row_cell = np.minimum((np.arange(rows) * height) // rows, height - 1)
    solid = np.zeros((width, height), dtype=bool)
    rr, cc = np.nonzero(blocked)
    solid[col_cell[cc], height - 1 - row_cell[rr]] = True
    walls = [_border(width, height), _raster_edges(solid)]
    explicit = _yaml_spawn(path, data.get("spawn"), width, height)
    meta = {
        "image": str(image_path),
        "resolution": resolution,
        "origin": list(origin),
        "cell_size_m": resolution * cols / width,
    }
    return _finish(path, _name(path, data), width, height, solid, walls, explicit, robot_radius, meta)


def _read_image(image_path: Path) -> np.ndarray:
    """A PGM or PNG image as 8-bit grey levels ``(rows, cols)``; its size is checked from the header
    before any pixel is decoded. Pillow raises on a bad file instead of printing (libpng does)."""
    from PIL import Image, UnidentifiedImageError

    raw = _read_file(image_path, MAX_IMAGE_BYTES, "map image")
    try:
        with Image.open(io.BytesIO(raw), formats=["PNG", "PPM"]) as image:
            cols, rows = image.size
            if cols * rows > MAX_IMAGE_PIXELS:
                raise MapError(f"{image_path}: {cols}x{rows} pixels, more than the limit of {MAX_IMAGE_PIXELS}")
            if cols * rows == 0:
                raise MapError(f"{image_path}: an empty image")
            image.load()
            if image.mode in ("I", "I;16", "I;16B", "I;16L", "I;16N"):  # 16-bit grey: keep the top 8 bits
                grey = (np.asarray(image, dtype=np.int64) >> 8).clip(0, 255).astype(np.uint8)
            else:
                grey = np.asarray(image.convert("L"), dtype=np.uint8)
    except MapError:
        raise
    except Image.DecompressionBombError:
        raise MapError(f"{image_path}: more pixels than the limit of {MAX_IMAGE_PIXELS}") from None
    except UnidentifiedImageError:
        raise MapError(f"{image_path} is not a readable PGM or PNG image (unknown format)") from None
    except (OSError, ValueError, SyntaxError, EOFError) as exc:
        detail = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
        raise MapError(f"{image_path} is not a readable PGM or PNG image ({detail})") from None
    return grey


def _check_keys(
    path: Path, prefix: str, data: dict[Any, Any], allowed: tuple[str, ...], required: tuple[str, ...] = ()
) -> None:
    for key in data:
        if key not in allowed:
            hint = difflib.get_close_matches(str(key), allowed, n=1)
            more = f"; did you mean '{hint[0]}'?" if hint else f" (expected one of: {', '.join(allowed)})"
            raise MapError(f"{path}: {prefix}{key}: unknown key{more}")
    for key in required:
        if key not in data:
            raise MapError(f"{path}: {prefix}{key}: required key is missing")


def _name(path: Path, data: dict[str, Any]) -> str:
    if "name" not in data:
        return one_line(path.stem)
    name = data["name"]
    if not isinstance(name, str) or not name or not name.isprintable() or len(name) > 100:
        raise MapError(f"{path}: name: expected one line of printable text (1-100 characters), got {_kind(name)}")
    return name


_REPR = reprlib.Repr()  # bounded: a value shown in an error may be a huge list
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 2, 4, 4, 40, 40, 40


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    return f"{type(value).__name__} {_REPR.repr(value)}"[:80]


def _fmt(value: float) -> str:
    return f"{value:g}"


def _list(path: Path, key: str, value: Any) -> list[Any]:
    if value is None:
        return []
    if not isinstance(value, list):
        raise MapError(f"{path}: {key}: expected a list, got {_kind(value)}")
    return value


def _number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(f"{path}: {key}: expected a number, got {_kind(value)}")
    if isinstance(value, int) and abs(value) > _MAX_NUMBER:  # before float(), which overflows
        raise MapError(f"{path}: {key}: number too large ({len(str(abs(value)))} digits)")
    if not math.isfinite(value) or abs(value) > _MAX_NUMBER:
        raise MapError(f"{path}: {key}: expected a finite number of moderate size, got {_kind(value)}")
    return float(value)


def _numbers(path: Path, key: str, value: Any, count: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != count:
        raise MapError(f"{path}: {key}: expected a list of {count} numbers, got {_kind(value)}")
    return tuple(_number(path, f"{key}[{i}]", v) for i, v in enumerate(value))


def _size(path: Path, value: Any, key: str = "size") -> tuple[int, int]:
    w, h = _numbers(path, key, value, 2)
    for i, v in enumerate((w, h)):
        if not v.is_integer() or v < 1:
            raise MapError(f"{path}: {key}[{i}]: expected a positive whole number of cells, got {_fmt(v)}")
        if v > MAX_CELLS:
            raise MapError(f"{path}: {key}[{i}]: {int(v)} cells exceed the limit of {MAX_CELLS}")
    return int(w), int(h)


# --------------------------------------------------------------------------- shared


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


def _occupancy(solid: np.ndarray, walls: np.ndarray, clearance: float) -> np.ndarray:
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


def _components(free: np.ndarray) -> np.ndarray:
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


def _finish(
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
    walls = np.concatenate([np.asarray(s, dtype=np.float64).reshape(-1, 2, 2) for s in segments])
    occupancy = _occupancy(solid, walls, robot_radius + WALL_RADIUS)
    free = ~occupancy
    if free.sum() < 2:
        raise MapError(f"{path}: only {int(free.sum())} free cell(s); two robots need at least 2")
    labels = _components(free)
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
                stacklevel=3,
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
