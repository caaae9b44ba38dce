"""The docs' figures, made from the committed result files under ``docs/data/``: one source for each.

A table or a figure in a page (``README.md``, ``docs/*.md``) that comes from data is marked by two
HTML comments, invisible on GitHub and on the site::

    <!-- data: quickstart-eval -->
    ```
    | pursuer | evader | ...
    ```
    <!-- /data -->

    a median <!-- data: eval quickstart learned random median_steps -->15<!-- /data --> steps

The first words name a generator below, the rest are its arguments; it reads its files from
``docs/data/`` and returns the text between the comments. When a measurement is redone, its data
file is replaced (a run's ``eval.json``, a sweep's ``summary.json``, ...) and ``--write`` rewrites
every page from it; ``--check`` (in ``.ci/run`` and the suite) fails naming each page, line and
figure that differs from its data.

    python -m pursuit_physics.analysis.docs --check
    python -m pursuit_physics.analysis.docs --write
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pursuit_physics.analysis import bench_tables
from pursuit_physics.files import atomic_write
from pursuit_physics.learning.evaluate import result_cells, results_table

__all__ = ["GENERATORS", "DataError", "Figure", "check", "figures", "main", "pages", "write"]

DATA = Path("docs") / "data"
_MARK = re.compile(r"<!-- data: (?P<name>[^>]*?) -->(?P<body>.*?)<!-- /data -->", re.DOTALL)


class DataError(Exception):
    """A marked figure whose generator or data file is missing or malformed (one line). Not a
    ValueError, so that a generator's own message passes its handlers for malformed data unwrapped."""


@dataclass(frozen=True)
class Figure:
    """One marked figure of a page."""

    page: Path
    line: int
    name: str
    text: str
    """what the page holds between the comments"""
    start: int
    end: int


def _json(root: Path, path: str) -> Any:
    file = root / DATA / path
    try:
        return json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{file.relative_to(root)}: no such data file") from None
    except (OSError, ValueError) as exc:
        raise DataError(f"{file.relative_to(root)}: not JSON ({exc})"[:200]) from None


def _eval_results(root: Path, run: str) -> list[dict[str, Any]]:
    data = _json(root, f"{run}/eval.json")
    if not isinstance(data, dict) or not isinstance(data.get("results"), list):
        raise DataError(f"{DATA / run / 'eval.json'}: not an eval.json (no results)")
    return data["results"]


def eval_table(root: Path, run: str, form: str = "fenced") -> str:
    """``eval``'s printed table of the run's evaluation (``docs/data/RUN/eval.json``): ``fenced`` as
    the terminal shows it, ``markdown`` a page's table, ``learned`` that table's pairings with a
    learned side only."""
    results = _eval_results(root, run)
    if form == "fenced":
        return f"```\n{results_table(results)}\n```"
    if form == "learned":
        return results_table([r for r in results if "learned" in (r.get("pursuer"), r.get("evader"))])
    if form != "markdown":
        raise DataError(f"eval-table form {form!r}: expected fenced, markdown or learned")
    return results_table(results)


_EVAL_CELLS = {
    "capture_rate": 3,
    "median_steps": None,
    "median_steps_ci": None,
    "pursuer_return": 5,
    "evader_return": 6,
}


def eval_figure(root: Path, run: str, pursuer: str, evader: str, field: str) -> str:
    """One figure of one pairing of a run's evaluation, as ``eval`` prints it: ``capture_rate``,
    ``median_steps``, ``median_steps_ci`` (``lo-hi``), ``pursuer_return`` or ``evader_return``."""
    if field not in _EVAL_CELLS:
        raise DataError(f"eval figure {field!r}: expected one of {', '.join(_EVAL_CELLS)}")
    for result in _eval_results(root, run):
        if (result["pursuer"], result["evader"]) == (pursuer, evader):
            cells = result_cells(result)
            median, _, interval = cells[4].partition(" (")  # "15 (15-16)", as eval prints it
            if field == "median_steps":
                return median
            if field == "median_steps_ci":
                return interval.rstrip(")")
            return cells[_EVAL_CELLS[field]]
    raise DataError(f"{DATA / run / 'eval.json'}: no pairing {pursuer} vs {evader}")


def _minutes(seconds: float) -> str:
    minutes, rest = divmod(round(seconds), 60)
    return f"{minutes} min {rest} s"


