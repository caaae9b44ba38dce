"""Learning: the Learner protocol and Q-learners, the trainer, run folders, evaluation, exploitability and sweeps."""

from .config import EvalConfig, TrainConfig
from .evaluate import evaluate, evaluate_run, results_table
from .learner import Learner, Seat, seat_layout
from .qlearning import EpsilonSchedule, QLearner, SarsaLearner, greedy_actions, state_strides
from .registry import learner_names, register_learner
from .runs import RunError, load_qtables
from .trainer import Trainer, train

__all__ = [
    "EpsilonSchedule",
    "EvalConfig",
    "Learner",
    "QLearner",
    "RunError",
    "SarsaLearner",
    "Seat",
    "TrainConfig",
    "Trainer",
    "evaluate",
    "evaluate_run",
    "greedy_actions",
    "learner_names",
    "load_qtables",
    "register_learner",
    "results_table",
    "seat_layout",
    "state_strides",
    "train",
]
