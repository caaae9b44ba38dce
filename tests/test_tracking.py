"""Trackers of the unseen opponent: the filters' invariants, the seam, the envs and the CLI."""

import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import pursuit_physics as pp
from pursuit_physics.cli import main
from pursuit_physics.discrete import cells
from pursuit_physics.env.core import Game
from pursuit_physics.maps import bundled_maps
from pursuit_physics.plugins import PluginError
from pursuit_physics.sensors import HistogramTracker, SensorView, make_tracker
from pursuit_physics.sensors.cells import cell_moves

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "custom_tracker.py"
TRACKERS = ("histogram", "kalman", "oracle")
EAST, NORTH = 0.0, math.pi / 2


def _true_cell_belief(game: Game) -> tuple[np.ndarray, np.ndarray]:
    """Each pair's belief at its opponent's true cell, and which pairs count (both robots in play)."""
    beliefs = game.beliefs()
    pairs = beliefs["pairs"]
    at = cells(game.poses[:, pairs[:, 1], :2], game.map.width, game.map.height)
    k = np.arange(game.n_games)[:, None]
    p = np.arange(len(pairs))[None, :]
    live = game.in_play[:, pairs[:, 0]] & game.in_play[:, pairs[:, 1]]
    return beliefs["belief"][k, p, at[..., 0], at[..., 1]], live


def _soak(game: Game, steps: int, seed: int = 0):
    """Random actions, restarting finished games; yields after every step."""
    rng = np.random.default_rng(seed)
    game.reset(rng)
    for _ in range(steps):
        result = game.step(rng.integers(6, size=(game.n_games, game.config.n_agents)))
        yield
        done = np.flatnonzero(result.captured | result.truncated)
        if len(done):
            game.reset(rng, done)


def _place(game: Game, poses: list[tuple[float, float, float]]) -> None:
    """Start a new episode with the robots at ``poses`` (x, y, theta)."""
    game.reset(np.random.default_rng(0))
    game.world.set_poses(np.array([poses], dtype=np.float64), np.arange(1))
    game.observe()


@pytest.mark.parametrize("tracker", TRACKERS)
def test_beliefs_sum_to_one_and_are_zero_where_no_robot_can_be(tracker):
    game = Game("paper", 4, tracker=tracker, pursuers=2)
    support = cell_moves(game.map, game.config.robot_radius, 1.0).support
    assert not support[game.map.solid].any()
    for _ in _soak(game, 60):
        belief = game.beliefs()["belief"]
        assert belief.shape == (4, 4, 20, 20)  # 2 pursuers x 1 evader + 1 evader x 2 pursuers
        np.testing.assert_allclose(belief.sum(axis=(2, 3)), 1.0, atol=1e-9)
        assert (belief >= 0).all() and not belief[:, :, ~support].any()


def test_a_not_sensed_update_empties_the_cells_in_view_and_keeps_the_others():
    game = Game("open", 1, tracker="histogram")
    _place(game, [(10.5, 10.5, EAST), (3.5, 10.5, EAST)])  # the evader behind the pursuer
    assert not game.view.sensed[0, 0]
    belief = game.beliefs()["belief"][0, 0]
    ahead = [(11, 10), (12, 12), (13, 8), (11, 14), (13, 10)]  # wholly inside the half-disk of radius 5
    assert all(belief[c] == 0 for c in ahead)
    behind = [(8, 10), (3, 10), (10, 3), (16, 18)]  # behind it or out of range
    assert all(belief[c] > 0 for c in behind)
    edge = (10, 10)  # the pursuer's own cell straddles the field's edge: it may be there
    assert belief[edge] > 0


def test_occlusion_keeps_the_mass_behind_a_wall():
    game = Game("paper", 1, tracker="histogram", occlusion=True)
    # facing the block [5, 10) x [5, 10) from its left side; the evader far away
    _place(game, [(3.5, 7.5, EAST), (17.5, 17.5, EAST)])
    belief = game.beliefs()["belief"][0, 0]
    assert belief[4, 7] == 0  # in view, in front of the block
    assert belief[(10, 7)] > 0  # behind the block, within range: hidden


