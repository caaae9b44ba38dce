"""Deep and tabular pursuers side by side: one Markdown table from seed sweeps of PPO and of the tabular learner.

    pursuit-physics sweep --out sweeps/deep-small --map small --learner ppo --observation lidar \\
        --continuous-actions true,false --evader-policy random,flee --steps 150000 --envs 8 \\
        --seeds 0-2 --eval-episodes 500
    pursuit-physics sweep --out sweeps/q-small --map small --learner q --evader-policy random,flee \\
        --episodes 2000 --lr 0.1 --envs 16 --seeds 0-2 --eval-episodes 500
    python -m pursuit_physics.analysis.deep_table sweeps/deep-small sweeps/q-small [more sweeps]

Rows, per map and training evader (random or flee): the PPO pursuer on the lidar with continuous
and with discrete actions, the tabular learner on the grid, and the scripted chaser and a random
pursuer (the baselines of the same evaluations), each against the evader it trained with. Every
figure is the mean over seeds with a 95% Student-t interval (clipped to what it can be: a rate to
0-100%, a median to 0 and the episode limit); capture within the episode limit,
median steps (an uncaught episode counts its full length), that median over the random
pursuer's, and each learner's env-steps and wall time of training (``RUN/training.json``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from pursuit_physics.analysis import finished_sweeps
from pursuit_physics.constants import MAX_STEPS
from pursuit_physics.stats import t_interval


def _metric(setting: dict[str, Any], pursuer: str, evader: str, name: str) -> dict[str, Any] | None:
    return next(
        (m for m in setting["metrics"] if m["pursuer"] == pursuer and m["evader"] == evader and m["metric"] == name),
        None,
    )


def _cell(m: dict[str, Any] | None, percent: bool = False, clip: tuple[float, float] = (0.0, 1e9)) -> str:
    if m is None:
        return ""
    lo, hi = max(m["ci"][0], clip[0]), min(m["ci"][1], clip[1])
    if percent:
        return f"{100 * m['mean']:.0f}% ({100 * lo:.0f}-{100 * hi:.0f})"
    return f"{m['mean']:.1f} ({lo:.1f}-{hi:.1f})"


def _training(sweep: Path, setting: dict[str, Any]) -> tuple[str, str]:
    """Mean env-steps and wall time of a setting's trials, from their ``training.json``."""
    steps, seconds = [], []
    for seed in setting["seeds"]:
        path = sweep / setting["folder"] / f"seed-{seed}" / "training.json"
        if path.is_file():
            record = json.loads(path.read_text())
            steps.append(record["env_steps"])
            seconds.append(record["seconds"])
    if not steps:
        return "", ""
    mean_s, ci_s, _ = t_interval(seconds)
    return f"{sum(steps) / len(steps):,.0f}", f"{mean_s:.0f} s ({max(ci_s[0], 0):.0f}-{ci_s[1]:.0f})"


def _label(sweep: dict[str, Any], setting: dict[str, Any]) -> str:
    merged = {**sweep["base"], **setting["setting"]}
    learner = merged.get("learner", "q")
    if learner == "ppo":
        actions = "continuous" if merged.get("continuous_actions") else "discrete"
        return f"PPO (lidar, {actions} actions)"
    return f"tabular {learner} (grid)"


def rows(sweeps: list[Path]) -> list[dict[str, Any]]:
    """One row per (map, evader, pursuer), in the order of the table."""
    out: dict[tuple[str, str], list[dict[str, Any]]] = {}
    baselines: dict[tuple[str, str], dict[str, dict[str, Any]]] = {}
    for folder in sweeps:
        sweep = json.loads((folder / "sweep.json").read_text())
        summary = json.loads((folder / "summary.json").read_text())
        for setting in summary["settings"]:
            merged = {**sweep["base"], **setting["setting"]}
            key = (str(merged.get("map", "paper")), str(merged.get("evader_policy", "learn")))
            evader = key[1] if key[1] in ("random", "flee") else "learned"
            steps, seconds = _training(folder, setting)
            longest = int(merged.get("max_steps", MAX_STEPS))  # no median exceeds the episode limit
            out.setdefault(key, []).append(
                {
                    "pursuer": _label(sweep, setting),
                    "max_steps": longest,
                    "capture": _metric(setting, "learned", evader, "capture_rate"),
                    "median": _metric(setting, "learned", evader, "median_steps"),
                    "steps": steps,
                    "seconds": seconds,
                    "seeds": len(setting["seeds"]),
                }
            )
            for name in ("chase", "random"):
                if _metric(setting, name, evader, "median_steps") and name not in baselines.get(key, {}):
                    baselines.setdefault(key, {})[name] = {
                        "pursuer": f"{name} (scripted)" if name == "chase" else "random",
                        "capture": _metric(setting, name, evader, "capture_rate"),
                        "median": _metric(setting, name, evader, "median_steps"),
                        "steps": "",
                        "seconds": "",
                        "seeds": len(setting["seeds"]),
                        "max_steps": longest,
                    }
    table = []
    for key in sorted(out, key=lambda k: (k[0] != "small", k[0], k[1] != "random", k[1])):
        found = baselines.get(key, {})
        reference = found.get("random", {}).get("median")
        learners = sorted(out[key], key=lambda r: (not r["pursuer"].startswith("PPO"), r["pursuer"]))
        for row in [*learners, *(found[n] for n in ("chase", "random") if n in found)]:
            ratio = ""
            if reference and row["median"] and reference["mean"]:
                ratio = f"{row['median']['mean'] / reference['mean']:.2f}"
            table.append({"map": key[0], "evader": key[1], **row, "ratio": ratio})
    return table


def table(sweeps: list[Path]) -> str:
    """The Markdown table of the sweeps' summaries."""
    lines = [
        "| map | evader | pursuer | seeds | env-steps | training time | capture | median steps | over random |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows(sweeps):
        lines.append(
            f"| {r['map']} | {r['evader']} | {r['pursuer']} | {r['seeds']} | {r['steps']} | {r['seconds']} | "
            f"{_cell(r['capture'], percent=True, clip=(0, 1))} | {_cell(r['median'], clip=(0, r['max_steps']))} | "
            f"{r['ratio']} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    sweeps = finished_sweeps(__doc__.splitlines()[0], argv)
    if sweeps is None:
        return 1
    print(table(sweeps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
