"""The compiled round (learning/compiled_round.py) against the trainer's Python loop: the same bytes.

Each configuration is trained twice from one seed, once with its steps in compiled calls and once
step by step in Python, and everything a run keeps is compared: the metric rows, every table, every
generator's state and the env-steps counted.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pursuit_physics as pp
from pursuit_physics.learning import compiled_round
from pursuit_physics.learning.compiled_round import CompiledSteps, step_budget
from pursuit_physics.learning.config import TrainConfig
from pursuit_physics.learning.qlearning import QLearner
from pursuit_physics.learning.trainer import Trainer
from pursuit_physics.sensors import HistogramTracker


def _trained(compiled: bool, rounds: int = 1, **settings) -> tuple[str, int, list[bool]]:
    """A digest of what a run keeps after ``rounds`` rounds, its env-steps, and for each round
    whether it ran compiled steps."""
    config = TrainConfig.make(**{"workers": 1, **settings})
    used = []
    with Trainer(config) as trainer:
        trainer.compiled_round = compiled
        trainer.compiled_episodes = trainer.compiled_tracker_episodes = 0  # short runs compiled too
        digest = hashlib.sha256()
        for _ in range(rounds):
            digest.update(trainer.run_round(config.episodes // rounds).tobytes())
            used.append(trainer.last_round_compiled)
        for name, table in sorted(trainer.tables().items()):
            digest.update(name.encode() + table.tobytes())
        for name, rng in trainer.generators.items():
            digest.update(name.encode() + repr(rng.bit_generator.state).encode())
        return digest.hexdigest(), int(trainer.env_steps), used


CASES = {
    "a lone game, both sides learning": dict(map="small", episodes=40, envs=1, lr=0.1, max_steps=120),
    "a random evader, three spaces": dict(map="small", evader_policy="random", episodes=150, envs=70, lr=0.1),
    "SARSA, truncations": dict(map="small", learner="sarsa", episodes=60, envs=8, max_steps=25, lr=0.1),
    "teams whose evaders leave": dict(map="small", pursuers=2, evaders=2, episodes=40, envs=5, lr=0.1),
    "shared tables": dict(map="small", pursuers=2, evaders=2, share_tables=True, episodes=40, envs=5),
    "a random pursuer, the range sensor": dict(
        map="paper", pursuer_policy="random", sensor="range", episodes=20, envs=6
    ),
    "the histogram tracker": dict(map="small", tracker="histogram", episodes=60, envs=8, lr=0.1, max_steps=120),
    "the histogram tracker, range, SARSA": dict(
        map="small", tracker="histogram", sensor="range", learner="sarsa", episodes=40, envs=6, max_steps=60
    ),
    "the oracle tracker, two pursuers": dict(map="small", tracker="oracle", pursuers=2, episodes=40, envs=5, lr=0.1),
}


@pytest.mark.parametrize("settings", CASES.values(), ids=CASES.keys())
def test_the_compiled_steps_give_the_python_loops_bytes(settings):
    compiled, python = _trained(True, rounds=2, **settings), _trained(False, rounds=2, **settings)
    assert compiled[2] == [True, True] and python[2] == [False, False]
    assert compiled[:2] == python[:2]


@pytest.mark.parametrize("tracker", ["none", "histogram"])
def test_one_two_and_three_threads_give_the_same_bytes(tracker):
    """The physics' spaces and a tracker's games are shared out over the threads."""
    settings = dict(map="small", evader_policy="random", episodes=200, envs=70, lr=0.1, max_steps=150, tracker=tracker)
    one = _trained(True, rounds=2, **settings)
    for workers in (2, 3):
        assert _trained(True, rounds=2, workers=workers, **settings) == one
    assert _trained(False, rounds=2, workers=2, **settings)[:2] == one[:2]


def test_a_call_returns_within_its_budget_and_the_budget_changes_nothing(monkeypatch):
    settings = dict(map="small", episodes=40, envs=4, lr=0.1, max_steps=200)
    whole = _trained(True, **settings)
    calls = []
    play = compiled_round.play_steps

    def counted(*args):
        played = play(*args)
        calls.append((args[-2], played.steps))
        return played

    monkeypatch.setattr(compiled_round, "WORK_PER_CALL", 12)
    monkeypatch.setattr(compiled_round, "play_steps", counted)
    assert step_budget(4) == 3 and step_budget(64) == 1
    assert _trained(True, **settings) == whole
    assert calls and all(steps <= budget for budget, steps in calls)
    assert any(steps == budget for budget, steps in calls)  # calls that stopped for the budget


class _Wrapped(QLearner):
    """The bundled Q-learner as a plugin would register it: the same rule, not the same class."""


def test_a_bundled_learner_wrapped_as_a_plugin_plays_the_python_loop_with_the_same_bytes():
    pp.register_learner("wrapped_q_test", _Wrapped, replace=True)
    settings = dict(map="small", episodes=40, envs=6, lr=0.1, max_steps=100)
    bundled = _trained(True, **settings)
    plugin = _trained(True, learner="wrapped_q_test", **settings)
    assert bundled[2] == [True] and plugin[2] == [False]  # the plugin's steps are Python's
    assert bundled[:2] == plugin[:2]


def test_what_the_compiled_steps_do_not_play_is_named():
    config = TrainConfig.make(map="small", episodes=4, envs=2, workers=1)
    with Trainer(config) as trainer:
        learners = list(trainer.learners.values())
        from pursuit_physics.env.core import Game
        from pursuit_physics.learning.baselines import random_policy

        game = Game(trainer.game_config, 2)
        assert CompiledSteps.applies(game, learners, [], random_policy)
        assert not CompiledSteps.applies(game, [], [], random_policy)
        assert not CompiledSteps.applies(game, learners, [object()], random_policy)
        for settings in (dict(tracker="kalman"), dict(occlusion=True), dict(observation="lidar")):
            other = TrainConfig.make(map="small", episodes=4, envs=2, **settings).game_config()
            assert not Game(other, 2).compiled_rules, settings
        for tracker in ("histogram", "oracle"):  # the bundled trackers with compiled steps
            assert Game(TrainConfig.make(map="small", tracker=tracker).game_config(), 2).compiled_rules
        # a plugin's tracker, even one that only inherits a bundled one, runs its own Python methods
        pp.register_tracker("inherited_histogram_test", type("Inherited", (HistogramTracker,), {}), replace=True)
        plugin = TrainConfig.make(map="small", tracker="inherited_histogram_test").game_config()
        assert not Game(plugin, 2).compiled_rules
    np.testing.assert_equal(step_budget(1), compiled_round.WORK_PER_CALL)


def test_a_run_too_short_to_win_back_its_compiling_plays_the_python_loop(monkeypatch):
    def compiled(**settings) -> bool:
        with Trainer(TrainConfig.make(map="small", envs=4, workers=1, **settings)) as trainer:
            trainer.run_round(8)
            return trainer.last_round_compiled

    monkeypatch.setattr(CompiledSteps, "machine_code_ready", lambda self: True)
    assert compiled(episodes=40)  # numba holds the round's code already: nothing to win back
    monkeypatch.setattr(CompiledSteps, "machine_code_ready", lambda self: False)
    assert not compiled(episodes=40)
    assert compiled(episodes=Trainer.compiled_episodes)
    assert not compiled(tracker="histogram", episodes=Trainer.compiled_episodes)  # a tracker's round costs more
    assert compiled(tracker="histogram", episodes=Trainer.compiled_tracker_episodes)
    monkeypatch.undo()
    assert compiled(episodes=Trainer.compiled_episodes)
    assert compiled(episodes=40)  # the round this process compiled: its records' signature is held


def _small_run_in_a_process(tracker: str = "none", **environment: str) -> subprocess.CompletedProcess:
    """A small compiled round (random evader, three games, ``tracker``) in a fresh Python process
    with ``environment`` set; its stdout is what :func:`_trained` returns."""
    code = (
        "import sys; sys.path.insert(0, 'tests'); from test_compiled_round import _trained; "
        "print(_trained(True, map='small', episodes=6, envs=3, lr=0.1, max_steps=40, evader_policy='random', "
        f"tracker={tracker!r}))"
    )
    root = Path(__file__).resolve().parents[1]
    return subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, env={**os.environ, **environment}
    )


@pytest.mark.slow
@pytest.mark.parametrize("tracker", ["none", "histogram"])
def test_the_compiled_steps_run_as_python_under_numba_disable_jit(tracker):
    """NUMBA_DISABLE_JIT=1 runs the same functions as plain Python: the same bytes."""
    got = [_small_run_in_a_process(tracker, NUMBA_DISABLE_JIT=flag) for flag in ("0", "1")]
    assert [run.returncode for run in got] == [0, 0], got[-1].stderr[-500:]
    assert got[0].stdout == got[1].stdout and "[True]" in got[0].stdout


def test_the_kernel_cache_is_cleared_when_any_source_changes(tmp_path, monkeypatch):
    """numba checks a cached kernel against its own file only; a callee's change elsewhere clears it."""
    from pursuit_physics import _kernel_cache

    package = tmp_path / "pkg"
    (package / "sub" / "__pycache__").mkdir(parents=True)
    (package / "__pycache__").mkdir()
    (package / "caller.py").write_text("# calls callee\n")
    (package / "sub" / "callee.py").write_text("# v1\n")
    cached = [
        package / "__pycache__" / "caller.f-3.py311.nbi",
        package / "sub" / "__pycache__" / "callee.g-1.py311.nbc",
    ]
    monkeypatch.setattr(_kernel_cache, "_PACKAGE", package)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)

    def cache_after_check() -> list[bool]:
        _kernel_cache.check_kernel_cache()
        return [path.exists() for path in cached]

    for path in cached:
        path.write_bytes(b"old")
    assert cache_after_check() == [False, False]  # no stamp yet: made before the check existed
    for path in cached:
        path.write_bytes(b"new")
    assert cache_after_check() == [True, True]  # the same sources: kept
    (package / "sub" / "callee.py").write_text("# v2\n")
    assert cache_after_check() == [False, False]  # a callee changed: the caller's cache goes too


