"""Deep learners: Stable-Baselines3 PPO on the lidar observation, in the same run folders as the tabular ones.

``train --learner ppo --observation lidar [--continuous-actions] --steps N`` trains one robot of
one side against a fixed opponent (``--evader-policy random|flee|learned:RUN`` or the pursuer's),
or, with both sides learning, both in alternating phases: each side trains against the other's
latest policy, frozen (sampling its actions), for ``steps / phases`` env-steps at a time.

Why alternating phases rather than one PPO over the PettingZoo env (SuperSuit's parameter sharing,
PettingZoo's own tutorial): sharing parameters is for agents that want the same thing; a pursuer
and an evader have opposite rewards and different action goals, so they need two networks, and
two independent learners updating at once chase a moving target (the learned-pair deadlocks of the
paper's Q-learners). Each phase is an ordinary single-agent problem with a stationary opponent,
trained on the batched games of :class:`~pursuit_physics.learning.sb3_env.GameVecEnv`.

The run folder is that of a tabular run: ``config.json``, ``metrics.csv`` (one row per episode),
``checkpoint.npz`` after every PPO update (the networks, Adam's moments, the generators, the
env-steps done) and, at the end, ``qtables.npz`` with each learner's actor weights as plain arrays
(see :mod:`~pursuit_physics.learning.ppo`) and ``policy.json`` with its architecture and spaces.
Nothing is pickled: no Stable-Baselines3 ``.zip`` is written or read. A killed run resumes from
its last checkpoint; the games in progress then start over, so a resumed run continues the same
learning but is not bit-identical to an uninterrupted one (tabular runs are).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..constants import TEAMS
from ..env.config import resolve_map
from ..env.rollout import Finished
from ..files import StorageError, storage_error
from ..maps import Map
from ..sensors.lidar import lidar_layout
from ..world import resolve_workers
from . import runs
from .baselines import Policy
from .config import TrainConfig
from .evaluate import frozen_team
from .lifecycle import (
    GracefulStop,
    RecentEpisodes,
    RunClaim,
    TrainResult,
    config_hash,
    progress_bar,
    start_run,
    write_final,
)
from .ppo import PPOPolicy

__all__ = ["POLICY_FILE", "DeepTrainer", "actor_state", "require_deep", "sampling_policy", "train_deep"]

log = logging.getLogger(__name__)

POLICY_FILE = "policy.json"


def require_deep(learner: str = "ppo") -> None:
    """Raise a one-line ConfigError naming what to install when Stable-Baselines3 or torch is missing."""
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError as exc:
        raise ConfigError(
            "learner",
            f"{learner} trains with Stable-Baselines3 and torch ({exc.name} is not installed): "
            "pip install 'pursuit_physics[deep]'",
        ) from None


def actor_state(policy: Any) -> dict[str, np.ndarray]:
    """The actor of a Stable-Baselines3 ``ActorCriticPolicy`` (an MLP) as :class:`PPOPolicy` arrays."""
    from torch import nn

    def array(t: Any) -> np.ndarray:
        return t.detach().cpu().numpy().astype(np.float32)

    out: dict[str, np.ndarray] = {}
    linear = [m for m in policy.mlp_extractor.policy_net if isinstance(m, nn.Linear)]
    for i, layer in enumerate(linear):
        out[f"hidden_{i}_weight"], out[f"hidden_{i}_bias"] = array(layer.weight), array(layer.bias)
    out["action_weight"], out["action_bias"] = array(policy.action_net.weight), array(policy.action_net.bias)
    out["activation"] = np.array(0 if policy.activation_fn is nn.Tanh else 1, dtype=np.int64)
    if hasattr(policy, "log_std"):
        out["log_std"] = array(policy.log_std)
    return out


def sampling_policy(actor: PPOPolicy) -> Policy:
    """A team policy playing ``actor`` as PPO explores: actions drawn from its distribution (from the
    actor's own generator)."""

    def policy(obs: np.ndarray, poses: np.ndarray, in_play: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.stack([actor.act(obs[:, j]) for j in range(obs.shape[1])], axis=1)

    policy.observes = "lidar"  # type: ignore[attr-defined]
    return policy


@dataclass
class _Side:
    """One learning robot: its seat, its games and its PPO."""

    seat: str
    env: Any
    model: Any
    actor: PPOPolicy
    """its latest actor as plain arrays: what the other side plays against when both learn"""


class DeepTrainer:
    """The PPO learners of a run and their games (see the module's docstring).

    Args:
        config: the run's settings (a deep ``learner``).
        game_map: the map (resolved from ``config.game.map`` when not given).
    """

    def __init__(self, config: TrainConfig, game_map: Map | None = None) -> None:
        config.validate()
        require_deep(config.learner)
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.logger import Logger

        from .sb3_env import GameVecEnv

        torch.set_num_threads(1)  # small networks: threads cost more than they give, and results stay put
        self.config = config
        game_map = game_map if game_map is not None else resolve_map(config.game.map, config.game.robot_radius)
        self.game_config = config.game_config(game_map)
        self.map = self.game_config.map
        self.hash = config_hash(config)
        self.metrics_fields = runs.metrics_fields(self.game_config.agents)
        deep = config.deep
        learning = [t for t in (0, 1) if config.policy_of(TEAMS[t]) == "learn"]
        seeds = np.random.SeedSequence(config.seed).spawn(6)
        self.frozen_states: dict[str, dict[str, np.ndarray]] = {}
        self.frozen_kinds: dict[str, str] = {}
        self.generators: dict[str, np.random.Generator] = {}
        opponents: dict[int, tuple[np.ndarray, Policy, np.random.Generator]] = {}
        actors: dict[int, PPOPolicy] = {}
        for team in (0, 1):
            members = self.game_config.team_agents(team)
            rng = np.random.default_rng(seeds[2 + team])
            self.generators[f"{TEAMS[team]}s"] = rng
            if team in learning:
                actors[team] = PPOPolicy(rng=rng)
                opponents[team] = (members, sampling_policy(actors[team]), rng)
            else:
                policy, states, kinds = frozen_team(self.game_config, team, config.policy_of(TEAMS[team]), 0.0)
                opponents[team] = (members, policy, rng)
                self.frozen_states.update(states)
                self.frozen_kinds.update(kinds)
        n_games = config.envs
        workers = resolve_workers(config.workers, n_games)
        rollout = max(1, deep.ppo_rollout // n_games)
        batch = min(deep.ppo_batch, rollout * n_games)
        hidden = deep.hidden_sizes()
        self.sides: list[_Side] = []
        self._pending: list[np.ndarray] = []
        self.episodes_done = 0
        self.on_rows: Callable[[np.ndarray], None] | None = None
        """called with the metrics rows of the episodes that end, as they end"""
        for team in learning:
            seat = f"{TEAMS[team]}_0"
            env_rng = np.random.default_rng(seeds[4 + team])
            self.generators[f"{seat}.env"] = env_rng
            others = [opponents[t] for t in (0, 1) if t != team]
            me = int(self.game_config.team_agents(team)[0])
            env = GameVecEnv(self.game_config, n_games, me, others, env_rng, self._episodes_ended, workers)
            model = PPO(
                "MlpPolicy",
                env,
                learning_rate=deep.ppo_lr,
                n_steps=rollout,
                batch_size=batch,
                n_epochs=deep.ppo_epochs,
                gamma=deep.ppo_gamma,
                ent_coef=deep.ppo_ent,
                policy_kwargs={"net_arch": {"pi": hidden, "vf": hidden}},
                seed=int(seeds[team].generate_state(1)[0] % 2**31),
                device="cpu",
                verbose=0,
            )
            # no logger output: Stable-Baselines3's default makes a folder in the system's temp dir per learn()
            model.set_logger(Logger(folder=None, output_formats=[]))
            actors[team].load_state(actor_state(model.policy))
            self.sides.append(_Side(seat, env, model, actors[team]))

    @property
    def steps_done(self) -> int:
        return int(sum(side.model.num_timesteps for side in self.sides))

    def close(self) -> None:
        for side in self.sides:
            side.env.close()

    def __enter__(self) -> DeepTrainer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _episodes_ended(self, finished: Finished) -> None:
        rows = runs.episode_rows(self.episodes_done, finished, 0.0)
        self.episodes_done += len(rows)
        self._pending.append(rows)
        if self.on_rows is not None:
            self.on_rows(rows)

    def take_rows(self) -> np.ndarray:
        """The metrics rows of the episodes ended since the last call."""
        rows = np.concatenate(self._pending) if self._pending else np.zeros((0, len(self.metrics_fields)))
        self._pending = []
        return rows

    # ------------------------------------------------------------------ checkpoints

    def checkpoint(self) -> runs.Checkpoint:
        import torch

        states: dict[str, dict[str, np.ndarray]] = {}
        for i, side in enumerate(self.sides):
            policy = side.model.policy
            state = {f"policy.{k}": v.detach().cpu().numpy() for k, v in policy.state_dict().items()}
            for p, moments in policy.optimizer.state_dict()["state"].items():
                for name, value in moments.items():
                    state[f"adam.{p}.{name}"] = np.asarray(value.cpu().numpy() if hasattr(value, "cpu") else value)
            state["num_timesteps"] = np.array(side.model.num_timesteps, dtype=np.int64)
            if i == 0:  # the process-wide generators Stable-Baselines3 draws from
                state["torch_rng"] = torch.get_rng_state().numpy()
                kind, keys, pos, has_gauss, cached = np.random.get_state()
                state["numpy_rng_keys"] = np.asarray(keys, dtype=np.uint32)
                state["numpy_rng_rest"] = np.array([pos, has_gauss, cached], dtype=np.float64)
            states[side.seat] = state
        return runs.Checkpoint(
            episodes_done=self.episodes_done,
            states=states,
            rng_states={name: rng.bit_generator.state for name, rng in self.generators.items()},
            config_hash=self.hash,
            steps_done=self.steps_done,
        )

    def restore(self, checkpoint: runs.Checkpoint, where: Path) -> None:
        """Put back a checkpoint; arrays the networks refuse are a one-line RunError naming ``where``."""
        import torch

        for i, side in enumerate(self.sides):
            state = checkpoint.states[side.seat]
            policy = side.model.policy
            try:
                weights = {k[len("policy.") :]: torch.as_tensor(v) for k, v in state.items() if k.startswith("policy.")}
                policy.load_state_dict(weights)
                optimizer = policy.optimizer.state_dict()
                moments: dict[int, dict[str, Any]] = {}
                for key, value in state.items():
                    if key.startswith("adam."):
                        _, p, name = key.split(".", 2)
                        moments.setdefault(int(p), {})[name] = torch.as_tensor(value)
                policy.optimizer.load_state_dict({"state": moments, "param_groups": optimizer["param_groups"]})
                side.model.num_timesteps = int(state["num_timesteps"])
                if i == 0:
                    torch.set_rng_state(torch.as_tensor(state["torch_rng"], dtype=torch.uint8))
                    pos, has_gauss, cached = state["numpy_rng_rest"].tolist()
                    keys = state["numpy_rng_keys"].astype(np.uint32)
                    np.random.set_state(("MT19937", keys, int(pos), int(has_gauss), float(cached)))
            except (RuntimeError, KeyError, ValueError, TypeError) as exc:
                raise runs.RunError(f"{where}: {side.seat}: {str(exc).splitlines()[0][:200]}") from None
        self.refresh_actors()
        for name, rng in self.generators.items():
            rng.bit_generator.state = checkpoint.rng_states[name]
        self.episodes_done = checkpoint.episodes_done

    def refresh_actors(self) -> None:
        """Copy each learner's current actor into its plain-array :class:`PPOPolicy` (what the other side
        plays against, and what ``policy.json`` describes)."""
        for side in self.sides:
            side.actor.load_state(actor_state(side.model.policy))

    def final_states(self) -> dict[str, dict[str, np.ndarray]]:
        """Each learner's actor as plain arrays, by seat."""
        return {side.seat: actor_state(side.model.policy) for side in self.sides}

    def describe(self) -> dict[str, Any]:
        """What ``policy.json`` holds: each learner's architecture and spaces, and the observation layout."""
        game = self.game_config
        out: dict[str, Any] = {
            "observation_layout": lidar_layout(game.lidar_rays, game.opponent_slots, game.tracker != "none"),
            "lidar_rays": game.lidar_rays,
            "lidar_range": game.lidar_range,
            "continuous_actions": game.continuous_actions,
            "learners": {},
        }
        self.refresh_actors()
        for side in self.sides:
            out["learners"][side.seat] = side.actor.describe()
        return out

    # ------------------------------------------------------------------ training

    def phases(self) -> list[tuple[_Side, int]]:
        """``(side, env-steps at which its phase ends)`` in order: one phase with one learner, else
        ``phases`` alternating ones, the pursuer first."""
        total = self.config.deep.steps
        if len(self.sides) == 1:
            return [(self.sides[0], total)]
        n = self.config.deep.phases
        return [(self.sides[i % 2], round(total * (i + 1) / n)) for i in range(n)]


def _callback(trainer: DeepTrainer, save: Any, stop: GracefulStop, bar: Any) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpointing(BaseCallback):
        """Checkpoints after every PPO update; stops at the next step once a stop is asked for and saved."""

        def __init__(self) -> None:
            super().__init__()
            self.first = True
            self.abort = False

        def _on_rollout_start(self) -> None:
            if self.first:  # no update since the phase began (its start is saved)
                self.first = False
                return
            save()
            if stop.requested:
                self.abort = True

        def _on_step(self) -> bool:
            if bar is not None:
                bar.update(trainer.sides[0].env.num_envs)
            return not self.abort

    return Checkpointing()


def train_deep(
    config: TrainConfig, run_dir: Path, resume: bool = False, force: bool = False, progress: bool = True
) -> TrainResult:
    """Train (or resume) a deep learner's run in ``run_dir`` (see the module's docstring)."""
    config.validate()
    require_deep(config.learner)
    saved = runs.read_config(run_dir) if resume else None
    trainer = DeepTrainer(config, runs.run_map(run_dir, saved) if saved else None)
    with RunClaim(run_dir, resume) as claim, trainer:
        if resume:
            if (run_dir / runs.CHECKPOINT).exists():
                checkpoint = runs.read_checkpoint(
                    run_dir, None, [s.seat for s in trainer.sides], list(trainer.generators)
                )
                if checkpoint.config_hash != trainer.hash:
                    raise runs.RunError(f"{run_dir / runs.CHECKPOINT}: belongs to other settings than {runs.CONFIG}")
                trainer.restore(checkpoint, run_dir / runs.CHECKPOINT)
            runs.truncate_metrics(run_dir, trainer.metrics_fields, trainer.episodes_done, config.game.max_steps)
            if trainer.steps_done >= config.deep.steps and (run_dir / runs.QTABLES).exists():
                log.info("%s: already complete (%d env-steps)", run_dir, trainer.steps_done)
                return TrainResult(run_dir, trainer.episodes_done, 0.0, 0)
            log.info("resuming %s at env-step %d of %d", run_dir, trainer.steps_done, config.deep.steps)
        else:
            if config.envs == 1:
                log.warning(
                    "%s with --envs 1 collects every rollout from one game: --envs 8 trains about 4 times faster",
                    config.learner,
                )
            start_run(run_dir, config, trainer.game_config, trainer.metrics_fields, force, claim)
            log.info(
                "training %s on %s with %s (%s): %d env-steps, %d game(s) at once",
                run_dir,
                trainer.map.name,
                config.learner,
                ", ".join(s.seat for s in trainer.sides),
                config.deep.steps,
                config.envs,
            )
        done = min(trainer.steps_done, config.deep.steps)
        bar = progress_bar(config.deep.steps, done, progress, "step", f"train {config.learner}")
        trainer.on_rows = RecentEpisodes(bar, count=False, window=200).add

        last_saved = {"steps": trainer.steps_done}

        def save() -> None:
            try:
                runs.append_metrics(run_dir, trainer.take_rows())
                checkpoint = trainer.checkpoint()
                runs.write_checkpoint(run_dir, checkpoint)
                last_saved["steps"] = checkpoint.steps_done
            except OSError as exc:
                raise StorageError(
                    f"{storage_error(run_dir, exc)}; the last checkpoint is kept: make room, then continue with: "
                    f"pursuit-physics train --resume {run_dir}"
                ) from None

        start, start_steps = time.perf_counter(), trainer.steps_done
        stop = GracefulStop("update")
        try:
            with stop:
                for side, end in trainer.phases():
                    todo = end - trainer.steps_done
                    if todo <= 0:
                        continue
                    trainer.refresh_actors()  # the other side plays its latest policy
                    callback = _callback(trainer, save, stop, bar)
                    side.model.learn(todo, callback=callback, reset_num_timesteps=False)
                    if callback.abort:
                        raise KeyboardInterrupt
                    save()
                    if stop.requested:
                        raise KeyboardInterrupt
        except (StorageError, KeyboardInterrupt) as exc:
            if bar is not None:
                bar.close()
            if isinstance(exc, KeyboardInterrupt):
                log.warning(
                    "interrupted: checkpoint at env-step %d is saved; continue with: pursuit-physics train --resume %s",
                    last_saved["steps"],
                    run_dir,
                )
            raise
        if bar is not None:
            bar.close()
        seconds = time.perf_counter() - start
        steps = trainer.steps_done - start_steps
        states = {**trainer.frozen_states, **trainer.final_states()}
        kinds = {**trainer.frozen_kinds, **{s.seat: config.learner for s in trainer.sides}}
        described = {POLICY_FILE: (json.dumps(trainer.describe(), indent=2) + "\n").encode()}
        done = (seconds, steps, trainer.episodes_done, resume)
        write_final(run_dir, config, trainer.map, states, kinds, trainer.hash, done, described)
        log.info(
            "done: %d env-steps (%d episodes) in %.1f s (%.0f env-steps/s); policy in %s",
            trainer.steps_done,
            trainer.episodes_done,
            seconds,
            steps / max(seconds, 1e-9),
            run_dir / runs.QTABLES,
        )
        return TrainResult(run_dir, trainer.episodes_done, seconds, steps)
