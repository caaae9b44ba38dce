"""The learner seam: the registry, run folders that keep any learner's whole state, and the example."""

import copy
import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pursuit_physics as pp
from pursuit_physics.cli import main
from pursuit_physics.config import ConfigError
from pursuit_physics.learning import QLearner, TrainConfig, Trainer, load_qtables, train
from pursuit_physics.learning.evaluate import run_learners
from pursuit_physics.learning.registry import make_learner
from pursuit_physics.learning.runs import read_checkpoint, read_config, run_game, write_checkpoint
from pursuit_physics.plugins import PluginError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "custom_learner.py"


class TwoTables(QLearner):
    """A Q-learner that also keeps a visit count: a state of two arrays, one of them integers."""

    def __init__(self, state_shape, n_actions=6, lr=0.01, gamma=0.9, rng=None):
        super().__init__(state_shape, lr=lr, gamma=gamma, rng=rng, n_actions=n_actions)
        self.visits = np.zeros(self.table.shape, dtype=np.int64)

    def update(self, obs, actions, rewards, next_obs, terminal, next_actions=None):
        super().update(obs, actions, rewards, next_obs, terminal)
        np.add.at(self.visits.reshape(-1), self.state_index(obs) * self.n_actions + actions, 1)

    def state(self):
        return {"table": self.table, "visits": self.visits}

    def load_state(self, state):
        super().load_state({"table": state["table"]})
        self.visits[...] = state["visits"]


def test_a_registered_learner_trains_and_its_whole_state_comes_back(tmp_path):
    pp.register_learner("two_tables_test", TwoTables, replace=True)
    run = tmp_path / "run"
    config = TrainConfig.make(map="small", learner="two_tables_test", episodes=40, envs=8, max_steps=80, lr=0.1)
    train(config, run, progress=False)
    loaded = load_qtables(run)
    assert loaded["kinds"] == {"pursuer_0": "two_tables_test", "evader_0": "two_tables_test"}
    visits = loaded["states"]["pursuer_0"]["visits"]
    assert visits.dtype == np.int64 and visits.sum() > 0
    with np.load(run / "qtables.npz", allow_pickle=False) as data:
        assert {"pursuer_0", "pursuer_0.visits", "evader_0", "evader_0.visits"} <= set(data.files)
    saved = read_config(run)
    learners = run_learners(run, run_game(run, saved), saved["config"])
    assert isinstance(learners["pursuer_0"], TwoTables)
    assert np.array_equal(learners["pursuer_0"].visits, visits)
    # a checkpoint keeps both arrays too: a restored trainer holds them bit for bit
    with Trainer(config) as trainer:
        trainer.run_round(16)
        write_checkpoint(tmp_path, trainer.checkpoint())
        expected = trainer.learners["evader_0"].visits.copy()
    with Trainer(config) as restored:
        restored.restore(read_checkpoint(tmp_path, None, list(restored.learners), list(restored.generators)))
        assert np.array_equal(restored.learners["evader_0"].visits, expected) and expected.sum() > 0


def test_learner_names_are_checked_and_broken_learners_named():
    with pytest.raises(ConfigError, match="did you mean 'sarsa'"):
        TrainConfig.make(map="small", learner="sarsaa").validate()
    with pytest.raises(ValueError, match="registered already"):
        pp.register_learner("q", TwoTables)
    pp.register_learner("no_methods_test", lambda *a, **k: object(), replace=True)
    with pytest.raises(PluginError, match="learner 'no_methods_test': the factory returned object, with no act"):
        pp.learning.Trainer(TrainConfig.make(map="small", learner="no_methods_test", episodes=4))

    class BadState(QLearner):
        def state(self):
            return {"table": self.table.tolist()}

    pp.register_learner("bad_state_test", BadState, replace=True)
    trainer = pp.learning.Trainer(TrainConfig.make(map="small", learner="bad_state_test", episodes=4))
    with pytest.raises(PluginError, match=r"learner 'bad_state_test': state\(\)\['table'\] is list"):
        trainer.checkpoint()


