"""Evaluation that shows what was learned: exploitability, exploring evaluation, fixed opponents,
and renders that pick episodes worth watching."""

import json
import os

import numpy as np
import pytest

from pursuit_physics.cli import main
from pursuit_physics.learning import TrainConfig, load_qtables, train


@pytest.fixture(scope="module")
def barely_trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "barely"
    config = TrainConfig.make(map="small", episodes=60, envs=16, lr=0.1, max_steps=150, seed=3, checkpoint_every=60)
    train(config, run, progress=False)
    return run


@pytest.mark.slow
def test_a_best_response_against_a_barely_trained_side_gains(barely_trained, capsys):
    assert (
        main(
            ["exploit", str(barely_trained), "--against", "evader", "--episodes", "2000"]
            + ["--eval-episodes", "200", "--quiet"]
        )
        == 0
    )
    assert "gain of the best response" in capsys.readouterr().out
    result = json.loads((barely_trained / "exploit_evader.json").read_text())
    assert set(result) >= {"against", "epsilon", "episodes", "eval_episodes", "learned", "best_response", "gain"}
    assert result["against"] == "evader" and result["episodes"] == 2000 and result["epsilon"] == 0.0
    for row in (result["learned"], result["best_response"]):
        assert row["episodes"] == 200 and {"pursuer_return_mean", "evader_return_mean"} <= set(row)
    gain = result["gain"]
    assert gain["return_mean"] == pytest.approx(
        result["best_response"]["pursuer_return_mean"] - result["learned"]["pursuer_return_mean"]
    )
    assert gain["ci"][0] > 0, gain  # the best response beats the barely trained pursuer, surely
    # the best response is an ordinary run folder whose frozen evader kept the run's table
    frozen = load_qtables(barely_trained / "exploit_evader")["tables"]["evader_0"]
    assert np.array_equal(frozen, load_qtables(barely_trained)["tables"]["evader_0"])
    # the same command again reuses the finished best response
    before = (barely_trained / "exploit_evader" / "qtables.npz").read_bytes()
    assert (
        main(
            ["exploit", str(barely_trained), "--against", "evader", "--episodes", "2000"]
            + ["--eval-episodes", "200", "--quiet"]
        )
        == 0
    )
    assert (barely_trained / "exploit_evader" / "qtables.npz").read_bytes() == before
    assert json.loads((barely_trained / "exploit_evader.json").read_text()) == result


@pytest.mark.slow
def test_eval_epsilon_explores_and_is_recorded(barely_trained, capsys):
    assert main(["eval", str(barely_trained), "--episodes", "40", "--envs", "8"]) == 0
    greedy = json.loads((barely_trained / "evals" / "episodes-40_envs-8.json").read_text())
    assert main(["eval", str(barely_trained), "--episodes", "40", "--envs", "8", "--epsilon", "0.3"]) == 0
    exploring = json.loads((barely_trained / "evals" / "episodes-40_envs-8_epsilon-0.3.json").read_text())
    assert json.loads((barely_trained / "evals" / "episodes-40_envs-8.json").read_text()) == greedy  # kept
    assert greedy["epsilon"] == 0.0 and exploring["epsilon"] == 0.3
    learned = [r for r in exploring["results"] if "learned" in (r["pursuer"], r["evader"])]
    assert learned != [r for r in greedy["results"] if "learned" in (r["pursuer"], r["evader"])]
    baselines = [r for r in exploring["results"] if "learned" not in (r["pursuer"], r["evader"])]
    assert baselines == [r for r in greedy["results"] if "learned" not in (r["pursuer"], r["evader"])]
    capsys.readouterr()
    assert main(["eval", str(barely_trained), "--epsilon", "1.5"]) == 2
    assert "--epsilon: must be in [0, 1]" in capsys.readouterr().err