def test_a_seen_opponent_is_in_the_field_only():
    game = Game("open", 1, tracker="histogram")
    _place(game, [(10.5, 10.5, EAST), (13.5, 10.5, EAST)])
    assert game.view.sensed[0, 0]
    belief = game.beliefs()["belief"][0, 0]
    assert belief[13, 10] > 0 and belief[5, 10] == 0 and belief[16, 10] == 0  # behind, out of range
    mass_ahead = belief[10:16, 5:16].sum()
    assert mass_ahead == pytest.approx(1.0)


def test_a_stationary_opponent_in_view_concentrates_the_belief_on_its_cell():
    # The range sensor reads the distance in 1-cell bins; the pursuer circles the evader at a
    # distance, keeping it in view, and the rings of the readings cross at the evader's cell.
    game = Game("open", 1, tracker="histogram", sensor="range")
    _place(game, [(6.5, 10.5, EAST), (10.5, 10.5, EAST)])
    mass, in_view = [], []
    for action in [5, 4, 1, 5, 1, 5, 1, 5, 1, 5, 1, 5, 1]:  # arcs and steps around the evader
        game.step(np.array([[action, 0]]))
        belief = game.beliefs()["belief"][0, 0]
        x, y = cells(game.poses[0, 1, :2], 20, 20)
        mass.append(belief[max(x - 1, 0) : x + 2, max(y - 1, 0) : y + 2].sum())
        in_view.append(bool(game.view.sensed[0, 0]))
    assert sum(in_view) >= 5
    mode = np.unravel_index(np.argmax(belief), belief.shape)
    assert max(abs(mode[0] - x), abs(mode[1] - y)) <= 1
    uniform_share = 9 / game.tracker.belief().shape[-1] ** 2
    assert max(m for m, seen in zip(mass, in_view, strict=True) if seen) > 0.5  # half the mass by its cell
    assert mass[-1] > 10 * uniform_share  # and still there a few steps out of view


def test_the_kalman_error_and_spread_shrink_while_the_opponent_is_in_view():
    game = Game("open", 1, tracker="kalman", sensor="range")
    _place(game, [(6.5, 10.5, EAST), (17.5, 3.5, EAST)])  # out of view: the start estimate
    mean, cov = game.tracker.estimate()
    start_error = np.linalg.norm(mean[0, 0] - game.poses[0, 1, :2])
    start_spread = np.linalg.eigvalsh(cov[0, 0])[-1]
    _place(game, [(6.5, 10.5, EAST), (10.0, 10.5, EAST)])  # in view, 3.5 cells ahead: mid-bin
    errors = []
    for _ in range(8):
        game.step(np.array([[0, 0]]))
        mean, cov = game.tracker.estimate()
        errors.append(np.linalg.norm(mean[0, 0] - game.poses[0, 1, :2]))
    assert errors[-1] < 0.3 < 3 < start_error
    assert np.linalg.eigvalsh(cov[0, 0])[-1] < start_spread / 5  # across the heading: no bearing read
    assert game.observe()[0][0, 0, 3] % 8 // 2 == 0  # read ahead


def test_the_kalman_filter_reads_the_lidar_observations_bearing():
    game = Game("open", 1, tracker="kalman", observation="lidar")
    _place(game, [(6.5, 10.5, EAST), (9.5, 12.5, EAST)])  # in view, off the heading
    for _ in range(4):
        game.step(np.array([[0, 0]]))
    mean, cov = game.tracker.estimate()
    assert np.linalg.norm(mean[0, 0] - game.poses[0, 1, :2]) < 0.1
    assert np.linalg.eigvalsh(cov[0, 0])[-1] < 0.05
    assert game.observe()[0][0, 0, 3] % 2 == 1  # confident