class _Broken(QLearner):
    """A plugin's learner with one bug, chosen by ``mode``."""

    mode = ""

    def act(self, obs, epsilon):
        actions = super().act(obs, epsilon)
        if self.mode == "column":
            return actions[:, None]
        if self.mode == "range":
            return actions + 6
        if self.mode == "float":
            return actions + 0.5
        if self.mode == "list":
            return actions.tolist()
        if self.mode == "act raises":
            raise KeyError("no such row")
        return actions

    def update(self, *args, **kwargs):
        if self.mode == "update raises":
            raise ZeroDivisionError("lr")
        super().update(*args, **kwargs)


@pytest.mark.parametrize(
    ("mode", "message"),
    [
        ("column", r"act returned int64 array of shape \(4, 1\), expected integer actions of shape \(4,\)"),
        ("range", r"act returned actions in \[\d, \d+\], outside \[0, 5\]"),
        ("float", r"act returned float64 array of shape \(4,\), expected integer actions of shape \(4,\)"),
        ("list", r"act returned list, expected integer actions of shape \(4,\)"),
        ("act raises", r"act raised KeyError: 'no such row' \(.*test_learners.py:\d+\)"),
        ("update raises", r"update raised ZeroDivisionError: lr \(.*test_learners.py:\d+\)"),
    ],
)
def test_a_learner_that_breaks_the_protocol_or_raises_is_a_one_line_plugin_error(mode, message):
    broken = type("Broken", (_Broken,), {"mode": mode})
    pp.register_learner("broken_test", broken, replace=True)
    with Trainer(TrainConfig.make(map="small", learner="broken_test", episodes=8, envs=4, max_steps=20)) as trainer:
        with pytest.raises(PluginError, match="^learner 'broken_test': " + message + "$") as info:
            trainer.run_round(8)
    assert "\n" not in str(info.value)


@pytest.mark.slow
def test_a_plugin_error_starts_its_own_line_below_the_progress_bar(tmp_path):
    """The bar is on screen when the learner breaks; the error line must not join the bar's line."""
    plugin = ROOT / "tests" / "data" / "broken_learner_plugin.py"
    args = ["--plugin", str(plugin), "train", "--map", "small", "--learner", "broken_learner_test"]
    args += ["--episodes", "30", "--out", str(tmp_path / "run")]
    proc = subprocess.run([sys.executable, "-m", "pursuit_physics.cli", *args], capture_output=True, text=True)
    assert proc.returncode == 1
    assert "train:" in proc.stderr  # the bar was drawn
    lines = proc.stderr.split("\n")  # a bar redraws with carriage returns: only a newline starts a line
    errors = [line for line in lines if "error:" in line]
    assert len(errors) == 1 and errors[0].startswith("pursuit-physics: error: learner 'broken_learner_test': act")


def test_a_checked_plugin_learner_trains_as_the_learner_itself():
    """The checks read a plugin learner's actions, never change them: the same tables."""
    pp.register_learner("plain_test", type("Plain", (_Broken,), {}), replace=True)
    tables = []
    for learner in ("q", "plain_test"):
        with Trainer(TrainConfig.make(map="small", learner=learner, episodes=40, envs=4, max_steps=40)) as trainer:
            trainer.run_round(40)
            tables.append({k: v.copy() for k, v in trainer.learners["pursuer_0"].state().items()})
            assert (type(trainer.learners["pursuer_0"]).__name__ == "_CheckedLearner") == (learner != "q")
    assert tables[0].keys() == tables[1].keys() and all(np.array_equal(tables[0][k], tables[1][k]) for k in tables[0])
    # a copy or a pickle of a checked learner is a checked copy of the learner
    pp.register_learner("copied_test", _Broken, replace=True)
    learner = make_learner("copied_test", (10, 10, 4, 2), 6, 0.1, 0.9, np.random.default_rng(0))
    learner.table[0, 0, 0, 0, 1] = 3.0
    learner.lr = 0.5  # written through to the learner itself
    assert learner._learner.lr == 0.5 and "lr" not in vars(learner)
    for copied in (copy.deepcopy(learner), pickle.loads(pickle.dumps(learner))):
        assert type(copied).__name__ == "_CheckedLearner" and isinstance(copied, _Broken)
        assert copied.table[0, 0, 0, 0, 1] == 3.0 and copied.table is not learner.table


