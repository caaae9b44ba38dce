"""The late phase of training, seed by seed: does the pursuer's advantage hold once exploration
reaches its floor, or do stretches of long episodes come back (an arms race)?

For each run folder (or every trial of a sweep folder) prints the median episode length of
each block of episodes after the exploration floor, the largest 101-episode rolling median
in that phase (the paper's figures smooth over about that many episodes), and how many of
those 101-episode windows have the step limit as their median (more than half of their
episodes uncaptured), and how many training rounds (``checkpoint_every`` episodes) do: a round's
episodes are the same whatever order a run lists them in.

    python -m pursuit_physics.analysis.late_training SWEEP_OR_RUN [...] [--from 50000] [--block 10000]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

WINDOW = 101


def run_folders(paths: list[Path]) -> list[Path]:
    """The run folders among ``paths``, a sweep folder standing for every trial in it."""
    out = []
    for path in paths:
        if (path / "metrics.csv").is_file():
            out.append(path)
        else:
            found = sorted(p.parent for p in path.glob("*/seed-*/metrics.csv"))
            if not found:
                sys.exit(f"{path}: neither a run folder nor a sweep folder (no metrics.csv)")
            out += found
    return out


def late_rounds(steps: np.ndarray, start: int, limit: float, round_size: int) -> int:
    """Training rounds (``round_size`` episodes) wholly from episode ``start`` whose median is ``limit``:
    unlike a window's, a round's median does not depend on the order its episodes are listed in (a
    run listed them as they ended before it listed them as they began)."""
    first = -(-start // round_size) * round_size
    n = (len(steps) - first) // round_size
    if n <= 0:
        return 0
    medians = np.median(steps[first : first + n * round_size].reshape(n, round_size), axis=1)
    return int(np.count_nonzero(medians >= limit))


def _round_size(folder: Path) -> int:
    """The run's training round (``checkpoint_every`` episodes), 1000 where its config says none."""
    try:
        return int(json.loads((folder / "config.json").read_text(encoding="utf-8"))["config"]["checkpoint_every"])
    except (OSError, ValueError, KeyError, TypeError):
        return 1000


def late_phase(folder: Path, start: int, block: int) -> dict:
    with open(folder / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    steps = np.array([float(r["steps"]) for r in rows])
    epsilon = np.array([float(r["epsilon"]) for r in rows])
    limit = steps.max()
    round_size = _round_size(folder)
    late = steps[start:]
    if len(late) < WINDOW:
        sys.exit(f"{folder}: fewer than {start + WINDOW} episodes")
    rolling = np.median(np.lib.stride_tricks.sliding_window_view(late, WINDOW), axis=1)
    blocks = [float(np.median(late[i : i + block])) for i in range(0, len(late), block)]
    at_limit = rolling >= limit
    # Stretches of consecutive windows at the limit, as (first, last) episodes of their centres.
    edges = np.flatnonzero(np.diff(np.r_[0, at_limit.astype(np.int8), 0]))
    centre = start + WINDOW // 2
    stretches = [(int(a) + centre, int(b) - 1 + centre) for a, b in zip(edges[::2], edges[1::2], strict=True)]
    rounds_at_limit = late_rounds(steps, start, limit, round_size)
    return {
        "run": str(folder),
        "listed_as_they_began": bool(np.all(np.diff(epsilon) <= 1e-9)),
        "rounds_at_limit": rounds_at_limit,
        "round_size": round_size,
        "block_medians": blocks,
        "max_rolling_median": float(rolling.max()),
        "episodes_at_limit": int(at_limit.sum()),
        "stretches": stretches,
        "limit": limit,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", type=Path)
    parser.add_argument("--from", dest="start", type=int, default=50_000, help="first episode of the late phase")
    parser.add_argument("--block", type=int, default=10_000, help="episodes per block median")
    args = parser.parse_args()
    for folder in run_folders(args.paths):
        phase = late_phase(folder, args.start, args.block)
        blocks = " ".join(f"{m:.0f}" for m in phase["block_medians"])
        print(
            f"{phase['run']}: block medians {blocks}; largest {WINDOW}-episode median "
            f"{phase['max_rolling_median']:.0f}; windows at the {phase['limit']:.0f}-step limit: "
            f"{phase['episodes_at_limit']} in {len(phase['stretches'])} stretches, in thousands of episodes: "
            + (", ".join(str(k) for k in sorted({e // 1000 for pair in phase["stretches"] for e in pair})) or "none")
            + f"; rounds of {phase['round_size']} episodes whose median is the limit: {phase['rounds_at_limit']}"
            + (
                ""
                if phase["listed_as_they_began"]
                else " (episodes listed as they ended: the windows at each round's end hold its longest episodes)"
            )
        )


if __name__ == "__main__":
    main()
