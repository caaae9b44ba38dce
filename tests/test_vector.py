import gymnasium as gym
import numpy as np
import pytest

import pursuit_physics  # noqa: F401 - registers the ids
from pursuit_physics.env.vector import PursuitEvasionVectorEnv


def test_make_vec_spaces_and_step():
    env = gym.make_vec("pursuit_physics/Pursuer-v0", num_envs=6, vectorization_mode="vector_entry_point", map="small")
    obs, info = env.reset(seed=0)
    assert obs.shape == (6, 4) and env.single_observation_space.contains(obs[0])
    assert env.action_space.shape == (6,)
    obs, rewards, term, trunc, info = env.step(np.ones(6, dtype=np.int64))
    assert rewards.shape == term.shape == trunc.shape == (6,)
    assert info["pose"].shape == (6, 3)


def test_next_step_autoreset():
    env = PursuitEvasionVectorEnv(num_envs=3, map="open", max_steps=4)
    env.reset(seed=1)
    env.game.world.set_poses(
        np.array(
            [
                [[5.5, 5.5, 0.0], [7.6, 5.5, np.pi]],
                [[1.5, 1.5, 0.0], [18.5, 18.5, 0.0]],
                [[1.5, 18.5, 0.0], [18.5, 1.5, 0.0]],
            ]
        )
    )
    env.opponent = lambda obs, poses, rng: np.zeros(len(obs), dtype=np.int64)
    obs, r, term, trunc, info = env.step(np.array([1, 0, 0]))
    assert term.tolist() == [True, False, False] and r[0] == 100.0
    obs, r, term, trunc, info = env.step(np.array([1, 0, 0]))
    # game 0 was reset by this step: its action was ignored, reward 0, flags down, a fresh start
    assert r[0] == 0.0 and not term[0] and not trunc[0] and info["step"][0] == 0
    assert np.allclose(env.game.poses[0, :, :2] % 1, 0.5)
    for _ in range(2):
        obs, r, term, trunc, info = env.step(np.array([0, 0, 0]))
    assert trunc.tolist() == [False, True, True]


def test_same_seed_same_rollout():
    def rollout(seed):
        env = PursuitEvasionVectorEnv(num_envs=4, map="paper")
        env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(50):
            out.append(env.step(rng.integers(6, size=4))[0])
        return np.array(out)

    assert np.array_equal(rollout(3), rollout(3))
    assert not np.array_equal(rollout(3), rollout(4))


def test_bad_actions():
    env = PursuitEvasionVectorEnv(num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(np.array([1, 7]))
    with pytest.raises(ValueError):
        env.step(np.array([1]))
