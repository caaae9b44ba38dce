"""Deep learners: PPO (Stable-Baselines3) trained into ordinary run folders, played back without pickle."""

import json
import os
import pickle
import signal
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from pursuit_physics.cli import main
from pursuit_physics.config import ConfigError
from pursuit_physics.learning import TrainConfig, load_qtables, train
from pursuit_physics.learning.deep import DeepTrainer, actor_state, require_deep
from pursuit_physics.learning.evaluate import run_learners
from pursuit_physics.learning.ppo import PPOPolicy
from pursuit_physics.learning.runs import read_checkpoint, read_config, read_metrics, run_game
from pursuit_physics.replay import read_replay
from tests.conftest import fill_disk_at_checkpoint

QUICK = {"map": "small", "learner": "ppo", "observation": "lidar", "envs": 4, "ppo_rollout": 512, "ppo_batch": 128}


def quick_flags(steps: int, run) -> list[str]:
    """``train`` flags of a quick PPO pursuer against a random evader, updated every 512 env-steps."""
    flags = ["--map", "small", "--learner", "ppo", "--observation", "lidar", "--steps", str(steps), "--envs", "4"]
    flags += ["--ppo-rollout", "512", "--ppo-epochs", "1", "--evader-policy", "random"]
    return [*flags, "--quiet", "--out", str(run)]


def ppo_config(**changes) -> TrainConfig:
    return TrainConfig.make(**{**QUICK, "evader_policy": "random", "steps": 2048, "ppo_epochs": 2, **changes})


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """A PPO pursuer with continuous commands, trained briefly against a random evader."""
    run = tmp_path_factory.mktemp("deep") / "run"
    train(ppo_config(continuous_actions=True), run, progress=False)
    return run


