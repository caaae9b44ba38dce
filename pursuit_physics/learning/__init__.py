"""Learning: independent Q-learners, the trainer, run folders, evaluation and baselines."""

from .config import EvalConfig, TrainConfig
from .qlearning import EpsilonSchedule, QLearner
from .runs import RunError, load_qtables
from .trainer import Trainer, train

__all__ = ["EpsilonSchedule", "EvalConfig", "QLearner", "RunError", "TrainConfig", "Trainer", "load_qtables", "train"]
