"""Sensors by name: the bundled ones and those that plugins register."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..plugins import PluginError, Registry
from .base import Sensor
from .front import BinarySensor, RangeSensor
from .histogram import HistogramTracker
from .kalman import KalmanTracker
from .oracle import OracleTracker
from .tracker import Tracker

__all__ = [
    "NO_TRACKER",
    "make_sensor",
    "make_tracker",
    "register_sensor",
    "register_tracker",
    "sensor_names",
    "tracker_names",
]

SENSORS = Registry("sensor", {"binary": BinarySensor, "range": RangeSensor})
NO_TRACKER = "none"
"""The tracker setting of a game without one (the paper's)."""
TRACKERS = Registry("tracker", {"histogram": HistogramTracker, "kalman": KalmanTracker, "oracle": OracleTracker})


def register_sensor(name: str, factory: Callable[[], Sensor], *, replace: bool = False) -> None:
    """Make ``sensor=name`` build ``factory()`` in every env, job and run folder.

    ``factory`` is a :class:`Sensor` subclass or any callable that returns a Sensor. Registering a
    taken name raises ValueError unless ``replace``.
    """
    SENSORS.register(name, factory, replace)


def sensor_names() -> tuple[str, ...]:
    """The registered sensors' names (after importing the plugins named so far)."""
    return SENSORS.names()


def is_sensor(name: object) -> bool:
    """``name`` is a registered sensor (plugins are imported first, once)."""
    return name in SENSORS


def unknown_sensor(name: object) -> str:
    """The one-line reason a sensor name is refused, with the nearest registered name."""
    return SENSORS.unknown(name)


def make_sensor(name: str) -> Sensor:
    """A new instance of the sensor registered as ``name``; :class:`PluginError` if its factory fails
    or returns something else than a :class:`Sensor` with a whole ``n_values`` of at least 1."""
    sensor = _built("sensor", name, SENSORS.factory(name), Sensor)
    f = getattr(sensor, "n_features", 0)
    if isinstance(f, bool) or not isinstance(f, int) or not 0 <= f <= 100_000:
        raise PluginError(f"sensor {name!r}: n_features must be a whole number in [0, 100000], got {f!r}")
    return sensor


def register_tracker(name: str, factory: Callable[[], Tracker], *, replace: bool = False) -> None:
    """Make ``tracker=name`` build ``factory()`` for every game (one instance per game).

    ``factory`` is a :class:`~pursuit_physics.sensors.Tracker` subclass or any callable that returns
    one. Registering a taken name (or ``"none"``) raises ValueError unless ``replace``.
    """
    if name == NO_TRACKER:
        raise ValueError(f"tracker name {NO_TRACKER!r} means no tracker")
    TRACKERS.register(name, factory, replace)


def tracker_names() -> tuple[str, ...]:
    """``"none"`` and the registered trackers' names."""
    return (NO_TRACKER, *TRACKERS.names())


def is_tracker(name: object) -> bool:
    """``name`` is ``"none"`` or a registered tracker."""
    return name == NO_TRACKER or name in TRACKERS


def unknown_tracker(name: object) -> str:
    """The one-line reason a tracker name is refused."""
    return TRACKERS.unknown(name).replace(
        "must be a registered tracker (", f"must be {NO_TRACKER} or a registered tracker ("
    )


def make_tracker(name: str) -> Tracker | None:
    """A new instance of the tracker registered as ``name`` (None for ``"none"``); :class:`PluginError`
    if its factory fails or returns something else than a Tracker with a whole ``n_values``."""
    if name == NO_TRACKER:
        return None
    return _built("tracker", name, TRACKERS.factory(name), Tracker)


def _built(kind: str, name: str, factory: Callable[[], object], cls: type) -> Any:
    """``factory()``, checked to be a ``cls`` with a whole ``n_values``: a one-line PluginError if not."""
    try:
        made = factory()
    except Exception as exc:  # noqa: BLE001 - third-party code, named
        raise PluginError(f"{kind} {name!r}: its factory raised {type(exc).__name__}: {exc}") from None
    if not isinstance(made, cls):
        raise PluginError(f"{kind} {name!r}: the factory returned {type(made).__name__}, not a {cls.__name__}")
    n = getattr(made, "n_values", None)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1_000_000:
        raise PluginError(f"{kind} {name!r}: n_values must be a whole number in [1, 1000000], got {n!r}")
    return made