def bench_table(root: Path, folder: str) -> str:
    """The targets of ``benchmarks.bench --json`` (``docs/data/FOLDER/bench.json``) and of each
    ``benchmarks.paper_run --json`` (``paper_run*.json``, where there are some): figure, goal, met."""
    bench = _json(root, f"{folder}/bench.json")
    lines = ["| target | threads | now | goal | met |", "|---|---:|---:|---:|:---:|"]
    for goal in bench.get("goals", []):
        now = f"{goal['now']:.0f} MB" if "MB" in goal["goal"] else f"{goal['now']:.2f}x"
        lines.append(
            f"| {goal['what']} | {goal['threads']} | {now} | {goal['goal']} | {'yes' if goal['met'] else 'no'} |"
        )
    for path in sorted((root / DATA / folder).glob("paper_run*.json")):
        run = _json(root, f"{folder}/{path.name}")
        if run.get("tracker", "none") != "none":  # a tracker arm's run: timed, not a target
            continue
        chosen = "--workers" in run.get("measured", {}).get("command", "")  # else the README's command: auto
        threads = run["threads"] if chosen else f"auto ({run['threads']})"
        what = (
            f"the paper-scale run, --workers {run['threads']}"
            if chosen
            else "the paper-scale run, the README's command"
        )
        wall, ratio = run["wall_s"], run["wall_over_floor"]
        met_wall, met_ratio = "yes" if wall <= 300 else "no", "yes" if ratio <= 1.5 else "no"
        lines.append(f"| {what} | {threads} | {_minutes(wall)} | <= 5 min | {met_wall} |")
        lines.append(f"| {what}, over its native floor | {threads} | {ratio:.2f}x | <= 1.5x | {met_ratio} |")
    return "\n".join(lines)


def measured(root: Path, path: str) -> str:
    """Where a benchmark's data file says it ran: its date, commit, machine and command."""
    where = _json(root, path).get("measured")
    if not isinstance(where, dict):
        raise DataError(f"{DATA / path}: no 'measured' record (date, commit, machine, command)")
    machine = f"{where['cores']} cores of {where['cpu']}"
    return f"on {where['date']} at commit {where['commit']} on {machine}: `{where['command']}`"


def paper_run_figure(root: Path, folder: str, field: str, name: str = "paper_run") -> str:
    """One figure of ``docs/data/FOLDER/NAME.json`` (``paper_run`` by default): ``wall`` (minutes and
    seconds), ``ratio`` (over the native floor), ``floor`` (seconds), ``native`` (CPU-seconds),
    ``threads`` or ``env_steps``."""
    run = _json(root, f"{folder}/{name}.json")
    values = {
        "wall": lambda: _minutes(run["wall_s"]),
        "ratio": lambda: f"{run['wall_over_floor']:.2f}x",
        "floor": lambda: f"{run['native_floor_s']:.0f} s",
        "native": lambda: f"{run['native_cpu_s']:.0f} CPU-seconds",
        "threads": lambda: str(run["threads"]),
        "env_steps": lambda: f"{run['env_steps']:,}",
    }
    if field not in values:
        raise DataError(f"paper-run figure {field!r}: expected one of {', '.join(values)}")
    return values[field]()


def first_command_figure(root: Path, folder: str, field: str) -> str:
    """One figure of ``docs/data/FOLDER/first_command.json`` (``benchmarks.first_command --json``):
    ``compile``, ``warm`` or ``cold`` (the range over its rounds, in seconds, and the median)."""
    run = _json(root, f"{folder}/first_command.json")
    if field not in ("compile", "warm", "cold"):
        raise DataError(f"first-command figure {field!r}: expected one of compile, warm, cold")
    values = [r[f"{field}_s"] for r in run.get("rounds", [])]
    if not values:
        raise DataError(f"{DATA / folder / 'first_command.json'}: no rounds")
    low, high = f"{min(values):.0f}", f"{max(values):.0f}"
    if low == high:  # every round within the same second
        return f"{low} s (each of {len(values)} runs)"
    return f"{low}-{high} s (median {run[f'{field}_s_median']:.0f} s)"


def bench_trainer(root: Path, folder: str, envs: str, workers: str) -> str:
    """The trainer's speed over the grid reference at K = ``envs`` with ``workers`` threads, from
    ``docs/data/FOLDER/bench.json`` (``1.02x``)."""
    bench = _json(root, f"{folder}/bench.json")
    for row in bench.get("trainer", []):
        if str(row["envs"]) == envs and str(row["workers"]) == workers and not row["competing_load"]:
            return f"{row['over_grid_reference']:.2f}x"
    raise DataError(f"{DATA / folder / 'bench.json'}: no trainer row at K={envs} with {workers} thread(s)")


_BENCH_VALUES: dict[str, tuple[str, str | Callable[[Any], str]]] = {
    "pettingzoo_us": ("pettingzoo_us_per_step", "{:.0f} us"),
    "pettingzoo_over_floor": ("pettingzoo_over_shared_floor", "{:.2f}x"),
    "pettingzoo_over_own_floor": ("pettingzoo_over_body_by_body", "{:.2f}x"),
    "peak_mb": ("training_peak_rss_mb_k256", "{:.0f} MB"),
    "grid_reference": ("shared_grid_reference_steps_per_s", "{:,} env-steps/s"),
    "native_share_64": ("trainer_native_share.64.native_share", "{:.0%}"),
    "native_share_256": ("trainer_native_share.256.native_share", "{:.0%}"),
    "k256_over_native": ("trainer_k256_over_native_physics", "{:.2f}x"),
    "histogram_us_k64": ("tracking.trackers.tracker=histogram.us_per_game_step_k64", "{:.2f} us"),
    # the trainer's env-steps/s of 64 games as microseconds per game-step
    "no_tracker_us_k64": ("tracking.trainer_k64_no_tracker_steps_per_s", lambda v: f"{1e6 / v:.1f} us"),
}


