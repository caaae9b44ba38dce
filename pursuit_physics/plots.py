"""Learning curves of a run (the paper's Figures 4 and 5), drawn with matplotlib's Agg backend."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .learning import runs

__all__ = ["median_filter", "plot_run"]


def median_filter(values: np.ndarray, width: int = 101) -> np.ndarray:
    """Running median over a centred window of ``width`` (shrinking at the ends), as in the paper's figures."""
    values = np.asarray(values, dtype=np.float64)
    n = len(values)
    if n == 0:
        return values.copy()
    half = width // 2
    padded = np.pad(values, half, mode="constant", constant_values=np.nan)
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    return np.nanmedian(windows, axis=1)


def _figure():  # noqa: ANN202
    import matplotlib

    matplotlib.use("Agg")  # no display needed
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:  # noqa: ANN001
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120, bbox_inches="tight")
    runs.atomic_write(path, buffer.getvalue())
    return path


def plot_run(run_dir: Path, width: int = 101) -> list[Path]:
    """Write ``returns.png`` (Figure 4), ``steps.png`` (Figure 5) and ``capture_rate.png`` into ``RUN/plots/``."""
    metrics = runs.read_metrics(run_dir)
    if len(metrics["episode"]) == 0:
        raise runs.RunError(f"{run_dir / runs.METRICS}: no episodes yet")
    plt = _figure()
    out_dir = run_dir / "plots"
    episode = metrics["episode"]
    written = []
    # Raw points are many: draw them small and light, the median on top.
    point = {"s": 1.5, "alpha": 0.25, "linewidths": 0, "rasterized": True}

    fig, ax = plt.subplots(figsize=(9, 4.8))
    for name, colour in (("pursuer", "tab:red"), ("evader", "tab:blue")):
        # a team's return: its members' mean (one member: the agent's own)
        members = [v for k, v in metrics.items() if k.startswith(f"{name}_") and k.endswith("_return")]
        values = np.mean(members, axis=0)
        label = name if len(members) == 1 else f"{name}s, mean of {len(members)}"
        ax.scatter(episode, values, color=colour, **point)
        ax.plot(episode, median_filter(values, width), color=colour, lw=1.6, label=f"{label} ({width}-episode median)")
    ax.axhline(0, color="0.4", lw=0.8)
    ax.set(xlabel="episode", ylabel="episode return (summed reward)", title="Returns per episode (paper Fig. 4)")
    ax.legend(loc="best")
    written.append(_save(fig, out_dir / "returns.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 4.8))
    ax.scatter(episode, metrics["steps"], color="tab:green", **point)
    ax.plot(episode, median_filter(metrics["steps"], width), color="darkgreen", lw=1.6, label=f"{width}-episode median")
    ax.set(xlabel="episode", ylabel="steps until capture (or truncation)", title="Steps per episode (paper Fig. 5)")
    ax.legend(loc="best")
    written.append(_save(fig, out_dir / "steps.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 4.8))
    window = max(1, min(1000, len(episode) // 10))
    rate = np.convolve(metrics["captured"], np.ones(window) / window, mode="valid")
    ax.plot(episode[window - 1 :], rate, color="tab:purple", lw=1.6, label=f"{window}-episode mean")
    ax2 = ax.twinx()
    ax2.plot(episode, metrics["epsilon"], color="0.5", lw=1, ls="--", label="epsilon")
    ax.set(xlabel="episode", ylabel="capture rate (every evader)", title="Capture rate over training", ylim=(0, 1.02))
    ax2.set(ylabel="exploration rate epsilon", ylim=(0, 1.02))
    lines = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    ax.legend(lines, [ln.get_label() for ln in lines], loc="lower right")
    written.append(_save(fig, out_dir / "capture_rate.png"))
    plt.close(fig)
    return written
