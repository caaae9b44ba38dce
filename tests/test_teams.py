"""Teams: N pursuers against M evaders, the capture rule, team rewards, spawns, learning, and the
one-against-one game unchanged by all of it."""

import hashlib
import json
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import pursuit_physics  # noqa: F401 - registers the Gymnasium ids
from pursuit_physics import PursuitEvasionEnv
from pursuit_physics.config import ConfigError
from pursuit_physics.env.config import GameConfig
from pursuit_physics.env.core import Game
from pursuit_physics.learning import EvalConfig, TrainConfig, load_qtables, train
from pursuit_physics.learning.evaluate import evaluate
from pursuit_physics.learning.trainer import Trainer

TEAMS = [(1, 1, "small"), (2, 1, "small"), (3, 2, "open"), (1, 3, "open")]


@pytest.mark.parametrize(("pursuers", "evaders", "map_name"), TEAMS)
def test_framework_checkers_for_teams(pursuers, evaders, map_name):
    def make():
        return PursuitEvasionEnv(map=map_name, pursuers=pursuers, evaders=evaders, max_steps=150)

    env = make()
    assert env.possible_agents == [f"pursuer_{i}" for i in range(pursuers)] + [f"evader_{i}" for i in range(evaders)]
    parallel_api_test(env, num_cycles=300)
    parallel_seed_test(make)
    for env_id in ("pursuit_physics/Pursuer-v0", "pursuit_physics/Evader-v0"):
        # render modes are checked by test_env and, human included, by the window test
        check_env(gym.make(env_id, map=map_name, pursuers=pursuers, evaders=evaders).unwrapped, skip_render_check=True)


def test_a_captured_evader_leaves_and_the_game_goes_on():
    env = PursuitEvasionEnv(map="open", pursuers=2, evaders=2)
    env.reset(seed=0)
    # pursuer_0 faces evader_0 two cells ahead; pursuer_1 and evader_1 are far apart
    env.game.world.set_poses(np.array([[[5.5, 5.5, 0.0], [15.5, 15.5, 0.0], [7.6, 5.5, math.pi], [2.5, 17.5, 0.0]]]))
    obs, rewards, terms, truncs, infos = env.step({"pursuer_0": 1, "pursuer_1": 0, "evader_0": 0, "evader_1": 0})
    assert terms == {"pursuer_0": False, "pursuer_1": False, "evader_0": True, "evader_1": False}
    # a team reward: both pursuers get +100, the captured evader -100, the other its step reward
    assert rewards == {"pursuer_0": 100.0, "pursuer_1": 100.0, "evader_0": -100.0, "evader_1": 1.0}
    assert infos["evader_0"]["captured"] and infos["pursuer_0"]["evaders_captured"] == 1
    assert env.agents == ["pursuer_0", "pursuer_1", "evader_1"]
    assert not env.game.world.present[0, 2]  # its body left the world
    caught_at = env.state()[2].copy()
    # the others drive on through where it was: nothing is there to collide with
    for _ in range(3):
        obs, rewards, terms, truncs, infos = env.step({"pursuer_0": 1, "pursuer_1": 0, "evader_1": 0})
        assert "evader_0" not in rewards and not any(terms.values())
    assert np.array_equal(env.state()[2], caught_at)
    assert env.state()[0, 0] > caught_at[0]  # pursuer_0 passed the spot
    # the last evader's capture ends the episode for every agent
    env.game.world.set_poses(np.array([[[5.5, 5.5, 0.0], [15.5, 15.5, 0.0], [9.5, 9.5, 0.0], [17.0, 15.5, 0.0]]]))
    env.game.world.remove([0], [2])
    obs, rewards, terms, truncs, infos = env.step({"pursuer_0": 0, "pursuer_1": 0, "evader_1": 0})
    assert terms == {"pursuer_0": True, "pursuer_1": True, "evader_1": True}
    assert rewards == {"pursuer_0": 100.0, "pursuer_1": 100.0, "evader_1": -100.0}
    assert env.agents == [] and infos["pursuer_0"]["captured"]


