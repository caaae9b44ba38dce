"""Constants and enums of the game, in one place (as MiniGrid's ``core/constants.py``).

Every number here is a fact of the paper "Reinforcement Learning in
Pursuit-Evasion Games" unless its comment says otherwise.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

TEAMS: tuple[str, str] = ("pursuer", "evader")
"""The two teams; agents are named after theirs, ``pursuer_0, ..., evader_0, ...`` (see :func:`agent_names`)."""

PURSUER = 0
"""Team index of the pursuers (and the first entry of every per-team pair below)."""
EVADER = 1
"""Team index of the evaders."""

MAX_TEAM = 32
"""Most robots a team may have."""


def agent_names(pursuers: int = 1, evaders: int = 1) -> tuple[str, ...]:
    """``("pursuer_0", ..., "pursuer_{N-1}", "evader_0", ..., "evader_{M-1}")``: the order of every
    robot axis of the batched arrays."""
    return tuple(f"pursuer_{i}" for i in range(pursuers)) + tuple(f"evader_{i}" for i in range(evaders))


class Action(IntEnum):
    """The paper's six actions, in the paper's order."""

    STOP = 0
    FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3
    MOVE_TURN_LEFT = 4
    MOVE_TURN_RIGHT = 5


class Heading(IntEnum):
    """The four heading bins; heading 0 points along +x, angles grow counter-clockwise."""

    EAST = 0
    NORTH = 1
    WEST = 2
    SOUTH = 3


N_ACTIONS = len(Action)
N_HEADINGS = len(Heading)

ACTION_COMPONENTS = np.array(
    [
        # (linear, angular): linear 1 = one cell per action, angular 1 = a quarter turn (left)
        (0.0, 0.0),  # stop
        (1.0, 0.0),  # forward
        (0.0, 1.0),  # turn left
        (0.0, -1.0),  # turn right
        (1.0, 1.0),  # move and turn left
        (1.0, -1.0),  # move and turn right
    ],
    dtype=np.float64,
)
"""Linear and angular component of each action, indexed by :class:`Action`."""

QUARTER_TURN = math.pi / 2

# Sensor (paper: range 5, 180-degree field of view, binary reading).
SENSOR_RANGE = 5.0
SENSOR_FOV = math.pi
SENSED = 0
"""Binary sensor value when the other robot is sensed (the paper's convention)."""
NOT_SENSED = 1
"""Binary sensor value when the other robot is not sensed."""
RANGE_BINS = 5
"""Distance bins of the ``range`` sensor (the paper's first try)."""

# Rewards per step, (pursuer, evader).
REWARD_STEP = (-1.0, 1.0)
"""Every step without capture."""
REWARD_SENSED = (2.0, -2.0)
"""Added when the agent's own sensor sees the other robot (and no capture)."""
REWARD_CAPTURE = (100.0, -100.0)
"""The capture step's reward, replacing the two above: the captured evader's, and every pursuer's
for each evader captured in that step (a team reward)."""

# Episode (public code: capture at centre distance <= 1.5 cells, at most 999 steps).
CAPTURE_DISTANCE = 1.5
MAX_STEPS = 999

# Learning (paper: lr 0.01, discount 0.9, 100,000 episodes).
LEARNING_RATE = 0.01
DISCOUNT = 0.9
EPISODES = 100_000

# Physics defaults (ours: the paper has no physics).
ROBOT_RADIUS = 0.3
WALL_RADIUS = 0.1
"""Half-thickness of the walls' collision shapes around their segments, in cells."""
SUBSTEPS = 10
SOLVER_ITERATIONS = 5
"""pymunk solver iterations per substep (see benchmarks/bench_physics.py for what fewer cost and keep)."""
GAMES_PER_SPACE = 32
"""Games tiled in one pymunk space; a world of more games holds several spaces (see world.World)."""
DEFAULT_MAP = "paper"

RENDER_FPS = 10
"""Frames per second of the envs' render metadata and of capture videos by default."""

PAPER_LOGGED_RUN = {
    "median_steps_early": 295.0,
    "median_steps_late": 85.0,
    "capture_rate_early": 0.81,
    "capture_rate_late": 0.96,
}
"""The paper's logged run, its training figures over episodes 0-40,000 (early) and 40,000-100,000 (late):
all the paper's logs give of it (``shared/PAPER.md``); the reproduction's tables and figures set ours beside them."""

REPRODUCTION_GOALS = {
    "median_steps_late": ("at most", 70.0),
    "capture_rate_late": ("at least", 0.98),
    "pair_deadlocks": ("at most", 0.20),
    "late_stretches": ("at most", 0.0),
}
"""The project's goals for a reproduction that beats the paper's logged run, set before the tracker
arm was trained (each a relation and a bound, in the arms table's units: steps, rates, counts): the
paper's 85 late steps and 96% late captures with room to spare, no arms race left after
exploration ends (no late stretch at the step limit), and a greedy pair that plays the game out."""
