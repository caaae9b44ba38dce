"""One self-contained HTML page for a run or a sweep: ``pursuit-physics report RUN|SWEEP``.

Everything is inside the file (styles, pictures and the capture animation as ``data:`` URIs),
so it opens offline in any browser and can be mailed or archived as it is.

* A run: its settings, learning curves, evaluation table(s) with intervals, exploitability
  where it was measured, and a capture animation picked as ``render`` picks it.
* A sweep: the settings grid, the summary over seeds (means and 95% intervals), and the
  curves with bands.
"""

from __future__ import annotations

import base64
import html
import json
import logging
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .constants import MAX_STEPS
from .files import atomic_write
from .learning import runs
from .learning.sweep import is_sweep, read_sweep

__all__ = ["write_report"]

log = logging.getLogger(__name__)

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 72em;
       color: #222; line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; margin-top: 1.6em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f3f3f0; } td.name, th.name { text-align: left; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.4em 0; }
.note { color: #666; font-size: 0.9em; } code { background: #f3f3f0; padding: 0 0.25em; }
.grid { display: flex; flex-wrap: wrap; gap: 1em; } .grid figure { margin: 0; flex: 1 1 28em; }
"""


def write_report(folder: Path, out: Path | None = None, progress: bool = True) -> Path:
    """Write the report of a run or sweep folder to ``out`` (default ``FOLDER/report.html``).

    Raises:
        RunError: the folder is neither a run nor a sweep, or its files are damaged (one line).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise runs.RunError(f"{folder}: no such run or sweep folder")
    sweep = is_sweep(folder)
    if not sweep and not runs.is_run(folder):
        raise runs.RunError(f"{folder}: neither a run folder (config.json) nor a sweep folder (sweep.json)")
    out = Path(out) if out is not None else folder / "report.html"
    steps = _sweep_sections if sweep else _run_sections
    parts: list[str] = []
    bar = None
    sections = list(steps(folder))
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(sections), unit="section", desc="report", dynamic_ncols=True)
    try:
        for name, make in sections:
            if bar is not None:
                bar.set_postfix_str(name)
            parts.append(make())
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    title = f"{'Sweep' if sweep else 'Run'} {folder.resolve().name}"
    page = (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><p class='note'>{html.escape(str(folder.resolve()))}</p>"
        + "".join(parts)
        + "</body></html>\n"
    )
    atomic_write(out, page.encode("utf-8"))
    return out


# --------------------------------------------------------------------------- a run


def _run_sections(folder: Path) -> list[tuple[str, Any]]:
    saved = runs.read_config(folder)  # checked before anything is drawn
    return [
        ("settings", lambda: _settings(saved)),
        ("curves", lambda: _curves(folder, sweep=False)),
        ("evaluation", lambda: _evaluation(folder)),
        ("exploitability", lambda: _exploitability(folder)),
        ("capture", lambda: _capture(folder)),
        ("replay", lambda: _replay(folder)),
    ]


def _settings(saved: dict[str, Any]) -> str:
    from .learning.config import applicable_settings

    config = saved["config"]
    versions = saved.get("versions", {})
    recorded = saved.get("map", {})
    text = "<h2>Settings</h2><div class='grid'>"
    for group, settings in applicable_settings(config).items():
        text += f"<figure><h3>{html.escape(group)}</h3>" + _table(["setting", "value"], settings.items(), left=2)
        text += "</figure>"
    text += "</div>"
    text += (
        f"<p class='note'>Only the settings the run's learner ({html.escape(config.learner)}) reads. "
        f"Map {html.escape(str(recorded.get('name', config.game.map)))}, "
        f"{html.escape('x'.join(map(str, recorded.get('size', ()))))} cells, "
        f"sha256 {html.escape(str(recorded.get('sha256', ''))[:16])}; "
        f"created {html.escape(str(saved.get('created', '')))}; "
        + ", ".join(f"{html.escape(k)} {html.escape(str(v))}" for k, v in versions.items())
        + "</p>"
    )
    return text


