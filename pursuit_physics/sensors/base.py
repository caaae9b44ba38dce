"""The Sensor protocol: what a sensor reads from the world and how it turns it into a discrete reading.

A sensor is one class. The game computes what every sensor may use (the poses, the map, the front
field of view with occlusion, distances between robots) once per step into a :class:`SensorView`;
the sensor's :meth:`Sensor.measure` turns it into one discrete value per robot, the ``z`` of the
learner's state ``(x, y, heading, z)``, so a Q-table's shape follows from :attr:`Sensor.n_values`.
The rules do not depend on the sensor: the +2 / -2 reward is for an opponent in the front field
of view (:attr:`SensorView.sensed`), whatever the sensor reports.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..constants import SENSOR_FOV, SENSOR_RANGE

if TYPE_CHECKING:
    from ..maps import Map

__all__ = ["FieldOfView", "Sensor", "SensorView"]


@dataclass(frozen=True)
class FieldOfView:
    """The robots' front field of view: what counts as seeing an opponent.

    Attributes:
        occlusion: walls block sight (tested against the physics' wall shapes).
        sensor_range: how far a robot sees, in cells.
        fov: the field's angle in radians, centred on the heading.
    """

    occlusion: bool = False
    sensor_range: float = SENSOR_RANGE
    fov: float = SENSOR_FOV

    def __post_init__(self) -> None:
        if not self.sensor_range > 0:
            raise ValueError(f"sensor_range must be positive, got {self.sensor_range}")
        if not 0 < self.fov <= 2 * math.pi:
            raise ValueError(f"fov must be in (0, 2*pi], got {self.fov}")


@dataclass(frozen=True)
class SensorView:
    """What a sensor may read in one step of K games with R robots each (all arrays read-only).

    Robots are in agent order (pursuers, then evaders); positions are in map coordinates
    (one unit is one cell).
    """

    poses: np.ndarray
    """``(K, R, 3)`` every robot's ``(x, y, theta)``."""
    in_play: np.ndarray
    """``(K, R)`` the robots still in their game (a captured evader is not)."""
    seen: np.ndarray
    """``(K, R, R)`` robot ``i`` sees opponent ``j`` in its front field of view (occlusion applied)."""
    distance: np.ndarray
    """``(K, R, R)`` distances between robot centres."""
    sensed: np.ndarray
    """``(K, R)`` each robot sees some opponent (what the rules reward)."""
    teams: np.ndarray
    """``(R,)`` each robot's team (0 pursuer, 1 evader)."""
    map: Map
    """the map: ``walls`` ``(S, 2, 2)`` segments, ``occupancy``, ``width``, ``height``."""
    field_of_view: FieldOfView
    """the field of view ``seen`` was computed with."""
    robot_radius: float
    """every robot's radius, in cells."""
    line_of_sight: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    """``line_of_sight(games, observers, targets)``: whether no wall lies between each pair of robots."""
    max_speed: float = 1.0
    """the farthest a robot's drive takes it in one step, in cells."""
    range_resolution: float = 0.0
    """the width of the distance bins in which the game's sensor reads an opponent in view, in cells
    (0: the sensor reads no distance). Trackers take from it what the sensor tells them."""
    reads_bearing: bool = False
    """the agents' observation reads an opponent in view's distance and bearing (the lidar observation)."""

    def nearest_seen(self) -> np.ndarray:
        """``(K, R)`` distance to the nearest opponent each robot sees (``inf`` where none)."""
        return np.minimum.reduce(np.where(self.seen, self.distance, np.inf), axis=2)


class Sensor(ABC):
    """A sensor: one discrete reading per robot per step, and optionally float features and an overlay.

    Subclass it, set :attr:`n_values`, implement :meth:`measure`, and register a factory with
    :func:`pursuit_physics.register_sensor`; ``sensor="NAME"`` then works in every env, ``train``,
    ``eval``, ``render`` and the run folders. One instance serves a whole batch of games, so keep
    no per-game state in it.
    """

    n_values: ClassVar[int] = 2
    """How many distinct readings :meth:`measure` returns (the ``z`` dimension of the state)."""
    n_features: ClassVar[int] = 0
    """Length of the float feature vector of :meth:`features` (0: none)."""
    range_bins: ClassVar[int] = 0
    """How many equal bins of the sensor range the sensor reads an opponent's distance in (0: it reads
    none); trackers use the distance to that resolution."""

    @abstractmethod
    def measure(self, view: SensorView) -> np.ndarray:
        """``(K, R)`` integer readings in ``[0, n_values)`` (entries of robots out of play are ignored)."""

    def features(self, view: SensorView) -> np.ndarray | None:
        """``(K, R, n_features)`` float features for continuous observations (None: the sensor has none)."""
        return None

    def render(self, frame: np.ndarray, to_pixels: Callable[[np.ndarray], np.ndarray], poses: np.ndarray) -> None:
        """Draw an overlay for the ``(R, 3)`` poses of one game onto ``frame`` (an image in the renderer's
        channel order) in place; ``to_pixels`` maps ``(..., 2)`` map coordinates to pixel coordinates.
        The default draws nothing."""
        return None