def test_a_kernels_cache_entry_from_other_sources_is_not_loaded(tmp_path, monkeypatch):
    """An entry saved by a process whose package sources differed (say, one that imported them
    before an edit) is stamped with their digest, and a process with other sources compiles anew."""
    import importlib.util

    from pursuit_physics import _kernel_cache

    module_file = tmp_path / "kernel_module.py"
    module_file.write_text("from numba import njit\n\n@njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    monkeypatch.setattr(_kernel_cache, "_PACKAGE", tmp_path)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)

    def hits_after_a_call(digest: str, name: str) -> int:
        monkeypatch.setattr(_kernel_cache._SourcesLocator, "digest", digest)
        spec = importlib.util.spec_from_file_location(name, module_file)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        assert module.twice(3) == 6
        return sum(module.twice.stats.cache_hits.values())

    assert hits_after_a_call("sources-a", "kernel_a1") == 0  # compiled and saved
    assert hits_after_a_call("sources-a", "kernel_a2") == 1  # the same sources: loaded
    assert hits_after_a_call("sources-b", "kernel_b1") == 0  # other sources: compiled again


def test_whether_numba_holds_a_kernels_machine_code_is_told_before_the_call(tmp_path, monkeypatch):
    """``has_machine_code``: not before the first compile, then in the process, then from the disk
    cache in a fresh copy of the module; another signature has none."""
    import importlib.util

    from pursuit_physics import _kernel_cache

    module_file = tmp_path / "held_module.py"
    module_file.write_text("from numba import njit\n\n@njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    monkeypatch.setattr(_kernel_cache, "_PACKAGE", tmp_path)
    monkeypatch.setattr(_kernel_cache._SourcesLocator, "digest", "held-sources")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)

    def fresh(name: str):
        spec = importlib.util.spec_from_file_location(name, module_file)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.twice

    twice = fresh("held_a")
    assert not _kernel_cache.has_machine_code(twice, (3,))
    assert twice(3) == 6 and _kernel_cache.has_machine_code(twice, (3,))
    again = fresh("held_b")
    assert not again.overloads and _kernel_cache.has_machine_code(again, (3,))  # on disk
    assert not _kernel_cache.has_machine_code(again, (3.5,))
    assert not _kernel_cache.has_machine_code(len, (3,))  # not a kernel: not known


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("tracker", ["none", "histogram", "oracle"])
def test_a_games_compiled_step_gives_the_bytes_of_its_kernels_called_one_by_one(monkeypatch, workers, tracker):
    """Game.step as one compiled call against the world's step, the tracker, the observation and
    the rules called from Python: 70 games in three spaces, some out of play, captures and restarts."""
    from pursuit_physics.env.core import Game

    def played(compiled: bool) -> str:
        monkeypatch.setattr(Game, "compiled_step", compiled)
        game = Game("small", 70, workers=workers, max_steps=60, tracker=tracker)
        rng = np.random.default_rng(3)
        game.reset(rng)
        digest = hashlib.sha256()
        for step in range(150):
            active = rng.random(70) < 0.9 if step % 3 else None
            result = game.step(rng.integers(0, 6, size=(70, 2)), active)
            for part in (result.obs, result.rewards, result.in_play, result.captured, result.truncated, result.poses):
                digest.update(np.ascontiguousarray(part).tobytes())
            digest.update(game.view.sensed.tobytes())
            if game.tracker is not None:
                digest.update(game.tracker.belief().tobytes())
            over = np.flatnonzero(result.captured | result.truncated)
            if len(over):
                game.reset(rng, over)
        return digest.hexdigest()

    assert played(True) == played(False)


def test_a_kernels_cache_entry_is_saved_under_the_folders_lock(tmp_path, monkeypatch):
    """Two processes that save entries of one kernel at once would pick the same data file name;
    a save waits for the folder's lock (held here as another process would hold it)."""
    import fcntl
    import threading

    from numba.core import caching

    import pursuit_physics  # noqa: F401  (the package's locator and locks are in place)
    from pursuit_physics import _kernel_cache

    folder = str(tmp_path)
    monkeypatch.setattr(_kernel_cache, "_package_cache_paths", {folder})
    files = caching.IndexDataCacheFile(cache_path=folder, filename_base="kernel", source_stamp=("s",))
    saved = threading.Event()

    def save() -> None:
        files.save("signature-b", b"code of b")
        saved.set()

    with open(tmp_path / "pursuit_physics_kernels.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process saving an entry
        writer = threading.Thread(target=save)
        writer.start()
        assert not saved.wait(0.3)  # waits for the lock
    writer.join(10)
    assert saved.is_set()
    files.save("signature-c", b"code of c")
    assert files.load("signature-b") == b"code of b" and files.load("signature-c") == b"code of c"


@pytest.mark.slow
def test_the_compiled_round_runs_from_a_fresh_cache_and_from_the_cache_it_made(tmp_path):
    """A cached kernel that calls a parallel one does not start numba's threading layer when it
    loads (numba issue 8578): the second process, which loads play_steps, had crashed."""
    got = [_small_run_in_a_process(NUMBA_CACHE_DIR=str(tmp_path / "cache")) for _ in range(2)]
    assert [run.returncode for run in got] == [0, 0], got[-1].stderr[-500:]
    assert got[0].stdout == got[1].stdout and "[True]" in got[0].stdout


def test_episodes_restart_inside_the_calls_with_the_bytes_of_restarts_in_python(monkeypatch):
    """The compiled restarts (start poses drawn, the same bodies rebuilt, the episodes reported)
    leave what the Python loop's restarts leave, and the calls then span many episodes."""
    settings = dict(map="small", evader_policy="random", episodes=300, envs=6, lr=0.1, max_steps=60)
    calls = []
    play = compiled_round.play_steps

    def counted(*args):
        played = play(*args)
        calls.append(int(args[5].counters[3]))  # the episodes the call restarted inside it
        return played

    monkeypatch.setattr(compiled_round, "play_steps", counted)
    inside = _trained(True, rounds=3, **settings)
    restarted = sum(calls)
    calls.clear()
    monkeypatch.setattr(Trainer, "compiled_restarts", False)
    handed_back = _trained(True, rounds=3, **settings)
    assert sum(calls) == 0 and inside == handed_back
    assert inside[:2] == _trained(False, rounds=3, **settings)[:2]
    assert restarted > 250  # nearly every episode ended and restarted inside a call


def test_auto_threads_follow_the_idle_cores_call_by_call_with_the_same_bytes(monkeypatch):
    """With ``--workers auto`` each call takes its thread count from the cores idle now."""
    from pursuit_physics.world import threads

    settings = dict(map="small", evader_policy="random", episodes=200, envs=70, lr=0.1, max_steps=150)
    fixed = _trained(True, rounds=2, **settings)
    counts = iter([1, 2, 3, 1, 2] * 1000)
    monkeypatch.setattr(threads.IdleGauge, "threads", lambda self: next(counts))
    given = []
    compiled = compiled_round.compiled_threads
    monkeypatch.setattr(compiled_round, "compiled_threads", lambda n: given.append(n) or compiled(n))
    assert _trained(True, rounds=2, **{**settings, "workers": "auto"}) == fixed
    assert given[:5] == [1, 2, 3, 1, 2]  # each call's own count (three spaces here)


def test_games_whose_episodes_ran_out_are_parked_inside_the_calls(monkeypatch):
    """A round's last episodes: their games leave the physics inside the call (Game.park's calls,
    through Chipmunk), with the bytes of the Python loop, team games included."""
    parked = []
    play = compiled_round.play_steps

    def counted(*args):
        active = args[8]
        before = int(active.sum())
        played = play(*args)
        parked.append(before - int(active.sum()))
        return played

    monkeypatch.setattr(compiled_round, "play_steps", counted)
    for settings, parks in (
        (dict(map="small", evader_policy="random", episodes=90, envs=40, lr=0.1, max_steps=80), True),
        # a team game's episodes mostly end after an evader left, a step Python finishes
        (dict(map="small", pursuers=2, evaders=2, episodes=30, envs=12, lr=0.1, max_steps=30), False),
    ):
        parked.clear()
        inside = _trained(True, rounds=3, **settings)
        assert not parks or sum(parked) > 0, settings  # some games were parked inside a call
        assert inside[:2] == _trained(False, rounds=3, **settings)[:2]
