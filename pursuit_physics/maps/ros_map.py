"""The ROS map_server format: a YAML file with an ``image`` key, a PGM or PNG image with ``resolution``,
``origin``, ``negate``, ``occupied_thresh`` and ``free_thresh``, turned into a grid of square cells.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .build import build_map
from .checks import check_keys, describe, fmt, map_name, number, numbers, size
from .files import read_file
from .geometry import border, raster_edges
from .model import MAX_IMAGE_BYTES, MAX_IMAGE_PIXELS, Map, MapError
from .registry import MapSource, register_map_format
from .yaml_map import spawn_cells

__all__ = ["read_ros"]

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


def read_ros(source: MapSource, robot_radius: float) -> Map:
    """The Map of a ROS map_server YAML file and its image."""
    path, data = source.path, source.mapping()
    check_keys(path, "", data, _ROS_KEYS, required=("image", "resolution", "origin"))
    image_name = data["image"]
    if not isinstance(image_name, str) or not image_name:
        raise MapError(f"{path}: image: expected a file name, got {describe(image_name)}")
    image_path = (path.parent / image_name) if not Path(image_name).is_absolute() else Path(image_name)
    if not image_path.exists():
        raise MapError(f"{path}: image: no such image file {image_path}")
    resolution = number(path, "resolution", data["resolution"])
    if resolution <= 0:
        raise MapError(f"{path}: resolution: must be positive, got {fmt(resolution)}")
    origin = numbers(path, "origin", data["origin"], 3)
    negate = data.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{path}: negate: expected 0 or 1, got {negate!r}")
    occupied = number(path, "occupied_thresh", data.get("occupied_thresh", 0.65))
    free = number(path, "free_thresh", data.get("free_thresh", 0.196))
    if not (0.0 <= free < occupied <= 1.0):
        raise MapError(
            f"{path}: free_thresh/occupied_thresh: need 0 <= free_thresh < occupied_thresh <= 1, "
            f"got {fmt(free)} and {fmt(occupied)}"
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
        width, height = size(path, data["grid"], key="grid")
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
    walls = [border(width, height), raster_edges(solid)]
    explicit = spawn_cells(path, data.get("spawn"), width, height)
    meta = {
        "image": str(image_path),
        "resolution": resolution,
        "origin": list(origin),
        "cell_size_m": resolution * cols / width,
    }
    return build_map(path, map_name(path, data), width, height, solid, walls, explicit, robot_radius, meta)


def _read_image(image_path: Path) -> np.ndarray:
    """A PGM or PNG image as 8-bit grey levels ``(rows, cols)``; its size is checked from the header
    before any pixel is decoded. Pillow raises on a bad file instead of printing (libpng does)."""
    from PIL import Image, UnidentifiedImageError

    raw = read_file(image_path, MAX_IMAGE_BYTES, "map image")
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


def _is_ros(source: MapSource) -> bool:
    """A ROS map is a YAML mapping that names its ``image``."""
    return "image" in source.mapping()


register_map_format("ros", (".yaml", ".yml"), read_ros, claims=_is_ros)
