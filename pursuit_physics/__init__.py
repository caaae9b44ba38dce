"""pursuit_physics: a 2D robot pursuit-evasion simulator with rigid-body physics and tabular learning."""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

import gymnasium as _gym

from ._kernel_cache import check_kernel_cache as _check_kernel_cache

_check_kernel_cache()  # before any kernel loads its cache

if TYPE_CHECKING:  # the names below, for type checkers and the API docs; at run time they load on first use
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

# Loaded on first use (PEP 562), so that a physics worker, which needs only the world, does not import
# the env, the learners and numba's compiled kernels (~70 MB and most of a second per process).
_EXPORTS = {
    "Action": ".constants",
    "Heading": ".constants",
    "GameConfig": ".env",
    "PursuitEvasionEnv": ".env",
    "SingleAgentEnv": ".env",
    "GameSettings": ".env.config",
    "Learner": ".learning",
    "register_learner": ".learning",
    "Map": ".maps",
    "MapError": ".maps",
    "bundled_maps": ".maps",
    "load_map": ".maps",
    "PluginError": ".plugins",
    "FieldOfView": ".sensors",
    "Sensor": ".sensors",
    "SensorView": ".sensors",
    "Tracker": ".sensors",
    "cast_rays": ".sensors",
    "register_sensor": ".sensors",
    "register_tracker": ".sensors",
    "sensor_names": ".sensors",
    "tracker_names": ".sensors",
}


def __getattr__(name: str) -> object:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})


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
