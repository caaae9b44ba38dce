"""The README's first command as a new user meets it: cold (numba compiling), then warm.

Each round runs the README's first command (the first line of its first bash block, without the
``pip install``) twice, each time in a fresh working folder: first with an empty
``NUMBA_CACHE_DIR``, then with the cache that run left. The difference is what compiling the
kernels costs a first run. The package is this checkout's (``PYTHONPATH``), whatever is installed.

    python -m benchmarks.first_command [--rounds 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.measures import provenance

ROOT = Path(__file__).resolve().parents[1]


def readme_first_command(readme: Path = ROOT / "README.md") -> list[list[str]]:
    """The commands of the README's first command, in order, as argument lists (the install left out)."""
    text = readme.read_text(encoding="utf-8")
    start = text.index("```bash\n") + len("```bash\n")
    line = text[start:].splitlines()[0]
    commands = [shlex.split(part) for part in line.split("&&")]
    return [c for c in commands if c and c[:2] != ["pip", "install"]]


def _run(commands: list[list[str]], cache: str) -> float:
    """Seconds to run ``commands`` one after the other in a fresh folder with numba's cache at ``cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        for command in commands:
            argv = command
            if command[0] == "pursuit-physics":  # the console script, by this interpreter: the checkout runs
                argv = [sys.executable, "-m", "pursuit_physics.cli", *command[1:]]
            subprocess.run(argv, cwd=folder, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="cold and warm pairs (default 3)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    commands = readme_first_command()
    rounds = []
    for _ in range(max(1, args.rounds)):
        with tempfile.TemporaryDirectory() as cache:
            cold = _run(commands, cache)
            warm = _run(commands, cache)
        rounds.append({"cold_s": round(cold, 2), "warm_s": round(warm, 2), "compile_s": round(cold - warm, 2)})
        if not args.json:
            print(f"cold {cold:.1f} s, warm {warm:.1f} s: {cold - warm:.1f} s of compiling", flush=True)
    figures = {
        "commands": [shlex.join(c) for c in commands],
        "rounds": rounds,
        **{f"{k}_median": statistics.median(r[k] for r in rounds) for k in ("cold_s", "warm_s", "compile_s")},
        "measured": provenance(),
    }
    if args.json:
        print(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
