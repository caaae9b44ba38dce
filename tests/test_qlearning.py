import numpy as np
import pytest

from pursuit_physics.learning.qlearning import EpsilonSchedule, QLearner, greedy_actions

SHAPE = (4, 3, 4, 2)


def learner(lr=0.1, gamma=0.9, seed=0):
    return QLearner(SHAPE, lr=lr, gamma=gamma, rng=np.random.default_rng(seed))


def test_update_matches_formula_and_bootstraps_on_truncation():
    q = learner()
    s, s2 = np.array([[1, 2, 3, 0]]), np.array([[2, 2, 0, 1]])
    q.table[2, 2, 0, 1] = [0, 5, 1, 0, 0, 0]  # max Q(s') = 5
    q.table[1, 2, 3, 0, 4] = 2.0
    q.update(s, np.array([4]), np.array([-1.0]), s2, np.array([False]))
    assert q.table[1, 2, 3, 0, 4] == pytest.approx(2.0 + 0.1 * (-1.0 + 0.9 * 5 - 2.0))


def test_no_bootstrap_from_terminal_capture():
    q = learner()
    s, s2 = np.array([[0, 0, 0, 0]]), np.array([[1, 0, 0, 0]])
    q.table[1, 0, 0, 0] = 50.0
    q.update(s, np.array([1]), np.array([100.0]), s2, np.array([True]))
    assert q.table[0, 0, 0, 0, 1] == pytest.approx(0.1 * 100.0)


def test_duplicate_updates_compose_sequentially():
    rng = np.random.default_rng(1)
    n = 50
    obs = np.column_stack([rng.integers(0, 2, n), rng.integers(0, 2, n), rng.integers(0, 2, n), rng.integers(0, 2, n)])
    nxt = np.column_stack([rng.integers(0, 4, n), rng.integers(0, 3, n), rng.integers(0, 4, n), rng.integers(0, 2, n)])
    actions = rng.integers(0, 2, n)
    rewards = rng.normal(size=n)
    terminal = rng.random(n) < 0.3
    batched = learner(lr=0.3)
    batched.table[...] = rng.normal(size=batched.table.shape)
    sequential = learner(lr=0.3)
    sequential.table[...] = batched.table
    before = batched.table.copy()
    batched.update(obs, actions, rewards, nxt, terminal)
    # one at a time, with targets from the table before the batch
    bootstrap = np.where(terminal, 0.0, 0.9 * before[tuple(nxt.T)].max(axis=1))
    targets = rewards + bootstrap
    for i in range(n):
        idx = tuple(obs[i]) + (actions[i],)
        sequential.table[idx] += 0.3 * (targets[i] - sequential.table[idx])
    assert np.array_equal(batched.table, sequential.table)  # the same order of operations, bit for bit
    assert not np.allclose(batched.table, before)


def test_greedy_ties_broken_uniformly_by_own_rng():
    q = np.zeros((20000, 6))
    q[:, [1, 4]] = 1.0  # actions 1 and 4 tie for best
    picks = greedy_actions(q, np.random.default_rng(0))
    assert set(np.unique(picks)) == {1, 4}
    assert abs((picks == 1).mean() - 0.5) < 0.02
    again = greedy_actions(q, np.random.default_rng(0))
    assert np.array_equal(picks, again)


def test_act_epsilon_extremes():
    q = learner()
    q.table[..., 3] = 1.0
    obs = np.zeros((1000, 4), dtype=int)
    assert (q.act(obs, 0.0) == 3).all()
    explored = q.act(obs, 1.0)
    assert len(np.unique(explored)) == 6


def test_epsilon_schedule_linear_then_flat():
    s = EpsilonSchedule(1.0, 0.05, 100)
    assert s(0) == pytest.approx(1.0)
    assert s(50) == pytest.approx(0.525)
    assert s(100) == pytest.approx(0.05)
    assert s(10_000) == pytest.approx(0.05)
    assert np.all(np.diff(s(np.arange(200))) <= 0)
    assert EpsilonSchedule(0.3, 0.1, 0)(0) == pytest.approx(0.1)
    with pytest.raises(ValueError):
        EpsilonSchedule(1.5, 0.1, 10)


def test_bad_hyperparameters():
    with pytest.raises(ValueError, match="lr"):
        QLearner(SHAPE, lr=0.0)
    with pytest.raises(ValueError, match="gamma"):
        QLearner(SHAPE, gamma=1.5)


def _numpy_act(q: QLearner, obs, epsilon, rng):
    """The epsilon-greedy rule written with numpy's own draws, as the learner's docs state it."""
    keys = rng.random((len(obs), q.n_actions))  # the tie keys, as greedy_actions draws them
    rows = q.table[tuple(np.asarray(obs).T)]
    actions = np.empty(len(obs), dtype=np.int64)
    for i, row in enumerate(rows):
        tied = row == row.max()
        actions[i] = int(np.argmax(np.where(tied, keys[i], 0.0)))
    explore = rng.random(len(obs)) < epsilon
    if explore.any():
        actions[explore] = rng.integers(q.n_actions, size=int(explore.sum()))
    return actions


@pytest.mark.parametrize("epsilon", [0.0, 0.3, 1.0, "per row"])
def test_act_draws_what_numpys_own_calls_draw(epsilon):
    q = learner(seed=11)
    values = np.random.default_rng(2).integers(0, 3, size=q.table.shape)  # many ties
    q.table[...] = values
    reference = np.random.default_rng(11)
    states = np.random.default_rng(4)
    for k in (1, 2, 17, 64):
        obs = np.column_stack([states.integers(0, n, k) for n in SHAPE])
        eps = states.random(k) if epsilon == "per row" else epsilon
        assert np.array_equal(q.act(obs, eps), _numpy_act(q, obs, eps, reference))
        # a strided column of a (K, R, 4) array, as the trainer hands over
        wide = np.stack([obs, obs[::-1]], axis=1)
        assert np.array_equal(q.act(wide[:, 1], eps), _numpy_act(q, wide[:, 1], eps, reference))
    assert q.rng.random() == reference.random()  # the same state after all of it


def test_greedy_draws_its_tie_keys_from_the_generator_it_is_given():
    q = learner(seed=1)
    q.table[..., [2, 5]] = 1.0
    obs = np.zeros((500, 4), dtype=np.int64)
    picks = q.greedy(obs, np.random.default_rng(9))
    assert np.array_equal(picks, greedy_actions(q.table[0, 0, 0, 0][None].repeat(500, 0), np.random.default_rng(9)))
    assert set(np.unique(picks)) == {2, 5}
    assert q.rng.random() == np.random.default_rng(1).random()  # its own generator untouched


def test_act_and_update_refuse_observations_and_epsilons_of_the_wrong_shape():
    q = learner()
    with pytest.raises(ValueError, match=r"expected observations of shape \(K, 4\), got \(3, 3\)"):
        q.act(np.zeros((3, 3), dtype=int), 0.1)
    with pytest.raises(ValueError, match=r"one epsilon or one per observation \(3\), got 2"):
        q.act(np.zeros((3, 4), dtype=int), [0.1, 0.2])
    with pytest.raises(ValueError, match="expected observations"):
        q.update(np.zeros(4, dtype=int), np.zeros(1, dtype=int), np.zeros(1), np.zeros((1, 4), dtype=int), [False])
