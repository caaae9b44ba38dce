"""Seed sweeps: a grid of training settings x seeds, each trial an ordinary run folder (train, then
eval), summarized as means over seeds with 95% confidence intervals.

Trials run in child processes, ``--parallel`` at a time, on this machine (``local``) or through
Ray Tune (``ray``). A trial's files do not depend on the backend, the parallelism or on being
interrupted: each trial trains deterministically from its seed and resumes from its
checkpoint. Every child process dies with the sweep (on Linux, through ``PR_SET_PDEATHSIG``),
so killing the sweep, even with SIGKILL, leaves no trial running; running the same command
again skips finished trials and resumes the others.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import logging
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..constants import TEAMS
from ..files import atomic_write, safe_name
from ..plugins import PluginError
from ..stats import t_interval
from . import runs
from .config import BACKENDS, EvalConfig, ExploitConfig, SweepConfig, TrainConfig, parse_seeds

__all__ = ["BACKENDS", "SweepConfig", "Trial", "parse_seeds", "run_sweep", "summarize_sweep", "t_interval"]

log = logging.getLogger(__name__)

SWEEP_FILE = "sweep.json"
_KIND = "pursuit_physics sweep"
NOT_GRIDDED = ("seed", "workers")
"""Train settings a sweep does not take from the grid: the seed comes from ``--seeds``, and each
trial steps its physics in its own process (results never depend on it)."""


def grid_settings(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values, flags in the order given, values in the order given."""
    names = list(grid)
    return [dict(zip(names, values, strict=True)) for values in itertools.product(*(grid[n] for n in names))]


def setting_name(setting: dict[str, Any]) -> str:
    """A folder name for a setting: ``lr-0.1_map-paper`` (``default`` for the empty one)."""
    parts = [f"{k}-{Path(str(v)).stem if k == 'map' else v}" for k, v in setting.items()]
    return safe_name("_".join(parts)) if parts else "default"


@dataclass(frozen=True)
class Trial:
    """One setting at one seed: a run folder under the sweep's folder."""

    setting: dict[str, Any]
    seed: int
    folder: Path

    def train_config(self, base: dict[str, Any]) -> TrainConfig:
        return TrainConfig.make(**{**base, **self.setting, "seed": self.seed, "workers": 1})

    def eval_config(self, eval_episodes: int) -> EvalConfig:
        return EvalConfig(episodes=eval_episodes, seed=self.seed, workers=1)

    def exploit_configs(
        self, base: dict[str, Any], eval_episodes: int, episodes: int, warm: bool = False
    ) -> list[ExploitConfig]:
        """The trial's best responses: one against each side that learns (none with ``episodes`` 0),
        and with ``warm`` a warm one beside each."""
        if not episodes:
            return []
        train = self.train_config(base)
        return [
            ExploitConfig(
                against=team, episodes=episodes, eval_episodes=eval_episodes, seed=self.seed, workers=1, warm=hot
            )
            for hot in ((False, True) if warm else (False,))
            for team in TEAMS
            if train.policy_of(team) == "learn"
        ]

    def spec(
        self, base: dict[str, Any], eval_episodes: int, exploit_episodes: int = 0, warm: bool = False
    ) -> dict[str, Any]:
        """What a trial process needs, as JSON."""
        exploits = self.exploit_configs(base, eval_episodes, exploit_episodes, warm)
        return {
            "folder": str(self.folder),
            "train": self.train_config(base).flat(),
            "eval": dataclasses.asdict(self.eval_config(eval_episodes)),
            "exploit": [dataclasses.asdict(c) for c in exploits],
        }


def plan(out: Path, grid: dict[str, list[Any]], base: dict[str, Any], config: SweepConfig) -> list[Trial]:
    """The trials of a sweep, every one checked to be a valid run (bad values fail here, before the disk)."""
    trials = []
    names = set()
    for setting in grid_settings(grid):
        name = setting_name(setting)
        if name in names:
            raise ConfigError("grid", f"two settings share the folder name {name!r}; give distinct values")
        names.add(name)
        for seed in parse_seeds(config.seeds):
            trial = Trial(setting, seed, out / name / f"seed-{seed}")
            trial.train_config(base).validate()
            trials.append(trial)
    return trials


