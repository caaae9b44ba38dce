"""Run folders: config, metrics, Q-tables and checkpoints, written atomically.

A run folder holds:

* ``config.json``: every setting, the map (path and content hash), package versions, seed.
* ``metrics.csv``: one row per episode.
* ``checkpoint.npz``: tables, every generator state and the episode count (atomic).
* ``qtables.npz``: both final tables plus metadata, read with ``allow_pickle=False``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import platform
import time
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import AGENTS, Action
from ..files import atomic_write
from ..maps import Map
from .config import TrainConfig

__all__ = [
    "METRICS_FIELDS",
    "Checkpoint",
    "RunError",
    "atomic_write",
    "load_qtables",
    "read_checkpoint",
    "read_config",
    "read_metrics",
]

FORMAT = 1
METRICS_FIELDS = ("episode", "pursuer_return", "evader_return", "steps", "captured", "epsilon")
CONFIG = "config.json"
METRICS = "metrics.csv"
CHECKPOINT = "checkpoint.npz"
QTABLES = "qtables.npz"
_MARKER = "pursuit_physics run"


class RunError(ValueError):
    """A run folder or one of its files is missing, corrupt or foreign; the message names the file."""


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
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


def is_run(folder: Path) -> bool:
    return (folder / CONFIG).is_file()


def write_config(folder: Path, config: TrainConfig, game_map: Map) -> None:
    data = {
        "format": FORMAT,
        "kind": _MARKER,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "config": dataclasses.asdict(config),
        "seed": config.seed,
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
    """The parsed ``config.json`` of a run folder (its ``config`` as a :class:`TrainConfig`)."""
    path = folder / CONFIG
    if not folder.is_dir():
        raise RunError(f"{folder}: no such run folder")
    if not path.is_file():
        raise RunError(f"{folder}: not a run folder (no {CONFIG})")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunError(f"{path}: unreadable run config: {exc}") from None
    if not isinstance(data, dict) or data.get("kind") != _MARKER or "config" not in data:
        raise RunError(f"{path}: not a pursuit_physics run config")
    try:
        data["config"] = TrainConfig(**data["config"])
        data["config"].validate()
    except (TypeError, ValueError) as exc:
        raise RunError(f"{path}: bad setting: {exc}") from None
    return data


def run_map(folder: Path, saved: dict[str, Any]) -> Map:
    """The map a run was trained on: its ``map`` setting, or the absolute path recorded when that
    setting was a relative path from elsewhere; either way it must still hash as it did."""
    from ..env.core import resolve_map
    from ..maps import MapError

    config: TrainConfig = saved["config"]
    recorded = saved.get("map", {})
    try:
        game_map = resolve_map(config.map, config.robot_radius)
    except MapError:
        if not recorded.get("path") or not Path(recorded["path"]).is_file():
            raise
        game_map = resolve_map(recorded["path"], config.robot_radius)
    if recorded.get("sha256") and recorded["sha256"] != game_map.content_hash():
        raise RunError(f"{folder / CONFIG}: the map {config.map!r} changed since the run started")
    return game_map


# --------------------------------------------------------------------------- metrics


def write_metrics_header(folder: Path) -> None:
    atomic_write(folder / METRICS, (",".join(METRICS_FIELDS) + "\n").encode())


def append_metrics(folder: Path, rows: np.ndarray) -> None:
    """Append rows ``(n, 6)`` and fsync."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    for episode, p_ret, e_ret, steps, captured, eps in rows.tolist():
        writer.writerow([int(episode), f"{p_ret:g}", f"{e_ret:g}", int(steps), int(captured), f"{eps:.6f}"])
    with open(folder / METRICS, "a", encoding="utf-8") as f:
        f.write(buffer.getvalue())
        f.flush()
        os.fsync(f.fileno())


def truncate_metrics(folder: Path, episodes: int) -> None:
    """Keep the header and the first ``episodes`` rows (what the last checkpoint covers)."""
    path = folder / METRICS
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True) if path.is_file() else []
    header = ",".join(METRICS_FIELDS) + "\n"
    kept = [line for line in lines[1 : episodes + 1] if line.endswith("\n")]
    if len(kept) < episodes:
        raise RunError(f"{path}: has {len(kept)} complete rows, the checkpoint covers {episodes}")
    atomic_write(path, (header + "".join(kept)).encode())


