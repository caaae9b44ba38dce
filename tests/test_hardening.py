"""Bad input and bad luck: every mistake is one line and a non-zero exit, and no run is ever lost.

Each test drives the CLI (``main``) as a user would and checks three things: the exit
status, that stderr is exactly one line naming the file or flag, and that no file of a
good run changed.
"""

import errno
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pursuit_physics.cli import build_parser, main
from pursuit_physics.learning import runs
from pursuit_physics.learning.qlearning import EpsilonSchedule
from pursuit_physics.learning.trainer import Trainer
from tests.conftest import fill_disk_at_checkpoint

TINY = ["--map", "small", "--episodes", "6", "--envs", "2", "--max-steps", "30", "--checkpoint-every", "3", "--quiet"]


def _one_line_error(capsys, *needles: str) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def good_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("good") / "run"
    assert main(["train", *TINY, "--out", str(run)]) == 0
    return run


@pytest.fixture
def run_copy(good_run, tmp_path) -> Path:
    copy = tmp_path / "run"
    copy.mkdir()
    for name, data in _snapshot(good_run).items():
        (copy / name).write_bytes(data)
    return copy


def _subcommands(parser, prefix=()):
    for action in parser._actions:
        if hasattr(action, "choices") and isinstance(action.choices, dict):
            for name, sub in action.choices.items():
                yield (*prefix, name)
                yield from _subcommands(sub, (*prefix, name))


def test_every_subcommand_has_working_help(capsys):
    commands = list(_subcommands(build_parser()))
    assert {("train",), ("eval",), ("plot",), ("render",), ("map",), ("map", "check"), ("map", "show")} <= set(commands)
    for command in [(), *commands]:
        with pytest.raises(SystemExit) as info:
            main([*command, "--help"])
        assert info.value.code == 0
        out = capsys.readouterr().out
        assert "usage:" in out and "Traceback" not in out


@pytest.mark.slow
def test_help_and_map_check_do_not_wait_for_the_kernels():
    """The top-level help and ``map check`` build only their own part of the parser: they import
    neither the learners nor numba (their import alone takes most of a second)."""
    code = (
        "import sys\n"
        "from pursuit_physics.cli import main\n"
        "assert main(['map', 'check', 'small']) == 0\n"
        "try:\n"
        "    main(['--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "heavy = ('numba', 'pymunk', 'pursuit_physics.learning', 'pursuit_physics.env')\n"
        "print(sorted(m for m in heavy if m in sys.modules))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--capture-distance", "inf"], "--capture-distance: expected a finite number"),
        (["--capture-distance", "nan"], "--capture-distance: expected a finite number"),
        (["--capture-distance", "200"], "--capture-distance: no pursuer and evader spawn cells"),
        (["--lr", "inf"], "--lr: expected a finite number"),
        (["--episodes", "10000000000"], "--episodes: must be in [1, 1000000000]"),
        (["--max-steps", "0"], "--max-steps: must be in"),
        (["--map", "no_such_map"], "--map: no_such_map: no such map file"),
        (["--robot-radius", "0.7"], "--robot-radius: must be in"),
    ],
)
def test_failing_force_leaves_the_old_run_byte_for_byte(run_copy, capsys, flags, needle):
    before = _snapshot(run_copy)
    args = ["train", *TINY, "--out", str(run_copy), "--force"]
    args[args.index("--map") + 1 : args.index("--map") + 2] = ["small"]
    assert main([*args, *flags]) == 2
    _one_line_error(capsys, needle)
    assert _snapshot(run_copy) == before
    assert not [p for p in run_copy.parent.iterdir() if p.name.startswith(".run.")]  # no staging left


def test_force_replaces_a_run_once_the_new_one_starts(run_copy, capsys):
    assert main(["train", *TINY, "--seed", "7", "--out", str(run_copy), "--force"]) == 0
    assert json.loads((run_copy / "config.json").read_text())["config"]["seed"] == 7
    assert not [p for p in run_copy.parent.iterdir() if p.name.startswith(".run.")]


