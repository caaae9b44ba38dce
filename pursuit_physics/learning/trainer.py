"""Training: every agent learns at once, by independent Q-learning (or one table per team), over K batched games.

Training runs in *rounds* of ``checkpoint_every`` episodes. Each round starts
from a freshly built physics world and ends when all of its episodes have
finished; the checkpoint is written between rounds. Because the round
structure does not depend on whether a checkpoint was written or read, a run
that is killed and resumed ends with exactly the tables and metrics of an
uninterrupted run with the same seed (for a given number of games K).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..config import ConfigError
from ..constants import GAMES_PER_SPACE, N_ACTIONS, TEAMS, Action
from ..env.config import resolve_map
from ..env.core import Game
from ..env.rollout import EpisodeSlots, Finished, Rollout, RolloutStep
from ..files import StorageError, storage_error
from ..maps import Map
from ..world import resolve_workers
from ..world.threads import IdleGauge, usable_cores
from . import runs
from .baselines import Policy, action_buffer, as_actions, random_policy, team_actions
from .compiled_round import CompiledSteps, seat_where
from .config import TrainConfig
from .evaluate import frozen_team
from .learner import Learner, Seat, seat_layout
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
from .registry import checked_state, is_deep, make_learner

__all__ = ["Trainer", "train_tabular"]

log = logging.getLogger(__name__)

_any = np.logical_or.reduce  # the ndarray method goes through a Python wrapper first

Where = tuple[np.ndarray, np.ndarray]
"""An index of some agents' entries in a ``(K, R)`` array: ``(games, agents)``, two integer arrays."""


