"""The start poses' kernel draws what the numpy code it replaced drew, from the same generator."""

import numpy as np
import pytest

from pursuit_physics.constants import N_HEADINGS, QUARTER_TURN
from pursuit_physics.draws import generator_handle
from pursuit_physics.env import Game, GameConfig
from pursuit_physics.env.spawn import spawn_cells, spawn_poses


def numpy_spawn(game: Game, rng: np.random.Generator, n: int) -> np.ndarray:
    """The start poses as the game drew them in numpy, robot by robot, then the headings, again
    for the games that break a rule (the reference the kernel must match)."""
    cells = [game._spawn_cells[r, : game._spawn_counts[r]] for r in range(game.config.n_agents)]
    pursuers, evaders = game._pursuers, game._evaders
    r = game.config.n_agents
    poses = np.empty((n, r, 3))
    todo = np.arange(n)
    while len(todo):
        for agent, robot_cells in enumerate(cells):
            poses[todo, agent, :2] = robot_cells[rng.integers(len(robot_cells), size=len(todo))]
        poses[todo, :, 2] = rng.integers(N_HEADINGS, size=(len(todo), r)) * QUARTER_TURN
        xy = poses[todo, :, :2]
        gaps = np.linalg.norm(xy[:, pursuers, None] - xy[:, None, evaders], axis=3)
        bad = (gaps <= game.capture_distance).any(axis=(1, 2))
        if r > 2:
            bad |= (xy[:, :, None] == xy[:, None, :]).all(axis=3).sum(axis=(1, 2)) > r
        todo = todo[bad]
    return poses


@pytest.mark.parametrize(
    ("map_name", "pursuers", "evaders", "capture"),
    [("paper", 1, 1, None), ("small", 1, 1, 4.0), ("open", 2, 3, 2.5), ("maze", 3, 2, None)],
)
def test_spawn_kernel_draws_as_numpy_did(map_name, pursuers, evaders, capture):
    extra = {} if capture is None else {"capture_distance": capture}
    game = Game(GameConfig.make(map_name, pursuers=pursuers, evaders=evaders, **extra))
    mine, numpys = np.random.default_rng(11), np.random.default_rng(11)
    for n in (1, 7, 64):
        assert np.array_equal(game.spawn_poses(mine, n), numpy_spawn(game, numpys, n))
    assert mine.random() == numpys.random()  # the generators are left in the same state


def test_spawn_that_finds_no_poses_says_why(monkeypatch):
    import pursuit_physics.env.core as core

    game = Game(GameConfig.make("small"))
    rng = np.random.default_rng(0)
    # one cell for both robots: every draw breaks the rule, and the kernel says so
    handle = generator_handle(rng)
    cells, counts = spawn_cells([np.array([[2.5, 2.5]]), np.array([[2.5, 2.5]])])
    poses, found = spawn_poses(handle, cells, counts, np.array([0]), np.array([1]), 1.5, 50, 4)
    assert not found and poses.shape == (4, 2, 3)
    monkeypatch.setattr(core, "SPAWN_TRIES", 0)
    with pytest.raises(RuntimeError, match="map small: no start poses found for 1 pursuer.* in 0 tries"):
        game.spawn_poses(rng, 3)
