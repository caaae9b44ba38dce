"""The paper's game by arm (a sweep's settings, such as ``--tracker none,histogram``), over seeds:
one Markdown table of the training windows, the greedy learned pair, what each side's learned
policy is worth and how exploitable it is, beside the paper's logged run.

Each cell is the mean over seeds with its 95% Student-t interval (a rate's clipped to
[0, 100%], a median's to [0, the episode limit]). Per trial:

* training: median steps and capture rate over the first 40% and the last 60% of the episodes
  (the paper's 0-40k and 40k-100k), the median of each tenth of the episodes, and the late
  stretches: runs of consecutive 101-episode windows after the exploration floor whose median is
  the episode limit (the arms race), and the late training rounds whose median is (the same
  whatever order a run lists its episodes in);
* the greedy learned pair (the trial's evaluation): its capture rate, and its deadlocks, the
  share of its episodes that reach the limit uncaught;
* each learned side's worth against the other side's frozen learned policy: the return the
  learned evader gains over a random evader (and the learned pursuer over a random pursuer);
* exploitability (a sweep run with ``--exploit-episodes``): the return a best response gains
  over the run's own agent of that side, and its capture rate.

    python -m pursuit_physics.analysis.arms_table [SWEEP ...] [--grid ARM=FILE ...] [--json]

``--json`` prints the per-trial figures the table is made from (``{"limit", "paper", "arms",
"grid"}``): the data file the docs keep under ``docs/data/`` for their tables (``python -m
pursuit_physics.analysis.docs``, generator ``arms-table``).

With several sweeps, each arm is named by its sweep folder (and its setting, where the sweep has
more than one): the arms of separate sweeps side by side.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from pursuit_physics.constants import PAPER_LOGGED_RUN, REPRODUCTION_GOALS
from pursuit_physics.learning import runs
from pursuit_physics.learning.config import EvalConfig
from pursuit_physics.learning.evaluate import find_evaluation
from pursuit_physics.learning.sweep import TRAINING_SPLIT, read_sweep, setting_name, training_figures
from pursuit_physics.stats import t_interval

from .late_training import WINDOW, late_rounds
from .paper_table import read_grid

ROWS = [
    ("median_steps_early", "median steps, training episodes 0-40%", "steps"),
    ("median_steps_late", "median steps, training episodes 40-100%", "steps"),
    ("capture_rate_early", "captured, training episodes 0-40%", "rate"),
    ("capture_rate_late", "captured, training episodes 40-100%", "rate"),
    ("late_stretches", "late stretches at the step limit (after the exploration floor)", "count"),
    ("late_windows", "late 101-episode windows at the step limit", "count"),
    ("late_rounds", "late training rounds whose median is the step limit", "count"),
    ("pair_capture_rate", "greedy learned pair: captured", "rate"),
    ("pair_deadlocks", "greedy learned pair: deadlocked (the step limit, uncaught)", "rate"),
    ("pursuer_vs_random", "learned pursuer vs random evader: captured", "rate"),
    (
        "evader_gain_over_random",
        "learned evader's return over a random evader's, against the learned pursuer",
        "return",
    ),
    (
        "pursuer_gain_over_random",
        "learned pursuer's return over a random pursuer's, against the learned evader",
        "return",
    ),
    ("exploit_evader_gain", "best-response pursuer's return gain against the frozen evader", "return"),
    ("exploit_evader_capture", "best-response pursuer against the frozen evader: captured", "rate"),
    ("exploit_pursuer_gain", "best-response evader's return gain against the frozen pursuer", "return"),
    ("exploit_pursuer_capture", "the frozen pursuer against a best-response evader: captured", "rate"),
    ("exploit_warm_evader_gain", "warm best-response pursuer's return gain against the frozen evader", "return"),
    ("exploit_warm_evader_capture", "warm best-response pursuer against the frozen evader: captured", "rate"),
    ("exploit_warm_pursuer_gain", "warm best-response evader's return gain against the frozen pursuer", "return"),
    ("exploit_warm_pursuer_capture", "the frozen pursuer against a warm best-response evader: captured", "rate"),
]
GRID_KEYS = {"capture_early": "capture_rate_early", "capture_late": "capture_rate_late"}
"""grid_paper_run.py's names for the training figures that differ from a sweep's"""


def _at_limit(steps: np.ndarray, start: int, limit: float) -> np.ndarray:
    """Whether each ``WINDOW``-episode window from episode ``start`` has ``limit`` as its median."""
    late = steps[start:]
    if len(late) < WINDOW:
        return np.zeros(0, dtype=bool)
    return np.median(np.lib.stride_tricks.sliding_window_view(late, WINDOW), axis=1) >= limit


def late_stretches(steps: np.ndarray, start: int, limit: float) -> int:
    """Runs of consecutive ``WINDOW``-episode windows from episode ``start`` whose median is ``limit``."""
    at_limit = _at_limit(steps, start, limit)
    return int(np.count_nonzero(np.diff(np.r_[0, at_limit.astype(np.int8)]) == 1))


def late_windows(steps: np.ndarray, start: int, limit: float) -> int:
    """The ``WINDOW``-episode windows from episode ``start`` whose median is ``limit``."""
    return int(np.count_nonzero(_at_limit(steps, start, limit)))


def tenth_medians(steps: np.ndarray) -> list[float]:
    """The median episode length of each tenth of a run's episodes (of the paper's 100,000:
    episodes 0-10,000, 10,000-20,000, ...), how the learning moves between the table's windows."""
    return [float(np.median(part)) for part in np.array_split(np.asarray(steps), 10) if len(part)]


