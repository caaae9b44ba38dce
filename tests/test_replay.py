"""The replay page: what it records (states, values, choices, beliefs, repeats), its errors, and the
page itself in a real browser (headless Chromium driven by Playwright)."""

import io
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

import pursuit_physics as pp
from pursuit_physics.browser import BrowserError, ReplayPage, chromium_path
from pursuit_physics.cli import main
from pursuit_physics.learning import TrainConfig, train
from pursuit_physics.learning.config import ReplayConfig
from pursuit_physics.learning.qlearning import QLearner
from pursuit_physics.learning.runs import load_qtables
from pursuit_physics.replay import _repeats, read_replay, replay_data, replay_page, write_replay

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("replay") / "run"
    train(TrainConfig.make(map="small", episodes=60, envs=8, max_steps=120, lr=0.1), run, progress=False)
    return run


@pytest.fixture(scope="module")
def long_page(tiny_run, tmp_path_factory):
    """A page of two episodes of at least 60 steps: the learned pursuer against a random evader."""
    out = tmp_path_factory.mktemp("pages") / "long.html"
    config = ReplayConfig(episodes=2, evader="random", pick="any", min_steps=60, seed=3)
    write_replay(tiny_run, out, config, progress=False)
    return out


def _frames(episode, key, size):
    return np.asarray(episode[key]).reshape(episode["steps"] + (0 if key in _PER_STEP else 1), -1, *size)


_PER_STEP = ("actions", "explored", "rewards")


def test_repeats_point_at_the_latest_earlier_frame_with_the_same_joint_state():
    states = np.array([[[0, 0, 0, 1]], [[0, 0, 1, 1]], [[0, 0, 0, 1]], [[0, 0, 0, 1]], [[1, 0, 0, 1]]])
    in_play = np.ones((5, 1), dtype=np.int8)
    before, times = _repeats(states, in_play)
    assert before == [-1, -1, 0, 2, -1]
    assert times == [0, 0, 1, 2, 0]
    gone = in_play.copy()
    gone[3] = 0  # who is in play is part of the joint state
    assert _repeats(states, gone)[0] == [-1, -1, 0, -1, -1]


def test_recorded_values_are_the_tables_rows_at_the_recorded_states(tiny_run, long_page):
    data = read_replay(long_page)
    table = load_qtables(tiny_run)["states"]["pursuer_0"]["table"]
    assert [a["policy"] for a in data["agents"]] == ["learned", "random"]
    assert data["agents"][0]["values_label"] == "Q-value" and data["agents"][1]["values_label"] is None
    for episode in data["episodes"]:
        steps = episode["steps"]
        assert steps >= 60
        states = _frames(episode, "states", (4,))
        values = np.asarray(episode["values"]["0"]).reshape(steps, 6)
        actions = _frames(episode, "actions", ())
        assert episode["values"]["1"] is None  # the random evader has none
        for t in range(steps):
            row = table[tuple(states[t, 0])]
            assert np.allclose(values[t], row, rtol=1e-6, atol=1e-9), t
            assert row[actions[t, 0]] == row.max()  # greedy (epsilon 0): the action taken is a best one
        assert not np.any(_frames(episode, "explored", ()))
        assert len(episode["seen_before"]) == steps + 1
        assert episode["belief"] is None  # no tracker


def test_replay_picks_the_episodes_render_picks(tiny_run, tmp_path):
    from pursuit_physics.learning.config import RenderConfig
    from pursuit_physics.record import record_run

    videos = record_run(tiny_run, tmp_path / "v", RenderConfig(episodes=2, format="png", seed=5), progress=False)
    page = write_replay(tiny_run, tmp_path / "r.html", ReplayConfig(episodes=2, seed=5), progress=False)
    steps = [e["steps"] for e in read_replay(page)["episodes"]]
    assert steps == [int(v.name.split("_")[3]) for v in videos]


def test_exploring_choices_are_marked(tiny_run, tmp_path):
    page = write_replay(
        tiny_run, tmp_path / "e.html", ReplayConfig(epsilon=1.0, pick="any", evader="random"), progress=False
    )
    episode = read_replay(page)["episodes"][0]
    explored = _frames(episode, "explored", ())
    assert explored[:, 0].all() and not explored[:, 1].any()  # the learned pursuer explores, the random evader not


