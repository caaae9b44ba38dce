"""Learning curves of a run or of a sweep over seeds (the paper's Figures 4 and 5), drawn with matplotlib's Agg
backend."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .learning import runs

__all__ = ["median_filter", "plot_run", "plot_sweep"]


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


def _legend_below(ax, handles=None, labels=None) -> None:  # noqa: ANN001
    """The legend under the axes, off the data (the saved figure grows to hold it)."""
    if handles is None:
        handles, labels = ax.get_legend_handles_labels()
    ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=min(3, len(handles)),
              fontsize="small", frameon=False)  # fmt: skip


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
        values, members = team_return(metrics, name)
        label = name if members == 1 else f"{name}s, mean of {members}"
        ax.scatter(episode, values, color=colour, **point)
        ax.plot(episode, median_filter(values, width), color=colour, lw=1.6, label=f"{label} ({width}-episode median)")
    ax.axhline(0, color="0.4", lw=0.8)
    ax.set(xlabel="episode", ylabel="episode return (summed reward)", title="Returns per episode (paper Fig. 4)")
    _legend_below(ax)
    written.append(_save(fig, out_dir / "returns.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 4.8))
    ax.scatter(episode, metrics["steps"], color="tab:green", **point)
    ax.plot(episode, median_filter(metrics["steps"], width), color="darkgreen", lw=1.6, label=f"{width}-episode median")
    ax.set(xlabel="episode", ylabel="steps until capture (or truncation)", title="Steps per episode (paper Fig. 5)")
    _legend_below(ax)
    written.append(_save(fig, out_dir / "steps.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 4.8))
    window = max(1, min(1000, len(episode) // 10))
    rate = np.convolve(metrics["captured"], np.ones(window) / window, mode="valid")
    ax.plot(episode[window - 1 :], rate, color="tab:purple", lw=1.6, label=f"{window}-episode mean")
    ax.set(xlabel="episode", ylabel="capture rate (every evader)", title="Capture rate over training", ylim=(0, 1.02))
    lines = ax.get_legend_handles_labels()[0]
    schedule = _epsilon_schedule(run_dir)
    if schedule is not None:
        # the schedule itself: rows are in the order episodes finish, so drawn by row the
        # epsilon of many games played at once is a jagged band
        ax2 = ax.twinx()
        shown = np.arange(int(episode.max()) + 1)
        ax2.plot(shown, schedule(shown), color="0.5", lw=1, ls="--", label="epsilon (the schedule)")
        ax2.set(ylabel="exploration rate epsilon", ylim=(0, 1.02))
        lines += ax2.get_legend_handles_labels()[0]
    _legend_below(ax, lines, [ln.get_label() for ln in lines])
    written.append(_save(fig, out_dir / "capture_rate.png"))
    plt.close(fig)
    return written


def _epsilon_schedule(run_dir: Path):  # noqa: ANN202
    """The run's epsilon schedule, or None for a learner that follows none (a deep learner's)."""
    from .learning.registry import is_deep

    config = runs.read_config(run_dir)["config"]
    return None if is_deep(config.learner) else config.epsilon_schedule()


def _paper_game_episodes(trials: list) -> int:
    """The episodes of a sweep whose every started trial plays the paper's game
    (``TrainConfig.is_the_papers_game``) for as many episodes, or 0."""
    episodes = set()
    for trial in trials:
        if not (trial.folder / runs.CONFIG).is_file():
            continue  # not started: it draws no band either
        config = runs.read_config(trial.folder)["config"]
        if not config.is_the_papers_game():
            return 0
        episodes.add(config.episodes)
    return episodes.pop() if len(episodes) == 1 else 0


def team_return(metrics: dict[str, np.ndarray], team: str) -> tuple[np.ndarray, int]:
    """A team's return per episode (its members' mean; one member: the agent's own) and its size."""
    members = [v for k, v in metrics.items() if k.startswith(f"{team}_") and k.endswith("_return")]
    return np.mean(members, axis=0), len(members)


