"""The Sensor seam: ray casting, the registry, plugins that break the protocol, and the example."""

import math
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import pursuit_physics as pp
from pursuit_physics.cli import main
from pursuit_physics.config import ConfigError
from pursuit_physics.constants import WALL_RADIUS
from pursuit_physics.env.core import Game
from pursuit_physics.plugins import PluginError
from pursuit_physics.sensors import make_sensor

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "custom_sensor.py"


def _march(walls, origins, angles, max_range, radius=WALL_RADIUS, min_step=1e-4):
    """The first distance along each ray at which a point is within ``radius`` of a wall, found by
    sphere tracing the walls' distance field (independent of the caster's algebra).

    The distance to the nearest wall bounds how far a ray can go without touching one, so each step
    is that distance less ``radius``, never less than ``min_step``: the answer overshoots the true
    hit by less than ``min_step``. ``angles`` (N,) are marched together, from ``origins`` (N, 2) or (2,)."""
    angles = np.atleast_1d(angles).astype(float)
    origins = np.broadcast_to(np.asarray(origins, dtype=float), (len(angles), 2))
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    a, b = walls[:, 0], walls[:, 1]
    ab = b - a
    t = np.zeros(len(angles))
    done = np.zeros(len(angles), dtype=bool)
    while not done.all():
        live = ~done
        points = origins[live] + t[live, None] * d[live]
        s = np.clip(((points[:, None, :] - a) * ab).sum(axis=2) / (ab * ab).sum(axis=1), 0, 1)
        gap = np.linalg.norm(points[:, None, :] - (a + s[..., None] * ab), axis=2).min(axis=1) - radius
        hit = gap <= 0
        t[live] = np.where(hit, t[live], t[live] + np.maximum(gap, min_step))
        done[live] = hit
        done |= t >= max_range
    return np.minimum(t, max_range)


def test_rays_hit_slanted_walls_where_an_independent_march_does():
    rng = np.random.default_rng(0)
    walls = np.array(
        [[(1, 1), (9, 3)], [(2, 8), (8, 6)], [(5, 0.5), (5.5, 9)], [(0.5, 5), (3, 9.5)], [(7, 2), (7.01, 2.01)]]
    )
    origins = rng.uniform(0.5, 9.5, (40, 2))
    angles = rng.uniform(-math.pi, math.pi, 40)
    got = pp.cast_rays(walls, origins, angles, max_range=12.0)
    expected = _march(walls, origins, angles, 12.0)
    assert got.shape == (40,)
    assert np.abs(got - expected).max() <= 3e-4
    assert (got < 12.0).sum() >= 20  # most rays hit something: the comparison is not vacuous


def test_rays_keep_the_leading_shape_and_read_zero_inside_a_wall():
    walls = np.array([[(0.0, 0.0), (10.0, 0.0)]])
    origins = np.array([[[1.0, 1.0], [1.0, 0.05]]])
    got = pp.cast_rays(walls, origins, np.array([[-math.pi / 2, 0.0]]), max_range=5.0)
    assert got.shape == (1, 2) and got[0, 0] == pytest.approx(1.0 - WALL_RADIUS) and got[0, 1] == 0.0
    with pytest.raises(ValueError, match="must match"):
        pp.cast_rays(walls, origins, np.zeros(3), 5.0)


class _Constant(pp.Sensor):
    n_values = 3

    def __init__(self, value=2, shape=None, dtype=np.int64):
        self.value, self.shape, self.dtype = value, shape, dtype

    def measure(self, view):
        return np.full(self.shape or view.sensed.shape, self.value, dtype=self.dtype)


def test_a_registered_sensor_sets_the_state_shape_and_the_readings():
    pp.register_sensor("constant_test", _Constant, replace=True)
    assert "constant_test" in pp.sensor_names()
    config = pp.GameConfig.make("small", sensor="constant_test")
    assert config.shape == (10, 10, 4, 3)
    game = Game(config, 4)
    obs = game.reset(np.random.default_rng(0))
    assert obs.shape == (4, 2, 4) and (obs[..., 3] == 2).all()
    env = pp.PursuitEvasionEnv(map="small", sensor="constant_test")
    assert env.observation_space("pursuer_0").nvec.tolist() == [10, 10, 4, 3]
    # a config with a plugin's sensor pickles (sweep workers), the instance rebuilt on use
    copy = pickle.loads(pickle.dumps(config))
    assert copy.sensor_model is not config.sensor_model and copy.shape == config.shape


