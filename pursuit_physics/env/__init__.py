"""Environments: the PettingZoo ParallelEnv, single-agent Gymnasium wrappers and the batched game core."""

from .core import Game, StepResult, resolve_map, step_rewards
from .parallel import PursuitEvasionEnv
from .single import SingleAgentEnv, random_policy
from .vector import PursuitEvasionVectorEnv

__all__ = [
    "Game",
    "PursuitEvasionEnv",
    "PursuitEvasionVectorEnv",
    "SingleAgentEnv",
    "StepResult",
    "random_policy",
    "resolve_map",
    "step_rewards",
]
