import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker
from pettingzoo.test import parallel_api_test, parallel_seed_test

import pursuit_physics  # noqa: F401 - registers the Gymnasium ids
from pursuit_physics import PursuitEvasionEnv, SingleAgentEnv
from pursuit_physics.env.core import Game
from pursuit_physics.maps import load_map

from .conftest import BUNDLED, step_twins, twin_games


@pytest.mark.parametrize("map_name", BUNDLED)
def test_pettingzoo_api_and_seed(map_name):
    parallel_api_test(PursuitEvasionEnv(map=map_name), num_cycles=300)
    parallel_seed_test(lambda: PursuitEvasionEnv(map=map_name))


@pytest.mark.parametrize("env_id", ["pursuit_physics/Pursuer-v0", "pursuit_physics/Evader-v0"])
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id)
    # check_env makes the env again in every render mode; "human" needs a display, which the
    # window test (tests/test_window.py) provides and where check_env runs with render checks
    check_env(env.unwrapped, skip_render_check=True)
    frames = gym.make(env_id, render_mode="rgb_array").unwrapped
    frames.reset(seed=0)
    env_render_passive_checker(frames)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert "pose" in info


def test_spaces_and_infos():
    env = PursuitEvasionEnv(map="rooms", sensor="range")
    assert env.possible_agents == ["pursuer_0", "evader_0"]
    assert env.observation_space("pursuer_0") is env.observation_space("pursuer_0")
    assert env.observation_space("evader_0").nvec.tolist() == [20, 20, 4, 6]
    assert env.action_space("pursuer_0").n == 6
    obs, infos = env.reset(seed=3)
    for agent in env.possible_agents:
        pose = infos[agent]["pose"]
        assert pose.shape == (3,)
        assert obs[agent][0] == math.floor(pose[0]) and obs[agent][1] == math.floor(pose[1])
        assert infos[agent]["captured"] is False


def rollout(seed, steps=150, map_name="paper"):
    env = PursuitEvasionEnv(map=map_name)
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    poses = [np.stack([infos[a]["pose"] for a in env.possible_agents])]
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
        actions = {a: int(rng.integers(6)) for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        poses.append(np.stack([infos[a]["pose"] for a in env.possible_agents]))
    return np.array(poses)


def test_same_seed_same_trajectory_different_seed_differs():
    a, b, c = rollout(1), rollout(1), rollout(2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_rewards_follow_rules_and_capture_terminates():
    env = PursuitEvasionEnv(map="open")
    env.reset(seed=0)
    # place the robots facing each other two cells apart, then drive the pursuer forward
    env.game.world.set_poses(np.array([[[5.5, 5.5, 0.0], [7.6, 5.5, math.pi]]]))
    obs, rewards, terms, truncs, infos = env.step({"pursuer_0": 1, "evader_0": 0})
    assert terms == {"pursuer_0": True, "evader_0": True}
    assert rewards == {"pursuer_0": 100.0, "evader_0": -100.0}
    assert infos["pursuer_0"]["captured"] and env.agents == []
    with pytest.raises(RuntimeError):
        env.step({"pursuer_0": 0, "evader_0": 0})


def test_sensing_rewards_in_env():
    env = PursuitEvasionEnv(map="open")
    env.reset(seed=0)
    # the pursuer faces the evader 4 cells away; the evader faces away
    env.game.world.set_poses(np.array([[[5.5, 5.5, 0.0], [9.5, 5.5, 0.0]]]))
    obs, rewards, terms, truncs, infos = env.step({"pursuer_0": 0, "evader_0": 0})
    assert obs["pursuer_0"][3] == 0 and obs["evader_0"][3] == 1
    assert rewards == {"pursuer_0": 1.0, "evader_0": 1.0}
    assert not any(terms.values())


def test_truncation_at_max_steps():
    env = PursuitEvasionEnv(map="open", max_steps=5)
    env.reset(seed=0)
    env.game.world.set_poses(np.array([[[1.5, 1.5, math.pi], [18.5, 18.5, 0.0]]]))
    for i in range(5):
        obs, rewards, terms, truncs, infos = env.step({"pursuer_0": 0, "evader_0": 0})
        assert truncs["pursuer_0"] == (i == 4) and not terms["pursuer_0"]
    assert env.agents == []


def test_occlusion_blocks_sensor_through_walls():
    # The pursuer at (4.5, 9.6) faces +x; the evader at (8.0, 12.9) is 4.8 cells away, in view,
    # but the line between them crosses the corner of the block [0:5, 10:15].
    poses = np.array([[[4.5, 9.6, 0.0], [8.0, 12.9, math.pi]]])
    for occlusion, expected in ((False, True), (True, False)):
        env = PursuitEvasionEnv(map="paper", occlusion=occlusion)
        env.reset(seed=0)
        env.game.world.set_poses(poses)
        _, sensed, _ = env.game.observe()
        assert sensed[0, 0] == expected
    # with a clear line, occlusion changes nothing
    env.game.world.set_poses(np.array([[[5.5, 7.5, 0.0], [9.5, 7.5, math.pi]]]))
    _, sensed, _ = env.game.observe()
    assert sensed[0].tolist() == [True, True]


def test_bad_actions_and_arguments():
    env = PursuitEvasionEnv()
    env.reset(seed=0)
    for bad in (6, -1, 1.5, "1", None, True):
        with pytest.raises(ValueError, match="action for 'pursuer_0'"):
            env.step({"pursuer_0": bad, "evader_0": 0})
    with pytest.raises(ValueError, match="missing action"):
        env.step({"pursuer_0": 0})
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"pursuer_0": 0, "evader_0": 0, "ghost": 1})
    with pytest.raises(ValueError, match="render_mode"):
        PursuitEvasionEnv(render_mode="human")
    with pytest.raises(ValueError, match="sensor"):
        PursuitEvasionEnv(sensor="lidar")
    with pytest.raises(ValueError, match="capture_distance"):
        PursuitEvasionEnv(capture_distance=0.2)
    with pytest.raises(ValueError, match="max_steps"):
        PursuitEvasionEnv(max_steps=0)
    with pytest.raises(ValueError, match="map"):
        PursuitEvasionEnv(map=3)
    with pytest.raises(ValueError, match="role"):
        SingleAgentEnv(role="referee")