def test_a_frozen_side_does_not_learn_and_the_run_says_what_it_was(barely_trained, tmp_path, capsys):
    run = tmp_path / "against_frozen"
    flags = ["--map", "small", "--episodes", "40", "--envs", "8", "--max-steps", "100", "--quiet"]
    assert main(["train", *flags, "--pursuer-policy", f"learned:{barely_trained}", "--out", str(run)]) == 0
    config = json.loads((run / "config.json").read_text())["config"]
    assert config["pursuer_policy"] == f"learned:{barely_trained}" and config["evader_policy"] == "learn"
    tables = load_qtables(run)["tables"]
    assert np.array_equal(tables["pursuer_0"], load_qtables(barely_trained)["tables"]["pursuer_0"])
    assert not np.array_equal(tables["evader_0"], load_qtables(barely_trained)["tables"]["evader_0"])
    # a side frozen as a baseline has no table; eval leaves out the pairings it cannot play
    random_evader = tmp_path / "random_evader"
    assert main(["train", *flags, "--evader-policy", "random", "--out", str(random_evader)]) == 0
    assert sorted(load_qtables(random_evader)["tables"]) == ["pursuer_0"]
    assert main(["eval", str(random_evader), "--episodes", "8", "--envs", "8"]) == 0
    rows = json.loads((random_evader / "evals" / "episodes-8_envs-8.json").read_text())["results"]
    assert {r["evader"] for r in rows} == {"random", "flee"} and "learned" in {r["pursuer"] for r in rows}
    # render's default "learned" evader is what the run's evader played: random
    videos = tmp_path / "videos"
    args = ["render", str(random_evader), "--episodes", "1", "--format", "png", "--pick", "any", "--size", "96"]
    assert main([*args, "--out", str(videos), "--quiet"]) == 0
    assert len(list(videos.iterdir())) == 1
    capsys.readouterr()
    for bad, message in (
        (["--evader-policy", "chase"], "--evader-policy: must be learn, random, flee or learned:RUN"),
        (["--pursuer-policy", "random", "--evader-policy", "flee"], "one side must learn"),
        (["--pursuer-policy", f"learned:{tmp_path / 'nowhere'}"], "no such run folder"),
    ):
        assert main(["train", *flags, *bad, "--out", str(tmp_path / "bad")]) == 2
        assert message in capsys.readouterr().err
        assert not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_render_min_steps_and_typical_captures(tmp_path):
    run = tmp_path / "run"
    train(
        TrainConfig.make(map="small", evader_policy="random", episodes=1500, envs=32, lr=0.1, max_steps=300),
        run,
        progress=False,
    )
    out = tmp_path / "videos"
    flags = ["--evader", "random", "--format", "png", "--size", "96", "--quiet"]
    assert (
        main(
            [
                "render",
                str(run),
                "--episodes",
                "3",
                "--pick",
                "any",
                "--min-steps",
                "12",
                *flags,
                "--out",
                str(out / "long"),
            ]
        )
        == 0
    )
    written = sorted((out / "long").iterdir())
    assert len(written) == 3
    for folder in written:  # frame 0 is the start: an episode of n steps has n + 1 frames
        assert len(list(folder.glob("frame_*.png"))) >= 13
        assert int(folder.name.rsplit("_", 1)[1]) >= 12
    # the default picks captures of typical length: never a 2-step capture, never an escape
    assert main(["render", str(run), "--episodes", "3", *flags, "--out", str(out / "typical")]) == 0
    names = [p.name for p in (out / "typical").iterdir()]
    assert len(names) == 3 and all("_captured_" in n for n in names)
    steps = [int(n.rsplit("_", 1)[1]) for n in names]
    assert max(steps) <= 4 * min(steps)


@pytest.mark.slow  # a default evaluation: 200 episodes a pairing
def test_a_default_evaluation_keeps_an_older_eval_json_made_with_other_settings(tmp_path):
    """Before evaluations were kept apart, eval.json held the latest one, whatever its settings;
    the next default evaluation moves that one to its own place instead of replacing it."""
    from pursuit_physics.learning import EvalConfig, TrainConfig, evaluate_run, train
    from pursuit_physics.learning.evaluate import evaluation_path, find_evaluation

    run = tmp_path / "run"
    train(TrainConfig.make(map="small", episodes=8, envs=4, max_steps=30), run, progress=False)
    other = EvalConfig(episodes=4, epsilon=0.5, envs=4)
    evaluate_run(run, other)
    kept = evaluation_path(run, other)
    assert kept == run / "evals" / "episodes-4_envs-4_epsilon-0.5.json"
    os.replace(kept, run / "eval.json")  # where the earlier code wrote it
    os.replace(kept.with_suffix(".csv"), run / "eval.csv")
    old = (run / "eval.json").read_bytes()
    assert find_evaluation(run, other) == run / "eval.json"  # a sweep still finds it there
    evaluate_run(run, EvalConfig(episodes=4, envs=32))  # not the default either: its own file
    assert (run / "eval.json").read_bytes() == old
    evaluate_run(run, EvalConfig())
    assert kept.read_bytes() == old and kept.with_suffix(".csv").is_file()
    assert json.loads((run / "eval.json").read_text())["settings"]["episodes"] == 200
    assert find_evaluation(run, other) == kept


def test_a_run_can_start_from_another_runs_learners(barely_trained, tmp_path, capsys):
    from pursuit_physics.learning.trainer import Trainer

    config = TrainConfig.make(map="small", episodes=20, envs=4, max_steps=60, init_from=str(barely_trained))
    trainer = Trainer(config)
    source = load_qtables(barely_trained)["tables"]
    for name, table in source.items():
        assert np.array_equal(trainer.learners[name].table, table)
    # a warm start the source cannot give: one line naming the setting and the run folder
    for bad, says in (
        (tmp_path / "nowhere", "nowhere"),
        (barely_trained, "expected floats of shape (20, 20"),
    ):
        args = ["train", "--map", "small" if bad != barely_trained else "paper", "--episodes", "4"]
        assert main([*args, "--init-from", str(bad), "--out", str(tmp_path / "out")]) != 0
        err = capsys.readouterr().err
        assert "--init-from" in err and says in err and "Traceback" not in err, err
        assert not (tmp_path / "out").exists()


def test_a_warm_best_response_starts_from_the_runs_own_side(barely_trained, capsys):
    args = ["exploit", str(barely_trained), "--against", "evader", "--episodes", "40", "--eval-episodes", "20"]
    assert main([*args, "--warm", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "best response (warm start)" in out and "exploit_evader_warm.json" in out
    result = json.loads((barely_trained / "exploit_evader_warm.json").read_text())
    assert result["warm"] is True and result["episodes"] == 40
    saved = json.loads((barely_trained / "exploit_evader_warm" / "config.json").read_text())["config"]
    run = json.loads((barely_trained / "config.json").read_text())["config"]
    assert saved["init_from"] == str(barely_trained.resolve())
    assert saved["epsilon_start"] == saved["epsilon_end"] == run["epsilon_end"]
    assert saved["evader_policy"] == f"learned:{barely_trained.resolve()}"
