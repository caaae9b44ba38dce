"""Training, run folders, resume after SIGKILL, evaluation and the learning CLI."""

import json
import os
import random
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest

from pursuit_physics.cli import main
from pursuit_physics.learning import EvalConfig, RunError, TrainConfig, load_qtables, train
from pursuit_physics.learning.evaluate import evaluate, evaluate_run
from pursuit_physics.learning.lifecycle import config_hash
from pursuit_physics.learning.runs import read_checkpoint, read_metrics
from pursuit_physics.maps import load_map

SMALL_MAPS = {
    "blocks.txt": "..........\n..........\n..........\n...##.....\n...##.....\n"
    ".......#..\n.......#..\n..........\n..........\n..........\n",
    "open8.yaml": "size: [8, 8]\n",
}


def quick(map_name, **kw):
    settings = dict(map=str(map_name), episodes=5000, envs=32, lr=0.1, max_steps=300, checkpoint_every=5000, seed=1)
    settings.update(kw)
    return TrainConfig.make(**settings)


@pytest.mark.slow
@pytest.mark.parametrize("map_name", ["small", *SMALL_MAPS])
def test_small_budget_really_learns(map_name, tmp_path):
    if map_name in SMALL_MAPS:
        (tmp_path / map_name).write_text(SMALL_MAPS[map_name])
        map_name = tmp_path / map_name
    run = tmp_path / "run"
    # the bundled 10 x 10 map has two spawn cells per side: at 5,000 episodes the co-learning evader
    # still wins some seeds (measured at 5 solver iterations: 1 seed of 3 passes; at 8,000 all 3)
    config = quick(map_name, episodes=8000 if map_name == "small" else 5000)
    train(config, run, progress=False)
    game = config.game_config(load_map(map_name))
    tables = load_qtables(run)["tables"]
    results = evaluate(
        game,
        tables,
        EvalConfig(episodes=200, seed=3),
        pairings=[("learned", "random"), ("random", "random")],
    )
    learned, baseline = (r["median_steps"] for r in results)
    assert learned <= baseline / 2, results


@pytest.mark.slow
def test_same_seed_same_run_and_different_seed_differs(tmp_path):
    a = train(quick("small", episodes=120, checkpoint_every=50, envs=4), tmp_path / "a", progress=False)
    b = train(quick("small", episodes=120, checkpoint_every=50, envs=4), tmp_path / "b", progress=False)
    c = train(quick("small", episodes=120, checkpoint_every=50, envs=4, seed=2), tmp_path / "c", progress=False)
    read = lambda r: (r.run_dir / "metrics.csv").read_bytes()  # noqa: E731
    assert read(a) == read(b) and read(a) != read(c)
    assert np.array_equal(
        load_qtables(a.run_dir)["tables"]["pursuer_0"], load_qtables(b.run_dir)["tables"]["pursuer_0"]
    )


def test_a_batched_run_lists_its_episodes_in_the_order_they_began(tmp_path):
    """With K games at once, episodes end out of order, and those still running when the rest of a
    round is done are its longest: listed as they end, every round would close with a false rise."""
    from pursuit_physics.learning.trainer import Trainer

    config = quick("small", episodes=200, envs=16, checkpoint_every=100, max_steps=120, epsilon_decay=1.0)
    with Trainer(config) as trainer:
        rounds = [trainer.run_round(100) for _ in range(2)]
    rows = np.concatenate(rounds)
    assert np.array_equal(rows[:, 0], np.arange(200))
    # epsilon falls with the episode's number, and each row holds its own episode's: it never rises
    epsilon = rows[:, -1]
    assert np.all(np.diff(epsilon) < 0)
    assert np.allclose(epsilon, config.epsilon_schedule()(np.arange(200)))


def test_run_folder_contents(tmp_path):
    run = tmp_path / "run"
    train(quick("small", episodes=30, checkpoint_every=10, envs=2, sensor="range"), run, progress=False)
    config = json.loads((run / "config.json").read_text())
    assert config["config"]["episodes"] == 30 and config["seed"] == 1
    assert len(config["map"]["sha256"]) == 64 and "pymunk" in config["versions"]
    metrics = read_metrics(run)
    assert metrics["episode"].tolist() == list(range(30))
    assert set(np.unique(metrics["captured"])) <= {0.0, 1.0}
    assert (metrics["steps"] >= 1).all() and (metrics["steps"] <= 300).all()
    with np.load(run / "qtables.npz", allow_pickle=False) as data:
        assert data["pursuer_0"].shape == data["evader_0"].shape == (10, 10, 4, 6, 6)
        assert list(data["learners"]) == ["pursuer_0", "evader_0"]
        assert str(data["sensor"]) == "range"
        assert list(data["actions"])[:2] == ["stop", "forward"]