def test_sensor_names_are_checked_with_a_hint():
    with pytest.raises(ConfigError, match="did you mean 'binary'"):
        pp.GameConfig.make("small", sensor="binry")
    with pytest.raises(ValueError, match="registered already"):
        pp.register_sensor("binary", _Constant)
    with pytest.raises(ValueError, match="identifier"):
        pp.register_sensor("no spaces", _Constant)


@pytest.mark.parametrize(
    ("factory", "message"),
    [
        (lambda: _Constant(shape=(1, 3)), r"measure returned int64 array of shape \(1, 3\), expected integers"),
        (lambda: _Constant(dtype=np.float64), "measure returned float64 array"),
        (lambda: _Constant(value=3), r"readings in \[3, 3\], outside \[0, 2\]"),
        (lambda: object(), "returned object, not a Sensor"),
    ],
)
def test_a_sensor_that_breaks_the_protocol_is_a_one_line_plugin_error(factory, message):
    pp.register_sensor("broken_test", factory, replace=True)
    with pytest.raises(PluginError, match=message) as info:
        Game(pp.GameConfig.make("small", sensor="broken_test")).reset(np.random.default_rng(0))
    assert "sensor 'broken_test'" in str(info.value) and "\n" not in str(info.value)


BROKEN_PLUGIN = Path(__file__).parent / "data" / "broken_sensor_plugin.py"
BROKEN_LINE = 10  # its raise


class _Raising(_Constant):
    def measure(self, view):
        return 1 // 0  # a plugin's bug

    def render(self, frame, to_pixels, poses):
        raise KeyError("no colour")


