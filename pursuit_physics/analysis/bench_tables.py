"""The benchmarks' tables, made from their ``--json`` figures.

One formatter per table: the benchmark prints it, and the docs (``analysis.docs``) write the
same table into a page from the committed figures, so a page and the command that measured it
cannot disagree.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

MARGIN_HEADERS = (
    "forward err (<= 0.02)",
    "turn err (<= 1 deg)",
    "arc err (<= 0.02)",
    "wall margin (>= -0.05)",
    "passed walls",
    "robots (>= -0.2)",
)
"""The columns of the physics invariants, with the suite's limits (``benchmarks.measures``)."""


def _margins(row: Mapping[str, Any]) -> str:
    return (
        f"{row['forward']:.4f} | {row['turn_deg']:.3f} | {row['arc']:.4f} | {row['wall']:+.3f} | "
        f"{row['passed']} | {row['robots']:+.3f}"
    )


def _header(*names: str) -> list[str]:
    return ["| " + " | ".join(names) + " |", "|---|" + "---:|" * (len(names) - 1)]


def _margins_table(
    rows: Sequence[Mapping[str, Any]], first: str, cost: tuple[str, str, str], name: Callable[[Mapping[str, Any]], str]
) -> str:
    """Rows of a cost (``cost``: its header, its key and its format; with its ratio to the first
    row's) and the invariants' margins, each row named by ``name``."""
    header, key, form = cost
    lines = _header(first, header, "ratio", *MARGIN_HEADERS)
    base = rows[0][key]
    lines += [f"| {name(r)} | {form.format(r[key])} | {r[key] / base:.2f} | {_margins(r)} |" for r in rows]
    return "\n".join(lines)


def physics_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """``benchmarks.bench_physics --json``: each solver setting's cost (and its ratio to the first
    row's) and the invariants' margins."""
    cost = ("cost per game-action", "us_per_game_action", "{:.1f} us")
    return _margins_table(rows, "iterations x substeps", cost, lambda r: f"{r['iterations']} x {r['substeps']}")


def drive_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """``benchmarks.probe_drive --json``: each drive's native steps (median over rounds, and its
    ratio to the first row's) and the invariants' margins."""
    cost = ("native us per game-action", "native_us_per_game_action", "{:.2f}")
    return _margins_table(rows, "drive", cost, lambda r: r["label"])


def render_table(figures: Mapping[str, Any]) -> str:
    """``benchmarks.bench_render --json``: frames per second of each renderer and over matplotlib's."""
    base = figures["matplotlib_savefig_fps"]
    rows = [
        ("OpenCV draw + mp4 encode", figures["opencv_mp4_fps"]),
        ("matplotlib savefig per frame", base),
    ]
    if "render_command_fps" in figures:
        rows.append(("the `render` command as a whole process", figures["render_command_fps"]))
    lines = _header("renderer", "frames/s", "over matplotlib")
    lines += [f"| {name} | {fps:.1f} | {fps / base:.1f} |" for name, fps in rows]
    return "\n".join(lines)


def _megabytes(mb: float) -> str:
    return "< 1 MB" if mb < 0.5 else f"{mb:.0f} MB"


def map_loads_table(figures: Mapping[str, Any]) -> str:
    """``benchmarks.bench_maps --json``: each generated map's load, in a fresh process (its peak
    memory is what the load adds to the process's peak after the imports)."""
    lines = _header("map", "cells", "wall segments", "load time", "peak memory")
    for r in figures["loads"]:
        n, load_ms, peak = r["size"], r["seconds"] * 1000, _megabytes(r["peak_mb"])
        lines.append(f"| {r['kind']} | {n} x {n} | {r['segments']:,} | {load_ms:,.0f} ms | {peak} |")
    return "\n".join(lines)


def map_downstream_table(figures: Mapping[str, Any]) -> str:
    """``benchmarks.bench_maps --json``: world build, step and training on the paper map and a
    large floor plan, K = 64."""
    lines = _header("map (K = 64 games)", "wall segments", "world build", "step per game", "training", "one Q-table")
    for r in figures["large"]:
        w, h = r["size"]
        lines.append(
            f"| {r['map']} {w} x {h} | {r['segments']:,} | {r['world_build_s_k64']:.2f} s | "
            f"{r['step_us_per_game_k64']:.1f} us | {r['train_env_steps_per_s']:,.0f} env-steps/s | "
            f"{r['table_mb_each']:.2f} MB |"
        )
    return "\n".join(lines)


def lidar_table(figures: Mapping[str, Any]) -> str:
    """``benchmarks.bench_lidar --json``: the lidar observation's step over the grid observation's."""
    us = figures["us_per_step"]
    lines = _header("step", "grid", "lidar", "lidar / grid")
    for label, k in (("PettingZoo env, K=1", "k1"), ("vector env, K=64", "k64")):
        ratio = figures[f"lidar_over_grid_{k}"]
        lines.append(f"| {label} | {us['grid_' + k]:.0f} us | {us['lidar_' + k]:.0f} us | {ratio:.2f} |")
    return "\n".join(lines)
