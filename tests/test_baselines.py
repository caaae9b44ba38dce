import numpy as np

from pursuit_physics.constants import Action
from pursuit_physics.env.config import GameConfig
from pursuit_physics.learning import EvalConfig
from pursuit_physics.learning.baselines import GridPaths, chase_policy, flee_policy, greedy_policy
from pursuit_physics.learning.evaluate import Episodes, evaluate, summarize
from pursuit_physics.maps import load_map


def test_grid_paths_go_around_walls():
    paths = GridPaths(load_map("paper"))
    dist = paths.distances((7, 2))
    assert dist[7, 2] == 0 and dist[7, 3] == 1
    assert dist[2, 7] == 5 + 5  # around the block [0:5, 0:5]
    assert dist[0, 0] == -1  # inside a block


def test_chase_turns_towards_and_drives_at_the_evader():
    policy = chase_policy(load_map("open"))
    rng = np.random.default_rng(0)
    facing = np.array([[[5.5, 5.5, 0.0], [9.5, 5.5, 0.0]]])
    playing = np.ones((1, 2), dtype=bool)
    assert policy(None, facing, playing, rng)[0, 0] == Action.FORWARD
    behind = np.array([[[5.5, 5.5, np.pi / 2], [9.5, 5.5, 0.0]]])
    assert policy(None, behind, playing, rng)[0, 0] == Action.TURN_RIGHT


def test_flee_moves_away():
    policy = flee_policy(load_map("open"))
    rng = np.random.default_rng(0)
    # evader at (10.5, 10.5) facing +x with the pursuer at its left: the far corner is (19, 0) or (19, 19) side
    poses = np.array([[[2.5, 10.5, 0.0], [10.5, 10.5, 0.0]]])
    assert policy(None, poses, np.ones((1, 2), dtype=bool), rng)[0, 0] == Action.FORWARD


def test_baselines_ranking_on_open_field():
    results = evaluate(
        GameConfig.make("open", max_steps=400),
        None,
        EvalConfig(episodes=40, seed=1),
        pairings=[("chase", "random"), ("random", "random"), ("random", "flee")],
    )
    chase, rand, flee = results
    assert chase["capture_rate"] == 1.0 and chase["median_steps"] < rand["median_steps"] / 3
    assert flee["capture_rate"] < rand["capture_rate"]


def test_greedy_policy_follows_table():
    table = np.zeros((3, 3, 4, 2, 6))
    table[1, 2, 3, 0, 5] = 1.0
    policy = greedy_policy(table)
    assert policy(np.array([[[1, 2, 3, 0]]]), None, None, np.random.default_rng(0)).tolist() == [[5]]


def test_summary_counts_uncaptured_as_max_steps():
    captured = np.array([1, 1, 0, 0, 1], bool)
    ep = Episodes(np.array([10, 20, 999, 999, 30]), captured, np.zeros((5, 2)), captured.astype(int), np.array([0, 1]))
    s = summarize(ep, np.random.default_rng(0), bootstrap=200)
    assert s["median_steps"] == 30 and s["capture_rate"] == 0.6
    assert s["median_steps_ci"][0] <= 30 <= s["median_steps_ci"][1]


def test_chase_goes_for_the_nearest_free_evader_and_flee_from_the_nearest_pursuer():
    game_map = load_map("open")
    pursuers, evaders = np.array([0, 1]), np.array([2, 3])
    chase = chase_policy(game_map, pursuers, evaders)
    rng = np.random.default_rng(0)
    # pursuer 0 at (5.5, 5.5) heading +x: evader 2 straight ahead (near), evader 3 far behind
    poses = np.array([[[5.5, 5.5, 0.0], [15.5, 15.5, 0.0], [8.5, 5.5, 0.0], [1.5, 5.5, 0.0]]])
    playing = np.ones((1, 4), dtype=bool)
    assert chase(None, poses, playing, rng)[0, 0] == Action.FORWARD
    playing[0, 2] = False  # evader 2 is captured: pursuer 0 turns towards evader 3
    assert chase(None, poses, playing, rng)[0, 0] in (Action.TURN_LEFT, Action.TURN_RIGHT)
    # an evader heads away from its nearest pursuer: evader 3 at (12.5, 12.5) facing +x is nearer
    # pursuer 1, so it makes for the corner (0, 0), not for (19, 19) as fleeing pursuer 0 would
    flee = flee_policy(game_map, evaders, pursuers)
    poses[0, 3] = [12.5, 12.5, 0.0]
    assert flee(None, poses, np.ones((1, 4), dtype=bool), rng)[0, 1] in (Action.TURN_LEFT, Action.TURN_RIGHT)


def test_flee_keeps_a_bounded_memory_of_its_goals_without_changing_a_choice(monkeypatch):
    """The farthest cell from a pursuer depends on the two cells only: the flee policy remembers it
    per pair, and a memory cleared at every step chooses the same actions."""
    from pursuit_physics.learning import baselines

    game_map = load_map("paper")
    rng = np.random.default_rng(3)
    free = np.argwhere(~game_map.occupancy) + 0.5
    states = []
    for _ in range(40):
        pick = free[rng.integers(len(free), size=(16, 2))]
        poses = np.concatenate([pick, rng.uniform(-np.pi, np.pi, (16, 2, 1))], axis=2)
        states.append(poses)
    remembering = flee_policy(game_map)
    chosen = [remembering(None, poses, np.ones((16, 2), dtype=bool), rng) for poses in states * 2]
    monkeypatch.setattr(baselines, "_TARGETS_KEPT", 1)
    forgetting = flee_policy(game_map)
    again = [forgetting(None, poses, np.ones((16, 2), dtype=bool), rng) for poses in states * 2]
    assert all(np.array_equal(a, b) for a, b in zip(chosen, again, strict=True))
    assert len({a.tobytes() for a in chosen}) > 10  # the states differ, and so do the choices