def test_a_tracker_run_keeps_every_agents_belief(tmp_path):
    run = tmp_path / "tracked"
    train(TrainConfig.make(map="small", episodes=20, envs=4, max_steps=60, tracker="histogram"), run, progress=False)
    page = write_replay(run, tmp_path / "t.html", ReplayConfig(pick="any"), progress=False)
    data = read_replay(page)
    episode = data["episodes"][0]
    belief = episode["belief"]
    assert belief.shape == (episode["steps"] + 1, 2, 10, 10)
    assert (belief.max(axis=(2, 3)) == 255).all()  # each frame's shares of its largest cell
    assert data["tracker"] == {"name": "histogram", "values": 8, "sectors": 4}
    table = load_qtables(run)["states"]["evader_0"]["table"]
    states = _frames(episode, "states", (4,))
    values = np.asarray(episode["values"]["1"]).reshape(episode["steps"], 6)
    assert np.allclose(values[0], table[tuple(states[0, 1])])


def test_teams_and_snapshots_replay(tmp_path):
    run = tmp_path / "teams"
    config = TrainConfig.make(
        map="small", pursuers=2, episodes=20, envs=4, max_steps=50, snapshot_every=10, checkpoint_every=10
    )
    train(config, run, progress=False)
    data = read_replay(write_replay(run, tmp_path / "t.html", ReplayConfig(pick="any"), progress=False))
    assert [a["name"] for a in data["agents"]] == ["pursuer_0", "pursuer_1", "evader_0"]
    assert all(data["episodes"][0]["values"][str(i)] is not None for i in range(3))
    snapshot = run / "snapshots" / "episode_000010"
    assert snapshot.is_dir()
    assert main(["replay", str(snapshot), "--pick", "any", "--quiet"]) == 0
    assert list((snapshot / "replays").glob("*.html"))


class _NoValues(QLearner):
    """A plugin learner without ``action_values``."""

    action_values = None  # hides QLearner's

    def __getattribute__(self, name):
        if name == "action_values":
            raise AttributeError(name)
        return super().__getattribute__(name)


class _WrongValues(QLearner):
    def action_values(self, obs):
        return np.zeros((len(obs), 2, 3))


