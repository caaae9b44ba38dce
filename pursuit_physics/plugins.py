"""Plugins: modules that register sensors or learners when imported.

A plugin is a module name or a ``.py`` file. They are named by ``pursuit-physics --plugin``, by
the ``PURSUIT_PHYSICS_PLUGINS`` environment variable (comma-separated; child processes such as
a sweep's workers inherit it), or by an installed package's ``pursuit_physics.plugins`` entry
point. They are imported when a name is looked up that is not registered yet.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from pathlib import Path

__all__ = ["ENV_VAR", "PluginError", "add_plugins", "load_plugins"]

ENV_VAR = "PURSUIT_PHYSICS_PLUGINS"
ENTRY_POINTS = "pursuit_physics.plugins"
_loaded: set[str] = set()


class PluginError(RuntimeError):
    """A plugin that cannot be loaded or that broke its contract (a one-line reason naming it)."""


def add_plugins(specs: list[str]) -> None:
    """Name plugins for this process and its children, and import them now."""
    known = [s for s in os.environ.get(ENV_VAR, "").split(",") if s]
    for spec in specs:
        spec = str(Path(spec).resolve()) if spec.endswith(".py") else spec
        if spec not in known:
            known.append(spec)
    os.environ[ENV_VAR] = ",".join(known)
    load_plugins()


def load_plugins() -> None:
    """Import every plugin named so far that is not imported yet (each once per process)."""
    for spec in [s.strip() for s in os.environ.get(ENV_VAR, "").split(",") if s.strip()]:
        if spec not in _loaded:
            _loaded.add(spec)
            _import(spec)
    if ENTRY_POINTS not in _loaded:
        _loaded.add(ENTRY_POINTS)
        from importlib.metadata import entry_points

        for point in entry_points(group=ENTRY_POINTS):
            try:
                point.load()
            except Exception as exc:  # noqa: BLE001 - any failure of third-party code, named
                raise PluginError(f"plugin entry point {point.name!r} ({point.value}): {_reason(exc)}") from None


def _import(spec: str) -> None:
    try:
        if spec.endswith(".py"):
            path = Path(spec)
            if not path.is_file():
                raise PluginError(f"plugin {spec}: no such file")
            name = f"pursuit_physics_plugin_{path.stem}"
            if name in sys.modules:
                return
            module_spec = importlib.util.spec_from_file_location(name, path)
            if module_spec is None or module_spec.loader is None:
                raise PluginError(f"plugin {spec}: not a Python module")
            module = importlib.util.module_from_spec(module_spec)
            sys.modules[name] = module
            module_spec.loader.exec_module(module)
        else:
            importlib.import_module(spec)
    except PluginError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of third-party code, named
        raise PluginError(f"plugin {spec}: {_reason(exc)}") from None


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")
