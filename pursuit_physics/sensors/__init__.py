"""Sensors behind one protocol (:class:`Sensor`), registered by name (:func:`register_sensor`).

The bundled sensors are the paper's front sensors, ``binary`` and ``range``
(:mod:`~pursuit_physics.sensors.front`). A new sensor is one class in one file; see
``examples/custom_sensor.py``.
"""

from .base import FieldOfView, Sensor, SensorView
from .front import BinarySensor, RangeSensor
from .rays import cast_rays
from .registry import make_sensor, register_sensor, sensor_names

__all__ = [
    "BinarySensor",
    "FieldOfView",
    "RangeSensor",
    "Sensor",
    "SensorView",
    "cast_rays",
    "make_sensor",
    "register_sensor",
    "sensor_names",
]
