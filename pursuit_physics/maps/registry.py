"""Map formats by file suffix and content, the bundled maps, and :func:`load_map`.

A format is one module that calls :func:`register_map_format` with its suffixes and a reader;
formats that share a suffix (YAML maps and ROS map_server files) tell theirs apart by content:
the first one whose ``claims`` accepts the file reads it, else the one without ``claims``.
"""

from __future__ import annotations

import difflib
import stat
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..constants import ROBOT_RADIUS
from ..plugins import PluginError, call_plugin, is_bundled, load_plugins
from .files import read_text
from .model import Map, MapError

__all__ = ["MapFormat", "MapSource", "bundled_maps", "load_map", "map_formats", "maps_dir", "register_map_format"]


@dataclass
class MapSource:
    """A map file being read: its path, its text (read once, bounded) and, for structured formats,
    its YAML document (parsed once, hardened, shared by every format that looks at it)."""

    path: Path
    _text: str | None = field(default=None, repr=False)
    _data: Any = field(default=None, repr=False)
    _parsed: bool = field(default=False, repr=False)

    @property
    def text(self) -> str:
        if self._text is None:
            self._text = read_text(self.path)
        return self._text

    def mapping(self) -> dict[str, Any]:
        """The file as a YAML mapping (a MapError names the file when it is not one)."""
        if not self._parsed:
            from .checks import describe
            from .safe_yaml import load_yaml

            self._data = load_yaml(self.path, self.text)
            self._parsed = True
            if not isinstance(self._data, dict):
                self._data = MapError(
                    f"{self.path}: expected a mapping of keys at the top level, got {describe(self._data)}"
                )
        if isinstance(self._data, MapError):
            raise self._data
        return self._data


@dataclass(frozen=True)
class MapFormat:
    """A map file format: its name, suffixes, reader and, where it shares a suffix, a content test."""

    name: str
    suffixes: tuple[str, ...]
    read: Callable[[MapSource, float], Map]
    """``read(source, robot_radius)``: the Map, or a MapError naming the file and the place."""
    claims: Callable[[MapSource], bool] | None = None
    """``claims(source)``: this format reads the file (None: it reads what no other format claims)."""


_FORMATS: list[MapFormat] = []


def register_map_format(
    name: str,
    suffixes: tuple[str, ...],
    read: Callable[[MapSource, float], Map],
    claims: Callable[[MapSource], bool] | None = None,
) -> MapFormat:
    """Make ``load_map`` read files with these suffixes (``".txt"``) by ``read``; see :class:`MapFormat`.
    Registering a name again replaces that format."""
    if not suffixes or not all(isinstance(s, str) and s.startswith(".") and len(s) > 1 for s in suffixes):
        raise ValueError(f"map format {name!r}: suffixes must be like '.txt', got {suffixes!r}")
    fmt = MapFormat(name, tuple(s.lower() for s in suffixes), read, claims)
    _FORMATS[:] = [f for f in _FORMATS if f.name != name]
    _FORMATS.append(fmt)
    return fmt


def map_formats() -> tuple[MapFormat, ...]:
    """The registered formats (after importing the plugins named so far)."""
    load_plugins()
    return tuple(_FORMATS)


def _suffixes() -> tuple[str, ...]:
    return tuple(dict.fromkeys(s for f in map_formats() for s in f.suffixes))


def maps_dir() -> Path:
    """The folder of bundled maps (inside the installed package, or the checkout's ``maps/``)."""
    package = Path(__file__).resolve().parent.parent
    for candidate in (package / "bundled_maps", package.parent / "maps"):
        if candidate.is_dir():
            return candidate
    return package / "bundled_maps"


def bundled_maps() -> list[str]:
    """Names of the bundled maps, sorted."""
    folder = maps_dir()
    if not folder.is_dir():
        return []
    suffixes = _suffixes()
    return sorted({p.stem for p in folder.iterdir() if p.suffix.lower() in suffixes})


def _resolve(path_or_name: str | Path) -> Path:
    path = Path(path_or_name)
    suffixes = _suffixes()
    if path.suffix.lower() in suffixes or path.exists() or len(path.parts) > 1:
        try:
            info = path.stat()  # follows links: what is read is what counts
        except FileNotFoundError:
            raise MapError(f"{path}: no such map file") from None
        except OSError as exc:
            raise MapError(f"{path}: cannot read: {exc.strerror or exc}") from None
        if stat.S_ISDIR(info.st_mode):
            raise MapError(f"{path}: is a folder, not a map file")
        if path.suffix.lower() not in suffixes:
            raise MapError(f"{path}: unknown map format {path.suffix!r} (expected {', '.join(suffixes)})")
        return path
    name = str(path_or_name)
    folder = maps_dir()
    for suffix in suffixes:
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
        path_or_name: a file of a registered format (``.txt``, ``.yaml``/``.yml``; see
            :func:`map_formats`), or the name of a bundled map.
        robot_radius: the clearance a free cell must have from every wall.

    Raises:
        MapError: the file is missing, not a regular file, too large or malformed; the
            one-line message names the file and the place.
    """
    path = _resolve(path_or_name)
    source = MapSource(path)
    source.text  # noqa: B018 - read (and check) the file before any format looks at it
    candidates = [f for f in map_formats() if path.suffix.lower() in f.suffixes]
    for fmt in candidates:
        if fmt.claims is not None and _call(fmt, "claims", source):
            return _call(fmt, "read", source, robot_radius)
    fallback = [f for f in candidates if f.claims is None]
    if not fallback:
        names = ", ".join(f.name for f in candidates)
        raise MapError(f"{path}: none of the formats for {path.suffix} ({names}) reads this file")
    return _call(fallback[-1], "read", source, robot_radius)


def _call(fmt: MapFormat, part: str, *args: Any) -> Any:
    """A format's ``read`` or ``claims``. A plugin format's code that raises anything but a
    MapError, or a reader that returns no Map, is a one-line PluginError naming the format."""
    function = getattr(fmt, part)
    if is_bundled(function):
        return function(*args)
    what = f"{args[0].path}: map format {fmt.name!r}: {part}"
    result = call_plugin(what, function, *args, passing=(MapError,))
    if part == "read" and not isinstance(result, Map):
        raise PluginError(f"{what} returned {type(result).__name__}, not a Map")
    return result
