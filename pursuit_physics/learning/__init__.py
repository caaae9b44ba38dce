"""Learning: the Learner protocol, Q-learners and PPO, the trainers, run folders, evaluation, exploits, sweeps."""

from .config import DeepSettings, EvalConfig, TrainConfig
from .evaluate import evaluate, evaluate_run, results_table
from .learner import Learner, Seat, seat_layout
from .ppo import PPOPolicy
from .qlearning import EpsilonSchedule, QLearner, SarsaLearner, greedy_actions, state_strides
from .registry import learner_names, register_learner
from .runs import RunError, load_qtables
from .trainer import Trainer
from .training import train

__all__ = [
    "DeepSettings",
    "EpsilonSchedule",
    "EvalConfig",
    "Learner",
    "PPOPolicy",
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