def _describe(grid: dict[str, list[Any]], base: dict[str, Any], config: SweepConfig) -> dict[str, Any]:
    """What makes a sweep the same sweep (resuming it must not change it)."""
    description = {
        "kind": _KIND,
        "grid": grid,
        "base": base,
        "seeds": parse_seeds(config.seeds),
        "eval_episodes": config.eval_episodes,
    }
    if config.exploit_episodes:  # absent at 0, as in sweeps made before exploitability was part of them
        description["exploit_episodes"] = config.exploit_episodes
    if config.exploit_warm:  # absent unless asked, likewise
        description["exploit_warm"] = True
    return description


ADDABLE = ("exploit_episodes", "exploit_warm")
"""What a sweep may gain when it is run again: its trials' training stays as it is."""


def _claim(out: Path, description: dict[str, Any]) -> dict[str, Any]:
    """Create the sweep folder, or check that the one there is this same sweep; return the
    description the folder holds (what it measured beyond ``description`` included)."""
    path = out / SWEEP_FILE
    if path.is_file():
        try:
            found = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise runs.RunError(f"{path}: unreadable sweep file: {exc}") from None
        wanted = json.loads(json.dumps(description))
        added = [k for k in ADDABLE if k not in found and k in wanted]
        if added and {k: v for k, v in wanted.items() if k not in added} == found:
            # exploitability (or warm best responses) added to a sweep: its trials' training is unchanged
            log.info("%s: adding each trial's %s", out, " and ".join(k.replace("_", " ") for k in added))
            atomic_write(path, (json.dumps(description, indent=2) + "\n").encode())
            return description
        if not added and {k: v for k, v in found.items() if k not in ADDABLE or k in wanted} == wanted:
            if found != wanted:  # run again without what was added: the trials and the summary keep it
                log.info("%s: keeps the exploitability it measured", out)
            return found
        if found != wanted:
            changed = sorted(k for k in description if found.get(k) != json.loads(json.dumps(description[k])))
            raise runs.RunError(
                f"{out}: holds another sweep (its {', '.join(changed)} differ); resume it with the same "
                f"command, or give a new --out"
            )
        return description
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise runs.RunError(f"{out}: exists and is not a sweep folder")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(path, (json.dumps(description, indent=2) + "\n").encode())
    return description


def _finished(trial: Trial, spec: dict[str, Any]) -> bool:
    """Trained, evaluated with the sweep's own settings (not those of a later ``eval``) and, if the
    sweep measures it, exploited with them."""
    from .evaluate import find_evaluation

    return (
        (trial.folder / runs.QTABLES).is_file()
        and find_evaluation(trial.folder, EvalConfig(**spec["eval"])) is not None
        and all(_exploited(trial.folder, ExploitConfig(**c)) for c in spec["exploit"])
    )