@pytest.mark.parametrize("tracker", ("histogram", "kalman"))
def test_a_batch_of_games_tracks_as_each_game_alone(tracker):
    batch = Game("rooms", 4, tracker=tracker, occlusion=True, sensor="range")
    alone = [make_tracker(tracker) for _ in range(4)]
    rng = np.random.default_rng(3)

    def view_of(g):
        v = batch.view
        return SensorView(
            *(a[g : g + 1] for a in (v.poses, v.in_play, v.seen, v.distance, v.sensed)),
            v.teams,
            v.map,
            v.field_of_view,
            v.robot_radius,
            v.line_of_sight,
            v.max_speed,
            v.range_resolution,
            v.reads_bearing,
        )

    def check(g, readings):
        np.testing.assert_array_equal(readings[0], batch.observe()[0][g, :, 3] % batch.tracker.n_values)
        np.testing.assert_array_equal(alone[g].belief()[0], batch.beliefs()["belief"][g])

    batch.reset(rng)
    for g, single in enumerate(alone):
        single.reset(view_of(g), np.arange(1))
        check(g, single.measure(view_of(g)))
    for _ in range(40):
        result = batch.step(rng.integers(6, size=(4, 2)))
        for g, single in enumerate(alone):
            single.predict()
            check(g, single.measure(view_of(g)))
        done = np.flatnonzero(result.captured | result.truncated)
        if len(done):
            batch.reset(rng, done)
            for g in done:
                alone[g].reset(view_of(g), np.arange(1))
        for g, single in enumerate(alone):  # every game observed again after the restart
            check(g, single.measure(view_of(g)))


@pytest.mark.parametrize("occlusion", (False, True))
@pytest.mark.parametrize("map_name", bundled_maps())
def test_the_true_cell_is_never_ruled_out_under_random_play(map_name, occlusion):
    game = Game(map_name, 8, tracker="histogram", occlusion=occlusion, sensor="range" if occlusion else "binary")
    for _ in _soak(game, 250, seed=11):
        value, live = _true_cell_belief(game)
        assert (value[live] > 0).all()


@pytest.mark.slow
@pytest.mark.parametrize("map_name", bundled_maps())
def test_the_true_cell_is_never_ruled_out_over_a_long_soak(map_name):
    for occlusion, sensor in ((False, "binary"), (True, "range")):
        game = Game(map_name, 32, tracker="histogram", occlusion=occlusion, sensor=sensor, pursuers=2)
        for _ in _soak(game, 1500, seed=5):
            value, live = _true_cell_belief(game)
            assert (value[live] > 0).all()


def test_the_tracker_sets_the_state_and_the_readings():
    config = pp.GameConfig.make("paper", tracker="histogram")
    assert config.shape == (20, 20, 4, 2 * 8)
    env = pp.PursuitEvasionEnv(map="paper", tracker="kalman", sensor="range")
    assert env.observation_space("pursuer_0").nvec.tolist() == [20, 20, 4, 6 * 8]
    obs, infos = env.reset(seed=1)
    z = obs["pursuer_0"][3]
    assert 0 <= z < 48
    info = infos["pursuer_0"]
    assert info["belief"].shape == (1, 20, 20) and info["belief_mean"].shape == (1, 2)
    assert info["belief_cov"].shape == (1, 2, 2)


def test_the_oracle_reads_the_true_bearing_sector():
    game = Game("open", 1, tracker="oracle")
    for evader, sector in (((14.5, 10.5), 0), ((10.5, 14.5), 1), ((6.5, 10.5), 2), ((10.5, 6.5), 3)):
        _place(game, [(10.5, 10.5, EAST), (*evader, NORTH)])
        z = game.observe()[0][0, 0, 3]
        assert z % 8 == 2 * sector + 1


