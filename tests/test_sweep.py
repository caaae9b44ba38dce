"""Seed sweeps: summaries that match their trials, resuming after SIGKILL, the Ray backend, grids."""

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pursuit_physics.cli import main
from pursuit_physics.learning.runs import read_metrics

GRID = ["--map", "small", "--episodes", "240", "--envs", "8", "--max-steps", "120", "--checkpoint-every", "60"]
GRID += ["--lr", "0.05,0.2", "--seeds", "0-1", "--eval-episodes", "10"]
TRIALS = [f"lr-{lr}/seed-{seed}" for lr in ("0.05", "0.2") for seed in (0, 1)]
EVALS = {0: "evals/episodes-10.json", 1: "evals/episodes-10_seed-1.json"}
"""each trial's evaluation, kept under what sets its settings apart from the default evaluation's"""


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweeps") / "reference"
    assert main(["sweep", "--out", str(out), *GRID, "--parallel", "2", "--quiet"]) == 0
    return out


def _files(out: Path) -> dict[str, bytes]:
    return {f"{t}/{name}": (out / t / name).read_bytes() for t in TRIALS for name in ("metrics.csv", "qtables.npz")}


def _t_interval(values):
    x = np.asarray(values, dtype=float)
    p = 0.975  # Student's t quantiles in closed form for df 1 and 2
    quantile = {1: math.tan(math.pi * (p - 0.5)), 2: (2 * p - 1) / math.sqrt(2 * p * (1 - p))}[len(x) - 1]
    half = quantile * x.std(ddof=1) / math.sqrt(len(x))
    return x.mean(), [x.mean() - half, x.mean() + half]


@pytest.mark.slow
def test_summary_equals_statistics_recomputed_from_the_trials(reference):
    summary = json.loads((reference / "summary.json").read_text())
    assert [s["setting"] for s in summary["settings"]] == [{"lr": 0.05}, {"lr": 0.2}]
    for s, lr in zip(summary["settings"], ("0.05", "0.2"), strict=True):
        assert s["seeds"] == [0, 1]
        folders = [reference / f"lr-{lr}/seed-{seed}" for seed in (0, 1)]
        evals = [json.loads((folder / EVALS[seed]).read_text())["results"] for seed, folder in enumerate(folders)]
        assert len(s["metrics"]) == 4 * len(evals[0])
        for m in s["metrics"]:
            rows = [next(r for r in e if (r["pursuer"], r["evader"]) == (m["pursuer"], m["evader"])) for e in evals]
            mean, ci = _t_interval([r[m["metric"]] for r in rows])
            assert m["mean"] == pytest.approx(mean) and m["ci"] == pytest.approx(ci) and m["n"] == 2
            assert m["values"] == [r[m["metric"]] for r in rows]  # each seed's own, in the order of "seeds"
        metrics = [read_metrics(reference / f"lr-{lr}/seed-{seed}") for seed in (0, 1)]
        late = [float(np.median(m["steps"][96:])) for m in metrics]  # the last 60% of 240 episodes
        early_capture = [float(m["captured"][:96].mean()) for m in metrics]
        training = {t["metric"]: t for t in s["training"]}
        assert training["median_steps_late"]["mean"] == pytest.approx(np.mean(late))
        assert training["median_steps_late"]["values"] == late
        assert training["capture_rate_early"]["ci"] == pytest.approx(_t_interval(early_capture)[1])
    csv_lines = (reference / "summary.csv").read_text().splitlines()
    assert csv_lines[0] == "setting,seeds,pursuer,evader,metric,mean,ci_low,ci_high,n"
    assert len(csv_lines) == 1 + sum(len(s["metrics"]) + len(s["training"]) for s in summary["settings"])
    assert main(["plot", str(reference)]) == 0
    assert (reference / "plots" / "steps.png").stat().st_size > 10_000


