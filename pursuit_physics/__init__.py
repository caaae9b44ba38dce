"""pursuit_physics: a 2D robot pursuit-evasion simulator with rigid-body physics and tabular learning."""

from importlib.metadata import PackageNotFoundError, version

import gymnasium as _gym

from .constants import Action, Heading
from .env import GameConfig, PursuitEvasionEnv, SingleAgentEnv
from .env.config import GameSettings
from .learning import Learner, register_learner
from .maps import Map, MapError, bundled_maps, load_map
from .plugins import PluginError
from .sensors import (
    FieldOfView,
    Sensor,
    SensorView,
    Tracker,
    cast_rays,
    register_sensor,
    register_tracker,
    sensor_names,
    tracker_names,
)

try:
    __version__ = version("pursuit_physics")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "Action",
    "FieldOfView",
    "GameConfig",
    "GameSettings",
    "Heading",
    "Learner",
    "Map",
    "MapError",
    "PluginError",
    "PursuitEvasionEnv",
    "Sensor",
    "SensorView",
    "SingleAgentEnv",
    "Tracker",
    "__version__",
    "bundled_maps",
    "cast_rays",
    "load_map",
    "register_learner",
    "register_sensor",
    "register_tracker",
    "sensor_names",
    "tracker_names",
]

for _role in ("Pursuer", "Evader"):
    _id = f"pursuit_physics/{_role}-v0"
    if _id not in _gym.registry:
        _gym.register(
            id=_id,
            entry_point="pursuit_physics.env.single:SingleAgentEnv",
            vector_entry_point="pursuit_physics.env.vector:PursuitEvasionVectorEnv",
            kwargs={"role": _role.lower()},
        )