def _curves(folder: Path, sweep: bool) -> str:
    from .plots import plot_run, plot_sweep

    title = "Learning curves, mean over seeds with 95% bands" if sweep else "Learning curves"
    try:
        paths = (plot_sweep if sweep else plot_run)(folder)
    except runs.RunError as exc:
        return f"<h2>{title}</h2><p class='note'>{html.escape(str(exc))}</p>"
    return f"<h2>{title}</h2>" + _figures(paths)


def _evaluation(folder: Path) -> str:
    from .learning.evaluate import RESULT_COLUMNS, evaluations, result_cells

    found = evaluations(folder)
    if not found:
        return (
            "<h2>Evaluation</h2><p class='note'>Not evaluated yet: "
            f"<code>pursuit-physics eval {html.escape(str(folder))}</code> adds it.</p>"
        )
    text = "<h2>Evaluation</h2>"
    if len(found) > 1:
        text += f"<p class='note'>{len(found)} evaluations, each with its own settings.</p>"
    for label, data in found:
        eps = data.get("epsilon", 0.0)
        how = "greedy" if not eps else f"epsilon-greedy at {eps:g}"
        settings = data.get("settings", {})
        episodes = settings.get("episodes") if isinstance(settings, dict) else None
        title = "default settings" if label == "default" else label.replace("_", ", ").replace("-", " ")
        text += (
            f"<h3>{html.escape(title)}</h3><p class='note'>Learned policies {how}; "
            f"seed {html.escape(str(data.get('seed')))}"
            + (f"; {html.escape(str(episodes))} episodes per pairing" if episodes else "")
            + "; the interval is a bootstrap of the median.</p>"
            + _table(list(RESULT_COLUMNS), [result_cells(r) for r in data.get("results", [])], left=2)
        )
    return text


def _exploitability(folder: Path) -> str:
    found = sorted(folder.glob("exploit_*.json"))
    if not found:
        return ""
    text = "<h2>Exploitability</h2>"
    for path in found:
        data = _json(path)
        text += (
            f"<p class='note'>{html.escape(path.name)}</p><pre>{html.escape(json.dumps(data, indent=1)[:4000])}</pre>"
        )
    return text


def _capture(folder: Path) -> str:
    from .record import RenderConfig, RenderError, record_run
    from .render import VideoError

    with tempfile.TemporaryDirectory() as tmp:
        try:
            videos = record_run(folder, Path(tmp), RenderConfig(episodes=1, format="gif", size=320), progress=False)
        except (RenderError, VideoError, runs.RunError) as exc:
            return f"<h2>A capture</h2><p class='note'>No animation: {html.escape(str(exc))}</p>"
        video = videos[0]
        uri = _data_uri(video.read_bytes(), "image/gif")
    label = video.stem.replace("_", " ")
    return (
        "<h2>An episode</h2><p class='note'>Picked as <code>render</code> picks it (a capture of typical "
        f"length where there is one): {html.escape(label)}.</p><img alt='{html.escape(label)}' src='{uri}'>"
    )


def _replay(folder: Path) -> str:
    """The same kind of episode as the GIF, as the step-by-step viewer (``replay``), in a frame of its own."""
    from .learning.config import ReplayConfig
    from .record import RenderError
    from .replay import write_replay

    with tempfile.TemporaryDirectory() as tmp:
        try:
            path = write_replay(folder, Path(tmp) / "replay.html", ReplayConfig(episodes=1), progress=False)
        except (RenderError, runs.RunError) as exc:
            return f"<h2>Step by step</h2><p class='note'>No replay: {html.escape(str(exc))}</p>"
        page = path.read_text(encoding="utf-8")
    return (
        "<h2>Step by step</h2><p class='note'>The animation's episode, played again from the same seed: "
        "each agent's state, its action values and the action taken, and the steps whose joint state repeats. "
        "Keys: space plays, the arrows step. "
        "<code>pursuit-physics replay RUN</code> writes it as a page of its own.</p>"
        f"<iframe title='replay' style='width:100%;height:980px;border:1px solid #ddd' srcdoc=\"{html.escape(page)}\">"
        "</iframe>"
    )


# --------------------------------------------------------------------------- a sweep