def read_metrics(folder: Path) -> dict[str, np.ndarray]:
    """``metrics.csv`` as columns."""
    path = folder / METRICS
    if not path.is_file():
        raise RunError(f"{path}: no metrics (has the run started?)")
    try:
        with open(path, encoding="utf-8", newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None or tuple(header) != METRICS_FIELDS:
                raise RunError(f"{path}:1: expected the header {','.join(METRICS_FIELDS)}")
            rows = []
            for line_no, row in enumerate(reader, start=2):
                if len(row) != len(METRICS_FIELDS):
                    raise RunError(f"{path}:{line_no}: expected {len(METRICS_FIELDS)} columns, got {len(row)}")
                rows.append([float(v) for v in row])
    except (OSError, UnicodeDecodeError) as exc:
        raise RunError(f"{path}: unreadable: {exc}") from None
    except ValueError as exc:
        if isinstance(exc, RunError):
            raise
        raise RunError(f"{path}: not a number: {exc}") from None
    data = np.array(rows, dtype=np.float64).reshape(-1, len(METRICS_FIELDS))
    return {name: data[:, i] for i, name in enumerate(METRICS_FIELDS)}


# --------------------------------------------------------------------------- tables and checkpoints


@dataclass
class Checkpoint:
    """Everything a run needs to continue exactly: tables, generator states, episodes done."""

    episodes_done: int
    tables: dict[str, np.ndarray]
    rng_states: dict[str, dict[str, Any]]
    config_hash: str


def _read_npz(path: Path, what: str) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise RunError(f"{path}: no {what}")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise RunError(f"{path}: corrupt or not a {what} ({type(exc).__name__}: {exc})"[:300]) from None


def write_checkpoint(folder: Path, checkpoint: Checkpoint) -> None:
    arrays = {f"table_{agent}": checkpoint.tables[agent] for agent in AGENTS}
    arrays["episodes_done"] = np.array(checkpoint.episodes_done, dtype=np.int64)
    arrays["rng_states"] = np.array(json.dumps(checkpoint.rng_states))
    arrays["config_hash"] = np.array(checkpoint.config_hash)
    arrays["kind"] = np.array(f"{_MARKER} checkpoint")
    arrays["format"] = np.array(FORMAT, dtype=np.int64)
    atomic_write(folder / CHECKPOINT, _npz_bytes(arrays))


def read_checkpoint(folder: Path, state_shape: tuple[int, ...]) -> Checkpoint:
    path = folder / CHECKPOINT
    data = _read_npz(path, "checkpoint")
    required = {"table_pursuer", "table_evader", "episodes_done", "rng_states", "config_hash", "kind"}
    if not required <= set(data) or str(data["kind"]) != f"{_MARKER} checkpoint":
        raise RunError(f"{path}: not a pursuit_physics checkpoint (keys: {', '.join(sorted(data))})")
    tables = {agent: data[f"table_{agent}"] for agent in AGENTS}
    for agent, table in tables.items():
        if table.shape != state_shape + (len(Action),) or not np.isfinite(table).all():
            raise RunError(f"{path}: table_{agent} has shape {table.shape}, expected {state_shape + (len(Action),)}")
    try:
        rng_states = json.loads(str(data["rng_states"]))
    except json.JSONDecodeError as exc:
        raise RunError(f"{path}: corrupt generator states: {exc}") from None
    return Checkpoint(int(data["episodes_done"]), tables, rng_states, str(data["config_hash"]))


def write_qtables(folder: Path, tables: dict[str, np.ndarray], game_map: Map, sensor: str, config_hash: str) -> None:
    arrays: dict[str, np.ndarray] = {agent: tables[agent] for agent in AGENTS}
    arrays["grid"] = np.array([game_map.width, game_map.height], dtype=np.int64)
    arrays["sensor"] = np.array(sensor)
    arrays["actions"] = np.array([a.name.lower() for a in Action])
    arrays["state_axes"] = np.array(["x", "y", "heading", "z", "action"])
    arrays["map_sha256"] = np.array(game_map.content_hash())
    arrays["config_hash"] = np.array(config_hash)
    arrays["kind"] = np.array(f"{_MARKER} qtables")
    arrays["format"] = np.array(FORMAT, dtype=np.int64)
    atomic_write(folder / QTABLES, _npz_bytes(arrays))


def load_qtables(path: str | Path) -> dict[str, Any]:
    """Read a ``qtables.npz`` (a run folder or the file); a corrupt or foreign file raises :class:`RunError`."""
    path = Path(path)
    if path.is_dir():
        path = path / QTABLES
    data = _read_npz(path, "Q-table file")
    required = {"pursuer", "evader", "grid", "sensor", "actions", "kind"}
    if not required <= set(data) or str(data["kind"]) != f"{_MARKER} qtables":
        raise RunError(f"{path}: not a pursuit_physics Q-table file (keys: {', '.join(sorted(data))})")
    w, h = (int(v) for v in data["grid"])
    n_z = 2 if str(data["sensor"]) == "binary" else 6
    expected = (w, h, 4, n_z, len(Action))
    for agent in AGENTS:
        table = data[agent]
        if table.shape != expected or table.dtype.kind != "f" or not np.isfinite(table).all():
            raise RunError(f"{path}: table {agent!r} has shape {table.shape}, expected {expected} of finite floats")
    return {
        "pursuer": data["pursuer"],
        "evader": data["evader"],
        "grid": (w, h),
        "sensor": str(data["sensor"]),
        "map_sha256": str(data.get("map_sha256", "")),
    }
