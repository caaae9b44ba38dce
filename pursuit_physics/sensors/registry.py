"""Sensors by name: the bundled ones and those that plugins register."""

from __future__ import annotations

from collections.abc import Callable

from ..plugins import PluginError, Registry
from .base import Sensor
from .front import BinarySensor, RangeSensor

__all__ = ["make_sensor", "register_sensor", "sensor_names"]

SENSORS = Registry("sensor", {"binary": BinarySensor, "range": RangeSensor})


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
    factory = SENSORS.factory(name)
    try:
        sensor = factory()
    except Exception as exc:  # noqa: BLE001 - third-party code, named
        raise PluginError(f"sensor {name!r}: its factory raised {type(exc).__name__}: {exc}") from None
    if not isinstance(sensor, Sensor):
        raise PluginError(f"sensor {name!r}: the factory returned {type(sensor).__name__}, not a Sensor")
    n = getattr(sensor, "n_values", None)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1_000_000:
        raise PluginError(f"sensor {name!r}: n_values must be a whole number in [1, 1000000], got {n!r}")
    f = getattr(sensor, "n_features", 0)
    if isinstance(f, bool) or not isinstance(f, int) or not 0 <= f <= 100_000:
        raise PluginError(f"sensor {name!r}: n_features must be a whole number in [0, 100000], got {f!r}")
    return sensor