def _lookup(value: Any, key: str) -> Any:
    """``key``'s value in nested data: a dotted key reaches into records, a number into a list,
    and ``field=value`` picks a list's record; None where there is none."""
    for part in key.split("."):
        if isinstance(value, list) and "=" in part:
            field, _, wanted = part.partition("=")
            value = next((item for item in value if isinstance(item, dict) and str(item.get(field)) == wanted), None)
        elif isinstance(value, list) and part.isdigit():
            value = value[int(part)] if int(part) < len(value) else None
        else:
            value = value.get(part) if isinstance(value, dict) else None
    return value


def bench_value(root: Path, folder: str, name: str) -> str:
    """One figure of ``docs/data/FOLDER/bench.json``, by a name of :data:`_BENCH_VALUES`."""
    if name not in _BENCH_VALUES:
        raise DataError(f"bench figure {name!r}: expected one of {', '.join(_BENCH_VALUES)}")
    key, form = _BENCH_VALUES[name]
    value = _lookup(_json(root, f"{folder}/bench.json"), key)
    if value is None:
        raise DataError(f"{DATA / folder / 'bench.json'}: no {key}")
    return form(value) if callable(form) else form.format(value)


def data_figure(root: Path, path: str, key: str, spec: str, over: str = "") -> str:
    """One number of ``docs/data/PATH`` by its dotted ``key`` (as :func:`_lookup` reads it), in
    Python's format ``spec`` (``.1f``, ``,.0f``, ``+.3f``); with ``over``, its ratio to that key's."""
    value = _lookup(_json(root, path), key)
    base = _lookup(_json(root, path), over) if over else 1.0
    for name, number in ((key, value), (over, base)):
        if not isinstance(number, (int, float)) or isinstance(number, bool):
            raise DataError(f"{DATA / path}: no number at {name!r}")
    try:
        return format(value / base if over else value, spec)
    except (ValueError, ZeroDivisionError) as exc:
        raise DataError(f"figure {key!r} of {DATA / path}: cannot format as {spec!r} ({exc})") from None


def figure_range(root: Path, pattern: str, key: str, spec: str, divisor: str = "1") -> str:
    """The least and the greatest of one number (dotted ``key``) over the files of ``docs/data/``
    that ``pattern`` matches (``paper-arms/grid-none-*.json``), each divided by ``divisor`` (``60``:
    seconds to minutes) and shown in Python's format ``spec``: ``lo-hi``, or one value where they agree."""
    files = sorted((root / DATA).glob(pattern))
    if not files:
        raise DataError(f"{DATA / pattern}: no data file matches")
    try:
        scale = float(divisor)
    except ValueError:
        raise DataError(f"figure-range divisor {divisor!r}: expected a number") from None
    values = []
    for file in files:
        value = _lookup(_json(root, str(file.relative_to(root / DATA))), key)
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise DataError(f"{file.relative_to(root)}: no number at {key!r}")
        values.append(value / scale)
    try:
        low, high = format(min(values), spec), format(max(values), spec)
    except (ValueError, ZeroDivisionError) as exc:
        raise DataError(f"figure-range {key!r}: cannot format as {spec!r} ({exc})") from None
    return low if low == high else f"{low}-{high}"


def _bench_table(benchmark: str, formatter: Callable[[Any], str]) -> Callable[[Path, str], str]:
    """A generator of one of :mod:`bench_tables`' tables from ``benchmarks.BENCHMARK --json``'s
    output, ``docs/data/PATH``."""

    def generate(root: Path, path: str) -> str:
        try:
            return formatter(_json(root, path))
        except (KeyError, IndexError, TypeError, ValueError, ZeroDivisionError) as exc:
            what = f"{type(exc).__name__}: {exc}"
            raise DataError(f"{DATA / path}: not benchmarks.{benchmark} --json's output ({what})"[:200]) from None

    generate.__doc__ = formatter.__doc__
    return generate


def tracking_cost(root: Path, folder: str) -> str:
    """What each tracker costs (the (f) rows of ``benchmarks.bench --json``, ``docs/data/FOLDER/bench.json``):
    its own predict and measure per game-step, and the trainer at K=64 with it over without."""
    tracking = _json(root, f"{folder}/bench.json").get("tracking")
    try:
        plain = tracking["trainer_k64_no_tracker_steps_per_s"]
        lines = [
            "| what | figure | over no tracker |",
            "|---|---:|---:|",
            f"| trainer, K=64 (paper map, both sides learning), no tracker | {plain:,} env-steps/s | 1.00 |",
        ]
        for row in tracking["trackers"]:
            name = row["tracker"]
            own = "its measure" if name == "oracle" else "its predict and measure"
            lines.append(
                f"| {name} tracker, {own} | {row['us_per_game_step_k1']:.1f} us per game-step at K=1, "
                f"{row['us_per_game_step_k64']:.2f} at K=64 | |"
            )
            lines.append(
                f"| trainer, K=64, {name} tracker | {row['trainer_k64_steps_per_s']:,} env-steps/s | "
                f"{row['trainer_k64_over_no_tracker']:.2f} |"
            )
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{DATA / folder / 'bench.json'}: no tracking figures ({type(exc).__name__}: {exc})") from None
    return "\n".join(lines)