def test_start_state():
    game = Game(load_map("paper"))
    rng = np.random.default_rng(0)
    poses = game.spawn_poses(rng, 500)
    assert (np.linalg.norm(poses[:, 0, :2] - poses[:, 1, :2], axis=1) > 1.5).all()
    assert np.allclose(poses[..., :2] % 1, 0.5)
    assert set(np.round(poses[..., 2] / (math.pi / 2)).astype(int).ravel()) == {0, 1, 2, 3}
    cells = poses[..., :2].astype(int)
    assert not game.map.occupancy[cells[..., 0], cells[..., 1]].any()


def test_batched_game_matches_single_envs():
    game_map = load_map("paper")
    k = 4
    rng = np.random.default_rng(5)
    batched, singles = twin_games(game_map, Game(game_map).spawn_poses(rng, k))
    for _ in range(100):
        res, ones = step_twins(batched, singles, rng.integers(6, size=(k, 2)))
        for g, (s, one) in enumerate(zip(singles, ones, strict=True)):
            assert np.array_equal(res.obs[g], one.obs[0])
            assert np.array_equal(res.rewards[g], one.rewards[0])
            assert np.allclose(batched.poses[g], s.poses[0], atol=1e-3)  # close, not bit-equal (docs/environments.md)
        # the paper's table: -1 / +1 a step, +2 / -2 while sensing, +100 / -100 at capture
        expected = np.where(res.sensed, [1.0, -1.0], [-1.0, 1.0])
        expected[res.captured] = [100.0, -100.0]
        assert np.array_equal(res.rewards, expected)


def test_single_agent_opponent_policy():
    seen = []

    def always_stop(obs, info, rng):
        seen.append(obs.copy())
        return 0

    env = SingleAgentEnv(role="evader", opponent=always_stop, map="open")
    obs, info = env.reset(seed=0)
    start = env.game.state()[0].copy()
    env.step(1)
    assert np.allclose(env.game.state()[0], start, atol=1e-6)  # the pursuer stood still
    assert len(seen) == 1


def test_episode_slots_deal_out_episodes():
    from pursuit_physics.env.rollout import EpisodeSlots
    from pursuit_physics.env.step_result import StepResult

    slots = EpisodeSlots(n_games=3, n_episodes=4, first=10)
    assert slots.episode_of.tolist() == [10, 11, 12]

    def result(ended):
        ended = np.array(ended)
        return StepResult(
            obs=None, rewards=np.ones((3, 2)), captured=ended, truncated=np.zeros(3, bool), sensed=None, distance=None
        )

    done = slots.record(result([False, True, True]))
    assert done.tolist() == [1, 2] and slots.returns[1].tolist() == [1.0, 1.0]
    restart = slots.release(done)
    assert restart.tolist() == [1]  # only one episode (13) was left to start
    assert slots.episode_of[1] == 13 and slots.active.tolist() == [True, True, False]
    assert slots.returns[1].tolist() == [0.0, 0.0] and not slots.all_finished
    restart = slots.release(slots.record(result([True, True, True])))  # the idle game does not count again
    assert restart.tolist() == [] and slots.finished == 4 and slots.all_finished