def test_output_paths_that_cannot_be_written(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    assert main(["train", *TINY, "--out", str(blocker / "run")]) == 2
    _one_line_error(capsys, str(blocker), "is a file, not a folder")
    assert main(["train", *TINY, "--out", str(blocker)]) == 2
    _one_line_error(capsys, str(blocker), "not a folder")
    folder = tmp_path / "pictures"
    folder.mkdir()
    assert main(["map", "show", "small", "--out", str(folder)]) == 2
    _one_line_error(capsys, str(folder), "is a folder")
    assert main(["map", "show", "small", "--size", "100000", "--out", str(tmp_path / "m.png")]) == 2
    _one_line_error(capsys, "--size: must be in [64, 4096]")
    assert not (tmp_path / "m.png").exists()


def test_a_bad_workers_value_and_a_missing_run_say_what_is_wrong(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["train", *TINY, "--workers", "x", "--out", str(tmp_path / "run")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "argument --workers: expected 'auto' or a whole number, got 'x'" in err and "parse_workers" not in err
    assert main(["plot", str(tmp_path / "nothing")]) == 2
    _one_line_error(capsys, str(tmp_path / "nothing"), "no such run or sweep folder")


def test_an_output_path_of_another_kind_of_file_is_not_overwritten(run_copy, capsys):
    before = _snapshot(run_copy)
    assert main(["report", str(run_copy), "--out", str(run_copy / "config.json"), "--quiet"]) == 2
    _one_line_error(capsys, "config.json: exists and is not a .html file; not overwriting it")
    assert main(["map", "show", "small", "--out", str(run_copy / "metrics.csv")]) == 2
    _one_line_error(capsys, "metrics.csv: exists and is not a .png file")
    assert _snapshot(run_copy) == before


def test_read_only_folder(tmp_path, capsys, monkeypatch):
    # Root may write anywhere, so the file system's refusal is simulated where it would surface.
    def refuse(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system", str(tmp_path))

    monkeypatch.setattr("tempfile.mkdtemp", refuse)
    assert main(["train", *TINY, "--out", str(tmp_path / "run")]) == 1
    _one_line_error(capsys, "cannot create the run folder", "Read-only file system")
    assert not (tmp_path / "run").exists()


def test_full_disk_mid_training_keeps_the_checkpoint_and_resumes_identically(good_run, tmp_path, capsys, monkeypatch):
    run = tmp_path / "run"
    fill_disk_at_checkpoint(monkeypatch, 2)  # the second round's checkpoint: the disk is full
    assert main(["train", *TINY, "--out", str(run)]) == 1
    line = _one_line_error(capsys, "No space left on device", "checkpoint at episode 3 is kept", "--resume")
    assert str(run) in line
    assert runs.read_checkpoint(run).episodes_done == 3
    assert not [p for p in run.iterdir() if p.name.endswith(".tmp")]
    monkeypatch.undo()
    assert main(["train", "--resume", str(run), "--quiet"]) == 0
    for name in ("metrics.csv", "qtables.npz"):
        assert (run / name).read_bytes() == (good_run / name).read_bytes()


def _rewrite_npz(path: Path, **changes) -> None:
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del arrays[key]
    np.savez(path, **arrays)


def _rng_states(run: Path) -> dict:
    with np.load(run / "checkpoint.npz") as data:
        return json.loads(str(data["rng_states"]))


@pytest.mark.parametrize(
    "damage, needle",
    [
        (lambda r: _rewrite_npz(r / "checkpoint.npz", episodes_done=np.array(-5)), "episodes_done: -5 is not where"),
        (lambda r: _rewrite_npz(r / "checkpoint.npz", episodes_done=np.array(4)), "episodes_done: 4 is not where"),
        (lambda r: _rewrite_npz(r / "checkpoint.npz", episodes_done=np.array("3")), "episodes_done: expected"),
        (
            lambda r: _rewrite_npz(
                r / "checkpoint.npz",
                rng_states=np.array(json.dumps({k: v for k, v in _rng_states(r).items() if k != "evader_0"})),
            ),
            "rng_states.evader_0: missing generator state",
        ),
        (
            lambda r: _rewrite_npz(
                r / "checkpoint.npz", rng_states=np.array(json.dumps({**_rng_states(r), "env": {"state": 1}}))
            ),
            "rng_states.env: not a PCG64 generator state",
        ),
        (
            lambda r: _rewrite_npz(r / "checkpoint.npz", table_pursuer_0=np.zeros((10, 10, 4, 2, 6), dtype=np.int64)),
            "checkpoint.npz: pursuer_0: expected floats",
        ),
        (lambda r: (r / "metrics.csv").write_bytes(b"\xff\xfe garbage\n"), "metrics.csv: not UTF-8"),
        (
            lambda r: (r / "metrics.csv").write_text((r / "metrics.csv").read_text().replace("\n1,", "\n7,", 1)),
            "metrics.csv:3: episode: expected 1",
        ),
        (
            lambda r: (r / "metrics.csv").write_text(
                "\n".join(
                    line.rsplit(",", 1)[0] + ",1.5" if i == 2 else line
                    for i, line in enumerate((r / "metrics.csv").read_text().split("\n"))
                )
            ),
            "metrics.csv:3: epsilon: expected a number in [0, 1]",
        ),
        (
            lambda r: (r / "config.json").write_text(
                (r / "config.json").read_text().replace('"lr": 0.01', '"lr": "fast"')
            ),
            "config.json: config.lr: expected a finite number",
        ),
        (
            lambda r: (r / "config.json").write_text((r / "config.json").read_text().replace('"gamma": 0.9,', "")),
            "config.json: config.gamma: missing setting",
        ),
        (lambda r: (r / "config.json").write_bytes(b"\xff{}"), "config.json: unreadable run config"),
    ],
)
def test_resume_validates_every_file_field_by_field(run_copy, capsys, damage, needle):
    (run_copy / "qtables.npz").unlink()  # as if killed before the end
    damage(run_copy)
    before = _snapshot(run_copy)
    assert main(["train", "--resume", str(run_copy), "--quiet"]) == 2
    _one_line_error(capsys, needle)
    assert _snapshot(run_copy) == before


@pytest.mark.parametrize(
    "changes, needle",
    [
        ({"grid": np.array(["20", "20"])}, "qtables.npz: grid: expected two whole numbers"),
        ({"grid": np.array([10, 10, 1])}, "qtables.npz: grid: expected two whole numbers"),
        ({"sensor": np.array("sonar")}, "qtables.npz: sensor: must be a registered sensor"),
        ({"sensor": np.array([1, 2])}, "qtables.npz: sensor: expected a string"),
        ({"pursuer_0": np.full((10, 10, 4, 2, 6), np.nan)}, "qtables.npz: pursuer_0: holds non-finite values"),
        ({"evader_0": np.zeros((10, 10, 4, 6))}, "qtables.npz: evader_0: expected floats of shape (10, 10, 4, 2, 6)"),
    ],
)
def test_eval_validates_the_tables_field_by_field(run_copy, capsys, changes, needle):
    _rewrite_npz(run_copy / "qtables.npz", **changes)
    assert main(["eval", str(run_copy), "--episodes", "2"]) == 2
    _one_line_error(capsys, needle)
    assert not (run_copy / "eval.json").exists() and not (run_copy / "evals").exists()


def test_metrics_epsilon_is_the_one_each_episode_was_played_with(tmp_path, monkeypatch):
    """Rows are in the order the episodes finish; each row's epsilon is the schedule's value at the
    episode's start index, the one its actions were chosen with."""
    from pursuit_physics.learning.qlearning import QLearner

    used: list[np.ndarray] = []
    real_act = QLearner.act

    def recording_act(self, obs, epsilon):
        used.append(np.array(epsilon, dtype=np.float64).ravel())
        return real_act(self, obs, epsilon)

    monkeypatch.setattr(QLearner, "act", recording_act)
    # the Python loop, where every choice goes through act (the compiled round chooses inside its
    # calls, with the same bytes: test_compiled_round.py)
    monkeypatch.setattr(Trainer, "compiled_round", False)
    run = tmp_path / "run"
    episodes = 24
    assert (
        main(
            [
                "train",
                "--map",
                "small",
                "--episodes",
                str(episodes),
                "--envs",
                "8",
                "--max-steps",
                "40",
                "--epsilon-decay",
                "1.0",
                "--checkpoint-every",
                "12",
                "--quiet",
                "--out",
                str(run),
            ]
        )
        == 0
    )
    metrics = runs.read_metrics(run)
    assert (metrics["episode"] == np.arange(episodes)).all()
    schedule = EpsilonSchedule(1.0, 0.05, episodes)
    # every episode's start index appears exactly once: the multiset of epsilons is the schedule's
    np.testing.assert_allclose(np.sort(metrics["epsilon"]), np.sort(schedule(np.arange(episodes))), atol=1e-6)
    played = np.unique(np.round(np.concatenate(used), 6))
    assert set(np.round(metrics["epsilon"], 6)) <= set(played)


def test_a_100_by_100_map_trains_end_to_end(tmp_path, capsys):
    """World, discretizer and training on a 100 x 100 floor plan: tables of 100 x 100 x 4 x 2 x 6."""
    grid = np.full((100, 100), ".")
    grid[::10, :] = "#"
    grid[:, ::10] = "#"
    grid[::10, 5::10] = "."  # doors
    grid[5::10, ::10] = "."
    (tmp_path / "plan.txt").write_text("\n".join("".join(row) for row in grid) + "\n")
    run = tmp_path / "run"
    args = ["train", "--map", str(tmp_path / "plan.txt"), "--episodes", "8", "--envs", "4", "--max-steps", "20"]
    assert main([*args, "--quiet", "--out", str(run)]) == 0
    tables = runs.load_qtables(run)["tables"]
    assert tables["pursuer_0"].shape == tables["evader_0"].shape == (100, 100, 4, 2, 6)
    assert np.abs(tables["pursuer_0"]).sum() > 0  # it learned something
    assert len(runs.read_metrics(run)["episode"]) == 8


def test_every_job_setting_has_its_help_text_and_a_class_without_source_is_an_error():
    import dataclasses

    from pursuit_physics.config import field_docs
    from pursuit_physics.learning.config import EvalConfig, TrainConfig
    from pursuit_physics.learning.exploit import ExploitConfig
    from pursuit_physics.learning.sweep import SweepConfig
    from pursuit_physics.record import RenderConfig

    for job in (TrainConfig, EvalConfig, RenderConfig, ExploitConfig, SweepConfig):
        docs = field_docs(job)
        missing = [f.name for f in dataclasses.fields(job) if not docs.get(f.name)]
        assert not missing, f"{job.__name__}: no docstring under {missing}"
    assert field_docs(RenderConfig)["pursuers"] == field_docs(EvalConfig)["pursuers"]  # declared once
    generated = dataclasses.make_dataclass("Generated", [("x", int, dataclasses.field(default=1))])
    with pytest.raises(RuntimeError, match="the field docs of Generated need its source"):
        field_docs(generated)


def test_the_readme_starts_with_its_two_commands_and_stays_short():
    lines = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 150
    blocks = [i for i, line in enumerate(lines) if line.startswith("```")]
    first, second = lines[blocks[0] + 1], lines[blocks[2] + 1]
    assert all(not line.strip() or line.startswith("#") for line in lines[: blocks[0]])  # nothing before them
    assert first.startswith("pip install . && pursuit-physics train ") and "--map small" in first
    assert second == 'pip install ".[test]" && python -m pytest -q'


def test_train_and_sweep_help_group_their_flags(capsys):
    from pursuit_physics.config import flat_fields
    from pursuit_physics.learning.config import TRAIN_GROUPS, TrainConfig
    from pursuit_physics.learning.sweep import NOT_GRIDDED

    names = [f.name for f in flat_fields(TrainConfig)]
    grouped = [name for group in TRAIN_GROUPS.values() for name in group]
    assert sorted(grouped) == sorted(names)  # every setting in exactly one group
    for command in ("train", "sweep"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        sections = {}
        for block in text.split("\n\n"):
            head, _, body = block.partition("\n")
            sections[head.rstrip(":")] = body
        for group, members in TRAIN_GROUPS.items():
            body = sections[f"{group} settings"]
            for name in members:
                if command == "sweep" and name in NOT_GRIDDED:
                    continue
                assert f"--{name.replace('_', '-')} " in body, (command, group, name)


def test_the_jobs_and_the_game_check_numbers_alike():
    """One set of validators: numpy numbers count everywhere (they did for the game, not for the jobs),
    and a bad value reads the same whichever setting holds it."""
    import numpy as np

    import pursuit_physics as pp
    from pursuit_physics.config import ConfigError
    from pursuit_physics.learning.config import EvalConfig, TrainConfig

    config = TrainConfig.make(map="small", episodes=np.int64(5), lr=np.float32(0.5))
    config.validate()
    assert type(config.episodes) is int and type(config.lr) is float  # stored plain: config.json is JSON
    evaluation = EvalConfig(episodes=np.int32(8))
    evaluation.validate()
    assert type(evaluation.episodes) is int
    assert pp.GameConfig.make("small", max_steps=np.int64(50)).max_steps == 50
    messages = []
    for make in (lambda: TrainConfig.make(episodes=2.5).validate(), lambda: pp.GameConfig.make("small", max_steps=2.5)):
        with pytest.raises(ConfigError) as info:
            make()
        messages.append(info.value.message)
    assert messages == ["expected a whole number, got 2.5"] * 2