@pytest.mark.parametrize("tracker", TRACKERS)
def test_envs_with_a_tracker_pass_the_frameworks_checkers(tracker):
    parallel_api_test(pp.PursuitEvasionEnv(map="small", tracker=tracker, occlusion=True), num_cycles=100)
    parallel_seed_test(lambda: pp.PursuitEvasionEnv(map="small", tracker=tracker))
    check_env(pp.SingleAgentEnv(map="small", tracker=tracker).unwrapped, skip_render_check=True)


def test_the_vector_env_gives_one_belief_per_game():
    from pursuit_physics.env.vector import PursuitEvasionVectorEnv

    env = PursuitEvasionVectorEnv(num_envs=3, map="small", tracker="histogram")
    _, infos = env.reset(seed=0)
    assert infos["belief"].shape == (3, 1, 10, 10)
    _, _, _, _, infos = env.step(np.ones(3, dtype=np.int64))
    np.testing.assert_allclose(infos["belief"].sum(axis=(2, 3)), 1.0)
    env.close()


def test_frames_show_the_belief():
    plain = pp.PursuitEvasionEnv(map="small", render_mode="rgb_array")
    tracked = pp.PursuitEvasionEnv(map="small", tracker="kalman", render_mode="rgb_array")
    plain.reset(seed=0)
    tracked.reset(seed=0)
    a, b = plain.render(), tracked.render()
    assert a.shape == b.shape
    purple = (b[..., 0] > 150) & (b[..., 1] < 120) & (b[..., 2] > 180)
    assert purple.sum() > 100 and ((a[..., 0] > 150) & (a[..., 1] < 120) & (a[..., 2] > 180)).sum() < purple.sum() / 10


class _WrongShape(pp.Tracker):
    def reset(self, view, games):
        self.pairs = np.zeros((2, 2), dtype=np.int64)

    def predict(self):
        pass

    def measure(self, view):
        return np.zeros(3, dtype=np.int64)

    def belief(self):
        return np.zeros(1)


def test_a_tracker_that_breaks_the_protocol_is_a_one_line_plugin_error():
    pp.register_tracker("wrong_shape_test", _WrongShape, replace=True)
    with pytest.raises(PluginError, match="tracker 'wrong_shape_test': measure returned int64 array of shape"):
        Game("small", 1, tracker="wrong_shape_test").reset(np.random.default_rng(0))
    with pytest.raises(ValueError, match="means no tracker"):
        pp.register_tracker("none", _WrongShape)
    with pytest.raises(ValueError, match="tracker.*must be none or a registered tracker.*did you mean 'histogram'"):
        pp.GameConfig.make("small", tracker="histogramm")


class _BadBelief(HistogramTracker):
    """The histogram filter with its belief corrupted one way, by ``damage``."""

    damage = "negative"

    def belief(self):
        belief = super().belief().astype(np.float64)
        if self.damage == "negative":
            belief[..., 1, 1] += belief[..., 0, 0] + 0.25  # still sums to 1: a signed measure
            belief[..., 0, 0] = -0.25
        elif self.damage == "sum":
            belief *= 2.0
        elif self.damage == "nan":
            belief[..., 1, 1] = np.nan
        elif self.damage == "wall":
            belief *= 0.5
            belief[..., 3, 4] += 0.5  # a wall cell of the small map
        return belief


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("negative", r"belief returned negative values \(the least -0\.25\)"),
        ("sum", r"belief returned a belief summing to 2 \(game 0, pair 0\), expected 1 over the cells"),
        ("nan", r"belief returned values that are not finite"),
        ("wall", r"belief returned 0\.5 on a wall cell, expected 0 on walls"),
    ],
)
def test_a_belief_that_is_not_a_distribution_is_a_one_line_plugin_error(damage, message):
    pp.register_tracker("bad_belief_test", type("Bad", (_BadBelief,), {"damage": damage}), replace=True)
    game = Game("small", 2, tracker="bad_belief_test")
    assert game.map.solid[3, 4]
    game.reset(np.random.default_rng(0))
    with pytest.raises(PluginError, match=r"^tracker 'bad_belief_test': " + message):
        game.beliefs()
    env = pp.PursuitEvasionEnv(map="small", tracker="bad_belief_test")
    with pytest.raises(PluginError, match="bad_belief_test"):  # the env's infos hold the belief
        env.reset(seed=0)
    # the same filter, its belief untouched, passes the check
    pp.register_tracker("good_belief_test", type("Good", (HistogramTracker,), {}), replace=True)
    good = Game("small", 2, tracker="good_belief_test")
    good.reset(np.random.default_rng(0))
    assert good.beliefs()["belief"].shape == (2, 2, 10, 10)


