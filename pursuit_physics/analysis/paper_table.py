"""The paper over seeds: one Markdown table of the paper's logged run, the plain-grid control and
a sweep of our paper-scale runs, each figure as the mean over seeds with a 95% Student-t
interval (a rate's interval clipped to [0, 100%], a median's to [0, 999 steps]).

    pursuit-physics sweep --out sweeps/paper --seeds 0-4 --map paper --episodes 100000 --envs 64
    for s in 0 1 2 3 4; do python -m benchmarks.grid_paper_run $s > grid-$s.json; done
    python -m pursuit_physics.analysis.paper_table sweeps/paper grid-*.json

The grid files are the one-line JSON outputs of ``benchmarks/grid_paper_run.py`` (the paper's
game on a grid, no physics, trained the paper's way); the control only trains, so its
evaluation cells are empty.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pursuit_physics.constants import (
    MAX_STEPS,
    PAPER_LOGGED_RUN,
)  # the paper's episode limit: a median's interval is clipped to it
from pursuit_physics.stats import t_interval

PAPER = PAPER_LOGGED_RUN
TRAINING_ROWS = [
    ("median_steps_early", "median steps, episodes 0-40k"),
    ("median_steps_late", "median steps, episodes 40k-100k"),
    ("capture_rate_early", "captured within 999 steps, episodes 0-40k"),
    ("capture_rate_late", "captured within 999 steps, episodes 40k-100k"),
]
GRID_KEYS = {
    "median_steps_early": "median_steps_early",
    "median_steps_late": "median_steps_late",
    "capture_rate_early": "capture_early",
    "capture_rate_late": "capture_late",
}


def cell(metric: str, mean: float, ci: list[float]) -> str:
    if metric.startswith("capture"):
        lo, hi = max(ci[0], 0.0), min(ci[1], 1.0)  # a rate's t interval clipped to [0, 1]
        return f"{100 * mean:.1f}% ({100 * lo:.1f} to {100 * hi:.1f})"
    return f"{mean:.1f} ({max(ci[0], 0.0):.1f} to {min(ci[1], MAX_STEPS):.1f})"


def read_grid(paths: list[Path]) -> list[dict]:
    """The grid control's runs: the last line of each ``grid_paper_run.py`` output (ValueError,
    naming the file, for one that is not)."""
    runs = []
    for path in paths:
        try:
            runs.append(json.loads(path.read_text(encoding="utf-8").strip().splitlines()[-1]))
        except (OSError, ValueError, IndexError) as exc:
            raise ValueError(f"{path}: not an output of grid_paper_run.py ({exc})") from None
    return runs


def table(summary: dict, grid: list[dict]) -> str:
    """The table of a sweep's ``summary.json`` (one setting) and the grid control's runs."""
    if len(summary["settings"]) != 1:
        raise ValueError(f"the table compares one setting, the sweep has {len(summary['settings'])}")
    ours = summary["settings"][0]
    training = {row["metric"]: row for row in ours["training"]}
    lines = [
        f"| | paper's logged run | plain grid, no physics ({len(grid)} seeds) "
        f"| ours, physics ({len(ours['seeds'])} seeds) |",
        "|---|---:|---:|---:|",
    ]
    for metric, label in TRAINING_ROWS:
        paper = f"{100 * PAPER[metric]:.0f}%" if metric.startswith("capture") else f"{PAPER[metric]:.0f}"
        control = ""
        if grid:
            mean, ci, _ = t_interval([g[GRID_KEYS[metric]] for g in grid])
            control = cell(metric, mean, ci)
        row = training[metric]
        lines.append(f"| {label} | {paper} | {control} | {cell(metric, row['mean'], row['ci'])} |")
    for row in ours["metrics"]:
        if row["metric"] in ("capture_rate", "median_steps"):
            what = "captured" if row["metric"] == "capture_rate" else "median steps"
            label = f"eval, {row['pursuer']} pursuer vs {row['evader']} evader: {what}"
            lines.append(f"| {label} | | | {cell(row['metric'], row['mean'], row['ci'])} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="a sweep folder of paper-scale runs (one setting)")
    parser.add_argument("grid", type=Path, nargs="*", help="grid_paper_run.py outputs, one per seed")
    args = parser.parse_args()
    try:
        summary = json.loads((args.sweep / "summary.json").read_text())
    except (OSError, ValueError) as exc:
        sys.exit(f"{args.sweep / 'summary.json'}: cannot read the sweep's summary ({exc})")
    try:
        grid = read_grid(args.grid)
    except ValueError as exc:
        sys.exit(str(exc))
    try:
        print(table(summary, grid))
    except (KeyError, TypeError, ValueError) as exc:
        sys.exit(f"{args.sweep}: {exc}")


if __name__ == "__main__":
    main()