def test_plugin_learners_values_or_their_absence(tmp_path, capsys):
    pp.register_learner("no_values_test", _NoValues, replace=True)
    pp.register_learner("wrong_values_test", _WrongValues, replace=True)
    for name in ("no_values_test", "wrong_values_test"):
        config = TrainConfig.make(map="small", learner=name, episodes=10, envs=4, max_steps=40)
        train(config, tmp_path / name, progress=False)
    page = write_replay(tmp_path / "no_values_test", tmp_path / "n.html", ReplayConfig(pick="any"), progress=False)
    data = read_replay(page)
    assert data["agents"][0]["values_label"] is None and data["episodes"][0]["values"]["0"] is None
    code = main(["replay", str(tmp_path / "wrong_values_test"), "--pick", "any", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1, err
    assert "'wrong_values_test' of the pursuers: action_values returned (1, 2, 3)" in err[0], err


def test_replay_command_errors_are_one_line(tiny_run, tmp_path, capsys):
    blocked = tmp_path / "file"
    blocked.write_text("x")
    cases = [
        (["replay", str(tiny_run), "--episodes", "51"], "[1, 50]"),
        (["replay", str(tmp_path / "missing")], "missing"),
        (["replay", str(tiny_run), "--out", str(blocked / "page.html")], "is a file"),
        (["replay", str(tiny_run), "--out", str(tmp_path)], "is a folder"),
        (["replay", str(tiny_run), "--pursuer", "smart"], "pursuer"),
    ]
    for argv, words in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)
    with pytest.raises(SystemExit) as exit_:
        main(["replay", str(tiny_run), "--frames", "3"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and "unrecognized" in err[0]


def _with_declared_shape(path: Path, member: str, shape: tuple[int, ...]) -> None:
    """Rewrite one npz member's header to declare ``shape`` (its data left as it was)."""
    with zipfile.ZipFile(path) as archive:
        items = {i.filename: archive.read(i) for i in archive.infolist()}
    array = np.lib.format.read_array(io.BytesIO(items[member]))
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": shape})
    items[member] = header.getvalue() + array.tobytes()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in items.items():
            archive.writestr(name, data)


def test_a_table_declaring_terabytes_is_one_line_for_every_reader(tiny_run, tmp_path, capsys):
    import shutil

    run = tmp_path / "damaged"
    shutil.copytree(tiny_run, run)
    _with_declared_shape(run / "qtables.npz", "pursuer_0.npy", (10**7, 10**6))  # 72.8 TiB
    for command in (["eval", str(run)], ["render", str(run), "--out", str(tmp_path / "v")], ["replay", str(run)]):
        assert main(command) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "qtables.npz: damaged Q-table file: pursuer_0 declares" in err[0], err


@pytest.mark.slow
def test_a_999_step_tracker_episode_fits_in_a_megabyte(tmp_path):
    run = tmp_path / "paper"
    train(TrainConfig.make(map="paper", episodes=4, envs=4, tracker="histogram"), run, progress=False)
    config = ReplayConfig(pursuer="random", evader="flee", pick="any", min_steps=999)
    page = write_replay(run, tmp_path / "long.html", config, progress=False)
    episode = read_replay(page)["episodes"][0]
    assert episode["steps"] == 999 and episode["belief"].shape == (1000, 2, 20, 20)
    assert page.stat().st_size <= 1_000_000, page.stat().st_size


# --------------------------------------------------------------------------- in a browser


def _browser_or_skip() -> None:
    """The browser tests run wherever a Chromium is; in CI (.ci/run installs one) its absence fails."""
    if chromium_path() is None:
        if os.environ.get("CI"):
            pytest.fail("no Chromium: .ci/run installs Debian's chromium for the browser tests")
        pytest.skip("no Chromium here (apt-get install chromium)")
    pytest.importorskip("playwright", reason="Playwright comes with the [test] extra")


def _check_page(page_path: Path, table: np.ndarray) -> list[str]:
    """Drive the page as a user would; return what disagrees with the page's data and the table."""
    data = read_replay(page_path)
    episode = data["episodes"][0]
    states = _frames(episode, "states", (4,))
    problems = []
    with ReplayPage(page_path) as page:
        page.press("ArrowRight", 10)
        if page.step() != 10:
            problems.append(f"the counter reads {page.step()} after 10 right arrows")
        if page.shown_state(0) != tuple(states[10, 0]):
            problems.append(f"state {page.shown_state(0)} shown, {tuple(states[10, 0])} recorded")
        shown = page.shown_values(0)
        if not np.allclose(shown, table[tuple(states[10, 0])], rtol=1e-6):
            problems.append(f"values {shown} shown at step 10, the table's row is {table[tuple(states[10, 0])]}")
        page.press("ArrowLeft", 3)
        if page.step() != 7:
            problems.append(f"the counter reads {page.step()} after 3 left arrows")
        repeated = [t for t, before in enumerate(episode["seen_before"]) if before >= 0]
        if not repeated:
            problems.append("no repeated state in the episode")
        else:
            t = repeated[-1]
            page.scrub_to(t)
            message = page.text("#repeat")
            if f"also seen at step {episode['seen_before'][t]}" not in message:
                problems.append(f"at step {t} the repeat message reads {message!r}")
            page.page.click("#go-repeat")
            if page.step() != episode["seen_before"][t]:
                problems.append("the repeat's button does not go to the earlier step")
        page.press(" ")  # play ...
        page.page.wait_for_timeout(300)
        page.press(" ")  # ... and pause
        if page.text("#play").strip() != "▶ play":
            problems.append("space does not pause")
        if page.errors:
            problems.append(f"console errors: {page.errors}")
    return problems


@pytest.mark.slow
def test_the_page_in_a_browser_shows_the_recorded_state_and_the_tables_values(tiny_run, long_page, tmp_path):
    _browser_or_skip()
    table = load_qtables(tiny_run)["states"]["pursuer_0"]["table"]
    assert _check_page(long_page, table) == []
    # the check can fail: the same page with each step's values shown one step late
    header = read_replay(long_page)
    blob = b"".join(e["belief"].tobytes() for e in header["episodes"] if e["belief"] is not None)
    for episode in header["episodes"]:
        values = np.asarray(episode["values"]["0"]).reshape(episode["steps"], 6)
        episode["values"]["0"] = np.roll(values, 1, axis=0).reshape(-1).tolist()
    late = tmp_path / "late.html"
    late.write_text(replay_page((header, blob)), encoding="utf-8")
    problems = _check_page(late, table)
    assert len(problems) == 1 and problems[0].startswith("values"), problems


@pytest.mark.slow
def test_the_page_reports_a_damaged_payload_in_the_browser(long_page, tmp_path):
    _browser_or_skip()
    text = long_page.read_text(encoding="utf-8")
    start = text.index("id='replay-data'>") + len("id='replay-data'>")
    damaged = tmp_path / "damaged.html"
    damaged.write_text(text[:start] + "AAAA" + text[start + 4 :], encoding="utf-8")
    with pytest.raises(BrowserError, match="could not be read"):
        with ReplayPage(damaged):
            pass


def test_replay_data_round_trips(tiny_run, tmp_path):
    from pursuit_physics.record import pick_episodes

    config = ReplayConfig(pick="any")
    picked = pick_episodes(tiny_run, config, progress=False, trace=True)
    header, blob = replay_data(picked, tiny_run, config)
    page = tmp_path / "p.html"
    page.write_text(replay_page((header, blob)), encoding="utf-8")
    again = read_replay(page)
    assert again["episodes"][0]["states"] == header["episodes"][0]["states"]
    assert again["map"]["width"] == 10
