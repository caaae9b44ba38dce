"""Learners by name: the bundled learning rules and those that plugins register.

A learner is anything that implements :class:`~pursuit_physics.learning.learner.Learner`; a
factory builds one from ``(state_shape, *, n_actions, lr, gamma, rng)``. Once registered,
``train --learner NAME`` trains it, and ``eval``, ``render``, ``exploit``, ``sweep`` and frozen
``learned:RUN`` sides rebuild it from a run folder: the folder keeps each learner's name and
its whole :meth:`~pursuit_physics.learning.learner.Learner.state`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..plugins import PluginError, Registry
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
    return learner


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
