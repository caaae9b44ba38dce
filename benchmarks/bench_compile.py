"""Cold-start compile time of the numba kernels: what a first run pays before numba's cache holds them.

Each round runs a fresh process with an empty ``NUMBA_CACHE_DIR`` that imports the package, trains a
few tabular episodes (the discretization, the rewards and the tabular learner: what the README's
first command compiles), then steps an env with each bundled tracker and with the lidar observation
(the kernels a run compiles only when it uses them). A last process repeats all of it with the cache
the round left, which is what every later run pays.

    python -m benchmarks.bench_compile [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile

PHASES = r"""
import json, pathlib, tempfile, time
t0 = time.perf_counter()
import pursuit_physics as pp
from pursuit_physics.learning import TrainConfig, train
t1 = time.perf_counter()
train(TrainConfig.make(map="small", episodes=4, envs=2, max_steps=40), pathlib.Path(tempfile.mkdtemp()) / "run",
      progress=False)
t2 = time.perf_counter()
for kwargs in ({"tracker": "histogram"}, {"tracker": "kalman"}, {"tracker": "oracle"}, {"observation": "lidar"}):
    env = pp.PursuitEvasionEnv(map="small", **kwargs)
    env.reset(seed=0)
    for _ in range(3):
        env.step({a: 0 for a in env.agents})
t3 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "tabular": t2 - t1, "trackers_lidar": t3 - t2, "total": t3 - t0}))
"""


def run_once(cache: str | None) -> dict[str, float]:
    """The phases' wall times in a fresh process with numba's cache in ``cache`` (None: the usual one)."""
    env = dict(os.environ) if cache is None else {**os.environ, "NUMBA_CACHE_DIR": cache}
    out = subprocess.run([sys.executable, "-c", PHASES], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="cold processes, each with an empty cache")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1, got {args.rounds}")
    if os.environ.get("NUMBA_DISABLE_JIT") == "1":
        parser.error("NUMBA_DISABLE_JIT=1 compiles nothing: unset it to time the compile")
    cold, warm = [], None
    for i in range(args.rounds):
        cache = tempfile.mkdtemp(prefix="numba-cache-")
        try:
            cold.append(run_once(cache))
            if i == args.rounds - 1:  # the one warm process, with the cache the last round left
                warm = run_once(cache)
        finally:
            shutil.rmtree(cache, ignore_errors=True)
    print(f"| phase | cold, {args.rounds} runs (s) | with the cache (s) |")
    print("|---|---:|---:|")
    for phase in ("import", "tabular", "trackers_lidar", "total"):
        values = [c[phase] for c in cold]
        print(
            f"| {phase} | {min(values):.1f}-{max(values):.1f} (median {statistics.median(values):.1f}) "
            f"| {warm[phase]:.1f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
