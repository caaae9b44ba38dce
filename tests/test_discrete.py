import math

import numpy as np
import pytest

from pursuit_physics.constants import NOT_SENSED, SENSED
from pursuit_physics.discrete import cells, heading_bins, in_view, observe
from pursuit_physics.env.core import Game


def test_cells_floor_and_clip():
    xy = np.array([[0.0, 0.0], [0.99, 19.99], [5.5, 7.2], [-0.3, 20.4], [19.0, 3.0]])
    assert cells(xy, 20, 20).tolist() == [[0, 0], [0, 19], [5, 7], [0, 19], [19, 3]]


def test_cells_and_heading_bins_write_into_a_given_array_as_they_return():
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(-2, 22, 200), rng.uniform(-2, 22, 200), rng.uniform(-7, 7, 200)])
    out = np.full((200, 3), -99, dtype=np.int64)
    cells(poses[:, :2], 20, 20, out=out[:, :2])
    heading_bins(poses[:, 2], out=out[:, 2])
    assert out[:, :2].tolist() == cells(poses[:, :2], 20, 20).tolist()
    assert out[:, 2].tolist() == heading_bins(poses[:, 2]).tolist()
    assert out[:, :2].min() >= 0 and out[:, 0].max() <= 19 and set(out[:, 2].tolist()) <= {0, 1, 2, 3}


@pytest.mark.parametrize(
    ("deg", "expected"),
    [
        (0, 0),
        (44, 0),
        (46, 1),
        (90, 1),
        (180, 2),
        (-180, 2),
        (-90, 3),
        (270, 3),
        (359, 0),
        (-44, 0),
        (-46, 3),
        (720, 0),
    ],
)
def test_heading_bins(deg, expected):
    assert heading_bins(math.radians(deg)) == expected


def pose_pair(p, e):
    return np.array([[p, e]], dtype=float)


def sensing(poses, sensor="binary", occlusion=False, game_map="open", pursuers=1, evaders=1):
    """``(z, sensed, distance)`` of one game whose robots stand at ``poses``, as the game computes them."""
    game = Game(game_map, sensor=sensor, occlusion=occlusion, pursuers=pursuers, evaders=evaders)
    game.world.set_poses(np.asarray(poses, dtype=float).reshape(1, -1, 3))
    obs, sensed, distance = game.observe()
    return obs[..., 3], sensed, distance


def test_binary_sensor_half_disc():
    # pursuer heading +x; evader straight ahead at 4: the pursuer sees it, the evader (facing away) not
    z, sensed, distance = sensing(pose_pair((5, 5, 0), (9, 5, 0)))
    assert sensed.tolist() == [[True, False]] and z.tolist() == [[SENSED, NOT_SENSED]]
    assert distance[0].tolist() == pytest.approx([4, 4])
    # just beside (90 degrees off the heading) still counts: 180-degree field of view
    assert sensing(pose_pair((5, 5, 0), (5, 8, 0)))[1][0, 0]
    # behind: not seen
    assert not sensing(pose_pair((5, 5, 0), (3, 5, 0)))[1][0, 0]
    # out of range 5
    assert not sensing(pose_pair((5, 5, 0), (10.01, 5, 0)))[1][0, 0]
    assert sensing(pose_pair((5, 5, 0), (10.0, 5, 0)))[1][0, 0]
    # the evader heading towards the pursuer sees it
    assert sensing(pose_pair((5, 5, 0), (8, 5, math.pi)))[1][0, 1]


def test_range_readings():
    for gap, expected in ((0.2 + 0.6, 0), (2.5, 2), (5.0, 4)):
        z, _, _ = sensing(pose_pair((5, 5, 0), (5 + gap, 5, math.pi)), sensor="range")
        assert z.tolist() == [[expected, expected]]
    z, _, _ = sensing(pose_pair((5, 5, 0), (7.5, 5, 0)), sensor="range")
    assert z.tolist() == [[2, 5]]  # the evader faces away: nothing in view, the last bin


def test_in_view_narrow_fov():
    seen, _ = in_view(pose_pair((0, 0, 0), (3, 3, 0)), fov=math.radians(60))
    assert not seen[0, 0, 1]
    seen, distance = in_view(pose_pair((0, 0, 0), (3, 1, 0)), fov=math.radians(60))
    assert seen[0, 0, 1] and not seen[0, 0, 0]  # a robot never sees itself
    assert distance[0, 0, 1] == distance[0, 1, 0] == pytest.approx(math.sqrt(10))


def test_occlusion_blocks_sight_through_a_wall():
    # the small map's block spans x 3-7, y 4-6: the robots face each other across it
    poses = pose_pair((5, 2.5, math.pi / 2), (5, 7.5, -math.pi / 2))
    assert sensing(poses, game_map="small")[1].tolist() == [[True, True]]
    assert sensing(poses, occlusion=True, game_map="small")[1].tolist() == [[False, False]]
    beside = pose_pair((1.5, 2.5, math.pi / 2), (1.5, 6.5, -math.pi / 2))  # past the block's end
    assert sensing(beside, occlusion=True, game_map="small")[1].tolist() == [[True, True]]


def test_observe_layout():
    poses = pose_pair((3.7, 2.1, math.pi / 2), (10.2, 0.5, -math.pi / 2))
    obs = observe(poses, np.array([[1, 0]]), 20, 20)
    assert obs.tolist() == [[[3, 2, 1, 1], [10, 0, 3, 0]]]


def test_rewards_table():
    sensed = np.array([[False, False], [True, False], [False, True], [True, True], [True, True]])
    caught = np.array([[False, False]] * 4 + [[False, True]])  # the evader caught in the last step
    r = Game("small", 5).score(sensed, caught)
    assert r.tolist() == [[-1, 1], [1, 1], [-1, -1], [1, -1], [100, -100]]


def test_sensor_sees_any_opponent_and_ranges_the_nearest():
    # pursuers 0 and 1, evaders 2 and 3; robot 0 heads +x with both evaders ahead, a teammate too
    poses = [(5, 5, 0), (6, 5, 0), (9, 5, 0), (7, 5, math.pi)]
    z, sensed, _ = sensing(poses, sensor="range", pursuers=2, evaders=2)
    assert sensed[0].tolist() == [True, True, False, True]  # evader 2 faces away from everyone
    assert z[0].tolist() == [2, 1, 5, 1]  # robot 3 sees pursuer 1, the nearer one, at 1


def test_team_rewards():
    teams = np.array([0, 0, 1, 1])
    sensed = np.array([[True, False, False, True], [False, False, True, False], [True, True, True, True]])
    caught = np.array([[False] * 4, [False, False, True, False], [False, False, True, True]])
    game = Game("open", 3, pursuers=2, evaders=2)
    assert game.teams.tolist() == teams.tolist()
    r = game.score(sensed, caught)
    assert r.tolist() == [
        [1, -1, 1, -1],  # no capture: step and sensor rewards per agent
        [100, 100, -100, 1],  # one capture: +100 to every pursuer, -100 to the captured evader
        [200, 200, -100, -100],  # two in one step: +100 per capture to every pursuer
    ]
    in_play = np.array([[True, True, True, False]] * 3)  # an evader captured earlier gets nothing
    assert game.score(sensed, caught, in_play)[:, 3].tolist() == [0, 0, 0]
