"""K batched games: a :class:`Game` holds the world, the discrete abstraction, the sensors and the
tracker, and steps them by the rules of :mod:`~pursuit_physics.env.rules`.

The PettingZoo env (K = 1), the Gymnasium wrappers, the vector env, the trainer, evaluation and
recording all step a :class:`Game`; all but the envs play their episodes through a
:class:`~pursuit_physics.env.rollout.Rollout`, and the trainer's compiled round
(:mod:`pursuit_physics.learning.compiled_round`) plays many steps through the same kernels.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..constants import EVADER, PURSUER
from ..discrete import observe, sight, view_angles
from ..draws import generator_handle
from ..maps import Map
from ..plugins import PluginError, call_plugin, is_bundled
from ..sensors import BinarySensor, RangeSensor, SensorView, make_tracker
from ..sensors.lidar import lidar_observation
from ..sensors.tracker import NO_TRACKER, NoTracker, TrackerRecord
from ..world import World
from ..world.threads import check_threading_layer, compiled_threads
from .config import GameConfig
from .rules import RulesRecord, front_observation, judge_games, play_step, reward_vectors, score
from .spawn import spawn_cells, spawn_poses
from .step_result import Observed, StepResult

__all__ = ["Game"]

SPAWN_TRIES = 10_000
"""Rounds of drawing start poses before a map whose spawn cells cannot hold the teams apart is refused."""


_any = np.logical_or.reduce  # the ndarray methods go through a Python wrapper first
_min = np.minimum.reduce
_max = np.maximum.reduce


BELIEF_TOLERANCE = 1e-4
"""How far from 1 a belief's sum over the cells may be (a float32 belief of a large map rounds)."""


def _not_a_distribution(belief: np.ndarray, solid: np.ndarray) -> str:
    """What keeps ``(K, P, W, H)`` beliefs from being distributions over the cells (``""`` if nothing):
    each must be finite, non-negative, sum to 1 and be 0 on the wall cells ``solid`` ``(W, H)``."""
    if belief.dtype.kind not in "fiu":
        return f"{belief.dtype} values, expected a distribution over the cells"
    values = belief.astype(np.float64, copy=False)
    if not np.isfinite(values).all():
        return "values that are not finite, expected a distribution over the cells"
    if values.size and values.min() < 0:
        return f"negative values (the least {values.min():.3g}), expected a distribution over the cells"
    sums = values.sum(axis=(2, 3))
    worst = np.unravel_index(np.argmax(np.abs(sums - 1.0)), sums.shape) if sums.size else None
    if worst is not None and abs(sums[worst] - 1.0) > BELIEF_TOLERANCE:
        game, pair = (int(i) for i in worst)
        return f"a belief summing to {sums[worst]:.6g} (game {game}, pair {pair}), expected 1 over the cells"
    on_walls = values[:, :, solid]
    if on_walls.size and on_walls.max() > 0:
        return f"{on_walls.max():.3g} on a wall cell, expected 0 on walls"
    return ""


def _checked_readings(z: object, n: int, shape: tuple[int, ...], name: str) -> np.ndarray:
    """A sensor's or tracker's readings, checked: a plugin that breaks the protocol is a one-line PluginError."""
    if not isinstance(z, np.ndarray) or z.shape != shape or z.dtype.kind not in "iub":
        got = f"{z.dtype} array of shape {z.shape}" if isinstance(z, np.ndarray) else type(z).__name__
        raise PluginError(f"{name}: measure returned {got}, expected integers of shape {shape}")
    low, high = int(_min(z, axis=None)), int(_max(z, axis=None))
    if low < 0 or high >= n:
        raise PluginError(f"{name}: measure returned readings in [{low}, {high}], outside [0, {n - 1}]")
    return z