class Trainer:
    """The run's learners (one per agent, or one per team with ``share_tables``), trained on a
    batched :class:`~pursuit_physics.env.core.Game` through the rollout loop.

    Args:
        config: the run's settings.
        game_map: the map (resolved from ``config.game.map`` when not given).
    """

    def __init__(self, config: TrainConfig, game_map: Map | None = None) -> None:
        config.validate()
        if is_deep(config.learner):
            raise ConfigError("learner", f"{config.learner} is trained by train() (Stable-Baselines3), not the Trainer")
        self.config = config
        game_map = game_map if game_map is not None else resolve_map(config.game.map, config.game.robot_radius)
        # every rule checked here, before a run folder is touched (the games are built per round)
        self.game_config = config.game_config(game_map)
        self.map = self.game_config.map
        self.schedule = config.epsilon_schedule()
        seats = seat_layout(self.game_config, config.share_tables)
        env_seed, *seat_seeds = np.random.SeedSequence(config.seed).spawn(1 + len(seats))
        self.env_rng = np.random.default_rng(env_seed)
        self.state_shape = self.game_config.shape
        learning = [config.policy_of(TEAMS[seat.team]) == "learn" for seat in seats]
        self.seats = [seat for seat, learns in zip(seats, learning, strict=True) if learns]
        self.learners: dict[str, Learner] = {
            seat.name: make_learner(
                config.learner, self.state_shape, N_ACTIONS, config.lr, config.gamma, np.random.default_rng(seed)
            )
            for seat, seed, learns in zip(seats, seat_seeds, learning, strict=True)
            if learns
        }
        if config.init_from:
            self._warm_start(Path(config.init_from))
        # A frozen side plays a fixed policy, drawing from the generator of its team's first seat.
        self.frozen: list[tuple[str, np.ndarray, Policy, np.random.Generator]] = []
        self.frozen_states: dict[str, dict[str, np.ndarray]] = {}
        """the states of a side frozen as learned:RUN, kept in this run's final file as RUN had them"""
        self.frozen_kinds: dict[str, str] = {}
        for team, name in enumerate(TEAMS):
            spec = config.policy_of(name)
            if spec != "learn":
                policy, states, kinds = frozen_team(self.game_config, team, spec, config.frozen_epsilon)
                first = next(i for i, seat in enumerate(seats) if seat.team == team)
                rng = np.random.default_rng(seat_seeds[first])
                self.frozen.append((f"frozen_{name}s", self.game_config.team_agents(team), policy, rng))
                self.frozen_states.update(states)
                self.frozen_kinds.update(kinds)
        self.metrics_fields = runs.metrics_fields(self.game_config.agents)
        self.episodes_done = 0
        self.env_steps = 0
        self.hash = config_hash(config)
        self._n_workers = resolve_workers(config.workers, config.envs)  # the world's physics threads
        self._gauge = None
        """with ``--workers auto``, each compiled call's threads: the cores idle now"""
        if config.workers == "auto":
            spaces = -(-config.envs // GAMES_PER_SPACE)
            self._gauge = IdleGauge(min(usable_cores(), spaces), self._n_workers)
        self.last_round_compiled = False
        """whether the last round played its steps in compiled calls (see :attr:`compiled_round`)"""

    def _warm_start(self, source: Path) -> None:
        """Start every learner from ``source``'s final learner of the same name (``init_from``)."""
        try:
            saved = runs.load_qtables(source)
        except runs.RunError as exc:
            raise ConfigError("init_from", str(exc)) from None
        for name, learner in self.learners.items():
            if name not in saved["states"]:
                have = ", ".join(saved["states"]) or "none"
                raise ConfigError("init_from", f"{source}: has no learner {name} (it has {have})")
            kind = saved["kinds"].get(name, self.config.learner)
            if kind != self.config.learner:
                raise ConfigError(
                    "init_from", f"{source}: {name} is a {kind} learner, this run's are {self.config.learner}"
                )
            try:
                learner.load_state(saved["states"][name])
            except (ValueError, KeyError, TypeError) as exc:
                raise ConfigError("init_from", f"{source}: {name}: {exc}") from None

    def close(self) -> None:
        """Nothing is left running between rounds (kept for ``with Trainer(...)``)."""

    def __enter__(self) -> Trainer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ state

    def states(self) -> dict[str, dict[str, np.ndarray]]:
        """Every learner's whole state, by seat name (checked to be storable)."""
        return {name: checked_state(self.config.learner, learner) for name, learner in self.learners.items()}

    def tables(self) -> dict[str, np.ndarray]:
        """The ``table`` of every learner that has one (a Q-learner's), by seat name."""
        return {name: state["table"] for name, state in self.states().items() if "table" in state}

    @property
    def generators(self) -> dict[str, np.random.Generator]:
        """Every generator of the run, by name: the env's, each learner's, each frozen side's."""
        return {
            "env": self.env_rng,
            **{name: learner.rng for name, learner in self.learners.items()},
            **{name: rng for name, _, _, rng in self.frozen},
        }

    def checkpoint(self) -> runs.Checkpoint:
        return runs.Checkpoint(
            episodes_done=self.episodes_done,
            states=self.states(),
            rng_states={name: rng.bit_generator.state for name, rng in self.generators.items()},
            config_hash=self.hash,
        )

    def snapshot_due(self) -> bool:
        """Whether the learners are to be kept as a snapshot now (``snapshot_every``, between rounds)."""
        every = self.config.snapshot_every
        return bool(every) and self.episodes_done > 0 and self.episodes_done % every == 0

    def kept_learners(self) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, str]]:
        """What a run folder keeps of the learners: every state and kind by name, a side frozen as
        learned:RUN keeping RUN's, untouched, beside them."""
        states = {**self.frozen_states, **self.states()}
        kinds = {**self.frozen_kinds, **dict.fromkeys(self.learners, self.config.learner)}
        return states, kinds

    def write_snapshot(self, run_dir: Path) -> Path:
        """Keep the learners as they are now (:meth:`kept_learners`) in ``run_dir``'s snapshots."""
        states, kinds = self.kept_learners()
        sensor = self.config.game.sensor
        return runs.write_snapshot(run_dir, self.episodes_done, states, kinds, self.map, sensor, self.hash)

    def restore(self, checkpoint: runs.Checkpoint, where: Path | None = None) -> None:
        """Put back a checkpoint; a state its learner refuses is a RunError naming ``where`` and the learner."""
        for name, learner in self.learners.items():
            try:
                learner.load_state(checkpoint.states[name])
            except (ValueError, KeyError, TypeError) as exc:
                raise runs.RunError(f"{where or 'checkpoint'}: {name}: {exc}") from None
        for name, rng in self.generators.items():
            rng.bit_generator.state = checkpoint.rng_states[name]
        self.episodes_done = checkpoint.episodes_done

    # ------------------------------------------------------------------ training

    def _choose(self, seat: Seat, rollout: Rollout, epsilons: np.ndarray) -> tuple[Where, np.ndarray]:
        """A seat's exploring actions for its agents that act next: ``(where, actions)``, where
        ``where`` (``(games, agents)``) indexes their entries in a ``(K, R)`` array, member after
        member (the order of the seat's batch), each member's games in order. ``epsilons`` ``(K,)``
        is each game's exploration rate."""
        games, agents = seat_where(rollout.acting, seat.agents)
        return (games, agents), self.learners[seat.name].act(rollout.obs[games, agents], epsilons[games])

    def _epsilons(self, slots: EpisodeSlots) -> np.ndarray:
        """``(K,)`` each game's exploration rate, from the episode it plays (read-only: it is handed to
        the learners as it is)."""
        epsilons = self.schedule(slots.episode_of)
        epsilons.flags.writeable = False
        return epsilons

    def run_round(self, n_episodes: int, on_episodes: Callable[[np.ndarray], None] | None = None) -> np.ndarray:
        """Play and learn from ``n_episodes`` episodes in a fresh world; return their metric rows, in
        the order the episodes began (their numbers, ``episodes_done`` on).

        ``on_episodes(rows)`` is called with the rows of the episodes that finish at each step.
        """
        k = min(self.config.envs, n_episodes)
        game = Game(self.game_config, k, workers=self._n_workers)
        rollout = Rollout(game, self.env_rng, n_episodes, first=self.episodes_done)
        rows = np.zeros((n_episodes, len(self.metrics_fields)))
        actions = action_buffer(self.game_config, k)
        frozen = [(members, policy, rng) for _, members, policy, rng in self.frozen]
        epsilons = self._epsilons(rollout.slots)  # changes only when episodes end
        chosen = {seat.name: self._choose(seat, rollout, epsilons) for seat in self.seats}
        compiled = self._compiled_steps(game, rollout)
        self.last_round_compiled = compiled is not None
        names = [seat.name for seat in self.seats]
        while not rollout.all_finished:
            if compiled is not None:
                # many steps in one call, episodes ending and restarting inside it, up to the budget
                # or a step that is Python's to finish, which it hands back
                step = compiled.play(chosen, names, epsilons)
                self.env_steps += compiled.env_steps
                if compiled.finished is not None:
                    epsilons = self._epsilons(rollout.slots)
                    self._report(compiled.finished, rows, on_episodes)
                if step is None:
                    continue
            else:
                actions[:] = Action.STOP
                for where, acts in chosen.values():
                    actions[where] = as_actions(acts, actions)
                if frozen:
                    team_actions(game, rollout.obs, frozen, actions, np.flatnonzero(rollout.slots.active))
                step = rollout.step(actions)
            result = step.result
            ended = step.finished
            if len(ended.games):
                epsilons = self._epsilons(rollout.slots)
            for seat in self.seats:
                learner = self.learners[seat.name]
                where, acts = chosen[seat.name]
                transition = (step.obs[where], acts, result.rewards[where], result.obs[where], result.terminated[where])
                if learner.on_policy:  # chooses first, then learns from the choice
                    chosen[seat.name] = self._choose(seat, rollout, epsilons)
                    learner.update(*transition, next_actions=self._next_actions(step, chosen[seat.name], where))
                else:  # the paper's order: learns, then chooses with the updated table
                    learner.update(*transition)
                    chosen[seat.name] = self._choose(seat, rollout, epsilons)
            self.env_steps += np.count_nonzero(_any(step.acting, axis=1))
            if len(ended.games):
                self._report(ended, rows, on_episodes)
        self.episodes_done += n_episodes
        return rows

    def _report(self, ended: Finished, rows: np.ndarray, on_episodes: Callable[[np.ndarray], None] | None) -> None:
        """Put the metrics rows of episodes that ended into the round's ``rows`` and hand them on."""
        # Each row goes where its episode began, as one game playing them in turn would list
        # them: in the order they end, a round's last rows would be its longest episodes
        # (the games still playing when the others are done), a false rise at every round's end.
        block = runs.episode_rows(ended.episodes, ended, self.schedule(ended.episodes))
        rows[ended.episodes - self.episodes_done] = block
        if on_episodes is not None:
            on_episodes(block)

    compiled_round = True
    """Play the steps that :class:`~.compiled_round.CompiledSteps` can in compiled calls (False: every
    step in Python, one at a time; the results are the same bytes)."""

    compiled_restarts = True
    """End episodes and start the next ones inside the compiled calls (False: each call hands back
    the first step that ends an episode, for Python to finish; the results are the same bytes)."""

    compiled_episodes = 10_000
    """A run plays its rounds compiled when it has at least this many episodes (0: always), or when
    numba holds the round's machine code already (compiled earlier in the process, or cached by an
    earlier run); the same bytes either way. numba compiles the round on its first use, 12-20 s on
    2 cores; the Python loop, with the same kernels, costs about 0.6 ms more per episode on the
    small map (the README's first command: 4.3 s of training against 2.4 s, warm), so a shorter
    run would not win the compile back and plays the Python loop."""

    compiled_tracker_episodes = 20_000
    """:attr:`compiled_episodes` for a run with a tracker. The compiled round is compiled anew for
    a tracker on its first use, 40-55 s on 2 cores; the Python loop costs about 10 us more per
    env-step, so on the paper's map the two break even near 10,000 episodes, on smaller maps later."""

    def _compiled_steps(self, game: Game, rollout: Rollout) -> CompiledSteps | None:
        """The round's compiled steps, where every part of the run is one they play."""
        learners = [self.learners[seat.name] for seat in self.seats]
        policies = [policy for _, _, policy, _ in self.frozen]
        if not self.compiled_round or not CompiledSteps.applies(game, learners, policies, random_policy):
            return None
        seats = [(np.asarray(seat.agents), self.learners[seat.name]) for seat in self.seats]
        frozen = [(members, rng) for _, members, _, rng in self.frozen]
        steps = CompiledSteps(game, rollout, seats, frozen, self.schedule, self.compiled_restarts, self._gauge)
        enough = self.compiled_tracker_episodes if game.tracker is not None else self.compiled_episodes
        if self.config.episodes < enough and not steps.machine_code_ready():
            return None  # too short a run to win back compiling the round
        return steps

    @staticmethod
    def _next_actions(step: RolloutStep, chosen: tuple[Where, np.ndarray], where: Where) -> np.ndarray:
        """For each transition at ``where`` (see :meth:`_choose`), the action chosen next in the same
        episode, or -1 where the agent's episode ended with it."""
        next_where, next_acts = chosen
        table = np.full(step.acting.shape, -1, dtype=np.int64)
        table[next_where] = next_acts
        table[step.finished.games] = -1  # those games restarted: their next actions are a new episode's
        return table[where]