def _sweep_setting(summary: Any, folder: str, wanted: str) -> dict[str, Any]:
    """The setting of a sweep's summary (``docs/data/FOLDER/summary.json``) whose folder is
    ``wanted``, or its one setting where ``wanted`` is empty."""
    if not wanted:
        (setting,) = summary["settings"]
        return setting
    setting = next((s for s in summary["settings"] if s["folder"] == wanted), None)
    if setting is None:
        folders = ", ".join(str(s["folder"]) for s in summary["settings"])
        raise DataError(f"{DATA / folder / 'summary.json'}: no setting {wanted!r} (it has {folders})")
    return setting


def _interval_figure(metric: str, mean: float, low: float, high: float, stat: str) -> str:
    """``mean``, ``low`` or ``high`` of a figure and its interval as the paper table shows them
    (:func:`~pursuit_physics.analysis.paper_table.cell`: a rate in percent, the interval clipped)."""
    from pursuit_physics.analysis.paper_table import cell

    shown, _, interval = cell(metric, mean, [low, high]).partition(" (")
    unit = "%" if metric.startswith("capture") else ""
    low_shown, _, high_shown = interval.rstrip(")").partition(" to ")
    return {"mean": shown, "low": low_shown + unit, "high": high_shown + unit}[stat]


def tracking_exploit(root: Path, folder: str, stat: str = "mean") -> str:
    """The capture rate of a tracker sweep's frozen learned pursuer against its best-response
    evader, as the tracking table's last column shows it: ``FOLDER:SETTING`` (``track-both:tracker-none``)
    names the setting of ``docs/data/FOLDER/summary.json``, whose seeds' folders hold
    ``exploit_pursuer.json``; ``mean`` over those seeds or the interval's ``low`` or ``high``."""
    from pursuit_physics.analysis import tracking_table as tracking

    if stat not in ("mean", "low", "high"):
        raise DataError(f"tracking-exploit: statistic {stat!r}, expected mean, low or high")
    folder, _, wanted = folder.partition(":")
    summary = _json(root, f"{folder}/summary.json")
    try:
        found = tracking._exploit(root / DATA / folder, _sweep_setting(summary, folder, wanted))
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{DATA / folder}: not a tracker sweep's results ({type(exc).__name__}: {exc})"[:200]) from None
    if found is None:
        raise DataError(f"{DATA / folder / wanted}: no seed's exploit_pursuer.json")
    mean, (low, high), _ = found
    return _interval_figure("capture_rate", mean, low, high, stat)


_TRACKER_LABELS = {"none": "none (the paper's state)", "oracle": "oracle (the true bearing)"}


def tracking_table(root: Path, folder: str, form: str = "page", only: str = "") -> str:
    """A tracker sweep's table (``tracking_table`` of ``docs/data/FOLDER/summary.json``, the sweep's
    own summary): ``page``, as the tracking page shows it, or ``readme``, its capture, median and
    ratio columns with the trackers named; ``only`` (``none,histogram``) keeps those trackers' rows."""
    from pursuit_physics.analysis import tracking_table as tracking

    summary = root / DATA / folder / "summary.json"
    if not summary.is_file():
        raise DataError(f"{summary.relative_to(root)}: no such data file")
    try:
        text = tracking.table(summary.parent)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DataError(
            f"{summary.relative_to(root)}: not a sweep's summary ({type(exc).__name__}: {exc})"[:200]
        ) from None
    if form not in ("page", "readme"):
        raise DataError(f"tracking-table form {form!r}: expected page or readme")
    header, rows = text.splitlines()[:2], text.splitlines()[2:]
    if only:
        trackers = {row.strip("|").split("|")[0].strip(): row for row in rows}
        missing = [name for name in only.split(",") if name not in trackers]
        if missing:
            have = ", ".join(trackers)
            raise DataError(f"{summary.relative_to(root)}: no tracker {', '.join(missing)} (it has {have})")
        rows = [row for name, row in trackers.items() if name in only.split(",")]
    if form == "page":
        return "\n".join([*header, *rows])
    lines = ["| tracker | capture rate | median steps | over no tracker |", "|---|---:|---:|---:|"]
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        lines.append(f"| {_TRACKER_LABELS.get(cells[0], cells[0])} | {cells[2]} | {cells[3]} | {cells[4]} |")
    return "\n".join(lines)