def test_sensors_see_opponents_not_teammates_nor_the_captured():
    env = PursuitEvasionEnv(map="open", pursuers=2, evaders=1)
    env.reset(seed=0)
    # pursuer_0 heads +x with pursuer_1 right ahead and the evader behind it
    env.game.world.set_poses(np.array([[[5.5, 5.5, 0.0], [7.5, 5.5, 0.0], [3.5, 5.5, 0.0]]]))
    _, sensed, _ = env.game.observe()
    assert sensed[0].tolist() == [False, False, True]  # only the evader, facing them, sees someone
    env.game.world.set_poses(np.array([[[5.5, 5.5, 0.0], [7.5, 5.5, 0.0], [9.5, 5.5, 0.0]]]))
    _, sensed, distance = env.game.observe()
    assert sensed[0].tolist() == [True, True, False] and distance[0].tolist() == [4.0, 2.0, 2.0]


def test_spawns_keep_robots_apart_and_in_their_teams_cells():
    config = GameConfig.make("small", pursuers=2, evaders=2)
    game = Game(config)
    poses = game.spawn_poses(np.random.default_rng(0), 200)
    cells = {tuple(c) for c in config.map.spawn["pursuer"]}, {tuple(c) for c in config.map.spawn["evader"]}
    for start in poses:
        xy = start[:, :2]
        assert {tuple(np.floor(p).astype(int)) for p in xy[:2]} == cells[0]  # two robots, two cells: both used
        assert {tuple(np.floor(p).astype(int)) for p in xy[2:]} == cells[1]
        gaps = np.linalg.norm(xy[:2, None] - xy[None, 2:], axis=2)
        assert (gaps > config.capture_distance).all()
    with pytest.raises(ConfigError, match="pursuers: 3 robots need as many pursuer spawn cells"):
        GameConfig.make("small", pursuers=3)
    with pytest.raises(ConfigError, match="did you mean 'pursuers'"):
        PursuitEvasionEnv(map="small", pursuer=2)
    for bad in (0, 33, 1.5, True):
        with pytest.raises(ConfigError, match="evaders"):
            GameConfig.make("open", evaders=bad)


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


# First computed on main before teams existed (8cb4d99) and held by every change since, teams
# included: the same seed, the same trajectories, metrics and tables. Recorded anew when the drive
# lost its gear joint (a physics change: every trajectory moved). The table update is a compiled loop
# in batch order, so the figures do not follow the CPU's SIMD width (checked on AVX2 and AVX-512
# machines); the same with NUMBA_DISABLE_JIT=1. The batched runs' rows were recorded anew when a
# round's metrics took the order its episodes began in (the same rows, reordered; the tables held).
ONE_AGAINST_ONE = {
    "train-1": ("8defc08c0721fee5", "9a1af6bdf96d89a0"),
    "train-16": ("fdb1cd150cd8bdf6", "ff4a060c3c5869ac"),
    "eval-1": "8b353bbad1e782f8",
    "eval-16": "2c0073f74b390920",
    "env": "1bc09f34c467d467",
    "occlusion": ("9b0c3f3b63fc825c", "baa1c2dd89835eb4"),
}
OLD_COLUMNS = [0, 1, 2, 3, 4, 6]  # episode, the two returns, steps, captured, epsilon (no evaders_captured)


