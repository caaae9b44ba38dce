"""Checks of values read from structured map files (YAML and ROS): one-line errors naming the key."""

from __future__ import annotations

import difflib
import math
import reprlib
from pathlib import Path
from typing import Any

from .model import MAX_CELLS, MapError, one_line

__all__ = ["check_keys", "describe", "fmt", "list_of", "map_name", "number", "numbers", "size"]

_MAX_NUMBER = 2.0**53
"""Numbers in map files beyond this magnitude are refused (no arbitrary-precision integers reach floats)."""


def check_keys(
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


def map_name(path: Path, data: dict[str, Any]) -> str:
    if "name" not in data:
        return one_line(path.stem)
    name = data["name"]
    if not isinstance(name, str) or not name or not name.isprintable() or len(name) > 100:
        raise MapError(f"{path}: name: expected one line of printable text (1-100 characters), got {describe(name)}")
    return name


_REPR = reprlib.Repr()  # bounded: a value shown in an error may be a huge list
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 2, 4, 4, 40, 40, 40


def describe(value: Any) -> str:
    if value is None:
        return "nothing"
    return f"{type(value).__name__} {_REPR.repr(value)}"[:80]


def fmt(value: float) -> str:
    return f"{value:g}"


def list_of(path: Path, key: str, value: Any) -> list[Any]:
    if value is None:
        return []
    if not isinstance(value, list):
        raise MapError(f"{path}: {key}: expected a list, got {describe(value)}")
    return value


def number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(f"{path}: {key}: expected a number, got {describe(value)}")
    if isinstance(value, int) and abs(value) > _MAX_NUMBER:  # before float(), which overflows
        raise MapError(f"{path}: {key}: number too large ({len(str(abs(value)))} digits)")
    if not math.isfinite(value) or abs(value) > _MAX_NUMBER:
        raise MapError(f"{path}: {key}: expected a finite number of moderate size, got {describe(value)}")
    return float(value)


def numbers(path: Path, key: str, value: Any, count: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != count:
        raise MapError(f"{path}: {key}: expected a list of {count} numbers, got {describe(value)}")
    return tuple(number(path, f"{key}[{i}]", v) for i, v in enumerate(value))


def size(path: Path, value: Any, key: str = "size") -> tuple[int, int]:
    w, h = numbers(path, key, value, 2)
    for i, v in enumerate((w, h)):
        if not v.is_integer() or v < 1:
            raise MapError(f"{path}: {key}[{i}]: expected a positive whole number of cells, got {fmt(v)}")
        if v > MAX_CELLS:
            raise MapError(f"{path}: {key}[{i}]: {int(v)} cells exceed the limit of {MAX_CELLS}")
    return int(w), int(h)