def plot_sweep(sweep_dir: Path, width: int = 101) -> list[Path]:
    """Figures 4 and 5 of a sweep, into ``SWEEP/plots/``: per setting (one colour each), the mean over
    seeds of each seed's ``width``-episode running median, with a band of its 95% Student-t interval."""
    from .constants import MAX_STEPS
    from .learning.sweep import read_sweep, setting_name
    from .stats import t_interval

    description, trials = read_sweep(sweep_dir)
    max_steps = float(description.get("base", {}).get("max_steps", MAX_STEPS))
    groups: dict[str, list] = {}
    for trial in trials:
        groups.setdefault(setting_name(trial.setting), []).append(trial)
    curves: dict[str, dict[str, list[np.ndarray]]] = {}
    for name, group in groups.items():
        for trial in group:
            if not (trial.folder / runs.METRICS).is_file():
                continue
            metrics = runs.read_metrics(trial.folder)
            if len(metrics["episode"]) == 0:
                continue
            per = curves.setdefault(name, {"pursuer": [], "evader": [], "steps": []})
            per["pursuer"].append(median_filter(team_return(metrics, "pursuer")[0], width))
            per["evader"].append(median_filter(team_return(metrics, "evader")[0], width))
            per["steps"].append(median_filter(metrics["steps"], width))
    if not curves:
        raise runs.RunError(f"{sweep_dir}: no trial has episodes yet")
    plt = _figure()
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    out_dir = sweep_dir / "plots"

    def band(ax, series: list[np.ndarray], colour: str, label: str, ls: str = "-", clip=None) -> None:  # noqa: ANN001
        n = min(len(s) for s in series)  # seeds resumed to different points: their common part
        stack = np.stack([s[:n] for s in series])
        mean = stack.mean(axis=0)
        if len(series) > 1:
            lo, hi = np.array([t_interval(stack[:, i])[1] for i in range(0, n, max(1, n // 400))]).T
            if clip is not None:  # what the figure can be: steps lie in [0, the episode limit]
                lo, hi = np.clip(lo, *clip), np.clip(hi, *clip)
            x = np.arange(0, n, max(1, n // 400))
            ax.fill_between(x, lo, hi, color=colour, alpha=0.2, lw=0)
        seeds = f"{len(series)} seed" + ("" if len(series) == 1 else "s")
        ax.plot(np.arange(n), mean, color=colour, lw=1.6, ls=ls, label=f"{label} ({seeds})")

    written = []
    fig, ax = plt.subplots(figsize=(9, 4.8))
    for i, (name, per) in enumerate(curves.items()):
        band(ax, per["pursuer"], colours[i % len(colours)], f"{name}: pursuer")
        band(ax, per["evader"], colours[i % len(colours)], f"{name}: evader", ls="--")
    ax.axhline(0, color="0.4", lw=0.8)
    ax.set(xlabel="episode", ylabel=f"return ({width}-episode median)", title="Returns, mean over seeds (paper Fig. 4)")
    _legend_below(ax)
    written.append(_save(fig, out_dir / "returns.png"))
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(9, 4.8))
    for i, (name, per) in enumerate(curves.items()):
        band(ax, per["steps"], colours[i % len(colours)], name, clip=(0, max_steps))
    episodes = _paper_game_episodes(trials)
    if episodes:  # the paper's game: its logged run's medians over the same windows, drawn over the bands
        from .constants import PAPER_LOGGED_RUN
        from .learning.sweep import TRAINING_SPLIT

        cut = TRAINING_SPLIT * episodes
        early, late = PAPER_LOGGED_RUN["median_steps_early"], PAPER_LOGGED_RUN["median_steps_late"]
        ax.hlines([early, late], [0, cut], [cut, episodes], colors="black", lw=2.2,
                  label=f"the paper's logged run: median of episodes 0-{cut:,.0f} ({early:.0f}) "
                  f"and {cut:,.0f}-{episodes:,.0f} ({late:.0f})")  # fmt: skip
    ax.set(xlabel="episode", ylabel=f"steps ({width}-episode median)", title="Steps, mean over seeds (paper Fig. 5)")
    _legend_below(ax)
    written.append(_save(fig, out_dir / "steps.png"))
    plt.close(fig)
    return written
