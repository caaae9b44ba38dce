"""CPU time of one PettingZoo step against the shared body-by-body pymunk floor, in one process.

On a shared machine wall time swings with other users' jobs; CPU time of this process swings
much less. Rounds interleave the floor (``benchmarks/pymunk_floor.py``'s world and loop)
with the env's step, so both see the same conditions, and the medians over rounds are
compared. ``--against CHECKOUT`` adds the step of another checkout of this repository (say a
``git worktree`` of an older commit), loaded under another package name, for a before/after
ratio of a change.

    python -m benchmarks.bench_step [--rounds 5] [--seconds 1.5] [--against ../old-checkout]
                                       [--trainer 64 256 --episodes 256 --workers 1 --run RUN --at 70000]

``--trainer`` adds the time per env-step of a training round at each K, interleaved too: CPU
time with one physics thread, wall time with ``--workers`` 2 or more (CPU time would add the
threads up); ``--run`` and ``--at`` continue a run's tables from a late episode. A checkout
from before the physics threads reads ``--workers`` as worker processes, which import
``pursuit_physics`` (this checkout).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import inspect
import math
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

clock = time.process_time


def floor_step(build: Any, seconds: float) -> float:
    """CPU microseconds per action of the shared floor's loop (the same body as its ``main``)."""
    space, bodies = build()
    n = 0
    start = clock()
    while clock() - start < seconds:
        for _ in range(100):
            w = 1.5707963 if n % 7 < 3 else 0.0
            for _ in range(10):
                for b in bodies:
                    a = b.angle
                    b.velocity = (math.cos(a), math.sin(a))
                    b.angular_velocity = w
                space.step(0.1)
            _poses = [(b.position.x, b.position.y, b.angle) for b in bodies]
            n += 1
    return (clock() - start) / n * 1e6


def env_step(package: str, seconds: float) -> float:
    """CPU microseconds per step of one env of ``package`` through the PettingZoo API, random actions."""
    env = importlib.import_module(f"{package}.env.parallel").PursuitEvasionEnv(map="paper")
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(6, size=(1_000_000, 2)).tolist()
    n = 0
    start = clock()
    while clock() - start < seconds:
        if not env.agents:
            env.reset()
        a = actions[n]
        env.step({"pursuer_0": a[0], "evader_0": a[1]})
        n += 1
    return (clock() - start) / n * 1e6


def trainer_step(package: str, k: int, episodes: int, workers: int = 1, run: Path | None = None, at: int = 0) -> float:
    """Microseconds per env-step of one training round of ``episodes`` episodes at K = ``k`` from
    seed 0 (the same games in every checkout whose results are the same): CPU time of this
    process with one physics thread, wall time with more (after a first round that starts them).
    With ``run``, the round continues that run's tables from episode ``at`` (the late phase)."""
    learning = importlib.import_module(f"{package}.learning")
    # checkouts before the game's settings were grouped take them flat in the constructor
    make = getattr(learning.TrainConfig, "make", learning.TrainConfig)
    config = make(map="paper", episodes=10**9, envs=k, workers=workers, checkpoint_every=10**9)
    timer = clock if workers == 1 else time.perf_counter
    with learning.Trainer(config) as trainer:
        if run is not None:
            read = learning.runs.read_checkpoint
            # checkouts before the learner seam read checkpoints against the Q-table shape
            legacy = "state_shape" in inspect.signature(read).parameters
            trainer.restore(read(run, trainer.state_shape) if legacy else read(run))
            trainer.episodes_done = at
        if workers > 1:
            trainer.run_round(k)
        steps = trainer.env_steps
        start = timer()
        trainer.run_round(episodes)
        return (timer() - start) / (trainer.env_steps - steps) * 1e6


