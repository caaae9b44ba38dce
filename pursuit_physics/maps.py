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
"""

from __future__ import annotations

import difflib
import hashlib
import math
import warnings
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .constants import AGENTS, ROBOT_RADIUS, WALL_RADIUS

__all__ = [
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
_MAX_CELLS = 1000  # per side: a tabular Q-table over more cells is not what this is for


class MapError(ValueError):
    """A map file is missing or malformed; the message starts with the file's path."""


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
        for agent in AGENTS:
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
        for agent in AGENTS:
            if not spawn[agent]:
                raise MapError(f"{where}: no {agent} spawn cell is free for a robot of radius {robot_radius}")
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
        if not path.exists():
            raise MapError(f"{path}: no such map file")
        if path.is_dir():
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
        MapError: the file is missing or malformed; the message names the file and place.
    """
    path = _resolve(path_or_name)
    text = _read_text(path)
    if path.suffix == ".txt":
        return _parse_ascii(path, text, robot_radius)
    return _parse_yaml(path, text, robot_radius)


def _read_text(path: Path) -> str:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MapError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if b"\x00" in raw:
        raise MapError(f"{path}: binary content (a NUL byte), not a text map")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    if not text.strip():
        raise MapError(f"{path}: empty map file")
    return text.lstrip("\ufeff")


# --------------------------------------------------------------------------- ASCII


def _parse_ascii(path: Path, text: str, robot_radius: float) -> Map:
    lines = text.splitlines()
    # Trailing blank lines are tolerated; blank lines inside are ragged rows.
    while lines and not lines[-1].strip():
        lines.pop()
    rows = [line.rstrip("\r") for line in lines]
    width = len(rows[0].rstrip())
    height = len(rows)
    if width == 0:
        raise MapError(f"{path}:1:1: empty first row")
    if width > _MAX_CELLS or height > _MAX_CELLS:
        raise MapError(f"{path}: map of {width}x{height} cells exceeds {_MAX_CELLS} per side")
    solid = np.zeros((width, height), dtype=bool)
    spawn: dict[str, list[tuple[int, int]]] = {a: [] for a in AGENTS}
    for line_no, row in enumerate(rows, start=1):
        row = row.rstrip()
        if len(row) != width:
            raise MapError(
                f"{path}:{line_no}:{min(len(row), width) + 1}: ragged row: {len(row)} cells, the first row has {width}"
            )
        y = height - line_no
        for col, char in enumerate(row, start=1):
            kind = _ASCII_CELLS.get(char)
            if kind is None:
                raise MapError(f"{path}:{line_no}:{col}: unknown cell character {char!r} (expected '#', '.', 'P', 'E')")
            x = col - 1
            if kind == "wall":
                solid[x, y] = True
            elif kind in spawn:
                spawn[kind].append((x, y))
    walls = _border(width, height) + _raster_edges(solid)
    explicit = {a: (cells if cells else None) for a, cells in spawn.items()}
    return _finish(path, path.stem, width, height, solid, walls, explicit, robot_radius, {})


def _border(width: float, height: float) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    corners = [(0.0, 0.0), (float(width), 0.0), (float(width), float(height)), (0.0, float(height))]
    return [(corners[i], corners[(i + 1) % 4]) for i in range(4)]


def _raster_edges(solid: np.ndarray) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """Edges between solid and free cells, merged into the fewest straight segments."""
    width, height = solid.shape
    segments: list[tuple[tuple[float, float], tuple[float, float]]] = []
    # Horizontal edges on the line y = j, between cells (i, j-1) and (i, j).
    for j in range(1, height):
        boundary = solid[:, j - 1] != solid[:, j]
        for start, stop in _runs(boundary):
            segments.append(((float(start), float(j)), (float(stop), float(j))))
    # Vertical edges on the line x = i, between cells (i-1, j) and (i, j).
    for i in range(1, width):
        boundary = solid[i - 1, :] != solid[i, :]
        for start, stop in _runs(boundary):
            segments.append(((float(i), float(start)), (float(i), float(stop))))
    return segments


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges where ``mask`` is True."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    changes = np.flatnonzero(np.diff(padded))
    return list(zip(changes[::2].tolist(), changes[1::2].tolist(), strict=True))


# --------------------------------------------------------------------------- YAML


def _parse_yaml(path: Path, text: str, robot_radius: float) -> Map:
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else str(path)
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise MapError(f"{where}: YAML syntax error: {problem}") from None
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
            cx = np.arange(width)[:, None] + 0.5
            cy = np.arange(height)[None, :] + 0.5
            solid |= (cx > x) & (cx < x + w) & (cy > y) & (cy < y + h)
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
    walls = _border(width, height) + _raster_edges(solid) + extra_segments
    explicit = _yaml_spawn(path, data.get("spawn"), width, height)
    name = _name(path, data)
    return _finish(path, name, width, height, solid, walls, explicit, robot_radius, {})


def _yaml_spawn(path: Path, spawn: Any, width: int, height: int) -> dict[str, list[tuple[int, int]] | None]:
    explicit: dict[str, list[tuple[int, int]] | None] = {a: None for a in AGENTS}
    if spawn is None:
        return explicit
    if not isinstance(spawn, dict):
        raise MapError(f"{path}: spawn: expected a mapping with 'pursuer' and 'evader', got {_kind(spawn)}")
    _check_keys(path, "spawn.", spawn, AGENTS)
    for agent, rects in spawn.items():
        cells: list[tuple[int, int]] = []
        for i, rect in enumerate(_list(path, f"spawn.{agent}", rects)):
            x, y, w, h = _numbers(path, f"spawn.{agent}[{i}]", rect, 4)
            if not all(float(v).is_integer() for v in (x, y, w, h)) or w <= 0 or h <= 0:
                raise MapError(
                    f"{path}: spawn.{agent}[{i}]: expected whole cells [x, y, width, height] "
                    "with positive width and height"
                )
            if x < 0 or y < 0 or x + w > width or y + h > height:
                raise MapError(f"{path}: spawn.{agent}[{i}]: rectangle lies outside the {width}x{height} map")
            cells += [(cx, cy) for cx in range(int(x), int(x + w)) for cy in range(int(y), int(y + h))]
        explicit[agent] = sorted(set(cells))
    return explicit


def _parse_ros(path: Path, data: dict[str, Any], robot_radius: float) -> Map:
    _check_keys(path, "", data, _ROS_KEYS, required=("image", "resolution", "origin"))
    image_name = data["image"]
    if not isinstance(image_name, str) or not image_name:
        raise MapError(f"{path}: image: expected a file name, got {_kind(image_name)}")
    image_path = (path.parent / image_name) if not Path(image_name).is_absolute() else Path(image_name)
    if not image_path.is_file():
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
    image = _read_image(image_path)
    if image is None or image.size == 0:
        raise MapError(f"{path}: image: {image_path} is not a readable PGM or PNG image")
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
    walls = _border(width, height) + _raster_edges(solid)
    explicit = _yaml_spawn(path, data.get("spawn"), width, height)
    meta = {
        "image": str(image_path),
        "resolution": resolution,
        "origin": list(origin),
        "cell_size_m": resolution * cols / width,
    }
    return _finish(path, _name(path, data), width, height, solid, walls, explicit, robot_radius, meta)


def _read_image(image_path: Path) -> np.ndarray | None:
    import cv2

    try:
        data = np.frombuffer(image_path.read_bytes(), dtype=np.uint8)
    except OSError:
        return None
    previous = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)  # we report the failure ourselves
    try:
        return cv2.imdecode(data, cv2.IMREAD_GRAYSCALE) if data.size else None
    finally:
        cv2.utils.logging.setLogLevel(previous)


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
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise MapError(f"{path}: name: expected a non-empty string, got {_kind(name)}")
    return name


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    return f"{type(value).__name__} {value!r}"[:80]


def _fmt(value: float) -> str:
    return f"{value:g}"


def _list(path: Path, key: str, value: Any) -> list[Any]:
    if value is None:
        return []
    if not isinstance(value, list):
        raise MapError(f"{path}: {key}: expected a list, got {_kind(value)}")
    return value


def _number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MapError(f"{path}: {key}: expected a number, got {_kind(value)}")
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
        if v > _MAX_CELLS:
            raise MapError(f"{path}: {key}[{i}]: {int(v)} cells exceed the limit of {_MAX_CELLS}")
    return int(w), int(h)


# --------------------------------------------------------------------------- shared


def wall_distance(points: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Distance from each point ``(..., 2)`` to the nearest of the segments ``(N, 2, 2)``."""
    points = np.asarray(points, dtype=np.float64)
    flat = points.reshape(-1, 2)
    out = np.empty(len(flat))
    a = walls[:, 0, :]
    d = walls[:, 1, :] - a
    length2 = np.maximum((d * d).sum(axis=1), 1e-12)
    for start in range(0, len(flat), 4096):  # bounded memory on large maps
        p = flat[start : start + 4096, None, :]
        t = np.clip(((p - a) * d).sum(axis=2) / length2, 0.0, 1.0)
        closest = a + t[..., None] * d
        out[start : start + 4096] = np.sqrt(((p - closest) ** 2).sum(axis=2).min(axis=1))
    return out.reshape(points.shape[:-1])


