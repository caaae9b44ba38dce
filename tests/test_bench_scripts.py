"""The benchmark scripts that measure where the trainer's time goes run, and leave nothing patched."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks import probe_drive
from benchmarks.measures import trainer_native_share
from pursuit_physics.cli import main
from pursuit_physics.learning import TrainConfig
from pursuit_physics.world import space as space_module
from pursuit_physics.world import testing

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_native_share_times_the_native_steps_of_a_round_and_restores_them(tmp_path):
    step = space_module._Space.step
    speed, share = trainer_native_share(TrainConfig.make(map="small", envs=8, workers=1, max_steps=60), 16)
    assert speed > 0 and 0.0 < share < 1.0
    assert space_module._Space.step is step  # the timed step is gone

    run = tmp_path / "run"
    args = "train --map small --episodes 20 --envs 4 --max-steps 60 --quiet --out".split()
    assert main([*args, str(run)]) == 0
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "benchmarks.native_share",
            "--run",
            str(run),
            "--at",
            "20",
            "--envs",
            "4",
            "--episodes",
            "8",
        ],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout
    assert "8 episodes from episode 20" in out and "native steps" in out


def test_drive_probe_builds_its_variant_only_inside_the_block():
    from pursuit_physics.constants import WALL_RADIUS
    from pursuit_physics.maps import load_map
    from pursuit_physics.world import World, space

    build = space._Space._build_robots
    with probe_drive.patched(probe_drive.VARIANTS["tank"]):
        world = World(load_map("open"), 1)
        parts = testing.local_spaces(world)[0]._parts[0]
        assert len(parts) == 5 and parts[1].moment < float("inf")  # tank.py's gear joint, a finite moment
        errors = probe_drive.motion_errors(5, 10)
        assert errors["turn_deg"] <= 1.0 and errors["forward"] <= 0.02
    with probe_drive.patched(probe_drive.VARIANTS["gearless-8"]):
        World(load_map("open"), 1, substeps=8)
        assert space.WALL_RADIUS == 0.15
    with probe_drive.patched(probe_drive.VARIANTS["slop-0.02"]):
        assert testing.local_spaces(World(load_map("open"), 1))[0].space.collision_slop == 0.02
    assert (space._Space._build_robots, space.WALL_RADIUS) == (build, WALL_RADIUS)
    world = World(load_map("open"), 1)
    parts = testing.local_spaces(world)[0]._parts[0]
    assert len(parts) == 4 and parts[1].moment == float("inf")  # no gear joint; contacts cannot spin it
    assert testing.local_spaces(world)[0].space.collision_slop == 0.005


@pytest.mark.slow
def test_the_tracking_benchmark_measures_every_tracker():
    from benchmarks.measures import TRACKERS, tracker_us_per_game_step

    for name in TRACKERS:
        assert tracker_us_per_game_step("small", name, 2, 0.01) > 0
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.bench_tracking", "--map", "small", "--seconds", "0.05", "--rounds", "1"],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout
    assert all(f"(f) trainer, K=64, {name} tracker" in out for name in TRACKERS)


@pytest.mark.slow
def test_the_lidar_benchmark_compares_the_two_observations():
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.bench_lidar", "--map", "small", "--rounds", "1", "--seconds", "0.05"],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout
    assert "| PettingZoo env, K=1 |" in out and "| vector env, K=64 |" in out


def test_the_compile_benchmark_times_each_phase_of_a_first_run(monkeypatch):
    from benchmarks import bench_compile

    # with the suite's own numba cache: the phases run (their timing is the benchmark's, not the test's)
    phases = bench_compile.run_once(None)
    assert set(phases) == {"import", "tabular", "trackers_lidar", "total"}
    assert phases["total"] >= phases["import"] + phases["tabular"] + phases["trackers_lidar"] - 1e-6 > 0
    monkeypatch.setenv("NUMBA_DISABLE_JIT", "1")
    with pytest.raises(SystemExit):  # nothing would compile: it says so rather than time plain Python
        bench_compile.main(["--rounds", "1"])


def test_the_memory_benchmark_counts_the_trainer_not_the_process_that_started_it():
    """Linux carries ``ru_maxrss`` over a fork's exec: read that way, a trainer started by a large
    process would report at least the starter's size."""
    from benchmarks.bench import training_peak_rss_mb

    ballast = np.ones(2**28 // 8)  # 256 MB, touched, before the trainer is started
    with open("/proc/self/status", encoding="ascii") as f:
        starter_mb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024
    peak = training_peak_rss_mb("small", 4, 8)
    del ballast
    assert 50 < peak < starter_mb - 128, (peak, starter_mb)  # a small trainer: about 170 MB


def test_the_grid_controls_filter_never_rules_out_the_opponents_true_cell():
    """The grid's tracker is an exact Bayes filter: through random play, the cell the opponent is
    in always keeps some belief, the belief stays a distribution, and the reading is one of 8."""
    from benchmarks import grid_tracker_run as g

    grid = g.blocks()
    degrees, views = g._degrees(grid), g._views()
    rng = np.random.default_rng(0)
    free = np.argwhere(~grid)
    belief, scratch = np.zeros((g.W, g.H)), np.zeros((g.W, g.H))
    (px, py), (ex, ey) = free[rng.integers(len(free))], free[rng.integers(len(free))]
    po, eo = 0, 2
    g._reset_belief(belief, grid)
    for step in range(400):
        if step:
            g._predict(belief, scratch, grid, degrees)
        seen = bool(views[px, py, po, ex, ey])
        reading = g._measure(belief, views[px, py, po], px, py, po, seen, grid)
        assert 0 <= reading < 8 and belief[ex, ey] > 0
        assert abs(belief.sum() - 1) < 1e-9 and belief[grid].max() == 0
        px, py, po = g._move(px, py, po, int(rng.integers(6)), grid)
        ex, ey, eo = g._move(ex, ey, eo, int(rng.integers(6)), grid)
    steps, captured = g.train(0, 50, True, grid)
    assert steps.min() >= 1 and steps.max() <= 999 and (steps[~captured] == 999).all()


def _grid_control_in_python(seed: int, episodes: int) -> tuple[list[int], list[bool]]:
    """The grid control as the benchmark references' pure-Python ``grid_paper_run.py`` plays it."""
    from benchmarks import grid_game as g

    grid, rng = g.blocks(), np.random.default_rng(seed)
    free = [(x, y) for x in range(g.W) for y in range(g.H) if not grid[x, y]]
    qp, qe = np.zeros((g.W, g.H, 4, 2, 6)), np.zeros((g.W, g.H, 4, 2, 6))

    def move(pose, a):
        o = (pose[2] + int(g.ACTIONS[a, 1])) % 4
        x, y = pose[0] + int(g.ACTIONS[a, 0] * g.DIRS[o, 0]), pose[1] + int(g.ACTIONS[a, 0] * g.DIRS[o, 1])
        return (pose[0], pose[1], o) if not (0 <= x < g.W and 0 <= y < g.H) or grid[x, y] else (x, y, o)

    def sense(me, other):
        dx, dy = other[0] - me[0], other[1] - me[1]
        return 1 if math.hypot(dx, dy) > 5 else 0 if dx * g.DIRS[me[2], 0] + dy * g.DIRS[me[2], 1] >= 0 else 1

    def act(q, s, eps):
        if rng.random() < eps:
            return int(rng.integers(6))
        best = np.flatnonzero(q[s] == q[s].max())
        return int(best[0]) if len(best) == 1 else int(best[rng.integers(len(best))])

    steps, captured = [], []
    for ep in range(episodes):
        eps = max(0.05, 1.0 - (1.0 - 0.05) * ep / (0.5 * episodes))
        while True:
            p = free[rng.integers(len(free))] + (int(rng.integers(4)),)
            e = free[rng.integers(len(free))] + (int(rng.integers(4)),)
            if math.hypot(p[0] - e[0], p[1] - e[1]) > 1.5:
                break
        sp, se = p + (sense(p, e),), e + (sense(e, p),)
        for t in range(999):  # noqa: B007 - its last value is the episode length
            ap, ae = act(qp, sp, eps), act(qe, se, eps)
            p, e = move(p, ap), move(e, ae)
            zp, ze = sense(p, e), sense(e, p)
            done = math.hypot(p[0] - e[0], p[1] - e[1]) <= 1.5
            rp = 100 if done else (-1 + (2 if zp == 0 else 0))
            re = -100 if done else (1 - (2 if ze == 0 else 0))
            sp2, se2 = p + (zp,), e + (ze,)
            qp[sp + (ap,)] += 0.01 * (rp + (0 if done else 0.9 * qp[sp2].max()) - qp[sp + (ap,)])
            qe[se + (ae,)] += 0.01 * (re + (0 if done else 0.9 * qe[se2].max()) - qe[se + (ae,)])
            sp, se = sp2, se2
            if done:
                break
        steps.append(t + 1)
        captured.append(done)
    return steps, captured


def test_the_compiled_grid_control_plays_the_pure_python_references_episodes():
    """``grid_paper_run`` is compiled, its draws taken from the same generator in the same order:
    every episode's length and capture are those of the pure-Python loop it replaced."""
    from benchmarks import grid_paper_run

    for seed in (0, 3):
        steps, captured = grid_paper_run.run(seed, 60)
        assert (steps.tolist(), captured.tolist()) == _grid_control_in_python(seed, 60)


def test_the_goal_table_judges_each_target_for_each_thread_count():
    from benchmarks.bench import goal_rows

    trainer = [
        {"envs": k, "workers": w, "competing_load": load, "over_grid_reference": value}
        for (k, w, value) in [(1, 1, 0.6), (64, 1, 1.2), (64, 2, 1.6), (256, 1, 2.5), (256, 2, 1.9)]
        for load in (False, True)
    ]
    figures = {
        "trainer": trainer,
        "pettingzoo_over_shared_floor": None,
        "pettingzoo_over_body_by_body": 1.7,
        "training_peak_rss_mb_k256": 150.0,
        "training_peak_rss_mb_k256_2_threads": 210.0,
        "tracking": {"trackers": [{"tracker": "histogram", "trainer_k64_over_no_tracker": 0.7}]},
    }
    got = {(g["what"].split(",")[0] + g["what"].split(",")[1], g["threads"]): g["met"] for g in goal_rows(figures)}
    assert got[("trainer K=64", 1)] is False and got[("trainer K=64", 2)] is True
    assert got[("trainer K=256", 1)] is True and got[("trainer K=256", 2)] is False
    assert ("trainer K=64", "auto") not in got  # not measured: no row
    assert [g["met"] for g in goal_rows(figures) if "PettingZoo" in g["what"]] == [False]
    assert [g["met"] for g in goal_rows(figures) if "memory" in g["what"]] == [True, False]
    assert [g["met"] for g in goal_rows(figures) if "--envs 1" in g["what"]] == [True]
    assert [g["met"] for g in goal_rows(figures) if "histogram" in g["what"]] == [False]  # 0.7x, the goal 0.8x


def test_the_paper_run_benchmark_times_the_readme_command_against_its_native_floor(tmp_path):
    from benchmarks.paper_run import paper_run

    figures = paper_run(6, "2", tmp_path / "run", sample=8)
    assert figures["command"].startswith("pursuit-physics train --map paper --episodes 6 --envs 64")
    assert (tmp_path / "run" / "metrics.csv").read_text().count("\n") == 7  # the header and every episode
    assert 0 < figures["native_cpu_s"] and figures["wall_over_floor"] > 1.0
    assert figures["env_steps"] > 0 and figures["threads"] == 2 and 0.0 <= figures["stolen"] <= 1.0


def test_the_paper_run_benchmark_times_a_tracker_arm_apart_from_the_targets(tmp_path):
    from benchmarks.paper_run import paper_run
    from pursuit_physics.analysis import docs

    figures = paper_run(4, "1", tmp_path / "run", sample=4, tracker="histogram")
    assert figures["command"].endswith("--workers 1 --tracker histogram") and figures["tracker"] == "histogram"
    assert figures["env_steps"] > 0 and figures["native_floor_s"] > 0
    folder = tmp_path / "docs" / "data" / "bench"
    folder.mkdir(parents=True)
    (folder / "bench.json").write_text(json.dumps({"goals": []}))
    (folder / "paper_run_histogram.json").write_text(json.dumps(figures))
    assert "paper-scale" not in docs.bench_table(tmp_path, "bench")  # timed, not judged against the goals


def test_the_first_command_benchmark_runs_the_readmes_first_command_without_the_install():
    from benchmarks.first_command import readme_first_command

    commands = readme_first_command()
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    first_line = readme.split("```bash\n", 1)[1].splitlines()[0]
    assert first_line.startswith("pip install . && ")
    assert [" ".join(c) for c in commands] == [part.strip() for part in first_line.split("&&")[1:]]
    assert commands[0][:2] == ["pursuit-physics", "train"]