_SLOW_ALONE = 5_000
"""From this many episodes, a run of one game at a time says how to go faster."""


def train_tabular(
    config: TrainConfig,
    run_dir: Path,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
) -> TrainResult:
    """Train (or resume) a tabular run in ``run_dir``; write metrics, checkpoints and final Q-tables
    (:func:`pursuit_physics.learning.training.train` chooses this trainer or the deep one).

    Raises:
        RunError: the run folder cannot be used (exists, corrupt, foreign).
        ConfigError: a bad setting.
    """
    config.validate()
    saved = runs.read_config(run_dir) if resume else None
    trainer = Trainer(config, runs.run_map(run_dir, saved) if saved else None)
    # the claim: released however training ends; the physics workers: stopped so
    with RunClaim(run_dir, resume) as claim, trainer:
        if resume:
            if (run_dir / runs.CHECKPOINT).exists():
                checkpoint = runs.read_checkpoint(run_dir, config, list(trainer.learners), list(trainer.generators))
                if checkpoint.config_hash != trainer.hash:
                    raise runs.RunError(f"{run_dir / runs.CHECKPOINT}: belongs to other settings than {runs.CONFIG}")
                trainer.restore(checkpoint, run_dir / runs.CHECKPOINT)
                if trainer.snapshot_due() and not runs.is_run(runs.snapshot_folder(run_dir, trainer.episodes_done)):
                    try:  # the run was stopped between its checkpoint and the snapshot due there
                        trainer.write_snapshot(run_dir)
                    except OSError as exc:
                        raise storage_error(run_dir, exc) from None
            runs.truncate_metrics(run_dir, trainer.metrics_fields, trainer.episodes_done, config.game.max_steps)
            if trainer.episodes_done >= config.episodes and (run_dir / runs.QTABLES).exists():
                log.info("%s: already complete (%d episodes)", run_dir, trainer.episodes_done)
                return TrainResult(run_dir, trainer.episodes_done, 0.0, 0)
            log.info("resuming %s at episode %d of %d", run_dir, trainer.episodes_done, config.episodes)
        else:
            start_run(run_dir, config, trainer.game_config, trainer.metrics_fields, force, claim)
            log.info(
                "training %s on %s, %d pursuer(s) against %d evader(s): %d episodes, %d game(s) at once",
                run_dir,
                trainer.map.name,
                config.game.pursuers,
                config.game.evaders,
                config.episodes,
                config.envs,
            )
            if config.envs == 1 and config.episodes >= _SLOW_ALONE:
                log.info(
                    "one game at a time (--envs 1, the paper's sequential updates): "
                    "--envs 64 plays about ten times the env-steps per second"
                )
        bar = progress_bar(config.episodes, trainer.episodes_done, progress)
        recent = RecentEpisodes(bar, count=True)
        start = time.perf_counter()
        start_steps = trainer.env_steps
        show = recent.add

        stop = GracefulStop()
        try:
            with stop:
                while trainer.episodes_done < config.episodes:
                    rows = trainer.run_round(
                        min(config.checkpoint_every, config.episodes - trainer.episodes_done), show
                    )
                    saved = trainer.episodes_done - len(rows)
                    try:
                        runs.append_metrics(run_dir, rows)
                        runs.write_checkpoint(run_dir, trainer.checkpoint())
                        saved = trainer.episodes_done
                        if trainer.snapshot_due():
                            trainer.write_snapshot(run_dir)
                    except OSError as exc:
                        # the checkpoint is written atomically: the last good one is still there
                        raise StorageError(
                            f"{storage_error(run_dir, exc)}; the checkpoint at episode {saved} is kept: "
                            f"make room, then continue with: pursuit-physics train --resume {run_dir}"
                        ) from None
                    log.debug("checkpoint at episode %d: %s", trainer.episodes_done, recent.summary())
                    if stop.requested:
                        raise KeyboardInterrupt
        except StorageError:
            if bar is not None:
                bar.close()  # the error line then stands on its own line
            raise
        except KeyboardInterrupt:
            if bar is not None:
                bar.close()
            log.warning(
                "interrupted: checkpoint at episode %d is saved; continue with: pursuit-physics train --resume %s",
                trainer.episodes_done,
                run_dir,
            )
            raise
        if bar is not None:
            bar.close()
        states, kinds = trainer.kept_learners()
        seconds = time.perf_counter() - start
        steps = trainer.env_steps - start_steps
        done = (seconds, steps, trainer.episodes_done, resume)
        write_final(run_dir, config, trainer.map, states, kinds, trainer.hash, done)
        log.info(
            "done: %d episodes in %.1f s (%.0f env-steps/s); tables in %s",
            trainer.episodes_done,
            seconds,
            steps / max(seconds, 1e-9),
            run_dir / runs.QTABLES,
        )
        return TrainResult(run_dir, trainer.episodes_done, seconds, steps)
