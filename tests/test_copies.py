"""Envs that third-party tools can copy: pickle, deepcopy, SuperSuit's vector wrappers, state_space,
the vector env's frames and metadata."""

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
import supersuit as ss
from gymnasium.vector import AutoresetMode

import pursuit_physics  # noqa: F401 - registers the Gymnasium ids
from pursuit_physics import PursuitEvasionEnv
from pursuit_physics.env.vector import PursuitEvasionVectorEnv
from pursuit_physics.world import wrap_angle


def _pose_gap(a: np.ndarray, b: np.ndarray) -> float:
    gap = np.abs(a - b)
    gap[..., 2] = np.abs(wrap_angle(a[..., 2] - b[..., 2]))
    return float(gap.max())


def _actions(rng: np.random.Generator) -> dict[str, int]:
    return {"pursuer_0": int(rng.integers(6)), "evader_0": int(rng.integers(6))}


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("map_name", ["paper", "maze"])
def test_parallel_env_copy_continues_exactly(how, map_name):
    env = PursuitEvasionEnv(map=map_name, occlusion=True)
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(60):  # into the episode, wall contacts included on the maze
        env.step(_actions(rng))
        if not env.agents:
            env.reset()
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    assert twin.agents == env.agents
    np.testing.assert_array_equal(twin.state(), env.state())
    for _ in range(300):
        actions = _actions(rng)
        if not env.agents:
            a, _ = env.reset()
            b, _ = twin.reset()
        else:
            a, ra, *_ = env.step(actions)
            b, rb, *_ = twin.step(actions)
            assert ra == rb
        for agent in a:
            np.testing.assert_array_equal(a[agent], b[agent])
        assert _pose_gap(env.state(), twin.state()) == 0.0  # replayed: bit for bit


def test_unstarted_and_finished_envs_copy():
    env = PursuitEvasionEnv(map="small")
    twin = copy.deepcopy(env)
    assert (
        twin.agents == [] and twin.reset(seed=1)[0]["pursuer_0"].tolist() == env.reset(seed=1)[0]["pursuer_0"].tolist()
    )


@pytest.mark.parametrize("env_id", ["pursuit_physics/Pursuer-v0", "pursuit_physics/Evader-v0"])
def test_single_agent_env_copy_continues_exactly(env_id):
    env = gym.make(env_id, map="rooms")
    env.reset(seed=2)
    for _ in range(40):
        env.step(env.action_space.sample())
    twin = pickle.loads(pickle.dumps(env))
    for step in range(200):
        action = step % 6
        a = env.step(action)
        b = twin.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        np.testing.assert_array_equal(a[4]["pose"], b[4]["pose"])
        if a[2] or a[3]:
            env.reset()
            twin.reset()


@pytest.mark.parametrize(("k", "tracker"), [(1, "none"), (40, "none"), (8, "histogram"), (8, "kalman")])
def test_vector_env_copy_continues_with_the_same_observations(k, tracker):
    # a tracker's beliefs are part of the state: a copy that restarted them would read other sectors
    env = PursuitEvasionVectorEnv(num_envs=k, map="paper", max_steps=80, tracker=tracker)
    env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(50):
        env.step(rng.integers(6, size=k))
    twin = copy.deepcopy(env)
    gaps = []
    for _ in range(200):
        actions = rng.integers(6, size=k)
        a = env.step(actions)
        b = twin.step(actions)
        np.testing.assert_array_equal(a[0], b[0])  # the same discrete observations
        for x, y in zip(a[1:4], b[1:4], strict=True):
            np.testing.assert_array_equal(x, y)
        gaps.append(_pose_gap(env.game.poses, twin.game.poses))
        if tracker != "none":
            np.testing.assert_allclose(env.game.tracker.belief(), twin.game.tracker.belief(), atol=1e-9)
    # joint and contact impulses start anew in the copy (documented): close, not bit-equal
    assert max(gaps) < 1e-2


def test_vector_env_renders_a_frame_per_game_and_declares_autoreset():
    env = PursuitEvasionVectorEnv(num_envs=3, map="small", render_mode="rgb_array")
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert "rgb_array" in env.metadata["render_modes"]
    env.reset(seed=0)
    frames = env.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    assert all(f.dtype == np.uint8 and f.ndim == 3 and f.shape[2] == 3 for f in frames)
    assert not np.array_equal(frames[0], frames[1])  # different games, different pictures
    assert PursuitEvasionVectorEnv(num_envs=2, map="small").render() is None
    with pytest.raises(ValueError, match="render_mode"):
        PursuitEvasionVectorEnv(num_envs=2, map="small", render_mode="human")
    vec = gym.make_vec(
        "pursuit_physics/Evader-v0", num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array"
    )
    vec.reset(seed=0)
    assert len(vec.render()) == 2
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP


def test_state_space_holds_the_state():
    env = PursuitEvasionEnv(map="rooms")
    env.reset(seed=5)
    for _ in range(30):
        env.step({"pursuer_0": 1, "evader_0": 4})
        assert env.state_space.contains(env.state())


def test_supersuit_concatenated_vector_env_steps():
    env = ss.pettingzoo_env_to_vec_env_v1(PursuitEvasionEnv(map="small", max_steps=50))
    vec = ss.concat_vec_envs_v1(env, 3, num_cpus=0, base_class="gymnasium")
    obs, infos = vec.reset(seed=0)
    assert obs.shape == (6, 4)  # 3 copies x 2 agents
    rng = np.random.default_rng(0)
    finished = 0
    for _ in range(300):
        obs, rewards, terms, truncs, infos = vec.step(rng.integers(6, size=6))
        assert obs.shape == (6, 4) and rewards.shape == (6,)
        finished += int(np.sum(terms | truncs))
    assert finished > 0  # episodes ended and the wrapper reset them
    vec.close()


def test_a_tracker_that_does_not_pickle_restarts_in_the_copy_with_a_warning(caplog):
    env = PursuitEvasionVectorEnv(num_envs=2, map="small", tracker="histogram")
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.int64))
    env.game.tracker.callback = lambda: None  # as a plugin's tracker might hold: lambdas do not pickle
    twin = copy.deepcopy(env)
    assert "does not pickle" in caplog.text
    assert twin.game.tracker is not env.game.tracker and not hasattr(twin.game.tracker, "callback")
    obs = twin.step(np.zeros(2, dtype=np.int64))[0]  # it starts its trackers over and plays on
    assert obs.shape == env.step(np.zeros(2, dtype=np.int64))[0].shape
