"""Learning: the Learner protocol and Q-learners, the trainer, run folders, evaluation, exploitability and sweeps."""

from .config import EvalConfig, TrainConfig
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
    "load_qtables",
    "seat_layout",
    "train",
]