@pytest.mark.parametrize(("envs", "episodes"), [(1, 30), (16, 120)])
def test_one_against_one_is_unchanged_by_teams(envs, episodes):
    config = TrainConfig.make(map="small", episodes=episodes, envs=envs, workers=1, max_steps=150, seed=7, lr=0.1)
    config.checkpoint_every = 50
    with Trainer(config) as trainer:
        rows = []
        while trainer.episodes_done < config.episodes:
            rows.append(trainer.run_round(min(config.checkpoint_every, config.episodes - trainer.episodes_done)))
        tables = trainer.tables()
        got = (_digest(np.concatenate(rows)[:, OLD_COLUMNS]), _digest(tables["pursuer_0"], tables["evader_0"]))
        assert got == ONE_AGAINST_ONE[f"train-{envs}"]
        results = evaluate(
            trainer.game_config, tables, EvalConfig(episodes=24, envs=8, workers=1, seed=2, bootstrap=200)
        )
    figures = [
        [r["capture_rate"], r["median_steps"], *r["median_steps_ci"], r["pursuer_return_mean"], r["evader_return_mean"]]
        for r in results
    ]
    assert _digest(figures) == ONE_AGAINST_ONE[f"eval-{envs}"]


def test_one_against_one_env_and_occluding_range_sensor_are_unchanged_by_teams():
    env = PursuitEvasionEnv(map="paper", max_steps=300)
    rng = np.random.default_rng(5)
    poses, rewards = [], []
    env.reset(seed=11)
    for _ in range(300):
        if not env.agents:
            env.reset()
        _, r, _, _, _ = env.step({"pursuer_0": int(rng.integers(6)), "evader_0": int(rng.integers(6))})
        poses.append(env.state())
        rewards.append([r["pursuer_0"], r["evader_0"]])
    assert _digest(poses, rewards) == ONE_AGAINST_ONE["env"]
    config = TrainConfig.make(
        map="rooms", episodes=40, envs=16, workers=1, max_steps=150, seed=4, sensor="range", occlusion=True
    )
    with Trainer(config) as trainer:
        rows = trainer.run_round(40)[:, OLD_COLUMNS]
        tables = trainer.tables()
    assert (_digest(rows), _digest(tables["pursuer_0"], tables["evader_0"])) == ONE_AGAINST_ONE["occlusion"]


def _learned_and_random(config: TrainConfig, run_dir):
    """Train ``config``; return its learned pursuers' and random pursuers' eval rows against a random
    evader (200 episodes each), and the run's tables."""
    train(config, run_dir, progress=False)
    tables = load_qtables(run_dir)["tables"]
    learned, baseline = evaluate(
        Trainer(config).game_config,
        tables,
        EvalConfig(episodes=200, seed=3),
        pairings=[("learned", "random"), ("random", "random")],
    )
    return learned, baseline, tables


@pytest.mark.slow
def test_two_learned_pursuers_catch_a_random_evader_in_half_the_steps_of_two_random_ones(tmp_path):
    # measured: at 4,000 episodes 2 seeds of 3 pass (the co-learning evader wins the third);
    # at 8,000 the learned pair needs 24 and 29 median steps (seeds 3, 1) where two random pursuers need 102
    config = TrainConfig.make(
        map="small", pursuers=2, episodes=8000, envs=32, lr=0.1, max_steps=300, checkpoint_every=8000, seed=1
    )
    learned, baseline, tables = _learned_and_random(config, tmp_path / "run")
    assert sorted(tables) == ["evader_0", "pursuer_0", "pursuer_1"]
    assert learned["pursuers"] == 2 and learned["evaders"] == 1
    assert learned["median_steps"] <= baseline["median_steps"] / 2, (learned, baseline)


def test_shared_tables_one_per_team_and_metrics_per_agent(tmp_path):
    config = TrainConfig.make(
        map="open", pursuers=2, evaders=2, share_tables=True, episodes=40, envs=8, max_steps=60, seed=2
    )
    train(config, tmp_path / "run", progress=False)
    tables = load_qtables(tmp_path / "run")["tables"]
    assert sorted(tables) == ["evaders", "pursuers"] and np.abs(tables["pursuers"]).sum() > 0
    header = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[0]
    assert header == (
        "episode,pursuer_0_return,pursuer_1_return,evader_0_return,evader_1_return,"
        "steps,captured,evaders_captured,epsilon"
    )
    results = evaluate(Trainer(config).game_config, tables, EvalConfig(episodes=16, envs=8, bootstrap=100))
    assert {r["evaders"] for r in results} == {2} and all(0 <= r["evaders_captured_mean"] <= 2 for r in results)