def _one_line_error(capsys, *needles: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


@pytest.mark.parametrize("continuous", [False, True])
def test_the_numpy_actor_plays_as_stable_baselines3_predicts(continuous):
    trainer = DeepTrainer(ppo_config(continuous_actions=continuous))
    try:
        side = trainer.sides[0]
        model = side.model
        # move the weights off their initialisation so that the comparison means something
        for p in model.policy.parameters():
            p.data.add_(0.3 * __import__("torch").randn_like(p))
        actor = PPOPolicy()
        actor.load_state(actor_state(model.policy))
        obs = np.random.default_rng(0).uniform(-1, 1, (64, side.env.observation_space.shape[0])).astype(np.float32)
        expected, _ = model.predict(obs, deterministic=True)
        got = actor.greedy(obs)
        if continuous:
            np.testing.assert_allclose(got, expected, atol=1e-5)
            assert got.shape == (64, 2)
        else:
            assert np.array_equal(got, expected) and len(set(got.tolist())) > 1
        sampled = actor.act(obs)
        assert sampled.shape == got.shape
    finally:
        trainer.close()


def test_a_policy_refuses_arrays_that_do_not_chain():
    actor = PPOPolicy()
    good = {
        "hidden_0_weight": np.ones((8, 5), np.float32),
        "hidden_0_bias": np.zeros(8, np.float32),
        "action_weight": np.ones((6, 8), np.float32),
        "action_bias": np.zeros(6, np.float32),
        "activation": np.array(0),
    }
    actor.load_state(good)
    assert actor.n_inputs == 5 and not actor.continuous
    with pytest.raises(ValueError, match="takes 7 inputs"):
        actor.load_state({**good, "action_weight": np.ones((6, 7), np.float32)})
    with pytest.raises(ValueError, match="non-finite"):
        actor.load_state({**good, "hidden_0_bias": np.full(8, np.nan, np.float32)})
    with pytest.raises(ValueError, match="two outputs"):
        actor.load_state({**good, "log_std": np.zeros(2, np.float32)})
    with pytest.raises(KeyError, match="action_bias"):
        actor.load_state({k: v for k, v in good.items() if k != "action_bias"})
    with pytest.raises(ValueError, match="reads observations of 5"):
        actor.greedy(np.zeros((3, 4)))
    with pytest.raises(TypeError, match="rollouts"):
        actor.update()


def test_the_run_folder_holds_plain_arrays_and_a_readable_description(ppo_run):
    loaded = load_qtables(ppo_run)
    assert loaded["kinds"] == {"pursuer_0": "ppo"}
    assert "log_std" in loaded["states"]["pursuer_0"]
    with zipfile.ZipFile(ppo_run / "qtables.npz") as z:  # every entry a plain .npy of numbers
        for name in z.namelist():
            with z.open(name) as f:
                assert b"pickle" not in f.read(200)
    described = json.loads((ppo_run / "policy.json").read_text())
    learner = described["learners"]["pursuer_0"]
    assert learner["action"] == {"type": "Box", "low": -1.0, "high": 1.0, "shape": [2]}
    assert learner["observation"]["shape"] == [len(described["observation_layout"])]
    assert described["observation_layout"][:4] == ["x", "y", "cos", "sin"]
    metrics = read_metrics(ppo_run)
    assert len(metrics["episode"]) > 0 and np.array_equal(metrics["episode"], np.arange(len(metrics["episode"])))
    record = json.loads((ppo_run / "training.json").read_text())
    assert record["env_steps"] >= 2048
    assert read_checkpoint(ppo_run, None, ["pursuer_0"], ["pursuers", "evaders", "pursuer_0.env"]).steps_done >= 2048


@pytest.mark.slow
def test_playing_a_run_needs_neither_torch_nor_stable_baselines3(ppo_run, tmp_path):
    code = (
        "import sys; sys.modules['torch'] = None; sys.modules['stable_baselines3'] = None\n"
        "from pursuit_physics.cli import main\n"
        f"sys.exit(main(['eval', {str(ppo_run)!r}, '--episodes', '8', '--envs', '4']))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "| learned | random |" in done.stdout


def _hostile_pickle(marker) -> bytes:
    class Hostile:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    return pickle.dumps(Hostile())


def test_hostile_pickles_in_a_run_folder_are_never_loaded(ppo_run, tmp_path, capsys):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(ppo_run, run)
    marker = tmp_path / "pwned"
    hostile = _hostile_pickle(marker)
    # the files Stable-Baselines3 would have written, hostile: nothing reads them
    (run / "model.zip").write_bytes(hostile)
    (run / "policy.pkl").write_bytes(hostile)
    assert main(["eval", str(run), "--episodes", "4", "--envs", "2"]) == 0
    capsys.readouterr()
    # the arrays themselves replaced by a pickled object array: refused in one line
    for name in ("qtables.npz", "checkpoint.npz"):
        np.savez(run / name, **{"pursuer_0.action_weight": np.array([hostile, object()], dtype=object)})
    assert main(["eval", str(run), "--episodes", "4"]) == 2
    _one_line_error(capsys, "qtables.npz")
    assert main(["train", "--resume", str(run), "--quiet"]) == 2
    _one_line_error(capsys, "checkpoint.npz")
    (run / "qtables.npz").write_bytes(hostile)  # a bare pickle where the arrays should be
    assert main(["render", str(run), "--episodes", "1", "--out", str(tmp_path / "v")]) == 2
    _one_line_error(capsys, "qtables.npz")
    assert not marker.exists()


@pytest.mark.slow
def test_eval_render_plot_exploit_and_report_on_a_ppo_run(ppo_run, tmp_path, capsys):
    assert main(["eval", str(ppo_run), "--episodes", "16", "--envs", "8"]) == 0
    out = capsys.readouterr().out
    assert "| learned | random |" in out and "| learned | flee |" in out
    videos = tmp_path / "videos"
    assert main(["render", str(ppo_run), "--episodes", "1", "--out", str(videos), "--quiet"]) == 0
    assert len(list(videos.glob("*.mp4"))) == 1
    assert main(["plot", str(ppo_run)]) == 0
    assert (ppo_run / "plots" / "steps.png").is_file()
    page = tmp_path / "replay.html"
    assert main(["replay", str(ppo_run), "--pick", "any", "--out", str(page), "--quiet"]) == 0
    replayed = read_replay(page)
    assert replayed["agents"][0]["values_label"] == "mean command"
    episode = replayed["episodes"][0]
    commands = np.asarray(episode["actions"]).reshape(episode["steps"], 2, 2)[:, 0]
    means = np.asarray(episode["values"]["0"]).reshape(episode["steps"], 2)
    assert episode["continuous"] and np.allclose(commands, means, atol=1e-4)  # greedy: the mean command
    # the run's evaders played random: the best response (a PPO evader) is compared with them
    exploit = ["exploit", str(ppo_run), "--against", "pursuer", "--steps", "1024", "--eval-episodes", "8"]
    assert main([*exploit, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "random (the run's)" in out and "best response" in out
    assert read_config(ppo_run / "exploit_pursuer")["config"].deep.steps == 1024
    assert main(["report", str(ppo_run), "--quiet"]) == 0
    assert (ppo_run / "report.html").stat().st_size > 10_000


@pytest.mark.slow
def test_train_through_the_cli_with_discrete_actions_then_eval(tmp_path, capsys):
    run = tmp_path / "run"
    flags = ["--map", "small", "--learner", "ppo", "--observation", "lidar", "--steps", "1024", "--envs", "4"]
    flags += ["--ppo-rollout", "512", "--ppo-epochs", "2", "--evader-policy", "flee"]
    assert main(["train", *flags, "--out", str(run), "--quiet"]) == 0
    assert "env-steps" in capsys.readouterr().out
    learners = run_learners(run, run_game(run, read_config(run)), read_config(run)["config"])
    assert not learners["pursuer_0"].continuous
    assert main(["eval", str(run), "--episodes", "8", "--envs", "4"]) == 0
    videos = tmp_path / "videos"
    assert main(["render", str(run), "--episodes", "1", "--evader", "random", "--out", str(videos), "--quiet"]) == 0
    assert len(list(videos.glob("*.mp4"))) == 1
    page = tmp_path / "replay.html"
    assert main(["replay", str(run), "--evader", "random", "--pick", "any", "--out", str(page), "--quiet"]) == 0
    episode = read_replay(page)["episodes"][0]
    probabilities = np.asarray(episode["values"]["0"]).reshape(episode["steps"], 6)
    actions = np.asarray(episode["actions"]).reshape(episode["steps"], 2)[:, 0]
    assert np.allclose(probabilities.sum(axis=1), 1.0, atol=1e-5)
    assert (probabilities.argmax(axis=1) == actions).all()  # greedy: the most likely action
    assert main(["train", "--resume", str(run), "--quiet"]) == 0  # complete: nothing to do
    assert "0 env-steps" in capsys.readouterr().out


@pytest.mark.slow
def test_both_sides_learn_in_alternating_phases(tmp_path, capsys):
    run = tmp_path / "both"
    config = TrainConfig.make(**QUICK, steps=2048, phases=4, ppo_epochs=1, continuous_actions=True)
    trainer = DeepTrainer(config)
    try:
        assert [(side.seat, end) for side, end in trainer.phases()] == [
            ("pursuer_0", 512),
            ("evader_0", 1024),
            ("pursuer_0", 1536),
            ("evader_0", 2048),
        ]
    finally:
        trainer.close()
    train(config, run, progress=False)
    loaded = load_qtables(run)
    assert sorted(loaded["kinds"]) == ["evader_0", "pursuer_0"]
    checkpoint = read_checkpoint(run, None, ["pursuer_0", "evader_0"], ["pursuers", "evaders"])
    each = [int(checkpoint.states[s]["num_timesteps"]) for s in ("pursuer_0", "evader_0")]
    assert each == [1024, 1024]  # two phases each of 512 env-steps
    assert main(["eval", str(run), "--episodes", "8", "--envs", "4"]) == 0
    assert "| learned | learned |" in capsys.readouterr().out
    assert main(["exploit", str(run), "--against", "evader", "--steps", "512", "--eval-episodes", "8", "--quiet"]) == 0


@pytest.mark.slow
def test_a_killed_ppo_run_resumes_from_its_last_checkpoint(tmp_path):
    run = tmp_path / "run"
    command = [sys.executable, "-m", "pursuit_physics.cli", "train", *quick_flags(30000, run)]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        import time

        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            ckpt = run / "checkpoint.npz"
            if ckpt.exists() and read_checkpoint(run, None, ["pursuer_0"], ["pursuers"]).steps_done >= 2048:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    saved = read_checkpoint(run, None, ["pursuer_0"], ["pursuers"])
    assert 2048 <= saved.steps_done < 30000
    assert len(read_metrics(run)["episode"]) >= saved.episodes_done  # rows past the checkpoint are cut on resume
    resumed = subprocess.run([sys.executable, "-m", "pursuit_physics.cli", "train", "--resume", str(run), "--quiet"],
                             capture_output=True, text=True, check=False)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    metrics = read_metrics(run)
    assert np.array_equal(metrics["episode"], np.arange(len(metrics["episode"])))
    assert read_checkpoint(run, None, ["pursuer_0"], ["pursuers"]).steps_done >= 30000
    assert json.loads((run / "training.json").read_text())["resumed"] is True


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"observation": "grid"}, "observation"),
        ({"pursuers": 2}, "pursuers"),
        ({"share_tables": True}, "share_tables"),
        ({"evader_policy": "learn", "steps": 4096, "phases": 10}, "phases"),
        ({"ppo_hidden": "64,x"}, "ppo_hidden"),
        ({"steps": 0}, "steps"),
    ],
)
def test_bad_deep_settings_are_one_line_config_errors(changes, field):
    with pytest.raises(ConfigError) as info:
        ppo_config(**changes).validate()
    assert info.value.field == field


