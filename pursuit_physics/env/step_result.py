"""What one step of K games produced: :class:`StepResult`, and its observation, :class:`Observed`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["Observed", "StepResult"]


class Observed(NamedTuple):
    """An observation of K games (see :class:`StepResult`)."""

    obs: np.ndarray
    sensed: np.ndarray
    distance: np.ndarray


@dataclass(kw_only=True)
class StepResult:
    """What one step of K games produced (arrays with a leading K axis, R = pursuers + evaders);
    built by name only, so that no two fields can be swapped unnoticed."""

    obs: np.ndarray
    """``(K, R, 4)`` discrete observations ``(x, y, heading, z)`` per agent."""
    rewards: np.ndarray
    """``(K, R)`` rewards (0 for agents out of the game)."""
    captured: np.ndarray
    """``(K,)`` the step captured the last evader: the episode terminates."""
    truncated: np.ndarray
    """``(K,)`` the step reached ``max_steps`` with evaders left."""
    sensed: np.ndarray
    """``(K, R)`` each agent's sensor sees an opponent."""
    distance: np.ndarray
    """``(K, R)`` each agent's distance to the nearest opponent still in the game (inf if none)."""
    terminated: np.ndarray | None = None
    """``(K, R)`` the agent's episode terminated in this step: an evader captured in it, or every
    pursuer when the last evader was."""
    in_play: np.ndarray | None = None
    """``(K, R)`` the agents still in the game after this step (captured evaders leave it)."""
    poses: np.ndarray | None = None
    """``(K, R, 3)`` the poses after this step, before any game is restarted (read-only)."""