@pytest.mark.slow
def test_sarsa_fits_the_learner_protocol_and_learns(tmp_path):
    config = TrainConfig.make(map="small", learner="sarsa", episodes=3000, envs=32, lr=0.1, max_steps=300, seed=1)
    config.checkpoint_every = 3000
    learned, baseline, _ = _learned_and_random(config, tmp_path / "run")
    assert learned["median_steps"] < baseline["median_steps"], (learned, baseline)


def test_cli_trains_evaluates_and_renders_teams(tmp_path, capsys):
    from pursuit_physics.cli import main

    run = tmp_path / "run"
    flags = ["--map", "open", "--pursuers", "2", "--evaders", "2", "--episodes", "12", "--envs", "4"]
    assert main(["train", *flags, "--max-steps", "40", "--out", str(run), "--quiet"]) == 0
    assert main(["eval", str(run), "--episodes", "8", "--envs", "4", "--pursuers", "3"]) == 0
    rows = json.loads((run / "evals" / "pursuers-3_episodes-8_envs-4.json").read_text())["results"]
    assert {(r["pursuers"], r["evaders"]) for r in rows} == {(3, 2)}
    videos = tmp_path / "videos"
    assert main(["render", str(run), "--episodes", "1", "--format", "png", "--out", str(videos), "--quiet"]) == 0
    frames = sorted(next(videos.iterdir()).glob("frame_*.png"))
    assert 2 <= len(frames) <= 41
    capsys.readouterr()
    assert main(["train", "--map", "small", "--pursuers", "3", "--out", str(tmp_path / "bad")]) == 2
    assert "--pursuers: 3 robots need as many pursuer spawn cells" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_format_2_run_folders_still_evaluate_plot_and_render_and_format_1_is_refused(tmp_path, capsys):
    """A format 2 run folder (one table per learner, no learner kinds) is read as it is; format 1
    (before teams) is refused in one line."""
    from pursuit_physics.cli import main

    run = tmp_path / "old"
    train(TrainConfig.make(map="small", episodes=20, envs=4, max_steps=60, seed=1), run, progress=False)
    config = json.loads((run / "config.json").read_text())
    config["format"] = 2
    (run / "config.json").write_text(json.dumps(config))
    with np.load(run / "qtables.npz", allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "learner_kinds"}
    arrays["format"] = np.array(2)
    np.savez_compressed(run / "qtables.npz", **arrays)
    assert main(["eval", str(run), "--episodes", "4", "--envs", "4"]) == 0
    assert main(["plot", str(run)]) == 0
    out = tmp_path / "videos"
    render = ["render", str(run), "--episodes", "1", "--format", "png", "--pick", "any", "--size", "96"]
    assert main([*render, "--out", str(out), "--quiet"]) == 0
    assert len(list(out.iterdir())) == 1
    config["format"] = 1
    (run / "config.json").write_text(json.dumps(config))
    capsys.readouterr()
    assert main(["eval", str(run), "--episodes", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "format 1: this version reads run folders of format 2 and 3" in err[0]


def test_in_play_is_replaced_by_steps_and_resets_never_changed_in_place():
    game = Game("small", 4, pursuers=1, evaders=2)
    rng = np.random.default_rng(0)
    game.reset(rng)
    first = game.in_play
    with pytest.raises(ValueError):
        first[0, 0] = False  # read-only: the game caches what it derives from it
    game.step(np.zeros((4, 3), dtype=np.int64))
    game.reset(rng, np.array([1]))
    assert game.in_play is not first and not game.in_play.flags.writeable
