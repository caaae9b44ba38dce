"""Helpers for the job dataclasses: field docstrings (for ``--help``) and JSON round trips."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import textwrap
from functools import cache
from typing import Any

__all__ = ["ConfigError", "check_float", "check_int", "check_workers", "field_docs", "from_dict", "parse_workers"]


class ConfigError(ValueError):
    """A job setting has a bad value; ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message

    @property
    def flag(self) -> str:
        """The error as a command line reports it: ``--capture-distance: must be ...``."""
        return f"--{self.field.replace('_', '-')}: {self.message}"


@cache
def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass (CleanRL style), by field name, the fields of
    its dataclass bases included. Raises RuntimeError naming the class when its source cannot be
    read (the help texts are part of the interface: no silent fallback to none)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass) or klass is object:
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError) as exc:
            raise RuntimeError(f"the field docs of {klass.__qualname__} need its source: {exc}") from None
        body = ast.parse(source).body[0].body  # type: ignore[attr-defined]
        for node, following in zip(body, body[1:], strict=False):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(following, ast.Expr)
                and isinstance(following.value, ast.Constant)
                and isinstance(following.value.value, str)
            ):
                docs[node.target.id] = " ".join(following.value.value.split())
    return docs


def from_dict(cls: type, data: dict[str, Any], where: str) -> Any:
    """Build dataclass ``cls`` from ``data``, rejecting unknown keys (naming ``where``)."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"{where}: {unknown[0]}", f"unknown setting (known: {', '.join(sorted(names))})")
    return cls(**data)


def check_int(cfg: object, name: str, low: int, high: int) -> None:
    """Raise :class:`ConfigError` unless field ``name`` of ``cfg`` is a whole number in ``[low, high]``."""
    value = getattr(cfg, name)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(name, f"expected a whole number, got {value!r}")
    if not low <= value <= high:
        raise ConfigError(name, f"must be in [{low}, {high}], got {value}")


def check_float(cfg: object, name: str, low: float, high: float, low_open: bool = False) -> None:
    """Raise :class:`ConfigError` unless field ``name`` is a finite number in ``[low, high]``
    (``(low, high]`` with ``low_open``)."""
    value = getattr(cfg, name)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(name, f"expected a finite number, got {value!r}")
    if not (low < value if low_open else low <= value) or value > high:
        raise ConfigError(name, f"must be in {'(' if low_open else '['}{low:g}, {high:g}], got {value:g}")


def parse_workers(text: str) -> int | str:
    """A ``--workers`` value: ``auto`` or a positive whole number."""
    if text == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"expected 'auto' or a whole number, got {text!r}") from None


def check_workers(cfg: object, name: str = "workers") -> None:
    """Raise :class:`ConfigError` unless the field is ``"auto"`` or a whole number in [1, 256]."""
    if getattr(cfg, name) != "auto":
        check_int(cfg, name, 1, 256)
