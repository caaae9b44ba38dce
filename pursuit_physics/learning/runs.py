"""Run folders: config, metrics, Q-tables and checkpoints, written atomically.

A run folder holds:

* ``config.json``: every setting, the map (path and content hash), package versions, seed.
* ``metrics.csv``: one row per episode: its number, every agent's return, its length, whether
  every evader was captured, how many were, and the epsilon it was played with.
* ``checkpoint.npz``: every learner's state, every generator state and the episode count (atomic).
* ``qtables.npz``: the final state of every learner (named by agent, ``pursuer_0``, or by
  team with shared tables, ``pursuers``), each learner's kind, plus metadata, read with
  ``allow_pickle=False``. A learner's state is the arrays its ``state()`` returns: entry
  ``pursuer_0`` for its ``table``, ``pursuer_0.KEY`` for any other ``KEY``. A Q-learner's
  file is so one table per learner, as in format 2, which is read too.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import time
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError, flat_fields
from ..constants import Action, agent_names
from ..env.config import GameConfig
from ..env.rollout import Finished
from ..files import atomic_write, storage_error
from ..maps import MAX_CELLS, Map
from ..sensors.registry import is_sensor, unknown_sensor
from .config import LATER_SETTINGS, TrainConfig
from .registry import is_learner, unknown_learner

__all__ = [
    "Checkpoint",
    "RunError",
    "atomic_write",
    "load_qtables",
    "read_checkpoint",
    "read_config",
    "metrics_fields",
    "read_metrics",
]

FORMAT = 3
READABLE_FORMATS = (2, 3)
"""Format 2 stored one table per learner, and no learner kinds (all were the run's ``learner``)."""
CONFIG = "config.json"
LOCK = ".lock"
"""The empty file a training process holds locked (``flock``) in its run folder: a second process
that would train into the same folder (``--resume``, ``--force``, a sweep run twice) is refused.
The kernel drops the lock when its holder exits, however it ends, so a killed run resumes."""
METRICS = "metrics.csv"
CHECKPOINT = "checkpoint.npz"
QTABLES = "qtables.npz"
SNAPSHOTS = "snapshots"
"""the folder of a run's snapshots (``snapshot_every``), one run folder per episode count"""
_MARKER = "pursuit_physics run"


class RunError(ValueError):
    """A run folder or one of its files is missing, corrupt or foreign; the message names the file."""


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """What ``np.savez_compressed`` writes, with a fixed timestamp on every member, so the same
    arrays give the same bytes (np.savez stamps the current time into the zip)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as archive:
        for name, value in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
    return buffer.getvalue()


def package_versions() -> dict[str, str]:
    names = ("pursuit_physics", "pymunk", "numpy", "gymnasium", "pettingzoo")
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


# --------------------------------------------------------------------------- config


TRAINING = "training.json"


def write_training_record(folder: Path, seconds: float, env_steps: int, episodes: int, resumed: bool) -> None:
    """What the last ``train`` of a run did: its wall time, env-steps and episodes (of that invocation)."""
    record = {"seconds": round(seconds, 3), "env_steps": int(env_steps), "episodes": int(episodes), "resumed": resumed}
    atomic_write(folder / TRAINING, (json.dumps(record, indent=2) + "\n").encode())


def is_run(folder: Path) -> bool:
    return (folder / CONFIG).is_file()


def write_config(folder: Path, config: TrainConfig, game: GameConfig) -> None:
    game_map = game.map
    data = {
        "format": FORMAT,
        "kind": _MARKER,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "config": config.flat(),
        "seed": config.seed,
        "game": game.settings(),
        "agents": list(game.agents),
        "map": {
            "name": game_map.name,
            "path": str(game_map.source.resolve()) if game_map.source else None,
            "sha256": game_map.content_hash(),
            "size": [game_map.width, game_map.height],
        },
        "versions": package_versions(),
    }
    atomic_write(folder / CONFIG, (json.dumps(data, indent=2) + "\n").encode())


def read_config(folder: Path) -> dict[str, Any]:
    """The parsed ``config.json`` of a run folder (its ``config`` as a :class:`TrainConfig`), checked
    field by field: every setting present, none unknown, each of the right type and range."""
    path = folder / CONFIG
    if not folder.is_dir():
        raise RunError(f"{folder}: no such run folder")
    if not path.is_file():
        raise RunError(f"{folder}: not a run folder (no {CONFIG})")
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise RunError(f"{path}: unreadable run config: {str(exc)[:120]}") from None
    if not isinstance(data, dict) or data.get("kind") != _MARKER or not isinstance(data.get("config"), dict):
        raise RunError(f"{path}: not a pursuit_physics run config")
    settings = data["config"]
    names = [f.name for f in flat_fields(TrainConfig)]
    for key in settings:
        if key not in names:
            raise RunError(f"{path}: config.{key}: unknown setting")
    if data.get("format") not in READABLE_FORMATS:
        raise RunError(f"{path}: format {data.get('format')!r}: this version reads run folders of format 2 and 3")
    for key in names:
        if key not in settings:
            if key not in LATER_SETTINGS:
                raise RunError(f"{path}: config.{key}: missing setting")
            settings[key] = LATER_SETTINGS[key]  # a run folder from before the setting existed
    try:
        data["config"] = TrainConfig.make(**settings)
        data["config"].validate()
    except ConfigError as exc:
        raise RunError(f"{path}: config.{exc}") from None
    recorded = data.get("map", {})
    if not isinstance(recorded, dict):
        raise RunError(f"{path}: map: expected a mapping, got {type(recorded).__name__}")
    if not isinstance(recorded.get("path"), str | None) or not isinstance(recorded.get("sha256", ""), str):
        raise RunError(f"{path}: map: 'path' and 'sha256' must be strings")
    return data


def run_map(folder: Path, saved: dict[str, Any]) -> Map:
    """The map a run was trained on: its ``map`` setting, or the absolute path recorded when that
    setting was a relative path from elsewhere; either way it must still hash as it did."""
    from ..env.config import resolve_map
    from ..maps import MapError

    config: TrainConfig = saved["config"]
    recorded = saved.get("map", {})
    try:
        game_map = resolve_map(config.game.map, config.game.robot_radius)
    except MapError:
        if not recorded.get("path") or not Path(recorded["path"]).is_file():
            raise
        game_map = resolve_map(recorded["path"], config.game.robot_radius)
    if recorded.get("sha256") and recorded["sha256"] != game_map.content_hash():
        raise RunError(f"{folder / CONFIG}: the map {config.game.map!r} changed since the run started")
    return game_map


def run_game(folder: Path, saved: dict[str, Any]) -> GameConfig:
    """The game a run was trained in (its map as :func:`run_map` finds it)."""
    try:
        return saved["config"].game_config(run_map(folder, saved))
    except ConfigError as exc:
        raise RunError(f"{folder / CONFIG}: config.{exc}") from None


# --------------------------------------------------------------------------- metrics


def metrics_fields(agents: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The columns of ``metrics.csv`` for a game's agents."""
    return ("episode", *(f"{a}_return" for a in agents), "steps", "captured", "evaders_captured", "epsilon")


def episode_rows(numbers: int | np.ndarray, finished: Finished, epsilon: np.ndarray | float) -> np.ndarray:
    """The metrics rows (as :func:`metrics_fields` orders them) of episodes that ended in one step:
    numbered ``numbers`` (one per episode), or from ``numbers`` on in the order they are reported."""
    n = len(finished.games)
    rows = np.empty((n, finished.returns.shape[1] + 5))
    rows[:, 0] = numbers + np.arange(n) if np.ndim(numbers) == 0 else numbers
    rows[:, 1:-4] = finished.returns
    rows[:, -4] = finished.steps
    rows[:, -3] = finished.captured
    rows[:, -2] = finished.evaders_captured
    rows[:, -1] = epsilon
    return rows


def write_metrics_header(folder: Path, fields: tuple[str, ...]) -> None:
    atomic_write(folder / METRICS, (",".join(fields) + "\n").encode())


def append_metrics(folder: Path, rows: np.ndarray) -> None:
    """Append rows (as :func:`metrics_fields` orders them) and fsync."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    for row in rows.tolist():
        episode, *returns, steps, captured, caught, eps = row
        writer.writerow(
            [int(episode), *(f"{r:g}" for r in returns), int(steps), int(captured), int(caught), f"{eps:.6f}"]
        )
    try:
        with open(folder / METRICS, "a", encoding="utf-8") as f:
            f.write(buffer.getvalue())
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise storage_error(folder / METRICS, exc) from None


def _metrics_lines(path: Path, fields: tuple[str, ...] | None = None) -> tuple[tuple[str, ...], list[str]]:
    """The columns and the lines after the header of ``metrics.csv``; the header must be ours
    (``fields``, when given)."""
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise RunError(f"{path}: no metrics (has the run started?)") from None
    except OSError as exc:
        raise RunError(f"{path}: unreadable: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise RunError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    lines = text.splitlines(keepends=True)
    header = lines[0].rstrip("\r\n").split(",") if lines else []
    agents = [h[: -len("_return")] for h in header if h.endswith("_return")]
    if fields is not None and tuple(header) != fields:
        raise RunError(f"{path}:1: expected the header {','.join(fields)}")
    if (
        not agents
        or tuple(header) != metrics_fields(agents)
        or agents
        != list(
            agent_names(sum(a.startswith("pursuer_") for a in agents), sum(a.startswith("evader_") for a in agents))
        )
    ):
        raise RunError(f"{path}:1: not a metrics header: {','.join(header)[:120]}")
    return tuple(header), lines[1:]


def _metrics_rows(path: Path, fields: tuple[str, ...], lines: list[str], max_steps: int | None = None) -> np.ndarray:
    """Parse and check metric rows: ``episode`` counts 0, 1, 2, ... in file order, returns are
    finite, ``steps`` a whole number >= 1 (at most ``max_steps``), ``captured`` 0 or 1,
    ``evaders_captured`` a whole number, ``epsilon`` in [0, 1]."""
    width = len(fields)
    rows = np.zeros((len(lines), width))
    n_evaders = sum(f.startswith("evader_") for f in fields)
    for i, line in enumerate(lines):
        where = f"{path}:{i + 2}"
        values = line.rstrip("\r\n").split(",")
        if len(values) != width:
            raise RunError(f"{where}: expected {width} columns, got {len(values)}")
        for j, (name, value) in enumerate(zip(fields, values, strict=True)):
            try:
                rows[i, j] = float(value)
            except ValueError:
                raise RunError(f"{where}: {name}: not a number: {value[:20]!r}") from None
        episode, *returns, steps, captured, caught, epsilon = rows[i]
        if episode != i:
            got = _number_text(episode)
            raise RunError(f"{where}: episode: expected {i} (rows are numbered 0, 1, 2, ...), got {got}")
        if not np.isfinite(returns).all():
            raise RunError(f"{where}: returns must be finite")
        if not (steps >= 1 and steps.is_integer() and (max_steps is None or steps <= max_steps)):
            raise RunError(
                f"{where}: steps: expected a whole number in [1, {max_steps or 'max_steps'}], got {_number_text(steps)}"
            )
        if captured not in (0.0, 1.0):
            raise RunError(f"{where}: captured: expected 0 or 1, got {_number_text(captured)}")
        if not (caught.is_integer() and 0 <= caught <= n_evaders) or (captured == 1.0) != (caught == n_evaders):
            raise RunError(
                f"{where}: evaders_captured: expected a whole number in [0, {n_evaders}] that is {n_evaders} "
                f"exactly when captured is 1, got {_number_text(caught)}"
            )
        if not 0.0 <= epsilon <= 1.0:
            raise RunError(f"{where}: epsilon: expected a number in [0, 1], got {_number_text(epsilon)}")
    return rows


def _number_text(x: float) -> str:
    """A number as a metrics check reports it."""
    return f"{x:g}"


def truncate_metrics(folder: Path, fields: tuple[str, ...], episodes: int, max_steps: int | None = None) -> None:
    """Keep the header and the first ``episodes`` rows (what the last checkpoint covers), which must
    be complete and valid; rows after them (an unfinished round's) are dropped."""
    path = folder / METRICS
    _, lines = _metrics_lines(path, fields) if path.is_file() or episodes else (fields, [])
    kept = [line for line in lines[:episodes] if line.endswith("\n")]
    if len(kept) < episodes:
        raise RunError(f"{path}: has {len(kept)} complete rows, the checkpoint covers {episodes}")
    _metrics_rows(path, fields, kept, max_steps)
    atomic_write(path, (",".join(fields) + "\n" + "".join(kept)).encode())


def read_metrics(folder: Path) -> dict[str, np.ndarray]:
    """``metrics.csv`` as columns (:func:`metrics_fields`), every row checked (see docs/training.md for
    the row order)."""
    path = folder / METRICS
    header, lines = _metrics_lines(path)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # a row being written when the file was read
    data = _metrics_rows(path, header, lines)
    agents = [h[: -len("_return")] for h in header[1:] if h.endswith("_return")]
    return {name: data[:, i] for i, name in enumerate(metrics_fields(agents))}


# --------------------------------------------------------------------------- tables and checkpoints


@dataclass
class Checkpoint:
    """Everything a run needs to continue exactly: tables, generator states, episodes done."""

    episodes_done: int
    states: dict[str, dict[str, np.ndarray]]
    """the state of every learner (its ``state()``), by seat name"""
    rng_states: dict[str, dict[str, Any]]
    """``env`` and every learner's generator state"""
    config_hash: str
    steps_done: int = 0
    """env-steps trained (what a deep learner's budget counts)"""


def _declared_sizes(path: Path, what: str) -> None:
    """Refuse an npz whose members declare more bytes than they hold, before anything is allocated
    (a damaged header can declare terabytes: numpy would try to allocate them)."""
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            if not info.filename.endswith(".npy"):
                continue
            with archive.open(info) as member:
                version = np.lib.format.read_magic(member)
                read_header = (
                    np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                )
                shape, _, dtype = read_header(member, max_header_size=10_000)
                header = member.tell()
            declared = math.prod(shape) * dtype.itemsize
            if declared > info.file_size - header:
                name = info.filename[: -len(".npy")]
                raise RunError(
                    f"{path}: damaged {what}: {name} declares {declared:,} bytes ({dtype} {shape}), "
                    f"the file holds {info.file_size - header:,}"[:300]
                )


def _read_npz(path: Path, what: str) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise RunError(f"{path}: no {what}")
    try:
        _declared_sizes(path, what)
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except RunError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError, MemoryError) as exc:
        raise RunError(f"{path}: corrupt or not a {what} ({type(exc).__name__}: {exc})"[:300]) from None


def _state_entries(states: dict[str, dict[str, np.ndarray]], prefix: str) -> dict[str, np.ndarray]:
    """npz entries of learner states: ``PREFIX + seat`` for a ``table``, ``PREFIX + seat.KEY`` otherwise."""
    return {
        f"{prefix}{seat}" if key == "table" else f"{prefix}{seat}.{key}": array
        for seat, state in states.items()
        for key, array in state.items()
    }


def _states(path: Path, data: dict[str, np.ndarray], learners: list[str], prefix: str) -> dict[str, dict[str, Any]]:
    """The learners' states of an npz (see :func:`_state_entries`), numeric arrays."""
    out: dict[str, dict[str, Any]] = {name: {} for name in learners}
    for entry, array in data.items():
        if not entry.startswith(prefix):
            continue
        seat, _, key = entry[len(prefix) :].partition(".")
        if seat not in out:
            continue
        if array.dtype.kind not in "fiub":
            raise RunError(f"{path}: {entry}: expected a numeric array, got {array.dtype}")
        out[seat][key or "table"] = array
    for name, state in out.items():
        if not state:
            keys = ", ".join(sorted(data))
            raise RunError(f"{path}: {prefix}{name}: no state for learner {name!r} (keys: {keys})"[:300])
    return out


def write_checkpoint(folder: Path, checkpoint: Checkpoint) -> None:
    arrays = _state_entries(checkpoint.states, "table_")
    arrays["learners"] = np.array(list(checkpoint.states))
    arrays["episodes_done"] = np.array(checkpoint.episodes_done, dtype=np.int64)
    arrays["rng_states"] = np.array(json.dumps(checkpoint.rng_states))
    arrays["config_hash"] = np.array(checkpoint.config_hash)
    arrays["steps_done"] = np.array(checkpoint.steps_done, dtype=np.int64)
    arrays["kind"] = np.array(f"{_MARKER} checkpoint")
    arrays["format"] = np.array(FORMAT, dtype=np.int64)
    atomic_write(folder / CHECKPOINT, _npz_bytes(arrays))


def _scalar(path: Path, data: dict[str, np.ndarray], key: str, kinds: str, what: str) -> Any:
    value = data[key]
    if value.shape != () or value.dtype.kind not in kinds:
        raise RunError(f"{path}: {key}: expected {what}, got an array of {value.dtype} with shape {value.shape}")
    return value.item()


def read_checkpoint(
    folder: Path,
    config: TrainConfig | None = None,
    learners: list[str] | None = None,
    generators: list[str] | None = None,
) -> Checkpoint:
    """The checkpoint of a run, checked field by field: a state for each of ``learners`` (default:
    one pursuer and one evader; the learners check their own arrays when they load them) and for
    each of ``generators`` (default: ``env`` and the learners'); with ``config``, ``episodes_done``
    must also be where a round of that run ends (a multiple of ``checkpoint_every``, or the budget)."""
    path = folder / CHECKPOINT
    learners = learners or ["pursuer_0", "evader_0"]
    data = _read_npz(path, "checkpoint")
    required = {"episodes_done", "rng_states", "config_hash", "kind"}
    if not required <= set(data) or data["kind"].dtype.kind != "U" or str(data["kind"]) != f"{_MARKER} checkpoint":
        raise RunError(f"{path}: not a pursuit_physics checkpoint (keys: {', '.join(sorted(data))[:200]})")
    states = _states(path, data, learners, "table_")
    episodes_done = int(_scalar(path, data, "episodes_done", "iu", "a whole number"))
    if config is not None:
        budget, every = config.episodes, config.checkpoint_every
        if not (0 <= episodes_done <= budget and (episodes_done % every == 0 or episodes_done == budget)):
            raise RunError(
                f"{path}: episodes_done: {episodes_done} is not where a round of this run ends "
                f"(multiples of checkpoint_every={every}, up to episodes={budget})"
            )
    elif episodes_done < 0:
        raise RunError(f"{path}: episodes_done: must be >= 0, got {episodes_done}")
    config_hash = str(_scalar(path, data, "config_hash", "U", "a string"))
    try:
        rng_states = json.loads(str(_scalar(path, data, "rng_states", "U", "a JSON string")))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise RunError(f"{path}: rng_states: corrupt generator states: {exc}") from None
    if not isinstance(rng_states, dict):
        raise RunError(f"{path}: rng_states: expected a mapping of generator states")
    for name in generators or ("env", *learners):
        if name not in rng_states:
            raise RunError(f"{path}: rng_states.{name}: missing generator state")
        try:
            np.random.PCG64().state = rng_states[name]  # the check: PCG64 validates every field
        except (TypeError, ValueError, KeyError, OverflowError):
            raise RunError(f"{path}: rng_states.{name}: not a PCG64 generator state") from None
    steps_done = int(_scalar(path, data, "steps_done", "iu", "a whole number")) if "steps_done" in data else 0
    if steps_done < 0:
        raise RunError(f"{path}: steps_done: must be >= 0, got {steps_done}")
    return Checkpoint(episodes_done, states, rng_states, config_hash, steps_done)


def write_qtables(
    folder: Path,
    states: dict[str, dict[str, np.ndarray]],
    kinds: dict[str, str],
    game_map: Map,
    sensor: str,
    config_hash: str,
) -> None:
    """The final state of every learner (by seat name), its kind (a registered learner's name) and
    what it was trained on."""
    arrays = _state_entries(states, "")
    arrays["learners"] = np.array(list(states))
    arrays["learner_kinds"] = np.array([kinds[name] for name in states])
    arrays["grid"] = np.array([game_map.width, game_map.height], dtype=np.int64)
    arrays["sensor"] = np.array(sensor)
    arrays["actions"] = np.array([a.name.lower() for a in Action])
    arrays["state_axes"] = np.array(["x", "y", "heading", "z", "action"])
    arrays["map_sha256"] = np.array(game_map.content_hash())
    arrays["config_hash"] = np.array(config_hash)
    arrays["kind"] = np.array(f"{_MARKER} qtables")
    arrays["format"] = np.array(FORMAT, dtype=np.int64)
    atomic_write(folder / QTABLES, _npz_bytes(arrays))


def snapshot_folder(run_dir: Path, episodes: int) -> Path:
    """Where a run keeps its learners as they were after ``episodes`` episodes."""
    return run_dir / SNAPSHOTS / f"episode_{episodes:06d}"


def write_snapshot(
    run_dir: Path,
    episodes: int,
    states: dict[str, dict[str, np.ndarray]],
    kinds: dict[str, str],
    game_map: Map,
    sensor: str,
    config_hash: str,
) -> Path:
    """Keep the learners after ``episodes`` episodes as a run folder of their own (the run's config and
    these learners' ``qtables.npz``), which eval, render and exploit read as they read a finished run.
    The config is written last, so a folder with one is whole."""
    folder = snapshot_folder(run_dir, episodes)
    write_qtables(folder, states, kinds, game_map, sensor, config_hash)
    atomic_write(folder / CONFIG, (run_dir / CONFIG).read_bytes())
    return folder


def load_qtables(path: str | Path) -> dict[str, Any]:
    """Read a ``qtables.npz`` (a run folder or the file), checked field by field; a corrupt or foreign
    file raises :class:`RunError` naming the field. Returns ``states`` (every learner's arrays, by
    learner name), ``kinds`` (each learner's registered name; empty for format 2, whose learners
    are all of the run's ``learner``), ``tables`` (the ``table`` of every learner that has one),
    ``grid``, ``sensor`` and ``map_sha256``."""
    path = Path(path)
    if path.is_dir():
        path = path / QTABLES
    data = _read_npz(path, "Q-table file")
    required = {"grid", "sensor", "actions", "kind"}
    if not required <= set(data) or data["kind"].dtype.kind != "U" or str(data["kind"]) != f"{_MARKER} qtables":
        raise RunError(f"{path}: not a pursuit_physics Q-table file (keys: {', '.join(sorted(data))[:200]})")
    grid = data["grid"]
    if grid.dtype.kind not in "iu" or grid.shape != (2,) or not ((grid >= 1) & (grid <= MAX_CELLS)).all():
        raise RunError(f"{path}: grid: expected two whole numbers in [1, {MAX_CELLS}], got {grid!r}"[:200])
    sensor = str(_scalar(path, data, "sensor", "U", "a string"))
    if not is_sensor(sensor):
        raise RunError(f"{path}: sensor: {unknown_sensor(sensor[:40])}")
    sha = str(_scalar(path, data, "map_sha256", "U", "a string")) if "map_sha256" in data else ""
    names = data.get("learners")
    if names is None or names.dtype.kind != "U" or names.ndim != 1 or not 1 <= len(names) <= 64:
        raise RunError(f"{path}: learners: expected a list of learner names")
    learners = [str(n) for n in names]
    kinds: dict[str, str] = {}
    if "learner_kinds" in data:
        listed = data["learner_kinds"]
        if listed.dtype.kind != "U" or listed.shape != names.shape:
            raise RunError(f"{path}: learner_kinds: expected one learner name per learner")
        kinds = dict(zip(learners, (str(k) for k in listed), strict=True))
        for name, kind in kinds.items():
            if not is_learner(kind):
                raise RunError(f"{path}: learner_kinds.{name}: {unknown_learner(kind[:40])}")
    states = _states(path, data, learners, "")
    for name, state in states.items():
        for key, array in state.items():
            if array.dtype.kind == "f" and not np.isfinite(array).all():
                raise RunError(f"{path}: {name if key == 'table' else f'{name}.{key}'}: holds non-finite values")
    w, h = (int(v) for v in grid)
    tables = {name: state["table"] for name, state in states.items() if "table" in state}
    return {"states": states, "kinds": kinds, "tables": tables, "grid": (w, h), "sensor": sensor, "map_sha256": sha}


def lock_run(folder: Path, create: bool = True) -> int | None:
    """Lock ``folder``'s :data:`LOCK` file for this process; return its descriptor (close it to
    unlock), or None where there is nothing to lock (no ``flock`` on this platform, or
    ``create=False`` and no lock file). A folder another process holds is a RunError."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, as before
        return None
    try:
        fd = os.open(folder / LOCK, os.O_RDWR | (os.O_CREAT if create else 0), 0o644)
    except FileNotFoundError:
        if create:
            raise RunError(f"{folder}: no such run folder") from None
        return None
    except OSError as exc:
        raise storage_error(folder / LOCK, exc, "cannot lock the run") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise RunError(
            f"{folder}: another process is training this run; let it finish (or stop it, then --resume)"
        ) from None
    return fd


def unlock_run(fd: int | None) -> None:
    """Release a :func:`lock_run` lock (the file stays: removing it would race another locker)."""
    if fd is not None:
        os.close(fd)