def _sweep_sections(folder: Path) -> list[tuple[str, Any]]:
    description, _ = read_sweep(folder)
    return [
        ("grid", lambda: _grid(description)),
        ("summary", lambda: _summary(folder, int(description.get("base", {}).get("max_steps", MAX_STEPS)))),
        ("curves", lambda: _curves(folder, sweep=True)),
    ]


def _grid(description: dict[str, Any]) -> str:
    grid = description.get("grid", {})
    base = description.get("base", {})
    rows = [(k, ", ".join(map(str, v))) for k, v in grid.items()] or [("(no grid)", "one setting")]
    return (
        "<h2>Settings</h2>"
        + _table(["swept", "values"], rows, left=2)
        + _table(["setting", "value"], list(base.items()), left=2)
        + f"<p class='note'>seeds {html.escape(str(description.get('seeds')))}; "
        f"{html.escape(str(description.get('eval_episodes')))} evaluation episodes per pairing</p>"
    )


def _summary(folder: Path, max_steps: int) -> str:
    path = folder / "summary.json"
    if not path.is_file():
        return "<h2>Summary</h2><p class='note'>No summary yet: the sweep has not finished.</p>"
    data = _json(path)
    text = (
        "<h2>Summary over seeds</h2><p class='note'>Mean and 95% Student-t interval over seeds; a rate's "
        f"interval clipped to [0, 100%], a median's to [0, {max_steps}] steps.</p>"
    )
    for setting in data.get("settings", []):
        name = ", ".join(f"{k} {v}" for k, v in setting.get("setting", {}).items()) or "the one setting"
        rows = [
            (m["pursuer"], m["evader"], m["metric"], *_mean_and_interval(m, max_steps), m["n"])
            for m in setting.get("metrics", [])
        ]
        rows += [
            ("training", "", t["metric"], *_mean_and_interval(t, max_steps), t["n"])
            for t in setting.get("training", [])
        ]
        rows += [
            (
                f"exploit{' (warm start)' if e.get('warm') else ''}, against the {e['against']}s",
                "",
                e["metric"],
                *_mean_and_interval(e, max_steps),
                e["n"],
            )
            for e in setting.get("exploit", [])
        ]
        head = ["pursuer", "evader", "metric", "mean", "95% CI", "seeds"]
        text += f"<h3>{html.escape(name)}</h3>" + _table(head, rows, left=3)
    return text


def _mean_and_interval(figure: dict[str, Any], max_steps: int) -> tuple[str, str]:
    """A summary figure as printed: rates in percent, intervals clipped to what the figure can be."""
    mean, (low, high) = figure["mean"], figure["ci"]
    if "capture_rate" in figure["metric"]:
        low, high = max(low, 0.0), min(high, 1.0)
        return f"{100 * mean:.1f}%", f"{100 * low:.1f} to {100 * high:.1f}%"
    if "steps" in figure["metric"]:
        low, high = max(low, 0.0), min(high, float(max_steps))
    return f"{mean:.1f}", f"{low:.1f} to {high:.1f}"  # as the sweep's closing lines print them


# --------------------------------------------------------------------------- pieces


def _json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise runs.RunError(f"{path}: unreadable: {exc}") from None
    if not isinstance(data, dict):
        raise runs.RunError(f"{path}: expected a JSON object")
    return data


def _data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _figures(paths: Iterable[Path]) -> str:
    return (
        "<div class='grid'>"
        + "".join(
            f"<figure><img alt='{html.escape(p.stem)}' src='{_data_uri(p.read_bytes(), 'image/png')}'></figure>"
            for p in paths
        )
        + "</div>"
    )


def _table(head: list[str], rows: Iterable[tuple], left: int = 1) -> str:
    """An HTML table; the first ``left`` columns are names (left-aligned)."""

    def cell(tag: str, i: int, value: Any) -> str:
        kind = " class='name'" if i < left else ""
        return f"<{tag}{kind}>{html.escape(str(value))}</{tag}>"

    header = "<tr>" + "".join(cell("th", i, h) for i, h in enumerate(head)) + "</tr>"
    body = "".join("<tr>" + "".join(cell("td", i, v) for i, v in enumerate(row)) + "</tr>" for row in rows)
    return f"<table>{header}{body}</table>"
