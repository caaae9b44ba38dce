import math

import numpy as np
import pytest

from pursuit_physics.constants import NOT_SENSED, SENSED
from pursuit_physics.discrete import Sensor, cells, heading_bins, in_view, observe
from pursuit_physics.env.core import step_rewards


def test_cells_floor_and_clip():
    xy = np.array([[0.0, 0.0], [0.99, 19.99], [5.5, 7.2], [-0.3, 20.4], [19.0, 3.0]])
    assert cells(xy, 20, 20).tolist() == [[0, 0], [0, 19], [5, 7], [0, 19], [19, 3]]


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


def test_binary_sensor_half_disc():
    s = Sensor()
    # pursuer at origin heading +x; evader straight ahead at 4: pursuer sees it
    sensed, dist = s.sensed(pose_pair((5, 5, 0), (9, 5, 0)))
    assert sensed.tolist() == [[True, False]] and dist[0] == pytest.approx(4)
    # just beside (90 degrees off the heading) still counts: 180-degree field of view
    assert s.sensed(pose_pair((5, 5, 0), (5, 8, 0)))[0][0, 0]
    # behind: not seen
    assert not s.sensed(pose_pair((5, 5, 0), (3, 5, 0)))[0][0, 0]
    # out of range 5
    assert not s.sensed(pose_pair((5, 5, 0), (10.01, 5, 0)))[0][0, 0]
    assert s.sensed(pose_pair((5, 5, 0), (10.0, 5, 0)))[0][0, 0]
    # the evader heading towards the pursuer sees it
    assert s.sensed(pose_pair((5, 5, 0), (8, 5, math.pi)))[0][0, 1]


def test_readings_binary_and_range():
    b = Sensor("binary")
    z = b.readings(np.array([[True, False]]), np.array([2.0]))
    assert z.tolist() == [[SENSED, NOT_SENSED]]
    r = Sensor("range")
    assert r.n_values == 6 and r.not_sensed == 5
    z = r.readings(np.array([[True, True], [True, False], [True, True]]), np.array([0.2, 2.5, 5.0]))
    assert z.tolist() == [[0, 0], [2, 5], [4, 4]]


def test_in_view_narrow_fov():
    seen, _ = in_view(pose_pair((0, 0, 0), (3, 3, 0)), fov=math.radians(60))
    assert not seen[0, 0]
    seen, _ = in_view(pose_pair((0, 0, 0), (3, 1, 0)), fov=math.radians(60))
    assert seen[0, 0]


def test_occlusion_uses_line_of_sight():
    s = Sensor(occlusion=True)
    calls = []

    def los(games, agents):
        calls.append((games.tolist(), agents.tolist()))
        return np.zeros(len(games), dtype=bool)

    sensed, _ = s.sensed(pose_pair((5, 5, 0), (8, 5, math.pi)), los)
    assert not sensed.any()
    assert calls == [([0, 0], [0, 1])]
    with pytest.raises(ValueError):
        s.sensed(pose_pair((5, 5, 0), (8, 5, 0)))


def test_bad_sensor_model():
    with pytest.raises(ValueError, match="sensor must be one of"):
        Sensor("sonar")


def test_observe_layout():
    poses = pose_pair((3.7, 2.1, math.pi / 2), (10.2, 0.5, -math.pi / 2))
    obs = observe(poses, np.array([[1, 0]]), 20, 20)
    assert obs.tolist() == [[[3, 2, 1, 1], [10, 0, 3, 0]]]


def test_rewards_table():
    sensed = np.array([[False, False], [True, False], [False, True], [True, True], [True, True]])
    captured = np.array([False, False, False, False, True])
    r = step_rewards(sensed, captured)
    assert r.tolist() == [[-1, 1], [1, 1], [-1, -1], [1, -1], [100, -100]]
