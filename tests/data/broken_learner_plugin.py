"""A plugin whose learner acts with a column of actions, (n, 1) instead of (n,): the tests' broken third-party code."""

import pursuit_physics as pp
from pursuit_physics.learning import QLearner


class ColumnLearner(QLearner):
    def act(self, obs, epsilon, rng=None):
        return super().act(obs, epsilon)[:, None]


pp.register_learner("broken_learner_test", ColumnLearner, replace=True)