_ARM_LABELS = {
    "paper-tracker-tracker-none": "physics, the paper's state",
    "paper-tracker-tracker-histogram": "physics, histogram tracker on both sides",
    "paper-tracker-lr02": "the same at lr 0.02, a deviation",
    "paper-tracker-decay40": "the same, exploration ending at 40,000, a deviation",
    "grid-paper": "the paper's state",
    "grid-histogram": "histogram tracker",
    "grid-none": "no tracker, a second draw",
}
"""How the pages name the arms of ``arms_table --json`` (by slug: see :func:`_arm_slug`); a grid
arm's label follows "plain grid, "."""


def _arm_slug(name: str, grid: bool = False) -> str:
    """An arm's name as one word for a marker: ``paper-tracker, tracker-none`` is
    ``paper-tracker-tracker-none``, a grid control's ``none`` is ``grid-none``."""
    return ("grid-" if grid else "") + re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")


@dataclass(frozen=True)
class _Arms:
    """``arms_table --json``'s data, the arms picked by slug and labelled for the page."""

    physics: dict[str, list[dict[str, float]]]
    grid: dict[str, list[dict[str, float]]]
    limit: float
    paper: bool
    order: list[tuple[str, bool]]  # (label, is a grid arm), in the order asked for

    def trials(self, index: int) -> list[dict[str, float]]:
        """The trials' figures of the ``index``-th arm asked for."""
        label, is_grid = self.order[index]
        return (self.grid if is_grid else self.physics)[label]


def _arms(root: Path, path: str, slugs: tuple[str, ...] = ()) -> _Arms:
    data = _json(root, path)
    try:
        found = {_arm_slug(n): (n, False) for n in data["arms"]}
        found |= {_arm_slug(n, grid=True): (n, True) for n in data.get("grid") or {}}
        limit, paper = float(data["limit"]), bool(data["paper"])
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise DataError(f"{DATA / path}: not arms_table --json output ({type(exc).__name__}: {exc})"[:200]) from None
    missing = [slug for slug in slugs if slug not in found]
    if missing:
        raise DataError(f"{DATA / path}: no arm {missing[0]!r} (it has {', '.join(found)})")
    physics: dict[str, list[dict[str, float]]] = {}
    grid: dict[str, list[dict[str, float]]] = {}
    order = []
    for slug in slugs or tuple(found):
        name, is_grid = found[slug]
        label = _ARM_LABELS.get(slug, name) if slugs else name
        (grid if is_grid else physics)[label] = (data["grid"] if is_grid else data["arms"])[name]
        order.append((label, is_grid))
    return _Arms(physics, grid, limit, paper, order)


def arms_table(root: Path, path: str, *slugs: str) -> str:
    """The paper's game by arm (``arms_table``'s table) from ``arms_table --json``'s per-trial
    figures in ``docs/data/PATH``: every arm, or those named (by slug, in that order, labelled as
    :data:`_ARM_LABELS` says)."""
    from pursuit_physics.analysis import arms_table as arms

    picked = _arms(root, path, slugs)
    try:
        return arms.table(picked.physics, picked.limit, picked.grid, paper=picked.paper)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{DATA / path}: not arms_table --json output ({type(exc).__name__}: {exc})"[:200]) from None


def arms_summary(root: Path, path: str, *slugs: str) -> str:
    """The arms named (by slug), one per row, beside the paper's logged run and the reproduction's
    goals (``arms_table.summary_table``), from ``docs/data/PATH``."""
    from pursuit_physics.analysis import arms_table as arms

    picked = _arms(root, path, slugs)
    rows = [
        (f"plain grid (no physics), {label}" if is_grid else label, picked.trials(i))
        for i, (label, is_grid) in enumerate(picked.order)
    ]
    try:
        return arms.summary_table(rows, picked.limit)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{DATA / path}: not arms_table --json output ({type(exc).__name__}: {exc})"[:200]) from None


_STATS = ("mean", "low", "high", "min", "max", "seeds")