def window_returns(metrics: dict[str, np.ndarray]) -> dict[str, float]:
    """The median return of each side's first seat over the same two windows as the training
    figures (the first 40% of the episodes and the rest): ``median_pursuer_return_early`` etc."""
    n = len(metrics["steps"])
    cut = int(round(TRAINING_SPLIT * n))
    out = {}
    for side in ("pursuer", "evader"):
        returns = metrics.get(f"{side}_0_return")
        if returns is None:
            continue
        for part, rows in (("early", slice(0, cut)), ("late", slice(cut, n))):
            window = returns[rows]
            out[f"median_{side}_return_{part}"] = float(np.median(window)) if len(window) else float("nan")
    return out


def _row(results: list[dict], pursuer: str, evader: str) -> dict:
    return next(r for r in results if (r["pursuer"], r["evader"]) == (pursuer, evader))


def trial_figures(folder: Path, eval_config: EvalConfig) -> dict[str, float]:
    """One trial's figures (those its folder has: a trial without exploit files has no exploit rows)."""
    saved = runs.read_config(folder)
    config = saved["config"]
    metrics = runs.read_metrics(folder)
    figures = training_figures(metrics)
    floor = int(round(config.epsilon_decay * config.episodes))
    figures["late_stretches"] = late_stretches(metrics["steps"], floor, float(config.game.max_steps))
    figures["late_windows"] = late_windows(metrics["steps"], floor, float(config.game.max_steps))
    figures["late_rounds"] = late_rounds(metrics["steps"], floor, float(config.game.max_steps), config.checkpoint_every)
    figures["tenth_medians"] = tenth_medians(metrics["steps"])
    figures |= window_returns(metrics)
    figures["episodes"] = float(len(metrics["steps"]))
    found = find_evaluation(folder, eval_config)
    if found is not None:
        results = json.loads(found.read_text())["results"]
        pair = _row(results, "learned", "learned")
        figures["pair_capture_rate"] = pair["capture_rate"]
        figures["pair_deadlocks"] = 1.0 - pair["capture_rate"]
        figures["pursuer_vs_random"] = _row(results, "learned", "random")["capture_rate"]
        figures["evader_gain_over_random"] = (
            pair["evader_return_mean"] - _row(results, "learned", "random")["evader_return_mean"]
        )
        figures["pursuer_gain_over_random"] = (
            pair["pursuer_return_mean"] - _row(results, "random", "learned")["pursuer_return_mean"]
        )
    for side in ("evader", "pursuer"):
        for kind in ("", "_warm"):
            path = folder / f"exploit_{side}{kind}.json"
            if path.is_file():
                result = json.loads(path.read_text())
                figures[f"exploit{kind}_{side}_gain"] = result["gain"]["return_mean"]
                figures[f"exploit{kind}_{side}_capture"] = result["best_response"]["capture_rate"]
    return figures


def interval(kind: str, values: list[float], limit: float) -> tuple[float, float, float]:
    """The mean of ``values`` (two or more) and its 95% Student-t interval, clipped to what a
    figure of ``kind`` can be: a rate to [0, 1], a median's steps to [0, ``limit``], a count to 0
    and up."""
    mean, (lo, hi), _ = t_interval(values)
    if kind == "rate":
        lo, hi = max(lo, 0.0), min(hi, 1.0)
    elif kind == "steps":
        lo, hi = max(lo, 0.0), min(hi, limit)
    elif kind == "count":
        lo = max(lo, 0.0)
    return mean, lo, hi