class _RaisingPredict(_WrongShape):
    def measure(self, view):
        return np.zeros(view.sensed.shape, dtype=np.int64)

    def predict(self):
        raise IndexError("no belief yet")


def test_a_tracker_that_raises_is_a_one_line_plugin_error_naming_its_line():
    pp.register_tracker("raising_test", _RaisingPredict, replace=True)
    game = Game("small", 1, tracker="raising_test")
    game.reset(np.random.default_rng(0))
    with pytest.raises(PluginError) as info:
        game.step(np.zeros((1, 2), dtype=np.int64))
    line = _RaisingPredict.predict.__code__.co_firstlineno + 1
    assert str(info.value) == f"tracker 'raising_test': predict raised IndexError: no belief yet ({__file__}:{line})"


def test_train_eval_render_and_exploit_take_a_tracker(tmp_path, capsys):
    run = tmp_path / "run"
    base = ["train", "--map", "small", "--episodes", "40", "--envs", "8", "--max-steps", "40", "--tracker", "histogram"]
    assert main([*base, "--quiet", "--out", str(run)]) == 0
    assert main(["eval", str(run), "--episodes", "8", "--envs", "8", "--tracker", "oracle"]) == 0
    assert "| learned | random |" in capsys.readouterr().out
    assert main(["eval", str(run), "--episodes", "8", "--tracker", "none"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tracker" in err[0] and "do not fit" in err[0]
    videos = tmp_path / "videos"
    assert main(["render", str(run), "--episodes", "1", "--pick", "any", "--format", "png", "--out", str(videos)]) == 0
    frames = sorted(next(videos.iterdir()).glob("*.png"))
    assert 2 <= len(frames) <= 41
    image = cv2.imread(str(frames[0]))  # BGR: the belief's purple heat map under the robots
    assert ((image[..., 2] > 150) & (image[..., 1] < 120) & (image[..., 0] > 180)).sum() > 100
    plain = tmp_path / "plain"
    render = ["render", str(run), "--episodes", "1", "--pick", "any", "--format", "png"]
    assert main([*render, "--no-belief", "--out", str(plain)]) == 0
    image = cv2.imread(str(sorted(next(plain.iterdir()).glob("*.png"))[0]))
    assert ((image[..., 2] > 150) & (image[..., 1] < 120) & (image[..., 0] > 180)).sum() < 50
    assert main(["exploit", str(run), "--against", "pursuer", "--episodes", "20", "--eval-episodes", "4"]) == 0
    assert (run / "exploit_pursuer.json").is_file()


def _transition(moves, stay: float | None) -> np.ndarray:
    """The motion model as a matrix, ``T[n, c]`` the share of cell ``c``'s mass that goes to ``n``,
    built from the reachable cells alone (``stay`` None: every reachable cell equally likely)."""
    cells_count = len(moves.cells)
    matrix = np.zeros((cells_count, cells_count))
    for c in range(cells_count):
        reached = [n for n in moves.neighbours[c] if n >= 0]
        others = [n for n in reached if n != c]
        assert c in reached and len(reached) == moves.degree[c]
        if stay is None:
            matrix[reached, c] = 1.0 / len(reached)
        else:
            matrix[others, c] = (1.0 - stay) / max(len(others), 1)
            matrix[c, c] = stay if others else 1.0
    return matrix


@pytest.mark.parametrize("stay", [None, 0.5, 0.0, 1.0])
def test_a_histogram_subclass_sets_its_motion_model_with_stay(stay):
    """``HistogramTracker.stay``: a cell keeps that share of its mass each step and gives the rest
    evenly to the other cells it reaches; the prediction is the leaky two-step mix of that model."""
    from pursuit_physics.sensors.histogram import LEAK

    pp.register_tracker("stay_test", type("Stay", (HistogramTracker,), {"stay": stay}), replace=True)
    game = Game("paper", 2, tracker="stay_test")
    game.reset(np.random.default_rng(0))
    tracker = game.tracker
    moves = tracker._moves
    assert moves.degree.max() > 2  # cells with several others to reach, so the models differ
    post = np.random.default_rng(1).random(tracker._post.shape)
    post /= post.sum(axis=-1, keepdims=True)
    tracker._post[...] = post
    tracker.predict()
    one = _transition(moves, stay)
    expected = post @ ((1.0 - LEAK) * one + LEAK * one @ one).T
    np.testing.assert_allclose(tracker._prior, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(tracker._prior.sum(axis=-1), 1.0, rtol=1e-12)  # no mass made or lost


@pytest.mark.parametrize("stay", [1.5, -0.1, "half", math.nan])
def test_a_motion_model_that_is_not_a_probability_is_a_one_line_error(stay):
    pp.register_tracker("stay_bad_test", type("StayBad", (HistogramTracker,), {"stay": stay}), replace=True)
    game = Game("small", 2, tracker="stay_bad_test")
    message = r"^tracker 'stay_bad_test': reset raised ValueError: StayBad\.stay is .+: a probability in \[0, 1\] \("
    with pytest.raises(PluginError, match=message):
        game.reset(np.random.default_rng(0))


def test_the_motion_model_example_registers_its_tracker_and_runs(capsys):
    import runpy

    runpy.run_path(str(ROOT / "examples" / "tracker_motion_model.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "histogram_stay: pursuer_0 observes" in out and "its belief sums to 1.000" in out
    assert make_tracker("histogram_stay").stay == 0.5


@pytest.mark.slow
def test_custom_tracker_example_runs(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLE), "--episodes", "200", "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert "parallel_api_test passed with tracker='histogram8'" in proc.stdout
    assert (tmp_path / "run" / "qtables.npz").is_file()
    assert sum(line.startswith("| learned | random |") for line in proc.stdout.splitlines()) == 1


@pytest.mark.slow
@pytest.mark.parametrize("tracker", ["kalman", "histogram"])
def test_a_tracker_run_does_not_depend_on_how_its_process_started(tracker, tmp_path):
    """The same run through the command line in a fresh process and through ``train()`` in this
    one, whose allocation history differs: the same tables and metrics, byte for byte. (Before
    the histogram's belief was compiled, its numpy reductions gave results that depended on the
    process, most likely through its arrays' alignment.)"""
    from pursuit_physics.learning import TrainConfig, train

    flags = dict(map="small", tracker=tracker, episodes=40, envs=4, seed=3, max_steps=60)
    command = [sys.executable, "-m", "pursuit_physics.cli", "train", "--out", str(tmp_path / "cli"), "--quiet"]
    command += [f"--{k.replace('_', '-')}={v}" for k, v in flags.items()]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-500:]
    unaligned = [np.ones(n) for n in range(1, 200, 7)]  # a different heap under this process's arrays
    train(TrainConfig.make(**flags), tmp_path / "here", progress=False)
    del unaligned
    assert (tmp_path / "cli" / "metrics.csv").read_bytes() == (tmp_path / "here" / "metrics.csv").read_bytes()
    with np.load(tmp_path / "cli" / "qtables.npz") as cli, np.load(tmp_path / "here" / "qtables.npz") as here:
        assert sorted(cli.files) == sorted(here.files)
        for key in cli.files:
            assert cli[key].tobytes() == here[key].tobytes(), key