def test_a_sensor_that_raises_is_a_one_line_plugin_error_naming_its_line(tmp_path, capsys, monkeypatch):
    from pursuit_physics.render import Renderer

    pp.register_sensor("raising_test", _Raising, replace=True)
    with pytest.raises(PluginError) as info:
        Game(pp.GameConfig.make("small", sensor="raising_test")).reset(np.random.default_rng(0))
    line = _Raising.measure.__code__.co_firstlineno + 1
    division = "ZeroDivisionError: integer division or modulo by zero"
    assert str(info.value) == f"sensor 'raising_test': measure raised {division} ({__file__}:{line})"
    assert isinstance(info.value.__cause__, ZeroDivisionError)  # the traceback kept for -v
    renderer = Renderer(pp.load_map("small"), sensor=_Raising(), size=64)
    with pytest.raises(PluginError, match=r"sensor _Raising: render raised KeyError: 'no colour' \(.*test_sensors.py:"):
        renderer.draw(np.array([[1.5, 1.5, 0.0], [5.5, 5.5, 0.0]]))
    # the CLI: one line and exit 1, the plugin's traceback only with -v
    monkeypatch.setenv("PURSUIT_PHYSICS_PLUGINS", "")  # --plugin adds to it: restored after the test
    plugin = BROKEN_PLUGIN
    args = ["--plugin", str(plugin), "train", "--map", "small", "--sensor", "broken_plugin_test", "--episodes", "2"]
    assert main([*args, "--quiet", "--out", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err
    line = BROKEN_LINE
    assert err.strip().splitlines()[-1] == (
        f"pursuit-physics: error: sensor 'broken_plugin_test': measure raised RuntimeError: broken ({plugin}:{line})"
    )
    assert "Traceback" not in err


def _cli(*args, env=None):
    return subprocess.run(
        [sys.executable, "-m", "pursuit_physics.cli", *args],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, **(env or {})},
        cwd=ROOT,
    )


@pytest.mark.slow
def test_a_plugin_sensor_trains_evaluates_and_renders_from_fresh_processes(tmp_path):
    run = tmp_path / "bumper"
    train = _cli("--plugin", str(EXAMPLE), "train", "--map", "small", "--sensor", "bumper", "--episodes", "40",
                 "--envs", "8", "--max-steps", "80", "--out", str(run), "--quiet")  # fmt: skip
    assert train.returncode == 0, train.stderr
    missing = _cli("eval", str(run), "--episodes", "10")
    assert missing.returncode == 2
    assert missing.stderr.count("\n") == 1 and "'bumper'" in missing.stderr and "--plugin" in missing.stderr
    evaluated = _cli("eval", str(run), "--episodes", "10", env={"PURSUIT_PHYSICS_PLUGINS": str(EXAMPLE)})
    assert evaluated.returncode == 0, evaluated.stderr
    assert "| learned | random | 10 |" in evaluated.stdout
    videos = tmp_path / "videos"
    rendered = _cli("render", str(run), "--episodes", "1", "--pick", "any", "--out", str(videos), "--quiet",
                    "--plugin", str(EXAMPLE))  # fmt: skip
    assert rendered.returncode == 0, rendered.stderr
    assert len(list(videos.glob("episode_000_*.mp4"))) == 1


def test_plugins_that_cannot_load_are_one_line_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PURSUIT_PHYSICS_PLUGINS", "")  # --plugin adds to it: restored after the test
    bad = tmp_path / "bad_plugin.py"
    bad.write_text("raise RuntimeError('boom')\n")
    assert main(["--plugin", str(bad), "map", "check", "small"]) == 2
    assert main(["--plugin", "no_such_module_here", "map", "check", "small"]) == 2
    assert main(["map", "check", "small", "--plugin"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3
    assert "RuntimeError: boom" in err[0] and "No module named 'no_such_module_here'" in err[1]


def test_a_plugin_sensor_that_breaks_the_protocol_mid_run_exits_1_with_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PURSUIT_PHYSICS_PLUGINS", "")
    plugin = tmp_path / "wrong_shape_plugin.py"
    plugin.write_text(
        "import numpy as np\nimport pursuit_physics as pp\n\n\n"
        "class WrongShape(pp.Sensor):\n    def measure(self, view):\n        return np.zeros(3, dtype=int)\n\n\n"
        "pp.register_sensor('wrong_shape', WrongShape, replace=True)\n"
    )
    out = tmp_path / "run"
    args = ["--plugin", str(plugin), "train", "--map", "small", "--sensor", "wrong_shape", "--episodes", "5"]
    assert main([*args, "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (
        "pursuit-physics: error: sensor 'wrong_shape': measure returned int64 array of shape (3,), "
        "expected integers of shape (1, 2)"
    )


def test_the_bundled_front_sensors_pass_the_api_test_through_the_seam():
    for sensor in ("binary", "range"):
        parallel_api_test(pp.PursuitEvasionEnv(map="small", sensor=sensor, occlusion=True), num_cycles=100)


@pytest.mark.slow
def test_custom_sensor_example_runs(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLE), "--episodes", "300", "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert "parallel_api_test passed with sensor='bumper'" in proc.stdout
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| learned | random |")]
    assert len(rows) == 1 and (tmp_path / "run" / "qtables.npz").is_file()


class _Whiskers(pp.Sensor):
    """Four rays (ahead, left, behind, right): distances to the walls as float features."""

    n_values = 2
    n_features = 4

    def measure(self, view):
        return view.sensed.astype(np.int64)

    def features(self, view):
        angles = view.poses[..., 2:3] + np.arange(4) * math.pi / 2
        origins = np.broadcast_to(view.poses[..., None, :2], (*angles.shape, 2))
        return pp.cast_rays(view.map.walls, origins, angles, max_range=20.0)


def test_a_sensors_features_reach_the_envs_infos():
    pp.register_sensor("whiskers_test", _Whiskers, replace=True)
    env = pp.PursuitEvasionEnv(map="small", sensor="whiskers_test")
    _, infos = env.reset(seed=0)
    x, y, theta = infos["pursuer_0"]["pose"]
    features = infos["pursuer_0"]["features"]
    assert features.dtype == np.float32 and features.shape == (4,)
    heading = round(theta / (math.pi / 2)) % 4  # the robots start axis-aligned, at a cell centre
    to_wall = [10 - 0.1 - x, 10 - 0.1 - y, x - 0.1, y - 0.1]  # the small map's outer walls, ahead first
    expected = np.roll(to_wall, -heading)
    assert np.all(features <= expected + 1e-4)  # the block in the middle may be nearer
    assert np.isclose(features, expected, atol=1e-4).any()
    vec = pp.env.vector.PursuitEvasionVectorEnv(num_envs=3, map="small", sensor="whiskers_test")
    _, vinfos = vec.reset(seed=0)
    assert vinfos["features"].shape == (3, 4)
    vec.close()


def test_features_of_the_wrong_shape_are_a_one_line_plugin_error():
    class Wrong(_Whiskers):
        def features(self, view):
            return np.zeros(3)

    pp.register_sensor("wrong_features_test", Wrong, replace=True)
    with pytest.raises(
        PluginError, match=r"features returned float64 array of shape \(3,\), expected numbers of shape"
    ):
        pp.PursuitEvasionEnv(map="small", sensor="wrong_features_test").reset(seed=0)


class _Wrapped(pp.Sensor):
    """A bundled front sensor behind the plugin seam: the game reads it as any plugin's."""

    def __init__(self, inner):
        self.inner = inner
        self.n_values, self.range_bins = inner.n_values, inner.range_bins

    def measure(self, view):
        return self.inner.measure(view)


def _plugin_sensor(name: str) -> str:
    pp.register_sensor(f"wrapped_{name}", lambda: _Wrapped(make_sensor(name)), replace=True)
    return f"wrapped_{name}"


STEP_FIELDS = ("obs", "rewards", "captured", "truncated", "sensed", "distance", "terminated", "in_play", "poses")


@pytest.mark.parametrize(("sensor", "tracker"), [("binary", "none"), ("range", "none"), ("binary", "histogram")])
def test_a_bundled_front_sensor_gives_the_same_bytes_compiled_and_wrapped_as_a_plugin(sensor, tracker):
    settings = dict(pursuers=2, evaders=2, tracker=tracker)
    compiled = Game(pp.GameConfig.make("paper", sensor=sensor, **settings), 6)
    plugin = Game(pp.GameConfig.make("paper", sensor=_plugin_sensor(sensor), **settings), 6)
    assert compiled._front_rule >= 0 and plugin._front_rule == -1  # the two paths are the ones compared
    rngs = np.random.default_rng(1), np.random.default_rng(1)
    assert np.array_equal(compiled.reset(rngs[0]), plugin.reset(rngs[1]))
    actions = np.random.default_rng(2)
    captures = sensed = 0
    for _ in range(400):
        move = actions.integers(6, size=(6, 4))
        a, b = compiled.step(move), plugin.step(move)
        for field in STEP_FIELDS:
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
        captures += int(a.terminated.sum())
        sensed += int(a.sensed.sum())
        done = np.flatnonzero(a.captured | a.truncated)
        if len(done):
            assert np.array_equal(compiled.reset(rngs[0], done), plugin.reset(rngs[1], done))
    assert captures > 0 and sensed > 0  # the comparison covered sightings, captures and removals


def test_a_bundled_sensor_trains_the_same_tables_compiled_and_as_a_plugin():
    from pursuit_physics.learning import TrainConfig
    from pursuit_physics.learning.trainer import Trainer

    tables = []
    for sensor in ("range", _plugin_sensor("range")):
        trainer = Trainer(TrainConfig.make(map="paper", episodes=40, envs=4, seed=3, sensor=sensor))
        rows = trainer.run_round(40)
        tables.append((rows, trainer.tables()))
    (rows_a, a), (rows_b, b) = tables
    assert np.array_equal(rows_a, rows_b) and a.keys() == b.keys()
    assert all(np.array_equal(a[k], b[k]) for k in a) and any(np.abs(a[k]).sum() > 0 for k in a)


def test_the_front_rules_read_as_their_definitions():
    rng = np.random.default_rng(5)
    seen = rng.random((50, 3, 3)) < 0.3
    distance = rng.random((50, 3, 3)) * 6.0
    sensed = seen.any(axis=2)
    rules = pp.sensors.front
    binary = rules.front_readings(rules.BINARY_RULE, seen, distance, sensed, 4.0)
    assert np.array_equal(binary, np.where(sensed, pp.constants.SENSED, pp.constants.NOT_SENSED))
    nearest = np.where(seen, distance, np.inf).min(axis=2)
    bins = np.minimum((np.where(sensed, nearest, 0.0) / 4.0 * 5).astype(np.int64), 4)
    ranged = rules.front_readings(rules.RANGE_RULE, seen, distance, sensed, 4.0)
    assert np.array_equal(ranged, np.where(sensed, bins, 5)) and len(np.unique(ranged)) == 6