def test_the_tabular_learners_still_refuse_lidar_on_their_own():
    with pytest.raises(ConfigError, match="deep learners"):
        TrainConfig.make(map="small", observation="lidar").validate()


def test_a_missing_stable_baselines3_names_the_extra(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(ConfigError, match=r"pursuit_physics\[deep\]"):
        require_deep()
    flags = ["--map", "small", "--learner", "ppo", "--observation", "lidar", "--quiet", "--out", str(tmp_path / "run")]
    assert main(["train", *flags]) == 2
    _one_line_error(capsys, "--learner", "pip install")


@pytest.mark.slow
def test_a_ppo_sweep_and_the_side_by_side_table(tmp_path, capsys):
    from pursuit_physics.analysis import deep_table

    out = tmp_path / "sweep"
    flags = ["--map", "small", "--learner", "ppo", "--observation", "lidar", "--continuous-actions", "true,false"]
    flags += ["--steps", "1024", "--ppo-rollout", "512", "--ppo-epochs", "1", "--envs", "4"]
    flags += ["--evader-policy", "random"]
    assert main(["sweep", "--out", str(out), *flags, "--seeds", "0-1", "--eval-episodes", "8", "--quiet"]) == 0
    capsys.readouterr()
    rows = deep_table.rows([out])
    assert [r["pursuer"] for r in rows] == [
        "PPO (lidar, continuous actions)",
        "PPO (lidar, discrete actions)",
        "chase (scripted)",
        "random",
    ]
    assert all(r["map"] == "small" and r["evader"] == "random" and r["seeds"] == 2 for r in rows)
    assert rows[-1]["ratio"] == "1.00" and rows[0]["steps"] == "1,024"
    assert deep_table.main([str(out)]) == 0
    assert "| small | random | PPO (lidar, continuous actions) | 2 | 1,024 |" in capsys.readouterr().out


@pytest.mark.slow
def test_a_tabular_learner_trains_against_a_frozen_ppo_side(ppo_run, tmp_path, capsys):
    run = tmp_path / "q"
    flags = ["--map", "small", "--pursuer-policy", f"learned:{ppo_run}", "--episodes", "20", "--envs", "4"]
    assert main(["train", *flags, "--out", str(run), "--quiet"]) == 2  # its pursuer plays commands
    _one_line_error(capsys, "continuous")
    flags += ["--observation", "lidar", "--continuous-actions"]
    assert main(["train", *flags, "--out", str(run), "--quiet"]) == 0
    assert load_qtables(run)["kinds"] == {"pursuer_0": "ppo", "evader_0": "q"}
    assert main(["eval", str(run), "--episodes", "8", "--envs", "4"]) == 0
    assert "| learned | learned |" in capsys.readouterr().out


@pytest.mark.slow
def test_the_stable_baselines3_example_trains_and_evaluates(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # its default logger's folder, else one in the temp dir
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "sb3_pursuer.py"
    spec = importlib.util.spec_from_file_location("sb3_pursuer", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = module.main(["--steps", "2048", "--eval-episodes", "60"])
    assert "after 2048 env-steps" in capsys.readouterr().out
    # the baseline: a random pursuer on the example's env, over as many episodes. 2,048 env-steps
    # teach PPO little (its policy starts near random), but its pursuer must not play much worse than
    # at random (standing still needs a median of about 400 steps, 2.5x), and the random one must
    # catch its evader (a median of 999 would say capture is broken, and hold any policy equal)
    import gymnasium as gym

    env = gym.make("pursuit_physics/Pursuer-v0", map="small", observation="lidar", continuous_actions=True)
    env.action_space.seed(0)
    lengths = []
    for episode in range(60):
        env.reset(seed=episode)
        steps, done = 0, False
        while not done:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            steps, done = steps + 1, terminated or truncated
        lengths.append(steps)
    random_median = float(np.median(lengths))
    assert random_median < 500
    assert np.isfinite(result["mean_return"]) and 1 <= result["median_steps"] <= 1.5 * random_median


def test_a_full_disk_mid_training_keeps_the_last_checkpoint(tmp_path, capsys, monkeypatch):
    run = tmp_path / "run"
    fill_disk_at_checkpoint(monkeypatch, 2)
    assert main(["train", *quick_flags(2048, run)]) == 1
    _one_line_error(capsys, "No space left on device", "--resume", str(run))
    assert read_checkpoint(run, None, ["pursuer_0"], ["pursuers"]).steps_done == 512
    assert not [p for p in run.iterdir() if p.name.endswith(".tmp")]
    monkeypatch.undo()
    assert main(["train", "--resume", str(run), "--quiet"]) == 0
    assert read_checkpoint(run, None, ["pursuer_0"], ["pursuers"]).steps_done == 2048


@pytest.mark.slow
def test_ctrl_c_stops_a_ppo_run_at_its_next_checkpoint(tmp_path):
    import time

    run = tmp_path / "run"
    command = [sys.executable, "-m", "pursuit_physics.cli", "train", *quick_flags(60000, run)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (run / "checkpoint.npz").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "stopping after this update" in err and "--resume" in err
    saved = read_checkpoint(run, None, ["pursuer_0"], ["pursuers"]).steps_done
    assert saved % 512 == 0 and 512 <= saved < 60000 and f"env-step {saved} is saved" in err


def test_the_side_by_side_table_clips_intervals_to_what_a_figure_can_be():
    from pursuit_physics.analysis.deep_table import _cell

    wide = {"mean": 670.7, "ci": [-742.0, 2083.4]}  # a t interval over three seeds, one of them 14 steps
    assert _cell(wide, clip=(0, 999)) == "670.7 (0.0-999.0)"
    assert _cell({"mean": 0.33, "ci": [-0.5, 1.2]}, percent=True, clip=(0, 1)) == "33% (0-100)"
