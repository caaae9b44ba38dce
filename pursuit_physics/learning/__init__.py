"""Learning: the Learner protocol and Q-learners, the trainer, run folders, evaluation, exploitability and sweeps."""

from .config import EvalConfig, TrainConfig
from .evaluate import evaluate, evaluate_run, results_table
from .learner import Learner, Seat, seat_layout
from .qlearning import EpsilonSchedule, QLearner, SarsaLearner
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
    "load_qtables",
    "results_table",
    "seat_layout",
    "train",
]
