"""The less discretised world: lidar observations and continuous actions on every env."""

import copy
import math
import pickle

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import pursuit_physics as pp
from pursuit_physics.config import ConfigError
from pursuit_physics.constants import ACTION_COMPONENTS
from pursuit_physics.env.core import Game
from pursuit_physics.env.vector import PursuitEvasionVectorEnv
from pursuit_physics.learning import TrainConfig
from pursuit_physics.maps import bundled_maps
from pursuit_physics.sensors.lidar import lidar_layout
from pursuit_physics.world import World
from tests.test_sensors import _march  # an independent ray march

SLANTED = """\
size: [12, 12]
walls:
  - [[1, 1], [10, 3.5]]
  - [[2, 10], [9, 7]]
  - [[6, 4.5], [6.5, 6.2]]
  - [[0.5, 6], [3, 10.5]]
"""


def test_lidar_readings_match_an_independent_march_on_slanted_walls(tmp_path):
    path = tmp_path / "slanted.yaml"
    path.write_text(SLANTED)
    env = pp.PursuitEvasionEnv(map=str(path), observation="lidar", lidar_rays=24, lidar_range=9.0)
    walls = env.map.walls
    checked = hits = 0
    for seed in range(6):
        obs, infos = env.reset(seed=seed)
        for _ in range(5):
            obs, _, _, _, infos = env.step({a: int(env.np_random.integers(6)) for a in env.agents})
            if not env.agents:
                break
        for agent in env.agents:
            x, y, theta = infos[agent]["pose"]
            readings = infos[agent]["lidar"]
            angles = theta + np.arange(24) * 2 * math.pi / 24  # from the heading, counter-clockwise
            expected = _march(walls, np.array([x, y]), angles, 9.0)
            assert np.abs(readings - expected).max() <= 5e-4
            rays = obs[agent][6 : 6 + 24]
            np.testing.assert_allclose(rays, np.minimum(expected / 9.0, 1.0), atol=1e-4)
            checked += 1
            hits += int((readings < 9.0).sum())
    assert checked >= 6 and hits >= 50  # the rays hit walls: the comparison is not vacuous


def test_the_observation_holds_the_pose_speeds_and_the_opponent_in_view():
    env = pp.PursuitEvasionEnv(map="open", observation="lidar")
    env.reset(seed=0)
    game = env.game
    game.world.set_poses(np.array([[(5.5, 10.5, 0.0), (8.5, 12.5, math.pi)]]), np.arange(1))
    game.observe()
    names = lidar_layout(16, 1, False)
    row = dict(zip(names, game.vector_observation()[0, 0], strict=True))
    assert row["x"] == pytest.approx(5.5 / 20) and row["cos"] == pytest.approx(1.0)
    assert row["opponent_0_in_view"] == 1.0
    assert row["opponent_0_distance"] == pytest.approx(math.hypot(3, 2) / 5, rel=1e-5)
    assert row["opponent_0_bearing"] == pytest.approx(math.atan2(2, 3) / math.pi, rel=1e-5)
    evader = dict(zip(names, game.vector_observation()[0, 1], strict=True))
    assert evader["opponent_0_in_view"] == 1.0  # facing west, the pursuer is ahead of it
    game.step(np.array([[[1.0, 0.0], [0.0, 0.0]]]))  # the pursuer drives forward at top speed
    row = dict(zip(names, game.vector_observation()[0, 0], strict=True))
    assert row["speed"] == pytest.approx(1.0, abs=0.1) and abs(row["turn"]) < 0.05
    obs = game.vector_observation()
    assert obs.dtype == np.float32 and (np.abs(obs) <= 1.0).all()


def test_a_tracker_adds_its_estimate_to_the_lidar_observation():
    env = pp.PursuitEvasionEnv(map="paper", observation="lidar", tracker="oracle", pursuers=2)
    obs, _ = env.reset(seed=3)
    names = lidar_layout(16, 2, True)
    assert env.observation_space("pursuer_0").shape == (len(names),)
    game = env.game
    row = dict(zip(names, obs["pursuer_0"], strict=True))
    x, y, theta = game.poses[0, 0]
    ex, ey = game.poses[0, 2, :2]
    ahead = ((ex - x) * math.cos(theta) + (ey - y) * math.sin(theta)) / math.hypot(20, 20)
    assert row["tracked_0_estimate_ahead"] == pytest.approx(ahead, abs=1e-6) and row["tracked_0_confident"] == 1.0
    assert row["tracked_1_confident"] == 0.0  # a pursuer has one opponent: the second slot stays 0


