"""What a tracker costs per step: its predict and measure alone, and the trainer with it.

For each tracker, at K = 1 and 64 games on the map: microseconds per game-step of the tracker's
own work (its ``predict`` and ``measure`` on the step's view, as the game calls them), and the
batched trainer's env-steps/s at K = 64 with the tracker over the same trainer without one, all
measured in this one command.

    python -m benchmarks.bench_tracking [--map paper] [--seconds 3] [--rounds 3] [--json]
"""

from __future__ import annotations

import argparse
import json

from benchmarks.measures import print_rows, tracking_figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="paper")
    parser.add_argument("--seconds", type=float, default=3.0, help="measuring time per figure")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the trainer figures (medians)")
    parser.add_argument("--json", action="store_true", help="print machine-readable figures")
    args = parser.parse_args()
    figures = tracking_figures(args.map, args.seconds, args.rounds)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"map {args.map}, {args.seconds:g} s per figure, all in one command\n")
    print("| what | figure | ratio |\n|---|---:|---:|")
    print_rows(figures)


if __name__ == "__main__":
    main()