def load_checkout(checkout: Path, folder: Path) -> str:
    """Copy another checkout's package (and its bundled maps) under the name ``pp_against``."""
    if not (checkout / "pursuit_physics" / "__init__.py").is_file():
        sys.exit(f"{checkout}: not a checkout of this repository (no pursuit_physics/__init__.py)")
    shutil.copytree(checkout / "pursuit_physics", folder / "pp_against")
    shutil.copytree(checkout / "maps", folder / "maps")
    package = folder / "pp_against"
    spec = importlib.util.spec_from_file_location(
        "pp_against", package / "__init__.py", submodule_search_locations=[str(package)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["pp_against"] = module  # its modules import each other by relative names
    spec.loader.exec_module(module)
    return "pp_against"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=1.5, help="CPU seconds per figure per round")
    parser.add_argument("--against", type=Path, help="another checkout to compare with")
    parser.add_argument(
        "--shared", type=Path, default=Path(__file__).resolve().parent, help="folder of pymunk_floor.py"
    )
    parser.add_argument(
        "--trainer",
        type=int,
        nargs="*",
        default=[],
        metavar="K",
        help="also time a training round on the paper map at each of these K",
    )
    parser.add_argument("--episodes", type=int, default=256, help="episodes of each --trainer round")
    parser.add_argument(
        "--workers", type=int, default=1, help="physics threads of the --trainer rounds (wall time when > 1)"
    )
    parser.add_argument("--run", type=Path, help="--trainer rounds continue this paper-map run's checkpoint ...")
    parser.add_argument("--at", type=int, default=0, help="... from this episode (its exploration rate)")
    args = parser.parse_args()
    floor = args.shared / "pymunk_floor.py"
    if not floor.is_file():
        sys.exit(f"{args.shared}: no pymunk_floor.py there (give --shared)")
    spec = importlib.util.spec_from_file_location("pymunk_floor", floor)
    floor_module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(floor_module)
    build = floor_module.build
    with tempfile.TemporaryDirectory() as tmp:
        packages = ["pursuit_physics"] + ([load_checkout(args.against.resolve(), Path(tmp))] if args.against else [])
        figures: dict[str, list[float]] = {"floor": [], **{p: [] for p in packages}}
        trainers: dict[tuple[str, int], list[float]] = {(p, k): [] for p in packages for k in args.trainer}
        for _ in range(args.rounds):
            figures["floor"].append(floor_step(build, args.seconds))
            for package in packages:
                figures[package].append(env_step(package, args.seconds))
            for k in args.trainer:
                for package in packages:
                    trainers[package, k].append(
                        trainer_step(package, k, args.episodes, args.workers, args.run, args.at)
                    )
    medians = {k: statistics.median(v) for k, v in figures.items()}
    floor = medians["floor"]
    print("| what | CPU us per action | ratio to the floor |")
    print("|---|---:|---:|")
    print(f"| shared body-by-body pymunk floor | {floor:.1f} | 1.00 |")
    ours = medians["pursuit_physics"]
    print(f"| PettingZoo step, this checkout | {ours:.1f} | {ours / floor:.2f} |")
    if args.against:
        against = medians["pp_against"]
        print(f"| PettingZoo step, {args.against} | {against:.1f} | {against / floor:.2f} |")
        print(f"\nthis checkout / {args.against}: {ours / against:.2f} of the time")
    if args.trainer:
        how = "one thread) | CPU" if args.workers == 1 else f"{args.workers} threads) | wall"
        print(f"\n| training round ({args.episodes} episodes, {how} us per env-step |", end="")
        print(" against / this |" if args.against else "")
        print("|---|---:|" + ("---:|" if args.against else ""))
        for k in args.trainer:
            this = statistics.median(trainers["pursuit_physics", k])
            row = f"| K={k}, this checkout | {this:.2f} |"
            if args.against:
                other = statistics.median(trainers["pp_against", k])
                row += f" {other / this:.2f} |\n| K={k}, {args.against} | {other:.2f} | |"
            print(row)


if __name__ == "__main__":
    main()