def _occupancy(solid: np.ndarray, walls: np.ndarray, clearance: float) -> np.ndarray:
    """Solid cells, plus cells whose centre is closer than ``clearance`` to a wall segment."""
    width, height = solid.shape
    cx, cy = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5, indexing="ij")
    near = wall_distance(np.stack([cx, cy], axis=-1), walls) < clearance - 1e-9
    return solid | near


def _components(free: np.ndarray) -> np.ndarray:
    """Label 4-connected regions of free cells (-1 for walls)."""
    width, height = free.shape
    labels = np.full((width, height), -1, dtype=np.int64)
    current = 0
    for x0 in range(width):
        for y0 in range(height):
            if not free[x0, y0] or labels[x0, y0] >= 0:
                continue
            labels[x0, y0] = current
            queue = deque([(x0, y0)])
            while queue:
                x, y = queue.popleft()
                for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
                    if 0 <= nx < width and 0 <= ny < height and free[nx, ny] and labels[nx, ny] < 0:
                        labels[nx, ny] = current
                        queue.append((nx, ny))
            current += 1
    return labels


def _finish(
    path: Path,
    name: str,
    width: int,
    height: int,
    solid: np.ndarray,
    segments: list[tuple[tuple[float, float], tuple[float, float]]],
    explicit: dict[str, list[tuple[int, int]] | None],
    robot_radius: float,
    meta: dict[str, Any],
) -> Map:
    walls = np.array(segments, dtype=np.float64).reshape(-1, 2, 2)
    occupancy = _occupancy(solid, walls, robot_radius + WALL_RADIUS)
    free = ~occupancy
    if free.sum() < 2:
        raise MapError(f"{path}: only {int(free.sum())} free cell(s); two robots need at least 2")
    labels = _components(free)
    spawn: dict[str, list[tuple[int, int]]] = {}
    has_explicit = any(cells is not None for cells in explicit.values())
    if has_explicit:
        for agent in AGENTS:
            cells = explicit[agent]
            if cells is None:
                cells = [tuple(c) for c in np.argwhere(free).tolist()]
            cells = [c for c in cells if free[c]]
            if not cells:
                raise MapError(f"{path}: spawn.{agent}: none of its cells is free")
            spawn[agent] = [(int(x), int(y)) for x, y in cells]
        regions_p = {int(labels[c]) for c in spawn["pursuer"]}
        regions_e = {int(labels[c]) for c in spawn["evader"]}
        if not regions_p & regions_e:
            p, e = spawn["pursuer"][0], spawn["evader"][0]
            raise MapError(
                f"{path}: spawn: pursuer cells (e.g. {p}) and evader cells (e.g. {e}) cannot reach each other"
            )
        shared = regions_p & regions_e
        for agent in AGENTS:
            spawn[agent] = [c for c in spawn[agent] if int(labels[c]) in shared]
    else:
        sizes = np.bincount(labels[labels >= 0])
        largest = int(np.argmax(sizes))
        cells = [(int(x), int(y)) for x, y in np.argwhere(labels == largest).tolist()]
        if len(sizes) > 1:
            dropped = int(sizes.sum() - sizes[largest])
            warnings.warn(
                f"{path}: {len(sizes) - 1} free pocket(s) of {dropped} cell(s) not connected to "
                f"the largest region ({int(sizes[largest])} cells); robots spawn only in the largest",
                MapWarning,
                stacklevel=3,
            )
        if len(cells) < 2:
            raise MapError(f"{path}: the largest free region has only {len(cells)} cell; two robots need 2")
        spawn = {agent: list(cells) for agent in AGENTS}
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