def _train_cmd(out, *extra, episodes=240):
    return [
        sys.executable,
        "-m",
        "pursuit_physics.cli",
        "train",
        "--map",
        "small",
        "--episodes",
        str(episodes),
        "--envs",
        "4",
        "--checkpoint-every",
        "30",
        "--max-steps",
        "200",
        "--lr",
        "0.1",
        "--seed",
        "5",
        *extra,
        "--quiet",
        "--out",
        str(out),
    ]


def _rows(run) -> int:
    """Episodes in a run's metrics file (its rows after the header)."""
    try:
        return max(0, len((run / "metrics.csv").read_bytes().splitlines()) - 1)
    except FileNotFoundError:
        return 0


def _wait_for(condition, proc, timeout=120.0) -> None:
    """Poll until ``condition()`` holds; fail the test if ``proc`` exits first or ``timeout`` passes
    (a test that went on would check a state it never reached)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"the process exited (status {proc.returncode}) before the awaited state")
        if time.monotonic() > deadline:
            pytest.fail(f"the awaited state did not come within {timeout:g} s")
        time.sleep(0.005)


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume_is_identical(tmp_path):
    # Killed at random points of its progress (each after a random number of finished episodes, a
    # round's checkpoint just written or being written), then resumed; at least 6 rounds always remain.
    episodes = 480
    reference = tmp_path / "reference"
    assert subprocess.run(_train_cmd(reference, episodes=episodes), capture_output=True, check=False).returncode == 0
    run = tmp_path / "killed"
    rng = random.Random(11)
    targets = sorted(rng.sample(range(1, episodes - 180), 4))
    proc = subprocess.Popen(_train_cmd(run, episodes=episodes), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for target in targets:
        _wait_for(lambda target=target: _rows(run) >= target, proc)  # fails if the run finished first
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        if (run / "checkpoint.npz").exists():  # never half-written: it always loads
            read_checkpoint(run)
        proc = subprocess.Popen(
            [sys.executable, "-m", "pursuit_physics.cli", "train", "--resume", str(run), "--quiet"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    assert proc.wait() == 0
    assert (run / "metrics.csv").read_bytes() == (reference / "metrics.csv").read_bytes()
    a, b = load_qtables(run)["tables"], load_qtables(reference)["tables"]
    assert np.array_equal(a["pursuer_0"], b["pursuer_0"]) and np.array_equal(a["evader_0"], b["evader_0"])


INTERRUPTED_EPISODES = 960
"""A run interrupted at its first checkpoint has 31 rounds left: the signal always lands mid-run."""


@pytest.mark.slow
def test_ctrl_c_exits_cleanly_and_resumes_identically(tmp_path):
    reference = tmp_path / "reference"
    command = _train_cmd(reference, episodes=INTERRUPTED_EPISODES)
    assert subprocess.run(command, capture_output=True, check=False).returncode == 0
    run = tmp_path / "interrupted"
    proc = subprocess.Popen(
        _train_cmd(run, episodes=INTERRUPTED_EPISODES), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    _wait_for(lambda: (run / "checkpoint.npz").exists(), proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err and "stopping after this round" in err
    saved = read_checkpoint(run)
    assert saved.episodes_done % 30 == 0 and saved.episodes_done >= 30  # a round boundary, saved on the way out
    assert main(["train", "--resume", str(run), "--quiet"]) == 0
    assert (run / "metrics.csv").read_bytes() == (reference / "metrics.csv").read_bytes()


def test_corrupt_truncated_and_foreign_files(tmp_path, capsys):
    run = tmp_path / "run"
    train(quick("small", episodes=20, checkpoint_every=10, envs=2), run, progress=False)
    good = (run / "qtables.npz").read_bytes()
    (run / "qtables.npz").write_bytes(good[: len(good) // 2])
    with pytest.raises(RunError, match="qtables.npz: corrupt"):
        load_qtables(run)
    np.savez(run / "qtables.npz", weights=np.zeros(3))
    with pytest.raises(RunError, match="not a pursuit_physics Q-table file"):
        load_qtables(run)
    (run / "qtables.npz").write_bytes(b"hello")
    assert main(["eval", str(run), "--episodes", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "qtables.npz" in err[0]
    ckpt = (run / "checkpoint.npz").read_bytes()
    (run / "checkpoint.npz").write_bytes(ckpt[:100])
    assert main(["train", "--resume", str(run), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "checkpoint.npz" in err[0]
    with zipfile.ZipFile(run / "checkpoint.npz", "w") as z:
        z.writestr("other.npy", b"not numpy")
    assert main(["train", "--resume", str(run), "--quiet"]) == 2


def test_cli_train_eval_plot(tmp_path, capsys):
    run = tmp_path / "run"
    args = [
        "train",
        "--map",
        "small",
        "--episodes",
        "40",
        "--envs",
        "8",
        "--max-steps",
        "100",
        "--quiet",
        "--out",
        str(run),
    ]
    assert main(args) == 0
    assert main(args) == 2  # refuses an existing run folder
    assert "--resume" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0
    assert main(["eval", str(run), "--episodes", "10", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "| learned | random |" in out and "| chase | flee |" in out
    data = json.loads((run / "evals" / "episodes-10_seed-2.json").read_text())
    assert len(data["results"]) == 9
    first = data["results"][0]
    assert set(first) == {
        "pursuer",
        "evader",
        "episodes",
        "capture_rate",
        "median_steps",
        "median_steps_ci",
        "pursuer_return_mean",
        "evader_return_mean",
        "pursuers",
        "evaders",
        "evaders_captured_mean",
    }
    assert first["median_steps_ci"][0] <= first["median_steps"] <= first["median_steps_ci"][1]
    assert (run / "evals" / "episodes-10_seed-2.csv").read_text().count("\n") == 10
    assert not (run / "eval.json").exists()  # the default evaluation's place, not made
    assert main(["plot", str(run)]) == 0
    for name in ("returns.png", "steps.png", "capture_rate.png"):
        assert (run / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["train", "--episodes", "-5"], "--episodes"),
        (["train", "--lr", "0"], "--lr"),
        (["train", "--lr", "1.5"], "--lr"),
        (["train", "--map", "nowhere"], "--map"),
        (["train", "--sensor", "sonar"], "--sensor"),
        (["train", "--envs", "0"], "--envs"),
        (["train", "--workers", "0"], "--workers"),
        (["train", "--resume", "/nonexistent/run"], "no such run folder"),
        (["eval", "/"], "not a run folder"),
        (["plot", "/"], "metrics"),
    ],
)
def test_bad_flags_exit_2_with_one_line(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_resume_rejects_new_settings(tmp_path, capsys):
    assert main(["train", "--resume", str(tmp_path), "--lr", "0.5"]) == 2
    assert "--resume takes every setting" in capsys.readouterr().err


def test_eval_is_reproducible(tmp_path):
    run = tmp_path / "run"
    train(quick("small", episodes=20, checkpoint_every=20, envs=4), run, progress=False)
    a = evaluate_run(run, EvalConfig(episodes=12, seed=4))
    b = evaluate_run(run, EvalConfig(episodes=12, seed=4))
    assert a == b


def test_run_with_relative_map_path_works_from_elsewhere(tmp_path, monkeypatch):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "tiny.yaml").write_text("size: [8, 6]\n")
    monkeypatch.chdir(tmp_path)
    assert (
        main(
            [
                "train",
                "--map",
                "maps/tiny.yaml",
                "--episodes",
                "20",
                "--envs",
                "4",
                "--max-steps",
                "50",
                "--checkpoint-every",
                "10",
                "--quiet",
                "--out",
                "run",
            ]
        )
        == 0
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["eval", "../run", "--episodes", "4"]) == 0
    (tmp_path / "maps" / "tiny.yaml").write_text("size: [8, 7]\n")  # the map changed: refuse, do not mix
    assert main(["eval", "../run", "--episodes", "4"]) == 2


def test_physics_threads_change_speed_not_results(tmp_path):
    # 40 games are two spaces (32 + 8), one per thread: the run is byte for byte the one-thread one
    reference = train(quick("small", episodes=120, envs=40, checkpoint_every=60), tmp_path / "ref", progress=False)
    split = tmp_path / "split"
    flags = ["--map", "small", "--episodes", "120", "--envs", "40", "--lr", "0.1", "--max-steps", "300"]
    flags += ["--checkpoint-every", "60", "--seed", "1", "--quiet"]
    assert main(["train", *flags, "--workers", "2", "--out", str(split)]) == 0
    assert json.loads((split / "config.json").read_text())["config"]["workers"] == 2
    assert (split / "metrics.csv").read_bytes() == (reference.run_dir / "metrics.csv").read_bytes()
    a, b = load_qtables(split)["tables"], load_qtables(reference.run_dir)["tables"]
    assert np.array_equal(a["pursuer_0"], b["pursuer_0"]) and np.array_equal(a["evader_0"], b["evader_0"])
    # the worker count is not a result-shaping setting: a run resumes with another one
    (split / "qtables.npz").unlink()
    assert main(["train", "--resume", str(split), "--workers", "1", "--quiet"]) == 0
    assert np.array_equal(load_qtables(split)["tables"]["pursuer_0"], b["pursuer_0"])
    assert config_hash(quick("small", workers=3)) == config_hash(quick("small"))
    assert config_hash(quick("small", envs=3)) != config_hash(quick("small"))


def test_idle_spaces_are_skipped_without_changing_results(monkeypatch):
    from pursuit_physics.learning import Trainer
    from pursuit_physics.world import World

    config = quick("small", episodes=10**6, envs=40)  # spaces of 32 and 8 games; the tail idles the small one
    skipping = Trainer(config)
    rows = skipping.run_round(100)
    step = World.step
    monkeypatch.setattr(World, "step", lambda self, actions, active=None: step(self, actions))
    stepping_all = Trainer(config)
    assert np.array_equal(stepping_all.run_round(100), rows)
    for agent in ("pursuer_0", "evader_0"):
        assert np.array_equal(stepping_all.learners[agent].table, skipping.learners[agent].table)


WORKER_FLAGS = ("--envs", "40", "--checkpoint-every", "60")  # two spaces: with --workers 2, one per thread


@pytest.mark.slow
def test_ctrl_c_with_physics_threads_exits_cleanly_and_resumes_identically(tmp_path):
    reference = tmp_path / "reference"
    command = _train_cmd(reference, *WORKER_FLAGS, episodes=INTERRUPTED_EPISODES)
    assert subprocess.run(command, capture_output=True, check=False).returncode == 0
    run = tmp_path / "interrupted"
    proc = subprocess.Popen(
        _train_cmd(run, *WORKER_FLAGS, "--workers", "2", episodes=INTERRUPTED_EPISODES),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    _wait_for(lambda: (run / "checkpoint.npz").exists(), proc)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C does: the whole process group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err
    assert main(["train", "--resume", str(run), "--quiet"]) == 0  # with the run's 2 threads
    assert (run / "metrics.csv").read_bytes() == (reference / "metrics.csv").read_bytes()


@pytest.mark.slow
def test_metrics_are_byte_identical_with_workers_1_2_and_auto(tmp_path):
    # 128 games are four spaces: auto picks a thread per idle core; whatever it picks, nothing changes
    flags = ["--map", "small", "--episodes", "256", "--envs", "128", "--lr", "0.1", "--max-steps", "100"]
    flags += ["--checkpoint-every", "128", "--seed", "3", "--quiet"]
    files = {}
    for workers in ("1", "2", "auto"):
        out = tmp_path / f"workers-{workers}"
        assert main(["train", *flags, "--workers", workers, "--out", str(out)]) == 0
        files[workers] = ((out / "metrics.csv").read_bytes(), (out / "qtables.npz").read_bytes())
    assert files["1"] == files["2"] == files["auto"]
    assert len(files["1"][0].splitlines()) == 257  # the header and every episode


def test_a_long_run_of_one_game_at_a_time_says_how_to_go_faster(tmp_path, monkeypatch, caplog):
    from pursuit_physics.learning import trainer as trainer_module

    monkeypatch.setattr(trainer_module, "_SLOW_ALONE", 4)
    caplog.set_level("INFO", logger="pursuit_physics")
    for envs, out in ((1, "alone"), (2, "batched")):
        config = TrainConfig.make(map="small", episodes=4, envs=envs, max_steps=20)
        trainer_module.train_tabular(config, tmp_path / out, progress=False)
    hints = [r for r in caplog.records if "--envs 64 plays about ten times" in r.getMessage()]
    assert len(hints) == 1  # the run of one game at a time only


@pytest.mark.slow
def test_a_run_another_process_is_training_is_refused_until_it_ends(tmp_path):
    """A second `train --resume` (or `--force`) of a run still being trained would append the same
    episodes again and race for its checkpoint: refused while the first holds the run's lock, which
    the kernel releases however the first ends (a SIGKILL here), so the run then resumes."""
    run = tmp_path / "run"
    proc = subprocess.Popen(_train_cmd(run, episodes=100_000), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for(lambda: _rows(run) > 0, proc)  # under way: its first checkpoint is written
        assert proc.poll() is None
        for flags in (["--resume", str(run)], ["--map", "small", "--episodes", "4", "--out", str(run), "--force"]):
            second = subprocess.run(
                [sys.executable, "-m", "pursuit_physics.cli", "train", *flags, "--quiet"],
                capture_output=True, text=True, timeout=60, check=False,
            )  # fmt: skip
            assert second.returncode == 2
            assert second.stderr.strip().splitlines() == [
                f"pursuit-physics: error: {run}: another process is training this run; "
                "let it finish (or stop it, then --resume)"
            ]
        assert json.loads((run / "config.json").read_text())["config"]["episodes"] == 100_000  # not replaced
    finally:
        proc.kill()
        proc.wait()
    resumed = subprocess.Popen(
        [sys.executable, "-m", "pursuit_physics.cli", "train", "--resume", str(run), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = resumed.stderr.readline()  # its first log line: resuming, or the refusal
    finally:
        resumed.kill()
        resumed.wait()
    assert f"resuming {run} at episode" in line, line


def test_snapshots_are_run_folders_of_the_tables_at_their_episode(tmp_path):
    # a constant epsilon: the tables after 40 of 80 episodes are those of a 40-episode run
    flat = dict(episodes=80, checkpoint_every=20, envs=4, max_steps=60, epsilon_start=0.3, epsilon_end=0.3)
    run = tmp_path / "run"
    train(quick("small", snapshot_every=40, **flat), run, progress=False)
    snapshots = sorted(p.name for p in (run / "snapshots").iterdir())
    assert snapshots == ["episode_000040", "episode_000080"]
    short = tmp_path / "short"
    train(quick("small", **{**flat, "episodes": 40}), short, progress=False)
    kept = load_qtables(run / "snapshots" / "episode_000040")["tables"]
    assert kept.keys() == {"pursuer_0", "evader_0"}
    for name, table in load_qtables(short)["tables"].items():
        np.testing.assert_array_equal(kept[name], table)
    final = load_qtables(run)["tables"]
    assert not np.array_equal(final["pursuer_0"], kept["pursuer_0"])  # the run learned on after episode 40
    for name, table in load_qtables(run / "snapshots" / "episode_000080")["tables"].items():
        np.testing.assert_array_equal(final[name], table)
    # a snapshot is read as a finished run is
    assert main(["eval", str(run / "snapshots" / "episode_000040"), "--episodes", "4"]) == 0


def test_a_resumed_run_writes_the_snapshot_it_was_stopped_before(tmp_path, monkeypatch):
    from pursuit_physics.learning.trainer import Trainer

    flat = dict(episodes=40, checkpoint_every=20, envs=4, max_steps=60, snapshot_every=20)
    whole = tmp_path / "whole"
    train(quick("small", **flat), whole, progress=False)
    stopped = tmp_path / "stopped"
    keep = Trainer.write_snapshot

    def killed(self, run_dir):  # as if killed between the checkpoint at episode 20 and its snapshot
        raise KeyboardInterrupt

    monkeypatch.setattr(Trainer, "write_snapshot", killed)
    with pytest.raises(KeyboardInterrupt):
        train(quick("small", **flat), stopped, progress=False)
    assert read_checkpoint(stopped, quick("small", **flat)).episodes_done == 20
    assert not (stopped / "snapshots").exists()
    monkeypatch.setattr(Trainer, "write_snapshot", keep)
    train(quick("small", **flat), stopped, resume=True, progress=False)
    for episodes in ("000020", "000040"):
        kept = load_qtables(stopped / "snapshots" / f"episode_{episodes}")["tables"]
        for name, table in load_qtables(whole / "snapshots" / f"episode_{episodes}")["tables"].items():
            np.testing.assert_array_equal(kept[name], table)


def test_snapshots_between_rounds_only(capsys):
    with pytest.raises(Exception, match="snapshot_every"):
        quick("small", checkpoint_every=30, snapshot_every=40).validate()
    assert (
        main(["train", "--map", "small", "--episodes", "10", "--checkpoint-every", "4", "--snapshot-every", "6"]) != 0
    )
    assert "--snapshot-every: snapshots are taken between rounds" in capsys.readouterr().err
