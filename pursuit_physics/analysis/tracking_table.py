"""Trackers judged by learning: one Markdown table per sweep over ``--tracker``, each figure the mean
over seeds with a 95% Student-t interval.

    pursuit-physics sweep --out sweeps/track --seeds 0-4 --map paper --evader-policy random \\
        --episodes 10000 --lr 0.1 --envs 64 --tracker none,histogram,kalman,oracle --eval-episodes 500
    python -m pursuit_physics.analysis.tracking_table sweeps/track [more sweeps]

Per tracker: the greedy learned pursuer against a random evader (capture rate within 999 steps,
median steps, and that median over the no-tracker arm's); where the evaders learned too, the
greedy learned pair's deadlock rate (episodes that reach 999 steps uncaught); and where the trial
folders hold ``exploit_pursuer.json`` (``pursuit-physics exploit RUN --against pursuer``), the
capture rate of the frozen learned pursuer against its best-response evader.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from pursuit_physics.analysis import finished_sweeps
from pursuit_physics.stats import t_interval


def _metric(setting: dict[str, Any], pursuer: str, evader: str, name: str) -> dict[str, Any] | None:
    for m in setting["metrics"]:
        if m["pursuer"] == pursuer and m["evader"] == evader and m["metric"] == name:
            return m
    return None


def _cell(mean: float, ci: list[float], percent: bool = False, clip: tuple[float, float] | None = None) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return ""
    lo, hi = ci
    if clip:
        lo, hi = max(lo, clip[0]), min(hi, clip[1])
    if percent:
        return f"{100 * mean:.1f}% ({100 * lo:.1f}-{100 * hi:.1f})"
    return f"{mean:.1f} ({lo:.1f}-{hi:.1f})"


def _exploit(sweep: Path, setting: dict[str, Any]) -> tuple[float, list[float], int] | None:
    rates = []
    for seed in setting["seeds"]:
        path = sweep / setting["folder"] / f"seed-{seed}" / "exploit_pursuer.json"
        if path.is_file():
            rates.append(json.loads(path.read_text())["best_response"]["capture_rate"])
    if not rates:
        return None
    mean, ci, n = t_interval(rates)
    return mean, list(ci), n


def table(sweep: Path) -> str:
    """The Markdown table of one sweep's ``summary.json``."""
    summary = json.loads((sweep / "summary.json").read_text())
    settings = summary["settings"]
    base = next((s for s in settings if s["setting"].get("tracker", "none") == "none"), None)
    base_steps = _metric(base, "learned", "random", "median_steps") if base else None
    both = any(_metric(s, "learned", "learned", "capture_rate") for s in settings)
    header = ["tracker", "seeds", "capture vs random", "median steps vs random", "over no tracker"]
    if both:
        header.append("learned pair deadlocks")
    exploits = {id(s): _exploit(sweep, s) for s in settings}
    if any(exploits.values()):
        header.append("capture vs best-response evader")
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" + "---:|" * (len(header) - 1)]
    for s in settings:
        capture = _metric(s, "learned", "random", "capture_rate")
        steps = _metric(s, "learned", "random", "median_steps")
        cells = [s["setting"].get("tracker", "none"), str(len(s["seeds"]))]
        cells.append(_cell(capture["mean"], capture["ci"], percent=True, clip=(0, 1)) if capture else "")
        cells.append(_cell(steps["mean"], steps["ci"], clip=(0, 999)) if steps else "")
        ratio = steps["mean"] / base_steps["mean"] if steps and base_steps and base_steps["mean"] else float("nan")
        cells.append("" if math.isnan(ratio) else f"{ratio:.2f}")
        if both:
            pair = _metric(s, "learned", "learned", "capture_rate")
            cells.append(
                _cell(1 - pair["mean"], [1 - pair["ci"][1], 1 - pair["ci"][0]], percent=True, clip=(0, 1))
                if pair
                else ""
            )
        if any(exploits.values()):
            e = exploits[id(s)]
            cells.append(f"{_cell(e[0], e[1], percent=True, clip=(0, 1))}, {e[2]} seeds" if e else "")
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    sweeps = finished_sweeps(__doc__.splitlines()[0], argv)
    if sweeps is None:
        return 1
    for sweep in sweeps:
        print(f"**{sweep.name}**\n")
        print(table(sweep))
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