class Game:
    """K independent pursuit-evasion games: a :class:`World` plus the discrete abstraction and rules.

    Args:
        config: the game (see :class:`~pursuit_physics.env.config.GameConfig`), or a map (a Map,
            a bundled name or a path) to build one from with ``settings``.
        n_games: K.
        offsets: world-space origin of each game (see :class:`~pursuit_physics.world.World`).
        workers: threads that step the physics, or ``"auto"`` (see
            :class:`~pursuit_physics.world.World`); the results do not depend on it.
        settings: game settings (see :data:`~pursuit_physics.env.config.GAME_SETTINGS`), only
            when ``config`` is a map.
    """

    compiled_step = False
    """Whether :meth:`step` plays a game with :attr:`compiled_rules` in one compiled call
    (:func:`play_step`, the compiled round's step) rather than its three kernels called one by one:
    the same bytes (tested). Off by default: from Python, numba's dispatch of the call's records
    costs more than the two calls it saves (a PettingZoo-sized step measured about 15% slower)."""

    def __init__(
        self,
        config: GameConfig | Map | str | Path,
        n_games: int = 1,
        offsets: np.ndarray | None = None,
        workers: int | str = 1,
        **settings: Any,
    ) -> None:
        if not isinstance(config, GameConfig):
            config = GameConfig.make(config, **settings)
        elif settings:
            raise ValueError(f"give a GameConfig or settings, not both (got {sorted(settings)})")
        self.config = config
        self.map = config.map
        self.world = World(
            config.map,
            n_games,
            robots=config.n_agents,
            robot_radius=config.robot_radius,
            substeps=config.substeps,
            drive=config.drive,
            offsets=offsets,
            workers=workers,
        )
        self.sensor = config.sensor_model
        self._bundled_sensor = is_bundled(self.sensor)
        front = type(self.sensor) in (BinarySensor, RangeSensor) and not config.field_of_view.occlusion
        self._front_rule = self.sensor.rule if front else -1
        """the compiled rule of a bundled front sensor, read in the field of view's kernel (-1: another sensor)"""
        self._cos_half, self._right_angle = view_angles(config.field_of_view.fov)
        self.tracker = make_tracker(config.tracker)
        """this game's own tracker (None without one): its beliefs are of these K games"""
        self._track_reset: np.ndarray | None = np.arange(n_games) if self.tracker is not None else None
        """games whose tracker starts over at the next observation (all, until the first)"""
        self._max_speed = float(np.abs(config.drive.body_velocities()[:, 0]).max())
        bins = int(getattr(self.sensor, "range_bins", 0) or 0)
        self._range_resolution = config.field_of_view.sensor_range / bins if bins > 0 else 0.0
        self.field_of_view = config.field_of_view
        self._view: SensorView | None = None
        self._lidar_of: SensorView | None = None  # the view the lidar and beliefs below were computed for
        self._beliefs_of: SensorView | None = None
        self._beliefs: dict[str, np.ndarray] = {}
        self._lidar: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
        self._lidar_robots: np.ndarray | None = None
        self.n_games = n_games
        self.max_steps = config.max_steps
        self.capture_distance = config.capture_distance
        self.teams = config.teams
        self._opponents = config.opponents
        self._pursuers = config.team_agents(PURSUER)
        self._evaders = config.team_agents(EVADER)
        spawn = [np.array(self.map.spawn[t], dtype=np.float64) + 0.5 for t in ("pursuer", "evader")]
        self._spawn_cells, self._spawn_counts = spawn_cells([spawn[t] for t in self.teams])
        self.in_play = np.ones((n_games, config.n_agents), dtype=bool)
        self.in_play.flags.writeable = False
        """``(K, R)`` the agents still in their game's current episode (captured evaders are not);
        replaced by every step and reset, never changed in place: treat it as read-only."""
        self._everyone = np.ones(n_games, dtype=bool)  # every game active, for the rules kernel
        self._rewards = reward_vectors(config.rewards, self.teams)
        self._evader_mask = self.teams == EVADER
        if not (self.teams[: config.pursuers] == PURSUER).all() or not self._evader_mask[config.pursuers :].all():
            raise AssertionError("the game's rules expect the pursuers first, then the evaders")
        self._facing_of: np.ndarray | None = None
        self._facing_cache = np.zeros(0, dtype=bool)

    @property
    def compiled_rules(self) -> bool:
        """Whether a compiled round can play this game's rules (:meth:`rules_record`): a bundled front
        sensor whose walls do not block sight, no tracker or a bundled one with compiled steps
        (:meth:`tracker_record`: ``histogram``, ``oracle``), grid observations and discrete actions."""
        config = self.config
        tracker = self.tracker
        return (
            self._front_rule >= 0
            and (tracker is None or (is_bundled(tracker) and tracker.compiled_kind != NO_TRACKER))
            and config.observation == "grid"
            and not config.continuous_actions
        )

    def tracker_record(self) -> TrackerRecord | NoTracker:
        """The tracker as compiled steps take it, its arrays its own (:meth:`Tracker.compiled`), or
        :class:`NoTracker`; valid after the first observation, until the next reset of all games."""
        if self.tracker is None:
            return NoTracker()
        if self._track_reset is not None:
            raise RuntimeError("a game's tracker is taken into compiled steps only once it has observed")
        return self.tracker.compiled()

    def rules_record(self) -> RulesRecord:
        """The rules of the next steps, for a compiled round (valid until ``in_play`` is replaced)."""
        field = self.field_of_view
        step, bonus, capture, evader = self._rewards
        return RulesRecord(
            self._facing(), float(field.sensor_range), float(self._cos_half), bool(self._right_angle),
            int(self.config.pursuers), int(self._front_rule), int(self.map.width), int(self.map.height),
            float(self.capture_distance), step, bonus, capture, evader, int(self.max_steps),
        )  # fmt: skip

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """Per-agent state dimensions ``(W, H, 4, n_z)``."""
        return self.config.shape

    def spawn_poses(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, R, 3)`` random start poses: centres of spawn cells of each robot's team, random
        headings among the 4, every robot in a cell of its own, no pursuer within capture distance
        of an evader (:func:`~pursuit_physics.env.spawn.spawn_poses`, drawn from ``rng``)."""
        poses, found = spawn_poses(generator_handle(rng), *self.spawn_record(), n)
        if not found:
            raise RuntimeError(self.spawn_error())
        return poses

    def spawn_record(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, int]:
        """The arguments of :func:`~pursuit_physics.env.spawn.spawn_poses` after the generator and
        before the count: the robots' spawn cells, the teams, the capture distance and the tries."""
        return (
            self._spawn_cells, self._spawn_counts, self._pursuers, self._evaders, float(self.capture_distance),
            SPAWN_TRIES,
        )  # fmt: skip

    def spawn_error(self) -> str:
        """What a spawn that found no start poses says."""
        return (
            f"map {self.map.name}: no start poses found for {self.config.pursuers} pursuer(s) and "
            f"{self.config.evaders} evader(s) with capture distance {self.capture_distance:g} "
            f"in {SPAWN_TRIES} tries: the spawn cells are too few or too close"
        )

    def reset(self, rng: np.random.Generator, games: np.ndarray | None = None) -> np.ndarray:
        """Start new episodes in ``games`` (default all); return the ``(K, R, 4)`` observations of all games."""
        games = np.arange(self.n_games) if games is None else np.asarray(games, dtype=np.int64)
        if len(games):
            self.world.set_poses(self.spawn_poses(rng, len(games)), games)
            in_play = self.in_play.copy()  # replaced, never changed in place (see _facing)
            in_play[games] = True
            in_play.flags.writeable = False
            self.in_play = in_play
            if self.tracker is not None:
                pending = self._track_reset
                self._track_reset = games if pending is None else np.union1d(pending, games)
        return self.observe()[0]

    def observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(obs, sensed, distance)`` of the current state of all games (see :class:`StepResult`)."""
        obs, sensed, distance, _ = self._observe()
        return obs, sensed, distance

    @property
    def view(self) -> SensorView:
        """What the sensors saw at the latest observation (:class:`~pursuit_physics.sensors.SensorView`),
        made again from the current state where a compiled step did not make one."""
        if self._view is None:
            self._observe()
        assert self._view is not None
        return self._view

    def _facing(self) -> np.ndarray:
        """``(K, R, R)`` robot i may sense robot j: opponents, both still in the game. Cached until
        ``in_play`` is replaced (it changes only on captures and resets, never in place)."""
        if self._facing_of is not self.in_play:
            in_play = self.in_play
            self._facing_cache = self._opponents & in_play[:, :, None] & in_play[:, None, :]
            self._facing_of = in_play
        return self._facing_cache

    def _observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(obs, sensed, distance, to_pursuer)`` of the current state: the sensor's observation
        (:meth:`_front_observe` or :meth:`_sensor_observe`), then the tracker's readings joined to
        the sensor's, ``z * n_values + reading``; the view is kept for :meth:`features`."""
        if self._front_rule >= 0:
            obs, sensed, distance, to_pursuer, view = self._front_observe()
        else:
            obs, sensed, distance, to_pursuer, view = self._sensor_observe()
        if self.tracker is not None:
            obs[..., 3] = obs[..., 3] * self.tracker.n_values + self._track(view)
        self._view = view  # the latest observation's, what features() reads
        return obs, sensed, distance, to_pursuer

    def _front_observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, SensorView]:
        """A bundled front sensor whose walls do not block sight (the common case): the field of
        view, the readings and the cells in one call (:func:`front_observation`)."""
        field = self.field_of_view
        seen, pair_distance, distance, to_pursuer, sensed, obs = front_observation(
            np.array(self.world.poses),  # writable, as the compiled steps' poses are: one compiled signature
            self._facing(),
            field.sensor_range,
            self._cos_half,
            self._right_angle,
            self.config.pursuers,
            self._front_rule,
            self.map.width,
            self.map.height,
        )
        return obs, sensed, distance, to_pursuer, self._sensor_view(seen, pair_distance, sensed)

    def _sensor_observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, SensorView]:
        """Any other sensor (a plugin's, or walls that block sight): the field of view, occlusion
        cast against the walls, then the sensor's own readings (:meth:`_measure`)."""
        poses, field = self.world.poses, self.field_of_view
        seen, pair_distance, distance, to_pursuer = sight(
            poses, self._facing(), field.sensor_range, field.fov, self.config.pursuers
        )
        if field.occlusion:
            games, observers, targets = np.nonzero(seen)
            if len(games):
                seen[games, observers, targets] = self.world.line_of_sight(games, observers, targets)
        sensed = _any(seen, axis=2)
        view = self._sensor_view(seen, pair_distance, sensed)
        obs = observe(poses, self._measure(view), self.map.width, self.map.height)
        return obs, sensed, distance, to_pursuer, view

    def _sensor_view(self, seen: np.ndarray, pair_distance: np.ndarray, sensed: np.ndarray) -> SensorView:
        """What the sensors see of the current state, given the field of view's results."""
        return SensorView(
            self.world.poses,
            self.in_play,
            seen,
            pair_distance,
            sensed,
            self.teams,
            self.map,
            self.field_of_view,
            self.config.robot_radius,
            self.world.line_of_sight,
            self._max_speed,
            self._range_resolution,
            self.config.observation == "lidar",
        )

    def features(self) -> np.ndarray | None:
        """``(K, R, n_features)`` float32 features of the sensor at the latest observation, or None for a
        sensor without them; a sensor that returns another shape is a one-line PluginError."""
        n = self.sensor.n_features
        if not n:
            return None
        got = self._call("sensor", "features", self.view)
        shape = (*self.view.sensed.shape, n)
        if not isinstance(got, np.ndarray) or got.shape != shape or got.dtype.kind not in "fiu":
            what = f"{got.dtype} array of shape {got.shape}" if isinstance(got, np.ndarray) else type(got).__name__
            raise PluginError(
                f"sensor {self.config.sensor!r}: features returned {what}, expected numbers of shape {shape}"
            )
        return got.astype(np.float32, copy=False)

    def _track(self, view: SensorView) -> np.ndarray:
        """The tracker's readings, after starting over the games reset since the last observation."""
        if self._track_reset is not None:
            self._call("tracker", "reset", view, self._track_reset)
            self._track_reset = None
        z = self._call("tracker", "measure", view)
        return _checked_readings(z, self.tracker.n_values, view.sensed.shape, f"tracker {self.config.tracker!r}")

    def beliefs(self) -> dict[str, np.ndarray] | None:
        """The tracker's beliefs at the latest observation (None without a tracker), computed once per
        observation: ``belief`` ``(K, P, W, H)`` per ``(observer, opponent)`` pair of ``pairs``
        ``(P, 2)``, and for a Gaussian tracker ``belief_mean`` ``(K, P, 2)`` and ``belief_cov``
        ``(K, P, 2, 2)``. A tracker that returns another shape is a one-line PluginError."""
        tracker = self.tracker
        if tracker is None:
            return None
        if self._view is None or self._track_reset is not None:
            self.observe()
        if self._beliefs_of is self.view:
            return self._beliefs
        pairs = tracker.pairs
        shape = (self.n_games, len(pairs), self.map.width, self.map.height)
        belief = self._call("tracker", "belief")
        if not isinstance(belief, np.ndarray) or belief.shape != shape:
            got = f"an array of shape {belief.shape}" if isinstance(belief, np.ndarray) else type(belief).__name__
            raise PluginError(f"tracker {self.config.tracker!r}: belief returned {got}, expected shape {shape}")
        if not is_bundled(tracker):
            problem = _not_a_distribution(belief, self.map.solid)
            if problem:
                raise PluginError(f"tracker {self.config.tracker!r}: belief returned {problem}")
        out = {"pairs": pairs, "belief": belief}
        estimate = self._call("tracker", "estimate")
        if estimate is not None:
            out["belief_mean"], out["belief_cov"] = estimate
        self._beliefs, self._beliefs_of = out, self.view
        return out

    def beliefs_of(self, observer: int) -> dict[str, np.ndarray] | None:
        """Robot ``observer``'s beliefs of its opponents in every game, as the envs' infos hold them:
        ``belief`` ``(K, opponents, W, H)`` and, for a Gaussian tracker, ``belief_mean`` and
        ``belief_cov``; None without a tracker."""
        beliefs = self.beliefs()
        if beliefs is None:
            return None
        rows = beliefs["pairs"][:, 0] == observer
        return {key: value[:, rows] for key, value in beliefs.items() if key != "pairs"}

    def lidar(self) -> np.ndarray:
        """``(K, R, lidar_rays)`` the lidar's wall distances in cells at the latest observation."""
        return self._vector()[1]

    def cast_lidar_for(self, robots: np.ndarray | None) -> None:
        """Cast the lidar's rays for these robots only (None: all), as an env whose other robots do not
        read them saves: the others' rays read NaN in :meth:`lidar` and :meth:`vector_observation`."""
        if robots is None:
            self._lidar_robots = None
        else:
            mask = np.zeros(self.config.n_agents, dtype=bool)
            mask[np.asarray(robots, dtype=np.int64)] = True
            self._lidar_robots = mask
        self._lidar_of = None

    def vector_observation(self) -> np.ndarray:
        """``(K, R, D)`` float32 lidar observations at the latest observation (see
        :mod:`~pursuit_physics.sensors.lidar` for the layout)."""
        return self._vector()[0]

    def _vector(self) -> tuple[np.ndarray, np.ndarray]:
        """The lidar observation and readings of the latest observation, computed once."""
        if self._view is None or self._track_reset is not None:
            self.observe()
        if self._lidar_of is not self.view:
            estimates = None
            if self.tracker is not None:
                point = self.tracker.point_estimate()
                if point is not None:
                    estimates = (self.tracker.pairs, point[0], point[1])
            config = self.config
            self._lidar = lidar_observation(
                self.view,
                self.world.velocities,
                config.opponent_slots,
                config.lidar_rays,
                config.drive.cell_speed,
                config.drive.turn_rate,
                config.lidar_range,
                estimates,
                self._lidar_robots,
            )
            self._lidar_of = self.view
        return self._lidar

    @property
    def vector_size(self) -> int:
        """Length of each robot's lidar observation vector."""
        return self.config.vector_size

    def tracker_state(self) -> tuple[Any, np.ndarray | None]:
        """The tracker with its beliefs and the games whose tracker starts over at the next
        observation, for a copy of this game to :meth:`set_tracker_state` (``(None, None)`` without one)."""
        return self.tracker, self._track_reset

    def set_tracker_state(self, state: tuple[Any, np.ndarray | None]) -> None:
        """Put back a :meth:`tracker_state` (of a game with the same settings)."""
        self.tracker, self._track_reset = state

    def drawn_belief(self, observer: int = 0) -> tuple[np.ndarray | None, tuple[np.ndarray, np.ndarray] | None]:
        """What a video shows of robot ``observer``'s tracker in every game: its belief of its first
        opponent ``(K, W, H)`` and, for a Gaussian tracker, that estimate's ``(mean (K, 2), cov (K, 2, 2))``;
        ``(None, None)`` without a tracker."""
        mine = self.beliefs_of(observer)
        if mine is None:
            return None, None
        estimate = (mine["belief_mean"][:, 0], mine["belief_cov"][:, 0]) if "belief_mean" in mine else None
        return mine["belief"][:, 0], estimate

    def _call(self, kind: str, method: str, *args: Any) -> Any:
        """``self.sensor.method(*args)`` (``kind`` "sensor") or the tracker's; what a plugin's
        raises is a one-line PluginError naming it (the bundled ones' errors are bugs, shown whole)."""
        obj = self.sensor if kind == "sensor" else self.tracker
        function = getattr(obj, method)
        if is_bundled(obj):
            return function(*args)
        return call_plugin(f"{kind} {getattr(self.config, kind)!r}: {method}", function, *args)

    def _measure(self, view: SensorView) -> np.ndarray:
        """The sensor's readings, checked: a plugin that breaks the protocol is a one-line PluginError
        (the bundled sensors' readings are tested instead, and not checked at every step)."""
        if self._bundled_sensor:
            return self.sensor.measure(view)
        z = self._call("sensor", "measure", view)
        return _checked_readings(z, self.sensor.n_values, view.sensed.shape, f"sensor {self.config.sensor!r}")

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> StepResult:
        """Apply ``(K, R)`` actions (or ``(K, R, 2)`` continuous commands, see :meth:`World.step`) for
        one time unit in every game and score the result.

        ``active`` ``(K,)`` marks the games in play, when some are not (see :meth:`World.step`);
        actions of agents out of the game are ignored.
        """
        before = self.in_play  # replaced below, never changed in place
        if self.compiled_step and self.compiled_rules and self._track_reset is None:
            return self._compiled_step(actions, active, before)
        self.world.step(actions, active)
        if self.tracker is not None and self._track_reset is None:
            self._call("tracker", "predict")
        obs, sensed, distance, to_pursuer = self._observe()
        playing = self._everyone if active is None else np.asarray(active, dtype=np.bool_)
        step, bonus, capture, evader = self._rewards
        judged = judge_games(
            to_pursuer, self.capture_distance, before, playing, sensed, step, bonus, capture, evader,
            self.world.steps, self.max_steps,
        )  # fmt: skip
        return self.judged(before, Observed(obs, sensed, distance), *judged)

    def _compiled_step(self, actions: np.ndarray, active: np.ndarray | None, before: np.ndarray) -> StepResult:
        """:meth:`step` as one compiled call (:func:`play_step`): the same bytes."""
        world = self.world
        actions = world.checked_actions(actions)
        playing = self._everyone if active is None else np.asarray(active, dtype=np.bool_).reshape(self.n_games)
        physics = world.native_physics()
        local = world.poses.reshape(-1, 3).copy()  # the spaces that do not step keep these
        threaded = compiled_threads(world.workers) > 1
        obs, sensed, distance, *judged = play_step(
            physics, self.rules_record(), self.tracker_record(), actions.reshape(-1), playing, before, local,
            world.steps, threaded,
        )  # fmt: skip
        if threaded:
            check_threading_layer()
        world.adopt_native(physics, local)
        self.forget_view(judged[-1])
        return self.judged(before, Observed(obs, sensed, distance), *judged)

    def forget_view(self, anyone_caught: bool) -> None:
        """After compiled steps: the sensors' view is made again when asked for, from the state
        then, except after a step that caught anyone, where it is made now, from ``in_play``
        before the captures, as the step of the Python loop made it."""
        self._view = None
        if anyone_caught:
            self._observe()

    def judged(
        self,
        before: np.ndarray,
        observed: Observed,
        rewards: np.ndarray,
        caught: np.ndarray,
        in_play: np.ndarray,
        captured: np.ndarray,
        truncated: np.ndarray,
        terminated: np.ndarray,
        anyone: bool,
    ) -> StepResult:
        """The end of a :meth:`step` whose physics, observation and rules ran (here, or in a compiled
        round): the captured evaders leave, and the step's result. ``before`` is ``in_play`` before
        the step, ``observed`` its observation, the rest what ``judge_games`` returned."""
        obs, sensed, distance = observed
        if not anyone:  # no capture, no termination: in_play stays, and what is cached from it
            return StepResult(
                obs=obs, rewards=rewards, captured=captured, truncated=truncated, sensed=sensed, distance=distance,
                terminated=caught, in_play=before, poses=self.world.poses,
            )  # fmt: skip
        in_play.flags.writeable = False
        self.in_play = in_play
        # A captured evader leaves the world while its game goes on; a finished game keeps its
        # robots until its next reset rebuilds them all.
        leaving = caught & ~captured[:, None]
        if leaving.any():
            games, robots = np.nonzero(leaving)
            self.world.remove(games, robots)
            obs, sensed, distance, _ = self._observe()  # the others no longer sense it
        return StepResult(
            obs=obs, rewards=rewards, captured=captured, truncated=truncated, sensed=sensed, distance=distance,
            terminated=terminated, in_play=in_play, poses=self.world.poses,
        )  # fmt: skip

    def score(self, sensed: np.ndarray, caught: np.ndarray, in_play: np.ndarray | None = None) -> np.ndarray:
        """The rewards ``(K, R)`` of a step from each agent's own sensing and the step's captures.

        Args:
            sensed: ``(K, R)`` each agent sees an opponent in its front field of view.
            caught: ``(K, R)`` the evaders captured in this step (pursuers' entries are ignored).
            in_play: ``(K, R)`` the agents that played this step (default all); the others get 0.

        No capture: the step reward (the paper: pursuers -1, evaders +1), plus the sensor reward
        (+2 / -2) for an agent that sees an opponent. A captured evader gets the capture reward
        (-100); in a step with captures every pursuer gets +100 per captured evader, instead of
        its step and sensor rewards.
        """
        return score(self._rewards, np.asarray(sensed, dtype=bool), np.asarray(caught, dtype=bool), in_play)

    @property
    def poses(self) -> np.ndarray:
        """``(K, R, 3)`` continuous poses."""
        return self.world.poses

    @property
    def steps(self) -> np.ndarray:
        """``(K,)`` steps taken in each game's current episode."""
        return self.world.steps

    def park(self, games: np.ndarray) -> None:
        """Take every robot of ``games`` out of the physics until their next :meth:`reset`: games
        with no episode left cost no physics while the others finish (their poses stay as they were)."""
        games = np.asarray(games, dtype=np.int64)
        r = self.config.n_agents
        self.world.remove(np.repeat(games, r), np.tile(np.arange(r), len(games)))

    def close(self) -> None:
        """Release the game's world (see :meth:`~pursuit_physics.world.World.close`)."""
        self.world.close()
