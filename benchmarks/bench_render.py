"""Benchmark: frames/s of OpenCV rendering plus mp4 encoding, against a matplotlib savefig-per-frame baseline.

Both are measured in the same process on the same episode (random policies on the
paper map, 640 px), so the ratio is fair on a shared, noisy machine. ``--command`` also
times the ``render`` command as a whole process (start-up, the search for typical
captures, drawing and encoding) on a run trained for 300 episodes on the paper map, as
frames written per second against the same baseline:

    python -m benchmarks.bench_render [--frames 300] [--baseline-frames 40] [--command] [--json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.measures import provenance
from pursuit_physics.analysis.bench_tables import render_table
from pursuit_physics.env.core import Game
from pursuit_physics.maps import load_map
from pursuit_physics.render import Renderer, VideoWriter, field_polygon


def episode_states(n: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    game = Game(load_map("paper"))
    rng = np.random.default_rng(seed)
    game.reset(rng)
    states = []
    for _ in range(n):
        result = game.step(rng.integers(6, size=(1, 2)))
        if result.captured[0] or result.truncated[0]:
            game.reset(rng)
        states.append((game.poses[0].copy(), result.sensed[0].copy()))
    return states


def bench_opencv(states, out: Path) -> float:
    renderer = Renderer(load_map("paper"), size=640, bgr=True)
    start = time.perf_counter()
    with VideoWriter(out / "bench.mp4", "mp4", fps=10) as writer:
        for step, (poses, sensed) in enumerate(states):
            writer.write(renderer.draw(poses, sensed, False, step, np.zeros(2)), bgr=True)
    return len(states) / (time.perf_counter() - start)


def bench_matplotlib(states, out: Path) -> float:
    """The paper's way: a matplotlib figure redrawn and saved as an image for every step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    game_map = load_map("paper")
    start = time.perf_counter()
    for step, (poses, _sensed) in enumerate(states):
        fig, ax = plt.subplots(figsize=(6.4, 6.72), dpi=100)  # 640 x 672 px, as the OpenCV frame
        for (ax_, ay), (bx, by) in game_map.walls:
            ax.plot([ax_, bx], [ay, by], color="k", lw=2)
        for i, colour in enumerate(("tab:red", "tab:blue")):
            ax.add_patch(Polygon(field_polygon(poses[i]), alpha=0.2, color=colour))
            ax.add_patch(Circle(poses[i, :2], 0.3, color=colour))
        ax.set_xlim(0, game_map.width)
        ax.set_ylim(0, game_map.height)
        ax.set_aspect("equal")
        ax.set_title(f"step {step}")
        fig.savefig(out / f"frame_{step:05d}.png")
        plt.close(fig)
    return len(states) / (time.perf_counter() - start)


def bench_command(out: Path, videos: int = 2) -> float:
    """Frames per second of ``pursuit-physics render RUN --episodes 2`` as a whole process."""
    from pursuit_physics.learning import TrainConfig, train

    run = out / "run"
    train(TrainConfig.make(map="paper", episodes=300, seed=1), run, progress=False)
    cli = [sys.executable, "-m", "pursuit_physics.cli", "render", str(run), "--episodes", str(videos), "--quiet"]
    subprocess.run([*cli, "--out", str(out / "warm")], check=True, capture_output=True)  # numba's cache, codecs
    start = time.perf_counter()
    subprocess.run([*cli, "--out", str(out / "videos")], check=True, capture_output=True)
    elapsed = time.perf_counter() - start
    frames = sum(int(p.stem.split("_")[3]) + 1 for p in (out / "videos").glob("episode_*.mp4"))
    return frames / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--baseline-frames", type=int, default=40)
    parser.add_argument("--command", action="store_true", help="also time the render command as a whole process")
    parser.add_argument("--json", action="store_true", help="print machine-readable figures")
    args = parser.parse_args()
    states = episode_states(max(args.frames, args.baseline_frames))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        bench_opencv(states[:20], out)  # warm up codecs and caches
        bench_matplotlib(states[:3], out)  # and matplotlib's (its font cache is built on first use)
        ours = bench_opencv(states[: args.frames], out)
        baseline = bench_matplotlib(states[: args.baseline_frames], out)
        command = bench_command(out) if args.command else None
    figures = {
        "opencv_mp4_fps": round(ours, 1),
        "matplotlib_savefig_fps": round(baseline, 1),
        "speedup": round(ours / baseline, 1),
        "size_px": 640,
    }
    if command is not None:
        figures["render_command_fps"] = round(command, 1)
        figures["render_command_speedup"] = round(command / baseline, 1)
    if args.json:
        print(json.dumps({**figures, "measured": provenance()}, indent=2))
        return
    print(render_table(figures))
    print(f"\nspeed-up: {ours / baseline:.1f}x (target: at least 25x)")
    if command is not None:
        print(f"render command speed-up: {command / baseline:.1f}x (target: at least 25x)")


if __name__ == "__main__":
    main()
