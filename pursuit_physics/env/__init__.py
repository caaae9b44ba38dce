"""Environments: the PettingZoo ParallelEnv, single-agent Gymnasium wrappers and the batched game core."""

from .config import GameConfig, Rewards, resolve_map
from .core import Game
from .parallel import PursuitEvasionEnv
from .rollout import Rollout
from .single import SingleAgentEnv, random_policy
from .step_result import StepResult
from .vector import PursuitEvasionVectorEnv

__all__ = [
    "Game",
    "GameConfig",
    "Rewards",
    "Rollout",
    "PursuitEvasionEnv",
    "PursuitEvasionVectorEnv",
    "SingleAgentEnv",
    "StepResult",
    "random_policy",
    "resolve_map",
]