def arms_figure(root: Path, path: str, slug: str, metric: str, stat: str = "mean", against: str = "") -> str:
    """One figure of one arm of ``docs/data/PATH``, in the arms table's units: ``mean`` over seeds,
    the interval's ``low`` or ``high`` (clipped as the table's), the seeds' ``min`` or ``max``,
    every seed's (``seeds``, in the order of the data) or the N-th trial's (``seed-N``, the sweep's
    seeds in order); ``against`` another arm's slug (or ``paper``, the paper's logged run) gives
    the difference of the two means, rounded to a whole number."""
    from pursuit_physics.analysis import arms_table as arms
    from pursuit_physics.constants import PAPER_LOGGED_RUN
    from pursuit_physics.stats import t_interval

    if stat not in _STATS and not re.fullmatch(r"seed-\d+", stat):
        raise DataError(f"arms-figure: statistic {stat!r}, expected one of {', '.join(_STATS)} or seed-N")
    kinds = {key: kind for key, _, kind in arms.ROWS}
    if metric not in kinds:
        raise DataError(f"arms-figure: no metric {metric!r} (known: {', '.join(kinds)})")
    if against == "paper" and metric not in PAPER_LOGGED_RUN:
        raise DataError(f"arms-figure: the paper's logged run has no {metric!r}")
    picked = _arms(root, path, (slug, *([against] if against and against != "paper" else [])))

    def values(i: int) -> list[float]:
        found = [float(v) for v in arms.every_trial(picked.trials(i), metric)]
        if not found:
            raise DataError(f"{DATA / path}: arm {(slug, against)[i]!r} has no {metric!r} in every trial")
        return found

    if against:
        other = PAPER_LOGGED_RUN[metric] if against == "paper" else t_interval(values(1))[0]
        gap = t_interval(values(0))[0] - other
        return f"{gap:.0f}" if kinds[metric] != "rate" else f"{100 * gap:.1f} points"
    found = values(0)

    def one(value: float) -> str:  # a trial's count is whole; a mean of counts keeps its decimal
        return f"{value:g}" if kinds[metric] == "count" else arms.figure_text(kinds[metric], value)

    if stat.startswith("seed-"):
        index = int(stat[5:])
        if index >= len(found):
            raise DataError(f"{DATA / path}: arm {slug!r} has {len(found)} trials, no {stat}")
        return one(found[index])
    if stat == "seeds":
        return ", ".join(one(v) for v in found)
    mean, low, high = arms.interval(kinds[metric], found, picked.limit) if len(found) > 1 else (found[0],) * 3
    value = {"mean": mean, "low": low, "high": high, "min": min(found), "max": max(found)}[stat]
    return arms.figure_text(kinds[metric], value)


def _trial(root: Path, path: str, slug: str, seed: str) -> tuple[dict[str, float], float]:
    """The figures of the N-th trial (``seed-N``, the sweep's seeds in order) of one arm, and the
    episode limit."""
    if not re.fullmatch(r"seed-\d+", seed):
        raise DataError(f"expected a trial as seed-N, got {seed!r}")
    picked = _arms(root, path, (slug,))
    trials = picked.trials(0)
    index = int(seed[5:])
    if index >= len(trials):
        raise DataError(f"{DATA / path}: arm {slug!r} has {len(trials)} trials, no {seed}")
    return trials[index], picked.limit


def arms_windows(root: Path, path: str, slug: str, seed: str) -> str:
    """One trial's training windows (the first 40% of its episodes and the rest) beside the
    paper's logged run: median steps, captures and each side's median return, from
    ``docs/data/PATH`` (``arms_table --json``)."""
    from pursuit_physics.constants import PAPER_LOGGED_RUN
    from pursuit_physics.learning.sweep import TRAINING_SPLIT

    trial, limit = _trial(root, path, slug, seed)
    windows = ("early", "late")
    paper = PAPER_LOGGED_RUN
    within = f"captured within {limit:g} steps"
    try:
        episodes = int(trial["episodes"])
        cut = int(round(TRAINING_SPLIT * episodes))
        rows = [
            ("median steps, this run", [f"{trial[f'median_steps_{w}']:g}" for w in windows]),
            ("median steps, the paper's logged run", [f"{paper[f'median_steps_{w}']:g}" for w in windows]),
            (f"{within}, this run", [f"{100 * trial[f'capture_rate_{w}']:.0f}%" for w in windows]),
            (f"{within}, the paper's run", [f"{100 * paper[f'capture_rate_{w}']:.0f}%" for w in windows]),
            (
                "median returns (pursuer / evader), this run",
                [f"{trial[f'median_{side}_return_{w}']:+g}" for w in windows for side in ("pursuer", "evader")],
            ),
        ]
    except (KeyError, TypeError, ValueError) as exc:
        what = f"{type(exc).__name__}: {exc}"
        raise DataError(f"{DATA / path}: arm {slug!r} {seed} lacks a window figure ({what})") from None
    lines = [f"| | episodes 0-{cut:,} | episodes {cut:,}-{episodes:,} |", "|---|---:|---:|"]
    rows[-1] = (rows[-1][0], [" / ".join(rows[-1][1][:2]), " / ".join(rows[-1][1][2:])])  # pursuer / evader
    lines += [f"| {name} | {early} | {late} |" for name, (early, late) in rows]
    return "\n".join(lines)