def cell(kind: str, values: list[float], limit: float) -> str:
    if not values:
        return ""
    if len(values) == 1:  # one seed gives no interval
        return f"{values[0]:g}" if kind == "count" else figure_text(kind, values[0])
    mean, lo, hi = interval(kind, values, limit)
    text = f"{figure_text(kind, mean)} ({figure_text(kind, lo, unit='')} to {figure_text(kind, hi, unit='')})"
    return text + (f"; by seed {', '.join(f'{v:g}' for v in values)}" if kind == "count" else "")


def figure_text(kind: str, value: float, unit: str = "%") -> str:
    """A figure of ``kind`` as the table shows it (a rate in percent, with ``unit``; a return signed)."""
    if kind == "rate":
        return f"{100 * value:.1f}{unit}"
    return f"{value:+.1f}" if kind == "return" else f"{value:.1f}"


def arms(sweep: Path) -> tuple[dict[str, list[dict[str, float]]], float, bool]:
    """Every arm's trial figures, by the arm's folder name, the episode limit, and whether every
    trial plays the paper's game."""
    description, trials = read_sweep(sweep)
    papers = True
    by_arm: dict[str, list[dict[str, float]]] = {}
    limit = 999.0
    for trial in trials:
        if not (trial.folder / runs.QTABLES).is_file():
            continue  # not finished yet
        eval_config = EvalConfig(episodes=description["eval_episodes"], seed=trial.seed, workers=1)
        by_arm.setdefault(setting_name(trial.setting), []).append(trial_figures(trial.folder, eval_config))
        config = runs.read_config(trial.folder)["config"]
        limit, papers = float(config.game.max_steps), papers and config.is_the_papers_game()
    return by_arm, limit, papers


def every_trial(trials: list[dict[str, float]], key: str) -> list[float]:
    """``key``'s figure of every trial, or none while some trial lacks it (a cell is over every
    seed its column names, never over the trials that happen to have finished a step)."""
    values = [t[key] for t in trials if key in t]
    return values if len(values) == len(trials) else []