@pytest.mark.parametrize("observation, continuous", [("lidar", False), ("lidar", True), ("grid", True)])
def test_envs_pass_the_frameworks_checkers(observation, continuous):
    settings = {"map": "small", "observation": observation, "continuous_actions": continuous, "occlusion": True}
    parallel_api_test(pp.PursuitEvasionEnv(**settings), num_cycles=100)
    parallel_seed_test(lambda: pp.PursuitEvasionEnv(**settings))
    check_env(pp.SingleAgentEnv(**settings).unwrapped, skip_render_check=True)
    env = pp.PursuitEvasionEnv(**settings)
    env.reset(seed=0)
    for _ in range(5):
        env.step({a: env.action_space(a).sample() for a in env.agents})
    clone = copy.deepcopy(env)  # a copy replays the episode's continuous actions too
    actions = {a: env.action_space(a).sample() for a in env.agents}
    a, b = env.step(actions)[0], clone.step(actions)[0]
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert pickle.loads(pickle.dumps(env)).game.steps[0] == env.game.steps[0]


def test_continuous_commands_drive_as_the_discrete_actions_do():
    game_map = pp.load_map("open")
    discrete, continuous = World(game_map, 1), World(game_map, 1)
    start = np.array([[[5.5, 5.5, 0.0], [15.5, 15.5, 1.0]]])
    discrete.set_poses(start)
    continuous.set_poses(start)
    for action in (1, 4, 5, 2, 3, 1, 0, 4):
        chosen = np.array([[action, action]])
        np.testing.assert_array_equal(discrete.step(chosen), continuous.step(ACTION_COMPONENTS[chosen]))
    half = World(game_map, 1)
    half.set_poses(start)
    for _ in range(4):
        poses = half.step(np.array([[[0.5, 0.0], [-1.0, 0.0]]]))
    assert poses[0, 0, 0] == pytest.approx(7.5, abs=0.02)  # half speed: 2 cells in 4 steps
    assert poses[0, 1, 0] < 15.5 and poses[0, 1, 1] < 15.5  # backwards along its heading
    with pytest.raises(ValueError, match="finite"):
        half.step(np.array([[[np.nan, 0.0], [0.0, 0.0]]]))


def test_the_vector_env_takes_continuous_actions_and_gives_lidar_rows():
    env = PursuitEvasionVectorEnv(num_envs=3, map="small", observation="lidar", continuous_actions=True)
    obs, infos = env.reset(seed=0)
    assert obs.shape == (3, env.game.vector_size) and infos["lidar"].shape == (3, 16)
    assert env.single_action_space.shape == (2,)
    obs, rewards, terminated, truncated, _ = env.step(np.full((3, 2), 0.5))
    assert obs.dtype == np.float32 and rewards.shape == (3,)
    with pytest.raises(ValueError, match="pairs of finite numbers"):
        env.step(np.zeros(3, dtype=np.int64))
    env.close()


def test_a_continuous_env_takes_the_papers_actions_as_integers():
    env = pp.PursuitEvasionEnv(map="small", continuous_actions=True)
    env.reset(seed=0)
    env.step({"pursuer_0": 1, "evader_0": np.array([0.2, -0.3])})
    with pytest.raises(ValueError, match="two finite numbers"):
        env.step({"pursuer_0": [1.0, 2.0, 3.0], "evader_0": 0})


def test_the_tabular_trainer_refuses_the_continuous_world_in_one_line():
    with pytest.raises(ConfigError, match="observation.*tabular learners"):
        TrainConfig.make(map="small", observation="lidar").validate()
    with pytest.raises(ConfigError, match="continuous_actions"):
        TrainConfig.make(map="small", continuous_actions=True).validate()
    with pytest.raises(ConfigError, match="observation: must be one of grid, lidar"):
        pp.GameConfig.make("small", observation="camera")


@pytest.mark.parametrize("map_name", bundled_maps())
def test_lidar_reads_walls_on_every_bundled_map(map_name):
    game = Game(map_name, 4, observation="lidar")
    game.reset(np.random.default_rng(0))
    readings = game.lidar()
    assert readings.shape == (4, 2, 16) and (readings > 0).all() and (readings <= 10.0).all()


def test_rays_cast_only_for_the_robots_that_read_them_are_the_same():
    everyone = Game(pp.GameConfig.make("paper", observation="lidar"), 8)
    learner_only = Game(pp.GameConfig.make("paper", observation="lidar"), 8)
    learner_only.cast_lidar_for([0])
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    everyone.reset(rng_a)
    learner_only.reset(rng_b)
    for _ in range(20):
        actions = rng_a.integers(6, size=(8, 2))
        rng_b.integers(6, size=(8, 2))
        everyone.step(actions)
        learner_only.step(actions)
        full, part = everyone.vector_observation(), learner_only.vector_observation()
        assert np.array_equal(full[:, 0], part[:, 0]) and np.array_equal(
            everyone.lidar()[:, 0], learner_only.lidar()[:, 0]
        )
        assert np.isnan(learner_only.lidar()[:, 1]).all()  # not cast: reading them shows
        assert np.array_equal(full[:, 1, :6], part[:, 1, :6])  # the rest of the other's row is computed
    vec = PursuitEvasionVectorEnv(num_envs=4, map="paper", observation="lidar")
    obs, infos = vec.reset(seed=0)
    assert np.isfinite(obs).all() and np.isfinite(infos["lidar"]).all()
    vec.close()
