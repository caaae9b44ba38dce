"""A trained PPO policy as plain arrays: the actor of Stable-Baselines3's ``MlpPolicy``, run in numpy.

``train --learner ppo`` trains with Stable-Baselines3 (:mod:`~pursuit_physics.learning.deep`);
the run folder keeps only the actor's weights, as numeric arrays in ``qtables.npz`` (read with
``allow_pickle=False``), and its architecture and spaces in ``policy.json``. Evaluation, videos,
exploitability and frozen ``learned:RUN`` sides rebuild the policy from those arrays with this
class: no pickle is read, and neither torch nor Stable-Baselines3 is needed to play a trained run.

The arrays (:meth:`PPOPolicy.state`): ``hidden_<i>_weight`` ``(out, in)`` and ``hidden_<i>_bias``
for each hidden layer, ``action_weight`` and ``action_bias`` of the output layer, ``activation``
(0 tanh, 1 relu) and, for continuous actions, ``log_std`` ``(2,)`` of the Gaussian.
"""

from __future__ import annotations

import numpy as np

from ..constants import N_ACTIONS

__all__ = ["ACTIVATIONS", "PPOPolicy"]

ACTIVATIONS = ("tanh", "relu")
"""The hidden layers' activation, by the code stored in ``activation``."""


class PPOPolicy:
    """A PPO actor over lidar observations ``(n, D)``: discrete (the paper's 6 actions, by their
    logits) or continuous (``(n, 2)`` commands, a Gaussian's mean clipped to [-1, 1]).

    It plays, it does not learn: :meth:`update` refuses, as PPO learns from whole rollouts in
    Stable-Baselines3 (``train --learner ppo``), not transition by transition.
    """

    on_policy = True
    deep = True
    """trained by :mod:`~pursuit_physics.learning.deep`, not by the tabular trainer"""
    observes = "lidar"
    """reads the lidar observation vector (``Game.vector_observation``), not the grid"""

    def __init__(
        self,
        state_shape: tuple[int, ...] = (),
        *,
        n_actions: int = N_ACTIONS,
        lr: float = 0.0,
        gamma: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.rng = rng if rng is not None else np.random.default_rng()
        self.hidden: list[tuple[np.ndarray, np.ndarray]] = []
        self.action_weight = np.zeros((n_actions, 0))
        self.action_bias = np.zeros(n_actions)
        self.log_std: np.ndarray | None = None
        self.activation = 0

    @property
    def continuous(self) -> bool:
        """It outputs ``(n, 2)`` commands rather than action indices."""
        return self.log_std is not None

    @property
    def n_inputs(self) -> int:
        """Length of the observation vector it reads."""
        first = self.hidden[0][0] if self.hidden else self.action_weight
        return int(first.shape[1])

    def _output(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_inputs:
            raise ValueError(
                f"the PPO policy reads observations of {self.n_inputs} numbers, got shape {x.shape}: "
                "play it in the game it was trained in (same lidar rays, opponents and tracker)"
            )
        squash = np.tanh if self.activation == 0 else (lambda v: np.maximum(v, 0.0))
        for weight, bias in self.hidden:
            x = squash(x @ weight.T + bias)
        return x @ self.action_weight.T + self.action_bias

    def greedy(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """The deterministic policy: the most likely action ``(n,)`` (ties to the lowest), or the mean
        command ``(n, 2)`` clipped to [-1, 1]."""
        out = self._output(obs)
        if self.continuous:
            return np.clip(out, -1.0, 1.0)
        return np.argmax(out, axis=1)

    @property
    def values_label(self) -> str:
        """What :meth:`action_values` gives: the action distribution, or the mean command."""
        return "mean command" if self.continuous else "probability"

    def action_values(self, obs: np.ndarray) -> np.ndarray:
        """A discrete policy's action probabilities ``(n, 6)`` (the softmax of its logits), or a
        continuous one's mean commands ``(n, 2)``, clipped to [-1, 1]; nothing is drawn."""
        out = self._output(obs)
        if self.continuous:
            return np.clip(out, -1.0, 1.0)
        p = np.exp(out - out.max(axis=1, keepdims=True))
        return p / p.sum(axis=1, keepdims=True)

    def act(self, obs: np.ndarray, epsilon: np.ndarray | float = 0.0) -> np.ndarray:
        """Actions sampled from the policy's own distribution (what PPO explores with); ``epsilon``
        is not used."""
        out = self._output(obs)
        if self.continuous:
            noise = self.rng.standard_normal(out.shape)
            return np.clip(out + noise * np.exp(self.log_std), -1.0, 1.0)
        logits = out - out.max(axis=1, keepdims=True)
        p = np.exp(logits)
        p /= p.sum(axis=1, keepdims=True)
        u = self.rng.random((len(p), 1))
        return np.minimum((np.cumsum(p, axis=1) < u).sum(axis=1), p.shape[1] - 1)

    def update(self, *args: object, **kwargs: object) -> None:
        raise TypeError(
            "a PPO policy learns from rollouts in Stable-Baselines3 (train --learner ppo), not from single transitions"
        )

    def state(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for i, (weight, bias) in enumerate(self.hidden):
            out[f"hidden_{i}_weight"], out[f"hidden_{i}_bias"] = weight, bias
        out["action_weight"], out["action_bias"] = self.action_weight, self.action_bias
        out["activation"] = np.array(self.activation, dtype=np.int64)
        if self.log_std is not None:
            out["log_std"] = self.log_std
        return out

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        """Put back :meth:`state` arrays, checked: the layers must chain, the numbers be finite."""
        for key in ("action_weight", "action_bias", "activation"):
            if key not in state:
                raise KeyError(f"no {key!r}: not a PPO policy's arrays")
        hidden = []
        i = 0
        while f"hidden_{i}_weight" in state:
            hidden.append((state[f"hidden_{i}_weight"], state.get(f"hidden_{i}_bias")))
            i += 1
        layers = [*hidden, (state["action_weight"], state["action_bias"])]
        width = None
        for j, (weight, bias) in enumerate(layers):
            name = f"hidden_{j}" if j < len(hidden) else "action"
            if (
                not isinstance(weight, np.ndarray)
                or not isinstance(bias, np.ndarray)
                or weight.ndim != 2
                or bias.shape != weight.shape[:1]
                or weight.dtype.kind != "f"
                or bias.dtype.kind != "f"
            ):
                raise ValueError(f"{name}: expected a float (out, in) weight and an (out,) bias")
            if width is not None and weight.shape[1] != width:
                raise ValueError(f"{name}: takes {weight.shape[1]} inputs, the layer before gives {width}")
            if not (np.isfinite(weight).all() and np.isfinite(bias).all()):
                raise ValueError(f"{name}: holds non-finite numbers")
            width = weight.shape[0]
        activation = state["activation"]
        if activation.shape != () or activation.dtype.kind not in "iu" or int(activation) not in (0, 1):
            raise ValueError(f"activation: expected 0 (tanh) or 1 (relu), got {activation!r}"[:120])
        log_std = state.get("log_std")
        if log_std is not None:
            if log_std.shape != (2,) or width != 2 or log_std.dtype.kind != "f" or not np.isfinite(log_std).all():
                raise ValueError("log_std: a continuous policy has two outputs and two finite log_std")
        elif width != N_ACTIONS:
            raise ValueError(f"action: a discrete policy has {N_ACTIONS} outputs, got {width}")
        self.hidden = [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in hidden]
        self.action_weight = np.asarray(state["action_weight"], np.float64)
        self.action_bias = np.asarray(state["action_bias"], np.float64)
        self.activation = int(activation)
        self.log_std = None if log_std is None else np.asarray(log_std, np.float64)

    def describe(self) -> dict[str, object]:
        """Architecture and spaces, as ``policy.json`` stores them."""
        return {
            "kind": "ppo actor (Stable-Baselines3 MlpPolicy)",
            "observation": {"type": "Box", "low": -1.0, "high": 1.0, "shape": [self.n_inputs]},
            "action": {"type": "Box", "low": -1.0, "high": 1.0, "shape": [2]}
            if self.continuous
            else {"type": "Discrete", "n": int(self.action_weight.shape[0])},
            "hidden": [int(w.shape[0]) for w, _ in self.hidden],
            "activation": ACTIVATIONS[self.activation],
            "deterministic": "argmax of the logits" if not self.continuous else "the Gaussian's mean, clipped",
        }
