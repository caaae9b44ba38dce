"""Benchmark: the paper-scale run, the README's command, timed against its own native floor.

Runs ``pursuit-physics train --map paper --episodes 100000 --envs 64`` (the README's command, in
this process, through the same entry point) and gives its wall time and the wall time over its
native floor on the machine's cores: what the run would take if nothing but the physics ran, on
every core. The trainer's compiled round steps the spaces inside its own call, where they cannot
be timed apart, so the floor is the run's env-steps times the native CPU-seconds per env-step of a
sample: the same game's first ``--sample`` episodes played by the Python loop with every native
step timed (a step's physics costs the same early and late: two robots, ten substeps). It also
says how many physics threads the run used (``auto`` picks them from the idle cores when the run
starts) and how much of the machine's CPU time the host stole while it ran.

    python -m benchmarks.paper_run [--episodes 100000] [--workers auto] [--sample 2000] [--tracker none]
        [--out FOLDER] [--json]

The targets: at most 5 minutes on an idle 2-core machine, and at most 1.5 x the floor.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.measures import provenance, trainer_native_share
from pursuit_physics.cli import main as cli
from pursuit_physics.learning import TrainConfig, runs
from pursuit_physics.world import resolve_workers, testing, usable_cores


def cpu_ticks() -> tuple[int, int]:
    """The machine's stolen and total CPU ticks so far (from ``/proc/stat``; zeros elsewhere)."""
    try:
        with open("/proc/stat", encoding="ascii") as f:
            fields = [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return fields[7], sum(fields[:8])


def native_seconds_per_step(sample: int, tracker: str = "none") -> float:
    """Native CPU-seconds per env-step of the paper game's first ``sample`` episodes at K=64."""
    config = TrainConfig.make(map="paper", envs=64, workers=1, tracker=tracker)
    speed, share = trainer_native_share(config, sample)
    return share / speed  # (native s / wall s) / (env-steps / wall s)


def paper_run(episodes: int, workers: str, out: Path, sample: int = 2000, tracker: str = "none") -> dict:
    """Train the README's paper-scale run into ``out`` (with ``tracker``: the paper page's tracker
    arm's training); its wall time, native floor and ratio (see the module), the physics threads it
    used and the share of the machine's CPU time the host stole meanwhile (a virtual machine's cores
    may be busy elsewhere)."""
    command = ["train", "--map", "paper", "--episodes", str(episodes), "--envs", "64", "--workers", workers]
    if tracker != "none":
        command += ["--tracker", tracker]
    steal0, total0 = cpu_ticks()
    start = time.perf_counter()
    with contextlib.redirect_stdout(sys.stderr):  # --json's standard output holds the JSON alone
        code = cli([*command, "--out", str(out), "--quiet"])
    wall = time.perf_counter() - start
    steal1, total1 = cpu_ticks()
    if code != 0:
        raise SystemExit(f"the run failed (exit {code})")
    threads = testing.physics_threads() if workers == "auto" else resolve_workers(workers, 64)
    cores = usable_cores()
    rows = runs.read_metrics(out)
    native = native_seconds_per_step(sample, tracker) * int(rows["steps"].sum())
    floor = native / cores
    return {
        "command": "pursuit-physics " + " ".join(command),
        "tracker": tracker,
        "episodes": episodes,
        "threads": threads,
        "stolen": round((steal1 - steal0) / max(1, total1 - total0), 3),
        "cores": cores,
        "env_steps": int(rows["steps"].sum()),
        "wall_s": round(wall, 3),
        "native_sample_episodes": sample,
        "native_cpu_s": round(native, 3),
        "native_floor_s": round(floor, 3),
        "wall_over_floor": round(wall / floor, 2),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100_000)
    parser.add_argument("--workers", default="auto", help="physics threads (default auto, as the README's command)")
    parser.add_argument("--sample", type=int, default=2000, help="episodes of the native sample (default 2000)")
    parser.add_argument("--tracker", default="none", help="the run's tracker (default none, as the README's command)")
    parser.add_argument("--out", type=Path, help="the run folder (default: a temporary one, removed)")
    parser.add_argument("--json", action="store_true", help="print machine-readable figures")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        figures = paper_run(args.episodes, args.workers, args.out or Path(scratch) / "run", args.sample, args.tracker)
    figures["measured"] = provenance()
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    minutes, seconds = divmod(figures["wall_s"], 60)
    print(
        f"{figures['command']}: {int(minutes)} min {seconds:.0f} s for {figures['env_steps']:,} env-steps; "
        f"native physics {figures['native_cpu_s']:.0f} CPU-s, a floor of {figures['native_floor_s']:.0f} s "
        f"on {figures['cores']} cores: {figures['wall_over_floor']:.2f} x the floor; {figures['threads']} physics "
        f"thread(s); the host stole {figures['stolen']:.0%} of the machine's CPU time meanwhile"
    )


if __name__ == "__main__":
    main()
