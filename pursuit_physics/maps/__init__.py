"""Maps: files to a validated :class:`Map` (size, wall segments, occupancy, spawn cells).

One world unit is one grid cell, as in the paper. Three formats are bundled, one module each
behind a registry (:func:`register_map_format`, keyed by suffix and content):

* ASCII ``.txt`` (:mod:`.ascii_map`): one line per row, the first line is the top row (highest y);
  ``#`` wall, ``.`` free, ``P``/``E`` pursuer/evader spawn cells.
* YAML ``.yaml``/``.yml`` (:mod:`.yaml_map`): ``size``, ``walls`` (polylines), ``blocks``
  (rectangles), optional ``spawn`` rectangles per agent.
* ROS map_server YAML (:mod:`.ros_map`, a YAML file with an ``image`` key): a PGM or PNG image
  with ``resolution``, ``origin``, ``negate``, ``occupied_thresh`` and ``free_thresh``,
  turned into a grid of square cells.

Every fault raises :class:`MapError` whose message starts with the file's path and says
where: ``line:column`` for ASCII, the key path for YAML.

Loading is bounded for any bytes at any path: only regular files are read, files and maps
have size limits (``MAX_FILE_BYTES``, ``MAX_IMAGE_BYTES``, ``MAX_IMAGE_PIXELS``,
``MAX_CELLS``), YAML may not use tags and is bounded in nesting and in nodes after alias
expansion (:mod:`.safe_yaml`), and every step costs time and memory linear in the map's
area and the length of its walls (:mod:`.geometry`).
"""

from . import ascii_map, ros_map, yaml_map  # noqa: F401 - each registers its format
from .build import build_map
from .geometry import border, raster_edges, wall_distance
from .model import MAX_CELLS, MAX_FILE_BYTES, MAX_IMAGE_BYTES, MAX_IMAGE_PIXELS, Map, MapError, MapWarning, one_line
from .registry import MapFormat, MapSource, bundled_maps, load_map, map_formats, maps_dir, register_map_format

__all__ = [
    "MAX_CELLS",
    "MAX_FILE_BYTES",
    "MAX_IMAGE_BYTES",
    "MAX_IMAGE_PIXELS",
    "Map",
    "MapError",
    "MapFormat",
    "MapSource",
    "MapWarning",
    "border",
    "build_map",
    "bundled_maps",
    "load_map",
    "map_formats",
    "maps_dir",
    "one_line",
    "raster_edges",
    "register_map_format",
    "wall_distance",
]