def exploit_table(root: Path, folder: str) -> str:
    """A run's best responses (``exploit``'s result files, ``docs/data/FOLDER/exploit_evader.json``
    and ``exploit_pursuer.json``, where there are): per frozen side, the run's own agent of the other
    side and the best response against it, and the gain in return with its 95% interval."""
    lines = [
        "| frozen (greedy) | learning side | best-response episodes | run's own agent: captured, median steps, "
        "return | best response: captured, median steps, return | gain in return (95% CI) |",
        "|---|---|---:|---|---|---:|",
    ]
    found = 0
    for against in ("evader", "pursuer"):
        path = f"{folder}/exploit_{against}.json"
        if not (root / DATA / path).is_file():
            continue
        result, found = _json(root, path), found + 1
        learning = "pursuer" if against == "evader" else "evader"
        try:
            cells = [
                f"{100 * row['capture_rate']:.0f}%, {row['median_steps']:g}, {row[f'{learning}_return_mean']:+.1f}"
                for row in (result["learned"], result["best_response"])
            ]
            gain, (low, high) = result["gain"]["return_mean"], result["gain"]["ci"]
            episodes = int(result["episodes"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"{DATA / path}: not an exploit result ({type(exc).__name__}: {exc})") from None
        interval = f"{gain:+.1f} ({low:+.1f} to {high:+.1f})"
        lines.append(f"| {against}s | {learning} | {episodes:,} | {cells[0]} | {cells[1]} | {interval} |")
    if not found:
        raise DataError(f"{DATA / folder}: no exploit_evader.json or exploit_pursuer.json")
    return "\n".join(lines)


def paper_table(root: Path, folder: str) -> str:
    """The paper's game over seeds (``paper_table``'s table) from a sweep's own summary,
    ``docs/data/FOLDER/summary.json``, and the grid control's runs beside it, ``grid-*.json``
    (``benchmarks.grid_paper_run``'s outputs, one per seed)."""
    from pursuit_physics.analysis import paper_table as paper

    summary = _json(root, f"{folder}/summary.json")
    try:
        grid = paper.read_grid(sorted((root / DATA / folder).glob("grid-*.json")))
    except ValueError as exc:
        raise DataError(str(exc)[:200]) from None
    try:
        return paper.table(summary, grid)
    except (KeyError, TypeError, ValueError) as exc:
        what = f"{DATA / folder / 'summary.json'}: not a sweep's summary ({type(exc).__name__}: {exc})"
        raise DataError(what[:200]) from None


def arms_tenths(root: Path, path: str, slug: str, first: str, last: str = "", seed: str = "") -> str:
    """The range over an arm's seeds (``docs/data/PATH``) of the median episode length in the
    tenths ``first`` to ``last`` of their training (0-9; of the paper's 100,000 episodes, tenth 5
    is episodes 50,000-60,000), as ``lo-hi``; with ``seed-N`` (in place of ``last`` or after it)
    the N-th trial's only, and one tenth as one figure."""
    if last.startswith("seed-"):
        last, seed = "", last
    try:
        low, high = int(first), int(last or first)
    except ValueError:
        raise DataError(f"arms-tenths: tenths {first!r} to {last!r}, expected whole numbers 0-9") from None
    trials = [_trial(root, path, slug, seed)[0]] if seed else _arms(root, path, (slug,)).trials(0)
    try:
        values = [float(v) for t in trials for v in t["tenth_medians"][low : high + 1]]
    except (KeyError, TypeError, ValueError):
        raise DataError(f"{DATA / path}: arm {slug!r} has no tenth_medians in every trial") from None
    if not values or not 0 <= low <= high <= 9:
        raise DataError(f"arms-tenths: no tenths {low}-{high} in arm {slug!r}")
    return f"{min(values):g}" if min(values) == max(values) else f"{min(values):g}-{max(values):g}"


def sweep_figure(root: Path, folder: str, pursuer: str, evader: str, metric: str, stat: str = "mean") -> str:
    """One evaluation figure of a sweep's ``docs/data/FOLDER/summary.json`` (its one setting, or
    with ``FOLDER:SETTING`` the setting of that folder, ``tracker-none``): ``capture_rate`` or
    ``median_steps`` of a pairing, or ``deadlock_rate``, the share of its episodes left uncaught
    (one less the capture rate, as the tracking table's deadlock column); its ``mean`` over seeds
    or the interval's ``low`` or ``high``, as the paper table shows it, or the seeds' own
    (``seeds``, in the sweep's order, or their ``min`` or ``max``) from a summary that keeps them."""
    if stat not in ("mean", "low", "high", "seeds", "min", "max"):
        raise DataError(f"sweep-figure: statistic {stat!r}, expected mean, low, high, seeds, min or max")
    folder, _, wanted = folder.partition(":")
    summary = _json(root, f"{folder}/summary.json")
    uncaught = metric == "deadlock_rate"
    if uncaught:
        metric = "capture_rate"
    try:
        setting = _sweep_setting(summary, folder, wanted)
        row = next(
            r
            for r in setting["metrics"]
            if (r.get("pursuer"), r.get("evader"), r["metric"]) == (pursuer, evader, metric)
        )
        mean, (low, high) = float(row["mean"]), (float(v) for v in row["ci"])
        if stat in ("seeds", "min", "max"):
            if "values" not in row:
                raise DataError(
                    f"{DATA / folder / 'summary.json'}: keeps no seed's own {metric} (a summary from before"
                    " sweeps kept them; run the sweep's command again to write it anew)"
                )
            values = [1.0 - float(v) if uncaught else float(v) for v in row["values"]]
    except StopIteration:
        raise DataError(f"{DATA / folder / 'summary.json'}: no {metric} of {pursuer} vs {evader}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{DATA / folder / 'summary.json'}: not a one-setting sweep's summary ({exc})"[:200]) from None
    if stat in ("seeds", "min", "max"):
        picked = {"seeds": values, "min": [min(values)], "max": [max(values)]}[stat]
        return ", ".join(f"{100 * v:.1f}%" if metric == "capture_rate" else f"{v:g}" for v in picked)
    if uncaught:  # the share uncaught: its interval turned over
        mean, low, high = 1.0 - mean, 1.0 - high, 1.0 - low
    return _interval_figure(metric, mean, low, high, stat)


GENERATORS: dict[str, Callable[..., str]] = {
    "arms-table": arms_table,
    "arms-summary": arms_summary,
    "arms-figure": arms_figure,
    "arms-tenths": arms_tenths,
    "arms-windows": arms_windows,
    "paper-table": paper_table,
    "exploit-table": exploit_table,
    "sweep-figure": sweep_figure,
    "tracking-table": tracking_table,
    "tracking-exploit": tracking_exploit,
    "tracking-cost": tracking_cost,
    "bench-trainer": bench_trainer,
    "bench": bench_value,
    "eval-table": eval_table,
    "eval": eval_figure,
    "bench-table": bench_table,
    "measured": measured,
    "paper-run": paper_run_figure,
    "first-command": first_command_figure,
    "figure": data_figure,
    "figure-range": figure_range,
    "physics-table": _bench_table("bench_physics", lambda data: bench_tables.physics_table(data["settings"])),
    "drive-table": _bench_table("probe_drive", lambda data: bench_tables.drive_table(data["variants"])),
    "render-table": _bench_table("bench_render", bench_tables.render_table),
    "map-loads-table": _bench_table("bench_maps", bench_tables.map_loads_table),
    "map-downstream-table": _bench_table("bench_maps", bench_tables.map_downstream_table),
    "lidar-table": _bench_table("bench_lidar", bench_tables.lidar_table),
}
"""Generators by name: each takes the repository's root and the marker's arguments."""


def pages(root: Path) -> list[Path]:
    """The pages whose figures come from data: the README and the docs' pages."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def figures(page: Path) -> list[Figure]:
    """Every marked figure of a page, in order."""
    text = page.read_text(encoding="utf-8")
    return [
        Figure(page, text.count("\n", 0, m.start()) + 1, m.group("name").strip(), m.group("body"), m.start(), m.end())
        for m in _MARK.finditer(text)
    ]


def made(root: Path, figure: Figure) -> str:
    """What the figure's generator makes of its data, laid out as the marker's body is (a block
    keeps its line breaks around the text)."""
    name, *arguments = figure.name.split()
    generator = GENERATORS.get(name)
    if generator is None:
        raise DataError(f"no data generator {name!r} (known: {', '.join(GENERATORS)})")
    try:
        text = generator(root, *arguments)
    except TypeError:
        raise DataError(f"data generator {name!r}: wrong arguments {arguments}") from None
    if figure.text.startswith("\n"):
        return f"\n{text}\n"
    return text


def check(root: Path) -> list[str]:
    """One line per figure that differs from its data (or cannot be made), naming page and line."""
    problems = []
    for page in pages(root):
        for figure in figures(page):
            where = f"{page.relative_to(root)}:{figure.line}: {figure.name}"
            try:
                wanted = made(root, figure)
            except DataError as exc:
                problems.append(f"{where}: {exc}")
                continue
            if wanted != figure.text:
                first = next(
                    (w, h)
                    for w, h in zip(wanted.splitlines() + [""], figure.text.splitlines() + [""], strict=False)
                    if w != h
                )
                problems.append(f"{where}: differs from its data: the data give {first[0]!r}, the page {first[1]!r}")
    return problems


def write(root: Path) -> list[Path]:
    """Rewrite every marked figure from its data; return the pages that changed."""
    changed = []
    for page in pages(root):
        text = page.read_text(encoding="utf-8")
        out, last = [], 0
        for figure in figures(page):
            out += [text[last : figure.start], f"<!-- data: {figure.name} -->", made(root, figure), "<!-- /data -->"]
            last = figure.end
        new = "".join(out) + text[last:]
        if new != text:
            atomic_write(page, new.encode("utf-8"))
            changed.append(page)
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pursuit_physics.analysis.docs", description=__doc__.splitlines()[0]
    )
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument("--check", action="store_true", help="fail, naming each figure that differs from its data")
    action.add_argument("--write", action="store_true", help="rewrite the marked figures from the data")
    parser.add_argument("--root", type=Path, default=Path("."), help="the repository (default: here)")
    args = parser.parse_args(argv)
    root = args.root.resolve()
    if not (root / DATA).is_dir():
        print(f"{root / DATA}: no such folder (run from the repository's root, or give --root)", file=sys.stderr)
        return 2
    if args.check:
        problems = check(root)
        for problem in problems:
            print(problem, file=sys.stderr)
        if problems:
            return 1
        print(f"every figure of the pages agrees with docs/data ({sum(len(figures(p)) for p in pages(root))} figures)")
        return 0
    try:
        changed = write(root)
    except DataError as exc:
        print(exc, file=sys.stderr)
        return 1
    for page in changed:
        print(f"wrote {page.relative_to(root)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
