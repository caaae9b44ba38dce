"""Sensors behind one protocol (:class:`Sensor`), registered by name (:func:`register_sensor`).

The bundled sensors are the paper's front sensors, ``binary`` and ``range``
(:mod:`~pursuit_physics.sensors.front`). A new sensor is one class in one file; see
``examples/custom_sensor.py``.

Trackers (:class:`Tracker`) are sensors with memory, a belief per robot and opponent:
``histogram`` (a Bayes filter on the cells), ``kalman`` (a constant-velocity Kalman filter) and
``oracle`` (the true bearing, an upper bound); :func:`register_tracker` adds one.
"""

from .base import FieldOfView, Sensor, SensorView
from .front import BinarySensor, RangeSensor
from .histogram import HistogramTracker
from .kalman import KalmanTracker
from .oracle import OracleTracker
from .rays import cast_rays
from .registry import make_sensor, make_tracker, register_sensor, register_tracker, sensor_names, tracker_names
from .tracker import Tracker

__all__ = [
    "BinarySensor",
    "FieldOfView",
    "HistogramTracker",
    "KalmanTracker",
    "OracleTracker",
    "RangeSensor",
    "Sensor",
    "SensorView",
    "Tracker",
    "cast_rays",
    "make_sensor",
    "make_tracker",
    "register_sensor",
    "register_tracker",
    "sensor_names",
    "tracker_names",
]