def test_a_state_its_learner_refuses_is_a_one_line_error_naming_the_file(tmp_path, capsys):
    run = tmp_path / "run"
    train(TrainConfig.make(map="small", episodes=8, envs=4, max_steps=40), run, progress=False)
    with np.load(run / "qtables.npz", allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["evader_0"] = arrays["evader_0"][..., :5]
    np.savez(run / "qtables.npz", **arrays)
    assert main(["eval", str(run), "--episodes", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "qtables.npz: evader_0: expected floats of shape (10, 10, 4, 2, 6)" in err[0]


def _entries(path):
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _cli(*args, cwd=ROOT):
    env = {**os.environ, "PURSUIT_PHYSICS_PLUGINS": str(EXAMPLE)}
    return subprocess.run(
        [sys.executable, "-m", "pursuit_physics.cli", *args], capture_output=True, text=True, env=env, cwd=cwd
    )


@pytest.mark.slow
def test_a_plugin_learner_through_train_eval_render_exploit_and_sweep(tmp_path):
    run = tmp_path / "run"
    tiny = ["--map", "small", "--max-steps", "60", "--envs", "8", "--lr", "0.1"]
    done = _cli("train", *tiny, "--learner", "double_q", "--episodes", "60", "--out", str(run), "--quiet")
    assert done.returncode == 0, done.stderr
    assert _cli("eval", str(run), "--episodes", "8").returncode == 0
    videos = tmp_path / "videos"
    rendered = _cli("render", str(run), "--episodes", "1", "--pick", "any", "--out", str(videos), "--quiet")
    assert rendered.returncode == 0, rendered.stderr
    exploited = _cli("exploit", str(run), "--against", "evader", "--episodes", "40", "--eval-episodes", "8", "--quiet")
    assert exploited.returncode == 0, exploited.stderr
    best = _entries(run / "exploit_evader" / "qtables.npz")  # this process has no double_q: read the file
    assert {"pursuer_0.table_a", "pursuer_0.table_b", "evader_0.table_a", "evader_0.table_b"} <= set(best)
    assert dict(zip(best["learners"].tolist(), best["learner_kinds"].tolist(), strict=True)) == {
        "pursuer_0": "double_q",  # the best response
        "evader_0": "double_q",  # the frozen side, kept as it was
    }
    sweep = tmp_path / "sweep"
    grid = [*tiny, "--learner", "double_q", "--episodes", "40", "--seeds", "0-1", "--eval-episodes", "8"]
    swept = _cli("sweep", "--out", str(sweep), *grid, "--parallel", "2", "--quiet")
    assert swept.returncode == 0, swept.stderr
    summary = json.loads((sweep / "summary.json").read_text())
    assert summary["settings"][0]["seeds"] == [0, 1]


@pytest.mark.slow
def test_custom_learner_example_runs(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLE), "--episodes", "3000", "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    row = next(line for line in proc.stdout.splitlines() if line.startswith("| learned | random |"))
    learned = float(row.split("|")[5].split()[0])
    random_row = next(line for line in proc.stdout.splitlines() if line.startswith("| random | random |"))
    assert learned < 0.5 * float(random_row.split("|")[5].split()[0])  # it learns: half a random pursuer's steps
    assert {"pursuer_0.table_a", "pursuer_0.table_b"} <= set(_entries(tmp_path / "run" / "qtables.npz"))
