"""Learners by name: the bundled learning rules and those that plugins register.

A learner is anything that implements :class:`~pursuit_physics.learning.learner.Learner`; a
factory builds one from ``(state_shape, *, n_actions, lr, gamma, rng)``. Once registered,
``train --learner NAME`` trains it, and ``eval``, ``render``, ``exploit``, ``sweep`` and frozen
``learned:RUN`` sides rebuild it from a run folder: the folder keeps each learner's name and
its whole :meth:`~pursuit_physics.learning.learner.Learner.state`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..plugins import PluginError, Registry, call_plugin, is_bundled
from .learner import Learner
from .ppo import PPOPolicy
from .qlearning import QLearner, SarsaLearner

__all__ = ["is_deep", "is_learner", "learner_names", "make_learner", "register_learner", "unknown_learner"]

LearnerFactory = Callable[..., Learner]
LEARNERS = Registry("learner", {"q": QLearner, "sarsa": SarsaLearner, "ppo": PPOPolicy})
_METHODS = ("act", "greedy", "update", "state", "load_state")


def register_learner(name: str, factory: LearnerFactory, *, replace: bool = False) -> None:
    """Make ``--learner name`` (``TrainConfig.make(learner=name)``) build ``factory(state_shape, n_actions=...,
    lr=..., gamma=..., rng=...)``. Registering a taken name raises ValueError unless ``replace``."""
    LEARNERS.register(name, factory, replace)


def learner_names() -> tuple[str, ...]:
    """The registered learners' names (after importing the plugins named so far)."""
    return LEARNERS.names()


def is_learner(name: object) -> bool:
    """``name`` is a registered learner (plugins are imported first, once)."""
    return name in LEARNERS


def is_deep(name: str) -> bool:
    """``name`` is a learner trained by :mod:`~pursuit_physics.learning.deep` (Stable-Baselines3) on the
    lidar observation, rather than transition by transition by the tabular trainer."""
    return is_learner(name) and bool(getattr(LEARNERS.factory(name), "deep", False))


def unknown_learner(name: object) -> str:
    """The one-line reason a learner name is refused, with the nearest registered name."""
    return LEARNERS.unknown(name)


def make_learner(
    name: str, state_shape: tuple[int, ...], n_actions: int, lr: float, gamma: float, rng: np.random.Generator
) -> Learner:
    """A new learner of the kind registered as ``name``; :class:`PluginError` if its factory fails or
    returns something without the Learner protocol's methods."""
    factory = LEARNERS.factory(name)
    try:
        learner = factory(tuple(state_shape), n_actions=n_actions, lr=lr, gamma=gamma, rng=rng)
    except Exception as exc:  # noqa: BLE001 - third-party code, named
        raise PluginError(f"learner {name!r}: its factory raised {type(exc).__name__}: {exc}") from None
    missing = [m for m in _METHODS if not callable(getattr(learner, m, None))]
    if missing or not isinstance(getattr(learner, "on_policy", None), bool):
        what = f"no {', '.join(missing)}" if missing else "no on_policy flag (True or False)"
        raise PluginError(f"learner {name!r}: the factory returned {type(learner).__name__}, with {what}")
    if getattr(learner, "rng", None) is not rng:
        raise PluginError(f"learner {name!r}: it must keep the generator it is given as .rng (for checkpoints)")
    if is_bundled(learner):
        return learner  # the bundled learners' actions are tested instead, and not checked at every call
    return _CheckedLearner(name, learner, n_actions)


_CHECKED_OWN = frozenset({"_name", "_learner", "_n_actions", "_continuous"})


class _CheckedLearner:
    """A plugin's learner whose calls are checked: actions that break the protocol (shape, type,
    range), and any exception its code raises, become a one-line :class:`PluginError` naming the
    learner. Everything else is the learner's own: attributes are read and written through, and
    ``isinstance`` sees the learner's class."""

    def __init__(self, name: str, learner: Learner, n_actions: int) -> None:
        self._name, self._learner, self._n_actions = name, learner, n_actions
        self._continuous = bool(getattr(learner, "continuous", False))

    def __getattr__(self, attribute: str):  # noqa: ANN204 - whatever the learner has
        if attribute in _CHECKED_OWN:  # not set yet (an object being unpickled): no recursion
            raise AttributeError(attribute)
        return getattr(self._learner, attribute)

    def __setattr__(self, attribute: str, value: Any) -> None:  # a setting changed is the learner's
        if attribute in _CHECKED_OWN:
            object.__setattr__(self, attribute, value)
        else:
            setattr(self._learner, attribute, value)

    @property  # type: ignore[misc]
    def __class__(self) -> type:  # isinstance() sees the learner's own class
        return type(self._learner)

    def __reduce__(self) -> tuple[Any, ...]:  # a copy or a pickle is checked as well
        return (_CheckedLearner, (self._name, self._learner, self._n_actions))

    def _call(self, method: str, *args: Any, passing: tuple[type[BaseException], ...] = (), **kwargs: Any) -> Any:
        function = getattr(self._learner, method)
        return call_plugin(f"learner {self._name!r}: {method}", function, *args, passing=passing, **kwargs)

    def _checked(self, method: str, actions: object, n: int) -> np.ndarray:
        if self._continuous:
            shape, expected = (n, 2), "finite commands"
            ok = isinstance(actions, np.ndarray) and actions.dtype.kind in "fiu" and bool(np.isfinite(actions).all())
        else:
            shape, expected = (n,), "integer actions"
            ok = isinstance(actions, np.ndarray) and actions.dtype.kind in "iu"
        if not ok or actions.shape != shape:  # type: ignore[union-attr]
            is_array = isinstance(actions, np.ndarray)
            got = f"{actions.dtype} array of shape {actions.shape}" if is_array else type(actions).__name__
            raise PluginError(f"learner {self._name!r}: {method} returned {got}, expected {expected} of shape {shape}")
        if not self._continuous and n:
            low, high = int(actions.min()), int(actions.max())
            if low < 0 or high >= self._n_actions:
                span = f"[{low}, {high}], outside [0, {self._n_actions - 1}]"
                raise PluginError(f"learner {self._name!r}: {method} returned actions in {span}")
        return actions

    def act(self, obs: np.ndarray, epsilon: np.ndarray | float) -> np.ndarray:
        return self._checked("act", self._call("act", obs, epsilon), len(obs))

    def greedy(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        return self._checked("greedy", self._call("greedy", obs, rng), len(obs))

    def update(self, *args: Any, **kwargs: Any) -> None:  # as the trainer calls it, with or without next_actions
        self._call("update", *args, **kwargs)

    def state(self) -> dict[str, np.ndarray]:
        return self._call("state")

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        # a state it refuses (ValueError, KeyError, TypeError): the caller names the file it came from
        self._call("load_state", state, passing=(ValueError, KeyError, TypeError))


def checked_state(name: str, learner: Learner) -> dict[str, np.ndarray]:
    """A learner's :meth:`state`, checked to be what a run folder can store: a mapping of identifier
    keys to numeric arrays."""
    state = learner.state()
    if not isinstance(state, dict) or not state:
        raise PluginError(f"learner {name!r}: state() returned {type(state).__name__}, expected a dict of arrays")
    for key, value in state.items():
        if not isinstance(key, str) or not key.isidentifier():
            raise PluginError(f"learner {name!r}: state() key {key!r} is not an identifier")
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "fiub":
            got = value.dtype if isinstance(value, np.ndarray) else type(value).__name__
            raise PluginError(f"learner {name!r}: state()[{key!r}] is {got}, expected a numeric array")
    return state