def _seeds(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def table(
    by_arm: dict[str, list[dict[str, float]]], limit: float, grid: dict[str, list[dict]] | None = None, paper=True
) -> str:  # noqa: ANN001
    """The Markdown table; ``paper``: with the paper's logged run's column (for the paper's game)."""
    names = list(by_arm)
    grid = grid or {}
    head = ["", *(["paper's logged run"] if paper else []), *(f"{n} ({_seeds(len(by_arm[n]))})" for n in names)]
    head += [f"plain grid, {n} ({_seeds(len(v))})" for n, v in grid.items()]
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    for key, label, kind in ROWS:
        logged = PAPER_LOGGED_RUN.get(key)
        paper_cell = (
            []
            if not paper
            else [""]
            if logged is None
            else [f"{100 * logged:.0f}%" if kind == "rate" else f"{logged:.0f}"]
        )
        cells = [cell(kind, every_trial(by_arm[n], key), limit) for n in names]
        cells += [cell(kind, every_trial(runs_, key), limit) for runs_ in grid.values()]
        if any(cells):
            lines.append("| " + " | ".join([label, *paper_cell, *cells]) + " |")
    return "\n".join(lines)


SUMMARY_COLUMNS = [
    ("median_steps_late", "late median steps", "steps"),
    ("capture_rate_late", "late captured", "rate"),
    ("median_steps_early", "early median steps", "steps"),
    ("pair_deadlocks", "greedy pair deadlocked", "rate"),
    ("late_stretches", "late stretches at the limit", "count"),
]
"""The arms' summary's columns: the figures the reproduction's goals judge, and the early median"""


def summary_cell(kind: str, values: list[float], limit: float) -> str:
    """A summary cell: the mean with its interval, or the one value every seed gives."""
    if values and all(v == values[0] for v in values):
        return f"{values[0]:g}" if kind == "count" else figure_text(kind, values[0])
    return cell(kind, values, limit).split(";")[0]  # a count's seeds are in the arms table


def _goal(key: str, kind: str) -> str:
    if key not in REPRODUCTION_GOALS:
        return ""
    relation, bound = REPRODUCTION_GOALS[key]
    if kind == "count" and bound == 0:
        return "none"
    return f"{relation} {100 * bound:.0f}%" if kind == "rate" else f"{relation} {bound:g}"


def summary_table(arms: list[tuple[str, list[dict[str, float]]]], limit: float) -> str:
    """The arms one per row (``arms``: each arm's label and its trials' figures, in order) beside the
    paper's logged run and the reproduction's goals, in the columns of :data:`SUMMARY_COLUMNS`."""
    lines = [
        "| five seeds each | " + " | ".join(label for _, label, _ in SUMMARY_COLUMNS) + " |",
        "|---|" + "---:|" * len(SUMMARY_COLUMNS),
    ]
    logged = [
        "" if key not in PAPER_LOGGED_RUN else figure_text(kind, PAPER_LOGGED_RUN[key]).replace(".0", "")
        for key, _, kind in SUMMARY_COLUMNS
    ]
    lines.append("| the paper's logged run (one run) | " + " | ".join(logged) + " |")
    for label, trials in arms:
        cells = [summary_cell(kind, every_trial(trials, key), limit) for key, _, kind in SUMMARY_COLUMNS]
        lines.append(f"| {label} ({_seeds(len(trials))}) | " + " | ".join(cells) + " |")
    goals = [_goal(key, kind) for key, _, kind in SUMMARY_COLUMNS]
    lines.append("| goal, a reproduction that beats the logged run | " + " | ".join(goals) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "sweeps", nargs="*", metavar="[NAME=]SWEEP", help="sweep folders of the paper's game, one setting per arm; "
        "NAME= names the folder's arm (or, for several settings, prefixes theirs) in place of the folder's name"
    )  # fmt: skip
    parser.add_argument(
        "--grid", action="append", default=[], metavar="ARM=FILE", help="a plain-grid control's output "
        "(benchmarks.grid_paper_run), one per seed; repeatable"
    )  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print the per-trial figures instead of the table")
    parser.add_argument(
        "--keep", type=Path, metavar="FILE", help="an earlier --json output: its arms and grid controls that "
        "this call does not give are carried over unchanged (to re-run one sweep of several)"
    )  # fmt: skip
    args = parser.parse_args()
    if not args.sweeps and not args.grid and args.keep is None:
        sys.exit("give sweep folders, --grid outputs or both")
    by_arm, limit, papers = {}, 999.0, True  # the grid controls alone play the paper's game
    kept_grid: dict[str, list[dict]] = {}
    if args.keep is not None:
        try:
            kept = json.loads(args.keep.read_text())
            by_arm, kept_grid = dict(kept["arms"]), dict(kept["grid"])
            limit, papers = float(kept["limit"]), bool(kept["paper"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            sys.exit(f"{args.keep}: not an arms_table --json output ({type(exc).__name__}: {exc})")
    kept_limit = limit
    for item in args.sweeps:
        named, _, folder = item.rpartition("=")
        sweep = Path(folder)
        try:
            found, limit, sweep_papers = arms(sweep)
        except runs.RunError as exc:
            sys.exit(str(exc))
        if not found:
            sys.exit(f"{sweep}: no trial has finished yet")
        if args.keep is not None and limit != kept_limit:
            sys.exit(f"{sweep}: its episode limit {limit:g} is not {args.keep}'s {kept_limit:g}")
        papers = papers and sweep_papers
        for name, figures in found.items():
            if len(args.sweeps) > 1 or args.keep is not None or named:  # named as in a call with every sweep
                prefix = named or sweep.name
                name = prefix if len(found) == 1 else f"{prefix}, {name}"
            by_arm[name] = figures  # a kept arm keeps its place
    grid: dict[str, list[dict]] = {}
    for item in args.grid:
        arm, _, path = item.partition("=")
        try:
            (figures,) = read_grid([Path(path)])
        except ValueError as exc:
            sys.exit(str(exc))
        grid.setdefault(arm, []).append({GRID_KEYS.get(k, k): v for k, v in figures.items()})
    grid = {**kept_grid, **grid}
    if args.json:
        print(json.dumps({"limit": limit, "paper": papers, "arms": by_arm, "grid": grid}, indent=1))
        return
    print(table(by_arm, limit, grid, paper=papers))
    print(f"\n(training windows split at {TRAINING_SPLIT:.0%} of the episodes; 95% Student-t intervals over seeds)")


if __name__ == "__main__":
    main()
