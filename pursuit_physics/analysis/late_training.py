"""The late phase of training, seed by seed: does the pursuer's advantage hold once exploration
reaches its floor, or do stretches of long episodes come back (an arms race)?

For each run folder (or every trial of a sweep folder) prints the median episode length of
each block of episodes after the exploration floor, the largest 101-episode rolling median
in that phase (the paper's figures smooth over about that many episodes), and how many of
those 101-episode windows have the step limit as their median (more than half of their
episodes uncaptured).

    python -m pursuit_physics.analysis.late_training SWEEP_OR_RUN [...] [--from 50000] [--block 10000]
"""

from __future__ import annotations

import argparse
import csv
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


def late_phase(folder: Path, start: int, block: int) -> dict:
    with open(folder / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    steps = np.array([float(r["steps"]) for r in rows])
    limit = steps.max()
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
    return {
        "run": str(folder),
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
        )


if __name__ == "__main__":
    main()
