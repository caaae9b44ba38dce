"""Plugins: modules that register sensors or learners when imported.

A plugin is a module name or a ``.py`` file. They are named by ``pursuit-physics --plugin``, by
the ``PURSUIT_PHYSICS_PLUGINS`` environment variable (comma-separated; child processes such as
a sweep's workers inherit it), or by an installed package's ``pursuit_physics.plugins`` entry
point. They are imported when a name is looked up that is not registered yet.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.util
import os
import sys
import traceback
from pathlib import Path
from typing import Any

__all__ = [
    "ENV_VAR",
    "PluginError",
    "Registry",
    "add_plugins",
    "call_plugin",
    "is_bundled",
    "load_plugins",
    "plugin_failure",
]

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


def is_bundled(obj: object) -> bool:
    """``obj`` (a sensor, tracker or learner, or a function) is this package's own code, not a
    plugin's: its errors are bugs to show whole, and its results need no checking."""
    return (getattr(obj, "__module__", None) or "").startswith("pursuit_physics.")


def plugin_failure(what: str, exc: BaseException) -> PluginError:
    """The one-line error for a plugin's code that raised: ``what`` (``"learner 'x': act"``), the
    exception, and the file and line of the plugin's frame it came from. Raise it ``from exc``:
    the traceback stays as its cause, which ``pursuit-physics -v`` prints."""
    frames = traceback.extract_tb(exc.__traceback__)
    ours = str(Path(__file__).resolve().parent) + os.sep
    # the innermost frame outside this package and the installed libraries (numpy...), else the
    # innermost outside this package (a plugin installed as a package)
    not_ours = [f for f in frames if not f.filename.startswith(ours)]
    theirs = [f for f in not_ours if not f.filename.startswith((sys.prefix, sys.base_prefix))]
    frame = (theirs or not_ours or frames or [None])[-1]
    where = f" ({frame.filename}:{frame.lineno})" if frame is not None else ""
    return PluginError(f"{what} raised {_reason(exc)}{where}")


def call_plugin(
    what: str, function: Any, *args: Any, passing: tuple[type[BaseException], ...] = (), **kwargs: Any
) -> Any:
    """``function(*args, **kwargs)``, a plugin's code: what it raises becomes :func:`plugin_failure`'s
    one-line error naming ``what``, but a PluginError and the ``passing`` exceptions (those its
    contract lets it raise, such as a MapError for a malformed file)."""
    try:
        return function(*args, **kwargs)
    except (PluginError, *passing):
        raise
    except Exception as exc:  # noqa: BLE001 - third-party code, named
        raise plugin_failure(what, exc) from exc


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


class Registry:
    """Factories by name, for one kind of extension (a sensor, a learner); a name not registered
    yet imports the plugins named so far before it is refused."""

    def __init__(self, kind: str, bundled: dict[str, Any]) -> None:
        self.kind = kind
        self._factories: dict[str, Any] = dict(bundled)

    def register(self, name: str, factory: Any, replace: bool = False) -> None:
        """Add ``factory`` as ``name``; a taken name raises ValueError unless ``replace``."""
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"a {self.kind} name must be an identifier, got {name!r}")
        if not callable(factory):
            raise ValueError(f"{self.kind} {name!r}: the factory must be callable, got {factory!r}")
        if name in self._factories and not replace and self._factories[name] is not factory:
            raise ValueError(f"{self.kind} {name!r} is registered already (pass replace=True to replace it)")
        self._factories[name] = factory

    def names(self) -> tuple[str, ...]:
        load_plugins()
        return tuple(self._factories)

    def __contains__(self, name: object) -> bool:
        if not isinstance(name, str):
            return False
        if name not in self._factories:
            load_plugins()
        return name in self._factories

    def factory(self, name: str) -> Any:
        if name not in self:
            raise KeyError(name)
        return self._factories[name]

    def unknown(self, name: object) -> str:
        """The one-line reason ``name`` is refused, with the nearest registered name."""
        names = self.names()
        hint = difflib.get_close_matches(str(name), names, n=1)
        more = f"; did you mean {hint[0]!r}?" if hint else ""
        return (
            f"must be a registered {self.kind} ({', '.join(names)}), got {name!r}{more} "
            f"(a plugin's {self.kind} needs --plugin MODULE_OR_FILE or {ENV_VAR})"
        )
