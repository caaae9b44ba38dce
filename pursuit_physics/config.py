"""Helpers for the job dataclasses: field docstrings (for ``--help``) and JSON round trips."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import textwrap
from functools import cache
from typing import Any

import numpy as np

__all__ = [
    "ConfigError",
    "check_float",
    "check_int",
    "check_workers",
    "finite_number",
    "whole_number",
    "field_docs",
    "flat_fields",
    "from_flat",
    "parse_workers",
    "to_flat",
]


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


def nested_type(f: dataclasses.Field) -> type | None:
    """The dataclass a field holds as a group of settings (a default factory that is a dataclass), or None."""
    factory = f.default_factory
    return factory if isinstance(factory, type) and dataclasses.is_dataclass(factory) else None


def flat_fields(cls: type) -> list[dataclasses.Field]:
    """The fields of a job dataclass as the command line and its JSON see them: a nested group's
    fields in place of the group."""
    out = []
    for f in dataclasses.fields(cls):
        group = nested_type(f)
        out.extend(dataclasses.fields(group) if group else [f])
    return out


def from_flat(cls: type, flat: dict[str, Any]) -> Any:
    """``cls`` from flat settings (a nested group's fields among the others); an unknown setting is a
    :class:`ConfigError` naming it (with the nearest known name)."""
    kwargs: dict[str, Any] = {}
    used: set[str] = set()
    for f in dataclasses.fields(cls):
        group = nested_type(f)
        if group is None:
            if f.name in flat:
                kwargs[f.name] = flat[f.name]
                used.add(f.name)
            continue
        part = {g.name: flat[g.name] for g in dataclasses.fields(group) if g.name in flat}
        used.update(part)
        kwargs[f.name] = group(**part)
    unknown = [k for k in flat if k not in used]
    if unknown:
        import difflib

        names = [f.name for f in flat_fields(cls)]
        hint = difflib.get_close_matches(str(unknown[0]), names, n=1)
        raise ConfigError(str(unknown[0]), "unknown setting" + (f"; did you mean {hint[0]!r}?" if hint else ""))
    return cls(**kwargs)


def to_flat(config: Any) -> dict[str, Any]:
    """A job dataclass's settings flat (the inverse of :func:`from_flat`), as plain values."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if nested_type(f) is not None:
            out.update({g.name: getattr(value, g.name) for g in dataclasses.fields(value)})
        else:
            out[f.name] = value
    return out


def whole_number(name: str, value: Any, low: int, high: int) -> int:
    """``value`` as an int, or a :class:`ConfigError` naming ``name`` unless it is a whole number in
    ``[low, high]`` (numpy's integers count; booleans do not). Every job and the game check with this."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(name, f"expected a whole number, got {value!r}")
    if not low <= int(value) <= high:
        raise ConfigError(name, f"must be in [{low}, {high}], got {value}")
    return int(value)


def finite_number(name: str, value: Any, low: float, high: float, low_open: bool = False) -> float:
    """``value`` as a float, or a :class:`ConfigError` naming ``name`` unless it is a finite number in
    ``[low, high]`` (``(low, high]`` with ``low_open``; numpy's numbers count, booleans do not)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigError(name, f"expected a finite number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ConfigError(name, f"expected a finite number, got {value!r}")
    if not (low < number if low_open else low <= number) or number > high:
        raise ConfigError(name, f"must be in {'(' if low_open else '['}{low:g}, {high:g}], got {number:g}")
    return number


def check_int(cfg: object, name: str, low: int, high: int) -> None:
    """Check field ``name`` of ``cfg`` with :func:`whole_number` and store it as a plain int."""
    object.__setattr__(cfg, name, whole_number(name, getattr(cfg, name), low, high))


def check_float(cfg: object, name: str, low: float, high: float, low_open: bool = False) -> None:
    """Check field ``name`` of ``cfg`` with :func:`finite_number`; a numpy number is stored as a plain
    float (a Python int stays as it is: ``lr=1`` is written back as given)."""
    value = getattr(cfg, name)
    number = finite_number(name, value, low, high, low_open)
    if not isinstance(value, int | float):
        object.__setattr__(cfg, name, number)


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
