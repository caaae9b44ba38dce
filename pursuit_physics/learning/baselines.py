"""Team policies for evaluation and videos: learned (greedy or epsilon-greedy), random, and scripted chase and flee.

Every policy chooses the actions of one team's robots in the batched state of K games:
``policy(obs, poses, in_play, rng)`` with ``obs`` the members' ``(K, n, 4)`` observations,
``poses`` every robot's ``(K, R, 3)`` true pose and ``in_play`` ``(K, R)`` the robots still in
the game (only the scripted baselines look at those two); it returns ``(K, n)`` actions.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence

import numpy as np

from ..constants import ACTION_COMPONENTS, EVADER, N_ACTIONS, PURSUER, Action
from ..discrete import cells, heading_bins
from ..env.config import GameConfig
from ..env.core import Game
from ..maps import Map
from .learner import Learner
from .qlearning import QLearner

__all__ = [
    "EVADER_POLICIES",
    "Choice",
    "PURSUER_POLICIES",
    "GridPaths",
    "Policy",
    "action_buffer",
    "as_actions",
    "chase_policy",
    "flee_policy",
    "greedy_policy",
    "learned_policy",
    "random_policy",
    "reads_lidar",
    "team_actions",
    "team_observations",
]

Policy = Callable[[np.ndarray, np.ndarray, np.ndarray, np.random.Generator], np.ndarray]

PURSUER_POLICIES = ("learned", "random", "chase")
EVADER_POLICIES = ("learned", "random", "flee")

# Heading bin of each grid move: +x, +y, -x, -y.
_MOVES = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])
_MOVE_LIST = _MOVES.tolist()  # the moves as Python ints, for the per-cell loops


class GridPaths:
    """Shortest 4-connected paths over a map's free cells (breadth-first, cached per source cell)."""

    def __init__(self, game_map: Map) -> None:
        self.map = game_map
        self.free = ~game_map.occupancy
        self._cache: dict[tuple[int, int], np.ndarray] = {}

    def distances(self, source: tuple[int, int]) -> np.ndarray:
        """Path lengths ``(W, H)`` from ``source`` to every cell (-1 where unreachable)."""
        key = (int(source[0]), int(source[1]))
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        w, h = self.free.shape
        dist = np.full((w, h), -1, dtype=np.int64)
        if self.free[key]:
            dist[key] = 0
            queue = deque([key])
            while queue:
                x, y = queue.popleft()
                for dx, dy in _MOVE_LIST:
                    nx, ny = x + dx, y + dy
                    if 0 <= nx < w and 0 <= ny < h and self.free[nx, ny] and dist[nx, ny] < 0:
                        dist[nx, ny] = dist[x, y] + 1
                        queue.append((nx, ny))
        self._cache[key] = dist
        return dist

    def step_towards(self, cell: tuple[int, int], dist_to_goal: np.ndarray) -> int | None:
        """The heading bin of a neighbour one step closer to the goal (None if at it or cut off)."""
        here = dist_to_goal[cell]
        w, h = dist_to_goal.shape
        if here <= 0:
            return None
        for heading, (dx, dy) in enumerate(_MOVE_LIST):
            nx, ny = cell[0] + dx, cell[1] + dy
            if 0 <= nx < w and 0 <= ny < h and dist_to_goal[nx, ny] == here - 1:
                return heading
        return None


def _drive(current: np.ndarray, wanted: int | None) -> int:
    """The action that turns a robot with heading bin ``current`` towards ``wanted``, or drives on."""
    if wanted is None:
        return int(Action.STOP)
    turn = (wanted - int(current)) % 4
    if turn == 0:
        return int(Action.FORWARD)
    if turn == 1:
        return int(Action.TURN_LEFT)
    if turn == 3:
        return int(Action.TURN_RIGHT)
    return int(Action.TURN_LEFT)  # a half turn: start it to the left