def _exploited(folder: Path, config: ExploitConfig) -> bool:
    """Whether ``folder``'s result for ``config`` (``exploit_<against>[_warm].json``) holds a best
    response with its settings."""
    try:
        data = json.loads(config.result_path(folder).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    if not isinstance(data, dict):  # another JSON value where a best response should be: made anew
        return False
    made = (data.get("episodes"), data.get("eval_episodes"), data.get("seed"), data.get("epsilon"))
    return (*made, bool(data.get("warm"))) == (
        config.episodes,
        config.eval_episodes,
        config.seed,
        config.epsilon,
        config.warm,
    )


# --------------------------------------------------------------------------- running trials


def _die_with_parent() -> None:
    """In a child: ask Linux to kill it when the process that started it dies (SIGKILL included)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the sweep's own handlers stop the children
        pass


def trial_command(spec: dict[str, Any]) -> list[str]:
    return [sys.executable, "-m", "pursuit_physics.learning.sweep", json.dumps(spec)]


def start_trial(spec: dict[str, Any]) -> subprocess.Popen:
    """Start one trial in a child process that dies with this one."""
    # one BLAS thread: the trials themselves are the parallelism
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.Popen(trial_command(spec), preexec_fn=_die_with_parent, env=env)  # noqa: PLW1509


def run_trial_process(spec: dict[str, Any]) -> int:
    """Run one trial in a child process that dies with this one; return its exit code."""
    process = start_trial(spec)
    try:
        return process.wait()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def run_trial(spec: dict[str, Any]) -> None:
    """Train (or resume, or skip) and evaluate one trial, in this process."""
    from .evaluate import evaluate_run, find_evaluation
    from .training import train

    folder = Path(spec["folder"])
    config = TrainConfig.make(**spec["train"])
    if not (folder / runs.QTABLES).is_file():
        resume = (folder / runs.CONFIG).is_file()
        train(config, folder, resume=resume, force=not resume and folder.exists(), progress=False)
    eval_config = EvalConfig(**spec["eval"])
    if find_evaluation(folder, eval_config) is None:
        evaluate_run(folder, eval_config)
    for exploit in map(lambda c: ExploitConfig(**c), spec.get("exploit", [])):
        if not _exploited(folder, exploit):
            from .exploit import exploit_run

            exploit_run(folder, exploit, progress=False)


def _run_local(todo: list[dict[str, Any]], parallel: int, progress: Any) -> list[str]:
    """Run trial processes, ``parallel`` at a time; return the folders of those that failed."""
    pending, running, failed = list(todo), {}, []
    try:
        while pending or running:
            while pending and len(running) < parallel:
                spec = pending.pop(0)
                running[spec["folder"]] = start_trial(spec)
            for folder, process in list(running.items()):
                code = process.poll()
                if code is not None:
                    del running[folder]
                    if code != 0:
                        failed.append(folder)
                    if progress is not None:
                        progress.update(1)
            time.sleep(0.05)
    finally:  # Ctrl-C or an error: stop every trial still running (they resume next time)
        for process in running.values():
            if process.poll() is None:
                process.terminate()
        for process in running.values():
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                process.kill()
    return failed


RAY_TRIAL_RETRIES = 3
"""Times Ray Tune starts a trial again after its worker died (with its node, say); each start resumes
the run folder from its last checkpoint, so the trial's files are those of an uninterrupted run."""


def _ray_trial(config: dict[str, Any]) -> dict[str, Any]:
    """The Ray Tune trainable: one trial, in a child process of the Ray worker (the same process a
    local sweep starts, so its files are the same). Its result names the node it ran on and whether
    it resumed a run folder an earlier attempt had checkpointed (Tune keeps both in its records)."""
    import ray

    folder = Path(config["spec"]["folder"])
    resumed = (folder / runs.CHECKPOINT).is_file() and not (folder / runs.QTABLES).is_file()
    code = run_trial_process(config["spec"])  # a failing trial returns its status: retried it would fail again
    return {"exit_code": code, "node_id": ray.get_runtime_context().get_node_id(), "resumed": resumed}


def _run_ray(todo: list[dict[str, Any]], parallel: int, address: str, storage: Path) -> list[str]:
    try:
        import ray
        from ray import tune
    except ImportError:
        raise ConfigError("backend", "the ray backend needs Ray Tune: pip install 'pursuit_physics[ray]'") from None
    started = False
    if not ray.is_initialized():
        ray.init(
            address=address or None,
            num_cpus=None if address else parallel,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
        started = True
    try:
        tuner = tune.Tuner(
            tune.with_resources(_ray_trial, {"cpu": 1}),
            param_space={"spec": tune.grid_search(todo)},
            tune_config=tune.TuneConfig(max_concurrent_trials=parallel),
            run_config=tune.RunConfig(
                name="ray",
                storage_path=str(storage.resolve()),
                verbose=0,
                failure_config=tune.FailureConfig(max_failures=RAY_TRIAL_RETRIES),
            ),
        )
        results = tuner.fit()
        failed = []
        for result in results:
            code = (result.metrics or {}).get("exit_code")
            if result.error is not None or code != 0:
                failed.append(result.config["spec"]["folder"])
        return failed
    finally:
        if started:
            ray.shutdown()


def run_sweep(
    out: Path, grid: dict[str, list[Any]], base: dict[str, Any], config: SweepConfig, progress: bool = True
) -> dict[str, Any]:
    """Run (or resume) a sweep into ``out``; write and return its summary."""
    config.validate()
    trials = plan(out, grid, base, config)
    held = _claim(out, _describe(grid, base, config))
    # run again without the best responses it added, a sweep still has them: they stay in its summary
    config = dataclasses.replace(
        config, exploit_episodes=held.get("exploit_episodes", 0), exploit_warm=bool(held.get("exploit_warm"))
    )
    specs = [t.spec(base, config.eval_episodes, config.exploit_episodes, config.exploit_warm) for t in trials]
    todo = [spec for trial, spec in zip(trials, specs, strict=True) if not _finished(trial, spec)]
    log.info(
        "sweep %s: %d settings x %d seeds, %d trials to run (%d done), %d at once on %s",
        out,
        len(grid_settings(grid)),
        len(parse_seeds(config.seeds)),
        len(todo),
        len(trials) - len(todo),
        config.parallel,
        config.backend,
    )
    if todo:
        if config.backend == "ray":
            failed = _run_ray(todo, config.parallel, config.ray_address, out)
        else:
            bar = None
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=len(todo), unit="trial", desc="sweep", dynamic_ncols=True)
            try:
                failed = _run_local(todo, config.parallel, bar)
            finally:
                if bar is not None:
                    bar.close()
        if failed:
            raise runs.RunError(
                f"{len(failed)} trial(s) failed, first {failed[0]} (its error is above); run the sweep again to retry"
            )
    summary = summarize_sweep(out, trials, config.eval_episodes, config.exploit_episodes, base, config.exploit_warm)
    atomic_write(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
    atomic_write(out / "summary.csv", summary_csv(summary).encode())
    return summary


# --------------------------------------------------------------------------- statistics


EVAL_METRICS = ("capture_rate", "median_steps", "pursuer_return_mean", "evader_return_mean")
TRAINING_SPLIT = 0.4
"""The training figures are taken over the first 40% and the last 60% of the episodes (the paper's
episodes 0-40k and 40k-100k)."""


def training_figures(metrics: dict[str, np.ndarray]) -> dict[str, float]:
    """Median steps and capture rate over the first 40% and the last 60% of a run's episodes."""
    n = len(metrics["episode"])
    cut = int(round(TRAINING_SPLIT * n))
    out = {}
    for part, rows in (("early", slice(0, cut)), ("late", slice(cut, n))):
        steps, captured = metrics["steps"][rows], metrics["captured"][rows]
        out[f"median_steps_{part}"] = float(np.median(steps)) if len(steps) else float("nan")
        out[f"capture_rate_{part}"] = float(captured.mean()) if len(captured) else float("nan")
    return out


def _evaluation_results(trial: Trial, eval_episodes: int) -> list[dict[str, Any]]:
    """The rows of the trial's evaluation made with the sweep's settings (not one a later ``eval`` added)."""
    from .evaluate import find_evaluation

    path = find_evaluation(trial.folder, trial.eval_config(eval_episodes))
    if path is None:
        raise runs.RunError(f"{trial.folder}: holds no evaluation with the sweep's settings; run the sweep again")
    return json.loads(path.read_text(encoding="utf-8"))["results"]


EXPLOIT_METRICS = {
    "gain": lambda r: r["gain"]["return_mean"],
    "learned_capture_rate": lambda r: r["learned"]["capture_rate"],
    "best_response_capture_rate": lambda r: r["best_response"]["capture_rate"],
    "learned_median_steps": lambda r: r["learned"]["median_steps"],
    "best_response_median_steps": lambda r: r["best_response"]["median_steps"],
}
"""What the summary keeps of each trial's best response against a side: the return it gains over the
run's own agent of the other side, and the capture rates and median steps of both against the frozen side."""


def _exploit_figures(group: list[Trial], configs: list[list[ExploitConfig]]) -> list[dict[str, Any]]:
    figures = []
    for config in configs[0] if configs else []:
        results = [json.loads(config.result_path(t.folder).read_text()) for t in group]
        for name, read in EXPLOIT_METRICS.items():
            values = [float(read(r)) for r in results]
            mean, ci, n = t_interval(values)
            figure = {"against": config.against, "metric": name, "mean": mean, "ci": ci, "n": n, "values": values}
            figures.append({**figure, "warm": True} if config.warm else figure)
    return figures


def summarize_sweep(
    out: Path,
    trials: list[Trial],
    eval_episodes: int,
    exploit_episodes: int = 0,
    base: dict[str, Any] | None = None,
    exploit_warm: bool = False,
) -> dict[str, Any]:
    """Per setting, every eval row's metrics (of each trial's evaluation with the sweep's settings),
    the training figures and, with ``exploit_episodes``, each side's exploitability, as means over
    seeds with 95% Student-t intervals, and each seed's value (``values``, in the order of ``seeds``)."""
    settings: list[dict[str, Any]] = []
    by_setting: dict[str, list[Trial]] = {}
    for trial in trials:
        by_setting.setdefault(json.dumps(trial.setting, sort_keys=True), []).append(trial)
    for group in by_setting.values():
        evals = [_evaluation_results(t, eval_episodes) for t in group]
        metrics = []
        for i, row in enumerate(evals[0]):
            for name in EVAL_METRICS:
                values = [float(rows[i][name]) for rows in evals]
                mean, ci, n = t_interval(values)
                pairing = {"pursuer": row["pursuer"], "evader": row["evader"], "metric": name}
                metrics.append({**pairing, "mean": mean, "ci": ci, "n": n, "values": values})
        figures = [training_figures(runs.read_metrics(t.folder)) for t in group]
        training = []
        for name in figures[0]:
            values = [float(f[name]) for f in figures]
            mean, ci, n = t_interval(values)
            training.append({"metric": name, "mean": mean, "ci": ci, "n": n, "values": values})
        entry = {
            "setting": group[0].setting,
            "folder": str(group[0].folder.parent.relative_to(out)),
            "seeds": [t.seed for t in group],
            "metrics": metrics,
            "training": training,
        }
        if exploit_episodes:
            configs = [t.exploit_configs(base or {}, eval_episodes, exploit_episodes, exploit_warm) for t in group]
            entry["exploit"] = _exploit_figures(group, configs)
        settings.append(entry)
    return {"interval": "95% Student t over seeds", "settings": settings}


def summary_csv(summary: dict[str, Any]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["setting", "seeds", "pursuer", "evader", "metric", "mean", "ci_low", "ci_high", "n"])
    for s in summary["settings"]:
        name = json.dumps(s["setting"], sort_keys=True)
        seeds = " ".join(str(x) for x in s["seeds"])
        for m in s["metrics"]:
            writer.writerow([name, seeds, m["pursuer"], m["evader"], m["metric"], f"{m['mean']:.6g}",
                             f"{m['ci'][0]:.6g}", f"{m['ci'][1]:.6g}", m["n"]])  # fmt: skip
        for m in s["training"]:
            writer.writerow([name, seeds, "", "", m["metric"], f"{m['mean']:.6g}",
                             f"{m['ci'][0]:.6g}", f"{m['ci'][1]:.6g}", m["n"]])  # fmt: skip
        for m in s.get("exploit", []):  # the frozen side in its column, the best response's in the other
            sides = ("frozen", "best response") if m["against"] == "pursuer" else ("best response", "frozen")
            kind = "exploit_warm" if m.get("warm") else "exploit"
            writer.writerow([name, seeds, *sides, f"{kind}_{m['metric']}", f"{m['mean']:.6g}",
                             f"{m['ci'][0]:.6g}", f"{m['ci'][1]:.6g}", m["n"]])  # fmt: skip
    return buffer.getvalue()


def read_sweep(out: Path) -> tuple[dict[str, Any], list[Trial]]:
    """A sweep folder's description and trials (for plotting)."""
    path = out / SWEEP_FILE
    try:
        description = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise runs.RunError(f"{path}: unreadable sweep file: {exc}") from None
    if not isinstance(description, dict) or description.get("kind") != _KIND:
        raise runs.RunError(f"{path}: not a pursuit_physics sweep")
    trials = [
        Trial(setting, seed, out / setting_name(setting) / f"seed-{seed}")
        for setting in grid_settings(description["grid"])
        for seed in description["seeds"]
    ]
    return description, trials


def is_sweep(folder: Path) -> bool:
    return (folder / SWEEP_FILE).is_file()


if __name__ == "__main__":  # a trial process: python -m pursuit_physics.learning.sweep SPEC_JSON
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the sweep decides when its trials stop
    try:
        run_trial(json.loads(sys.argv[1]))
    except (runs.RunError, ConfigError, OSError, ValueError, PluginError) as exc:
        print(f"trial {json.loads(sys.argv[1])['folder']}: {exc}", file=sys.stderr)
        sys.exit(1)