def _trial_processes(out: Path) -> list[int]:
    """Pids of running processes whose command line names the sweep folder."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                cmdline = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if str(out).encode() in cmdline and b"pursuit_physics.learning.sweep" in cmdline:
                pids.append(int(entry.name))
    return pids


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_a_sigkilled_sweep_leaves_no_trial_running_and_resumes_to_the_same_files(reference, tmp_path):
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "pursuit_physics.cli", "sweep", "--out", str(out), *GRID, "--quiet"]
    sweep = subprocess.Popen([*command, "--parallel", "2"], stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not any(out.glob("*/seed-*/checkpoint.npz")) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _trial_processes(out), "no trial was running"
    sweep.send_signal(signal.SIGKILL)
    sweep.wait()
    deadline = time.monotonic() + 10
    while _trial_processes(out) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _trial_processes(out) == []
    assert main(["sweep", "--out", str(out), *GRID, "--parallel", "1", "--quiet"]) == 0
    assert _files(out) == _files(reference)


@pytest.mark.slow
def test_an_eval_with_other_settings_is_kept_apart_and_does_not_leak_into_the_summary(reference, tmp_path, capfd):
    out = tmp_path / "copy"
    shutil.copytree(reference, out)
    trial = out / TRIALS[0]
    sweep_eval = (trial / EVALS[0]).read_bytes()
    assert main(["eval", str(trial), "--epsilon", "0.5", "--episodes", "6", "--envs", "2"]) == 0
    assert main(["eval", str(trial), "--episodes", "6"]) == 0
    assert (trial / EVALS[0]).read_bytes() == sweep_eval  # kept, beside the two new ones
    other = json.loads((trial / "evals" / "episodes-6_envs-2_epsilon-0.5.json").read_text())
    assert other["settings"]["epsilon"] == 0.5 and other["results"] != json.loads(sweep_eval)["results"]
    assert json.loads((trial / "evals" / "episodes-6.json").read_text())["settings"]["episodes"] == 6
    before = {p: p.stat().st_mtime_ns for p in (trial / "evals").iterdir()}
    capfd.readouterr()
    assert main(["sweep", "--out", str(out), *GRID, "--parallel", "1", "--quiet"]) == 0
    assert {p: p.stat().st_mtime_ns for p in (trial / "evals").iterdir()} == before  # nothing evaluated again
    summary = json.loads((out / "summary.json").read_text())
    assert summary == json.loads((reference / "summary.json").read_text())


@pytest.mark.slow
def test_a_changed_grid_is_refused(reference, capsys):
    changed = [a if a != "0.05,0.2" else "0.05,0.3" for a in GRID]
    assert main(["sweep", "--out", str(reference), *changed, "--quiet"]) == 2
    assert "holds another sweep (its grid differ)" in capsys.readouterr().err
    for bad, message in (
        (["--seeds", "3-1"], "--seeds: expected a range"),
        (["--lr", "0.1,x"], "--lr: not a float: 'x'"),
        (["--lr", "0.1,0.1"], "--lr: a value is given twice"),
        (["--backend", "spark"], "--backend: must be one of local, ray"),
        (["--lr", "0.1,2"], "--lr: must be in (0, 1]"),
    ):
        assert main(["sweep", "--out", str(reference.parent / "bad"), "--map", "small", *bad, "--quiet"]) == 2
        assert message in capsys.readouterr().err
        assert not (reference.parent / "bad").exists()


@pytest.mark.slow
@pytest.mark.ray
def test_the_ray_backend_gives_the_same_trial_files(reference, tmp_path):
    pytest.importorskip("ray.tune")
    out = tmp_path / "ray"
    assert main(["sweep", "--out", str(out), *GRID, "--backend", "ray", "--parallel", "2", "--quiet"]) == 0
    assert _files(out) == _files(reference)
    assert json.loads((out / "summary.json").read_text()) == json.loads((reference / "summary.json").read_text())


@pytest.mark.slow
def test_the_paper_table_and_late_phase_scripts_read_a_sweep(reference, tmp_path):
    summary = json.loads((reference / "summary.json").read_text())
    one = tmp_path / "one"
    one.mkdir()
    (one / "summary.json").write_text(json.dumps({"settings": summary["settings"][:1]}))
    grid = [tmp_path / f"grid-{s}.json" for s in (0, 1)]
    for path, steps in zip(grid, (400.0, 440.0), strict=True):
        path.write_text(
            json.dumps(
                {"median_steps_early": steps, "median_steps_late": 100.0, "capture_early": 0.7, "capture_late": 0.9}
            )
        )
    table = subprocess.run(
        [sys.executable, "-m", "pursuit_physics.analysis.paper_table", str(one), *map(str, grid)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    early = next(line for line in table if line.startswith("| median steps, episodes 0-40k"))
    training = {t["metric"]: t for t in summary["settings"][0]["training"]}
    assert early.split(" | ")[1:] == [
        "295",
        "420.0 (165.9 to 674.1)",
        f"{training['median_steps_early']['mean']:.1f} "
        f"({training['median_steps_early']['ci'][0]:.1f} to "
        f"{training['median_steps_early']['ci'][1]:.1f}) |",
    ]
    assert sum(line.startswith("| eval,") for line in table) == 2 * 9  # capture rate and median steps per pairing
    refused = subprocess.run(
        [sys.executable, "-m", "pursuit_physics.analysis.paper_table", str(reference)], capture_output=True, text=True
    )
    assert refused.returncode != 0 and "one setting" in refused.stderr

    late = subprocess.run(
        [
            sys.executable,
            "-m",
            "pursuit_physics.analysis.late_training",
            str(reference),
            "--from",
            "100",
            "--block",
            "70",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    assert len(late) == 4  # one line per trial
    metrics = read_metrics(reference / TRIALS[0])
    blocks = [f"{np.median(metrics['steps'][a : a + 70]):.0f}" for a in (100, 170)]
    assert f"block medians {' '.join(blocks)};" in late[0]


@pytest.mark.slow
def test_a_trial_stopped_by_a_broken_plugin_says_so_in_one_line(tmp_path, monkeypatch):
    plugin = Path(__file__).parent / "data" / "broken_sensor_plugin.py"
    monkeypatch.setenv("PURSUIT_PHYSICS_PLUGINS", "")
    out = tmp_path / "sweep"
    args = ["--plugin", str(plugin), "sweep", "--out", str(out), "--map", "small", "--sensor", "broken_plugin_test"]
    proc = subprocess.run(
        [sys.executable, "-m", "pursuit_physics.cli", *args, "--episodes", "4", "--seeds", "0", "--quiet"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if not line.startswith("INFO")]
    assert "Traceback" not in proc.stderr, proc.stderr
    assert lines == [
        f"trial {out}/default/seed-0: sensor 'broken_plugin_test': measure raised RuntimeError: broken ({plugin}:10)",
        f"pursuit-physics: error: 1 trial(s) failed, first {out}/default/seed-0 (its error is above); "
        "run the sweep again to retry",
    ]


@pytest.mark.slow
def test_a_sweep_measures_each_trials_exploitability_of_both_sides(tmp_path):
    out = tmp_path / "exploit"
    flags = ["--map", "small", "--episodes", "60", "--envs", "8", "--max-steps", "60", "--lr", "0.1"]
    flags += ["--seeds", "0-1", "--eval-episodes", "10", "--parallel", "2", "--quiet"]
    assert main(["sweep", "--out", str(out), *flags]) == 0
    metrics = (out / "default/seed-0/metrics.csv").read_bytes()
    flags += ["--exploit-episodes", "40"]  # added to the finished sweep: its trials are not trained again
    assert main(["sweep", "--out", str(out), *flags]) == 0
    assert (out / "default/seed-0/metrics.csv").read_bytes() == metrics
    assert json.loads((out / "sweep.json").read_text())["exploit_episodes"] == 40
    summary = json.loads((out / "summary.json").read_text())["settings"][0]
    gains = {}
    for seed in (0, 1):
        for side in ("pursuer", "evader"):
            result = json.loads((out / f"default/seed-{seed}/exploit_{side}.json").read_text())
            assert (result["episodes"], result["eval_episodes"], result["seed"]) == (40, 10, seed)
            gains.setdefault(side, []).append(result["gain"]["return_mean"])
    for side in ("pursuer", "evader"):
        figure = next(f for f in summary["exploit"] if f["against"] == side and f["metric"] == "gain")
        mean, ci = _t_interval(gains[side])
        assert figure["mean"] == pytest.approx(mean) and figure["n"] == 2 and figure["values"] == gains[side]
    # run again: every trial is finished, its best responses included; nothing is trained again
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("default/seed-*/exploit_*.json")}
    assert main(["sweep", "--out", str(out), *flags]) == 0
    assert {p: p.stat().st_mtime_ns for p in out.glob("default/seed-*/exploit_*.json")} == stamps
    assert main(["sweep", "--out", str(out), *flags[:-1], "30"]) == 2  # another budget is another sweep
    # the arms table reads the same figures, seed by seed
    from pursuit_physics.analysis.arms_table import arms, table

    by_arm, limit, papers = arms(out)
    assert limit == 60 and not papers and len(by_arm["default"]) == 2
    assert [f["exploit_pursuer_gain"] for f in by_arm["default"]] == gains["pursuer"]
    text = table(by_arm, limit, paper=papers)
    assert "paper's logged run" not in text and "best-response evader's return gain" in text
    assert "warm" not in text
    # warm best responses added to the sweep: beside the fresh ones, which stay as they were
    assert main(["sweep", "--out", str(out), *flags, "--exploit-warm"]) == 0
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    for seed in (0, 1):
        for side in ("pursuer", "evader"):
            warm = json.loads((out / f"default/seed-{seed}/exploit_{side}_warm.json").read_text())
            assert warm["warm"] is True and warm["episodes"] == 40
    summary = json.loads((out / "summary.json").read_text())["settings"][0]
    assert {(f["against"], bool(f.get("warm"))) for f in summary["exploit"]} == {
        (side, warm) for side in ("pursuer", "evader") for warm in (False, True)
    }
    assert "exploit_warm_gain" in (out / "summary.csv").read_text()
    assert "warm best-response evader's return gain" in table(*arms(out)[:2], paper=False)
    assert main(["sweep", "--out", str(out), *flags[:-2]]) == 0  # without the flags: it keeps what it measured
    assert json.loads((out / "summary.json").read_text())["settings"][0]["exploit"] == summary["exploit"]
    assert main(["sweep", "--out", str(tmp_path / "other"), "--exploit-warm", "--seeds", "0"]) == 2


def test_late_stretches_count_runs_of_windows_at_the_limit():
    from pursuit_physics.analysis.arms_table import late_stretches

    steps = np.full(1000, 50.0)
    assert late_stretches(steps, 0, 999.0) == 0
    steps[200:400] = 999.0  # one stretch of windows whose median is the limit
    steps[600:700] = 999.0  # another: the windows centred in these 100 have a majority at the limit
    assert late_stretches(steps, 0, 999.0) == 2
    assert late_stretches(steps, 500, 999.0) == 1  # only what lies after the floor counts


def test_a_best_response_file_that_is_not_an_object_is_made_anew(tmp_path):
    from pursuit_physics.learning.config import ExploitConfig
    from pursuit_physics.learning.sweep import _exploited

    config = ExploitConfig(against="evader", episodes=10, eval_episodes=4, seed=3)
    path = tmp_path / "exploit_evader.json"
    for text in ("[1, 2]", '"text"', "3", "{not json"):
        path.write_text(text, encoding="utf-8")
        assert _exploited(tmp_path, config) is False
    path.write_text(json.dumps({"episodes": 10, "eval_episodes": 4, "seed": 3, "epsilon": 0.0}), encoding="utf-8")
    assert _exploited(tmp_path, config) is True


def test_late_phase_counts_rounds_at_the_limit_whatever_the_order_of_their_episodes(tmp_path):
    """A round of a batched run ends with its longest episodes when listed as they ended: its
    101-episode windows there touch the limit, its median does not."""
    from pursuit_physics.analysis.late_training import late_phase

    steps = np.full(4000, 60.0)
    steps[1000 - 70 : 1000] = 999  # round 1's tail, as a run listing episodes as they ended shows it
    steps[3000:3600] = 999  # round 3: mostly at the limit, whatever the order
    epsilon = np.r_[np.linspace(1.0, 0.5, 2000), np.full(2000, 0.5)]
    epsilon[[10, 11]] = epsilon[[11, 10]]  # listed as they ended: epsilon, by the episode's start, rises
    (tmp_path / "config.json").write_text(json.dumps({"config": {"checkpoint_every": 1000}}))
    lines = [
        "episode,steps,epsilon",
        *(f"{i},{s:g},{e:.6f}" for i, (s, e) in enumerate(zip(steps, epsilon, strict=True))),
    ]
    (tmp_path / "metrics.csv").write_text("\n".join(lines) + "\n")
    phase = late_phase(tmp_path, 0, 1000)
    assert len(phase["stretches"]) == 2  # the tail of round 1 and round 3
    assert phase["rounds_at_limit"] == 1 and phase["round_size"] == 1000
    assert not phase["listed_as_they_began"]


def test_late_rounds_are_counted_from_the_first_whole_round_after_the_floor():
    from pursuit_physics.analysis.arms_table import late_rounds, late_stretches

    steps = np.full(5000, 50.0)
    steps[1900:2000] = 999  # the tail of a round that began before the floor at 1500: not counted
    steps[3000:3501] = 999  # most of round 3
    steps[4930:5000] = 999  # a tail: a window, not a round
    assert late_rounds(steps, 1500, 999.0, 1000) == 1
    assert late_stretches(steps, 1500, 999.0) == 3


def test_an_arm_of_one_seed_gets_its_value_and_no_interval():
    from pursuit_physics.analysis.arms_table import cell

    assert cell("steps", [477.0], 999.0) == "477.0"
    assert cell("rate", [0.863], 999.0) == "86.3%"
    assert cell("count", [46], 999.0) == "46"
    assert cell("count", [0, 2], 999.0).endswith("; by seed 0, 2")
    assert cell("steps", [470.0, 480.0], 999.0).startswith("475.0 (")


@pytest.mark.slow
def test_the_arms_table_sets_separate_sweeps_side_by_side(tmp_path, monkeypatch, capsys):
    from pursuit_physics.analysis import arms_table

    flags = ["--map", "small", "--episodes", "20", "--envs", "4", "--max-steps", "40", "--seeds", "0"]
    flags += ["--eval-episodes", "4", "--parallel", "1", "--quiet"]
    assert main(["sweep", "--out", str(tmp_path / "slow"), *flags]) == 0
    assert main(["sweep", "--out", str(tmp_path / "fast"), *flags, "--lr", "0.1,0.2"]) == 0
    assert "(95% CI 40.0-40.0, 1 seed)" in capsys.readouterr().out
    monkeypatch.setattr(sys, "argv", ["arms_table", str(tmp_path / "slow"), str(tmp_path / "fast")])
    arms_table.main()
    head = capsys.readouterr().out.splitlines()[0]
    assert head == "|  | slow (1 seed) | fast, lr-0.1 (1 seed) | fast, lr-0.2 (1 seed) |", head
    monkeypatch.setattr(sys, "argv", ["arms_table", str(tmp_path / "slow"), str(tmp_path / "nowhere")])
    with pytest.raises(SystemExit, match="nowhere"):
        arms_table.main()
    # one sweep of several re-made into an earlier --json: the other arms carried over, in place
    monkeypatch.setattr(sys, "argv", ["arms_table", str(tmp_path / "slow"), str(tmp_path / "fast"), "--json"])
    arms_table.main()
    both = capsys.readouterr().out
    (tmp_path / "arms.json").write_text(both)
    keep = ["--keep", str(tmp_path / "arms.json"), "--json"]
    monkeypatch.setattr(sys, "argv", ["arms_table", str(tmp_path / "slow"), *keep])
    arms_table.main()
    assert capsys.readouterr().out == both
    # an arm re-run in a sweep of its own, named as the arm it replaces
    renamed = f"fast, lr-0.1={tmp_path / 'slow'}"
    monkeypatch.setattr(sys, "argv", ["arms_table", renamed, *keep])
    arms_table.main()
    again = json.loads(capsys.readouterr().out)
    assert list(again["arms"]) == ["slow", "fast, lr-0.1", "fast, lr-0.2"]
    assert again["arms"]["fast, lr-0.1"] == json.loads(both)["arms"]["slow"]
    (tmp_path / "bad.json").write_text("[1]")
    monkeypatch.setattr(sys, "argv", ["arms_table", str(tmp_path / "slow"), "--keep", str(tmp_path / "bad.json")])
    with pytest.raises(SystemExit, match="bad.json: not an arms_table --json output"):
        arms_table.main()


def test_window_returns_are_each_sides_median_over_the_training_windows():
    from pursuit_physics.analysis.arms_table import window_returns

    pursuer = np.r_[np.full(40, -300.0), np.full(60, -50.0)]
    pursuer[0] = 5000.0  # one outlier moves a mean, not a median
    metrics = {"steps": np.ones(100), "pursuer_0_return": pursuer, "evader_0_return": -pursuer}
    figures = window_returns(metrics)
    assert figures == {
        "median_pursuer_return_early": -300.0,
        "median_pursuer_return_late": -50.0,
        "median_evader_return_early": 300.0,
        "median_evader_return_late": 50.0,
    }
    assert window_returns({"steps": np.ones(3)}) == {}  # a run without returns logged gives none