def random_policy(obs: np.ndarray, poses: np.ndarray, in_play: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Uniformly random actions."""
    return rng.integers(N_ACTIONS, size=obs.shape[:2])


Choice = Callable[[int, np.ndarray, np.ndarray, np.ndarray], None]
"""``on_choice(member, obs, actions, explored)``: what a learned policy read and chose for one team
member in every game: ``obs`` ``(K, ...)``, ``actions`` ``(K,)`` or ``(K, 2)``, ``explored`` ``(K,)``
(the action was drawn at random, not the greedy one)."""


def learned_policy(learners: Sequence[Learner], epsilon: float = 0.0, on_choice: Choice | None = None) -> Policy:
    """The learned policy of a team: member ``j`` plays by ``learners[j]`` (the same learner for
    every member with shared tables), greedy or, with ``epsilon`` > 0, epsilon-greedy; ties and
    exploration drawn from the caller's generator. Learners that read the lidar (``observes =
    "lidar"``) make a policy that does too (see :func:`team_observations`), and continuous ones
    (``continuous``) one that returns ``(K, n, 2)`` commands (exploring: uniform commands).
    ``on_choice`` (see :data:`Choice`) sees every member's choice; it draws nothing."""
    lidar = {getattr(learner, "observes", "grid") == "lidar" for learner in learners}
    if len(lidar) > 1:
        raise ValueError("a team's learners must all read the grid or all the lidar")
    reads_lidar = lidar == {True}
    continuous = any(bool(getattr(learner, "continuous", False)) for learner in learners)
    tail = (2,) if continuous else ()

    def policy(obs: np.ndarray, poses: np.ndarray, in_play: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        obs = np.asarray(obs) if reads_lidar else np.asarray(obs, dtype=np.int64)
        out = np.empty(obs.shape[:2] + tail, dtype=np.float64 if continuous else np.int64)
        for j in range(obs.shape[1]):
            out[:, j] = learners[j].greedy(obs[:, j], rng)
            explore = None
            if epsilon > 0:
                explore = rng.random(len(out)) < epsilon
                n = int(explore.sum())
                out[explore, j] = rng.uniform(-1.0, 1.0, (n, 2)) if continuous else rng.integers(N_ACTIONS, size=n)
            if on_choice is not None:
                on_choice(j, obs[:, j], out[:, j], np.zeros(len(out), bool) if explore is None else explore)
        return out

    policy.observes = "lidar" if reads_lidar else "grid"  # type: ignore[attr-defined]
    return policy


def reads_lidar(policy: Policy) -> bool:
    """The policy reads the lidar vectors (``policy.observes == "lidar"``), not the grid."""
    return getattr(policy, "observes", "grid") == "lidar"


def team_observations(policy: Policy, game: Game, obs: np.ndarray) -> np.ndarray:
    """What a team policy reads, for every robot: the grid observations ``obs`` ``(K, R, 4)``, or the
    game's lidar vectors ``(K, R, D)`` for a policy that reads the lidar (:func:`reads_lidar`)."""
    return game.vector_observation() if reads_lidar(policy) else obs


def action_buffer(config: GameConfig, n_games: int) -> np.ndarray:
    """An array for one step's actions: ``(K, R)`` action indices, or ``(K, R, 2)`` commands in a game
    with ``continuous_actions`` (where the paper's actions are played as their commands)."""
    if config.continuous_actions:
        return np.zeros((n_games, config.n_agents, 2))
    return np.zeros((n_games, config.n_agents), dtype=np.int64)


def as_actions(picked: np.ndarray, buffer: np.ndarray) -> np.ndarray:
    """A policy's choices in the form of ``buffer`` (see :func:`action_buffer`): action indices become
    their commands in a continuous game; commands in a discrete game are a ValueError."""
    picked = np.asarray(picked)
    if buffer.ndim == 3:
        return ACTION_COMPONENTS[picked] if picked.dtype.kind in "iu" else picked
    if picked.dtype.kind not in "iu":
        raise ValueError("a policy of continuous commands plays only in a game with continuous_actions")
    return picked


def team_actions(
    game: Game,
    obs: np.ndarray,
    policies: Sequence[tuple[np.ndarray, Policy, np.random.Generator]],
    buffer: np.ndarray,
    games: np.ndarray | None = None,
) -> np.ndarray:
    """Fill ``buffer`` (see :func:`action_buffer`) with the choices of each ``(members, policy, rng)``
    for its robots in every game, or in ``games`` only; return it."""
    poses, in_play = game.poses, game.in_play
    for members, policy, rng in policies:
        seen = team_observations(policy, game, obs)
        if games is None:
            buffer[:, members] = as_actions(policy(seen[:, members], poses, in_play, rng), buffer)
        else:
            picked = policy(seen[games][:, members], poses[games], in_play[games], rng)
            buffer[games[:, None], members] = as_actions(picked, buffer)
    return buffer


def greedy_policy(tables: np.ndarray | Sequence[np.ndarray], epsilon: float = 0.0) -> Policy:
    """:func:`learned_policy` of Q-tables, one per team member (or one table for a lone agent)."""
    tables = [tables] if isinstance(tables, np.ndarray) else list(tables)
    return learned_policy([QLearner.from_table(t) for t in tables], epsilon)


def _path_policy(
    game_map: Map,
    team: np.ndarray,
    others: np.ndarray,
    goal: Callable[[GridPaths, tuple, list[tuple]], np.ndarray],
    drive_at_goal: bool,
) -> Policy:
    """A scripted policy for the robots ``team`` that each follow the shortest grid path to a goal.

    ``goal(paths, my_cell, other_cells)`` gives the path lengths to the goal from every cell, given
    the cells of the ``others`` still in the game (never empty when called).
    """
    paths = GridPaths(game_map)
    w, h = game_map.width, game_map.height

    def policy(obs: np.ndarray, poses: np.ndarray, in_play: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        # Python lists of every game's cells, headings and who is left: indexing numpy per game costs more
        mine = cells(poses[:, team, :2], w, h).tolist()
        theirs = cells(poses[:, others, :2], w, h).tolist()
        headings = heading_bins(poses[:, team, 2]).tolist()
        alive = np.asarray(in_play)[:, others].tolist()
        out = np.full((len(poses), len(team)), int(Action.STOP), dtype=np.int64)
        for g in range(len(poses)):
            left = [tuple(c) for c, free in zip(theirs[g], alive[g], strict=True) if free]
            if not left:
                continue
            for j in range(len(team)):
                here = tuple(mine[g][j])
                dist = goal(paths, here, left)
                wanted = paths.step_towards(here, dist)
                if wanted is None and dist[here] == 0 and drive_at_goal:
                    wanted = headings[g][j]  # in the goal's cell: drive at it
                out[g, j] = _drive(headings[g][j], wanted)
        return out

    return policy


def _nearest(paths: GridPaths, here: tuple, others: list[tuple]) -> tuple:
    """The cell among ``others`` nearest to ``here`` by path (the first one when none is reachable)."""
    if len(others) == 1:
        return others[0]
    lengths = [paths.distances(o)[here] for o in others]
    reachable = [(d, i) for i, d in enumerate(lengths) if d >= 0]
    return others[min(reachable)[1]] if reachable else others[0]


def chase_policy(game_map: Map, pursuers: np.ndarray | None = None, evaders: np.ndarray | None = None) -> Policy:
    """Pursuers that know where the evaders are: each follows the shortest grid path to the nearest
    evader still free (the Greedy policy of Kim et al., cited by the paper). ``pursuers`` and
    ``evaders`` are the robot indices of the teams (default: robot 0 against robot 1)."""
    pursuers = np.array([PURSUER]) if pursuers is None else np.asarray(pursuers)
    evaders = np.array([EVADER]) if evaders is None else np.asarray(evaders)
    return _path_policy(
        game_map, pursuers, evaders, lambda paths, here, free: paths.distances(_nearest(paths, here, free)), True
    )


_TARGETS_KEPT = 1 << 16
"""How many goals a flee policy keeps (each a reference to a cached path map): the farthest cell
from a pursuer depends on the two cells only, and an evaluation meets the same pairs again and
again; a bound keeps a long evaluation on a large map from growing without end."""


def flee_policy(game_map: Map, evaders: np.ndarray | None = None, pursuers: np.ndarray | None = None) -> Policy:
    """Evaders that each head for the reachable cell farthest by path from their nearest pursuer."""
    evaders = np.array([EVADER]) if evaders is None else np.asarray(evaders)
    pursuers = np.array([PURSUER]) if pursuers is None else np.asarray(pursuers)

    targets: dict[tuple[tuple, tuple], np.ndarray] = {}  # the goal of each (cell, pursuer's cell) met

    def farthest(paths: GridPaths, here: tuple, chasers: list[tuple]) -> np.ndarray:
        pursuer = _nearest(paths, here, chasers)
        found = targets.get((here, pursuer))
        if found is None:
            if len(targets) >= _TARGETS_KEPT:
                targets.clear()
            score = np.where(paths.distances(here) >= 0, paths.distances(pursuer), -1)
            found = paths.distances(np.unravel_index(int(np.argmax(score)), score.shape))
            targets[(here, pursuer)] = found
        return found

    return _path_policy(game_map, evaders, pursuers, farthest, False)
