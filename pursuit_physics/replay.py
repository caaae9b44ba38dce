"""Episode replays in the browser: ``pursuit-physics replay RUN`` writes one self-contained HTML page.

The page shows why a policy acts, step by step: the map with both robots, their fields of view,
trails and (with a tracker) the belief as a heat map; beside it a panel per agent with its discrete
state in words, its action values (the chosen action marked, and "explored" when it was not the
greedy one), its reward and its return. A timeline scrubs through the episode and marks the steps
whose joint discrete state was seen before in it: a deadlock shows as a run of repeats.

Everything is in the file: the episodes as one zlib-compressed payload (a JSON header followed by
the beliefs' bytes), decompressed by the browser's own ``DecompressionStream``, and the viewer's
script and style (``pursuit_physics/viewer/``, ours). It opens offline from ``file://``.
"""

from __future__ import annotations

import base64
import json
import math
import struct
import zlib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .constants import TEAMS, Action, Heading
from .env.config import GameConfig
from .files import atomic_write, safe_name
from .learning import runs
from .learning.config import ReplayConfig
from .plugins import is_bundled
from .record import Picked, _Episode, pick_episodes
from .sensors import make_tracker

__all__ = ["FORMAT_VERSION", "ReplayConfig", "default_replay_path", "read_replay", "replay_data", "write_replay"]

FORMAT_VERSION = 1
"""The version of the page's payload (``read_replay`` refuses others)."""
_MAGIC = b"PPRP"
_DATA_ID = "replay-data"


def default_replay_path(run_dir: Path, config: ReplayConfig) -> Path:
    """``RUN/replays/<settings>.html``: the file name says who played, the seed and the pick."""
    parts = [f"{config.pursuer}-vs-{config.evader}", f"seed{config.seed}", config.pick]
    if config.until_capture:
        parts[-1] = "capture"
    if config.epsilon:
        parts.append(f"eps{config.epsilon:g}")
    if config.min_steps:
        parts.append(f"min{config.min_steps}")
    if config.episodes != 1:
        parts.append(f"{config.episodes}ep")
    for name in ("pursuers", "evaders"):
        if getattr(config, name):
            parts.append(f"{getattr(config, name)}{name}")
    if config.tracker:
        parts.append(config.tracker)
    return Path(run_dir) / "replays" / f"{safe_name('_'.join(parts))}.html"


def write_replay(run_dir: Path, out: Path | None, config: ReplayConfig, progress: bool = True) -> Path:
    """Play ``run_dir``'s policies as ``config`` asks (episodes picked as ``render`` picks them) and
    write the replay page to ``out`` (default :func:`default_replay_path`); return its path."""
    config.validate()
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else default_replay_path(run_dir, config)
    picked = pick_episodes(run_dir, config, progress, trace=True)
    page = replay_page(replay_data(picked, run_dir, config))
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, page.encode("utf-8"))
    return out


# --------------------------------------------------------------------------- the data


def _rounded(values: np.ndarray, digits: int) -> list:
    """Numbers as JSON lists, rounded (the page shows fewer digits than it keeps)."""
    return np.round(np.asarray(values, dtype=np.float64), digits).tolist()


def _significant(values: np.ndarray, digits: int = 7) -> list:
    """Numbers as JSON lists, to ``digits`` significant digits (action values span many scales)."""
    flat = np.asarray(values, dtype=np.float64)
    return [float(f"{v:.{digits}g}") for v in flat.reshape(-1)]


def _describe_sensor(game_config: GameConfig) -> dict[str, Any]:
    sensor = game_config.sensor_model
    kind = game_config.sensor if is_bundled(sensor) else "plugin"
    return {"name": game_config.sensor, "kind": kind, "values": int(sensor.n_values)}


def _describe_tracker(game_config: GameConfig) -> dict[str, Any] | None:
    if game_config.tracker == "none":
        return None
    tracker = make_tracker(game_config.tracker)
    # the bundled trackers read sector * 2 + confident (sensors.tracker.bearing_readings)
    bearing = is_bundled(tracker)
    return {
        "name": game_config.tracker,
        "values": int(game_config.tracker_values),
        "sectors": int(getattr(tracker, "sectors", 0)) if bearing else 0,
    }


def _repeats(states: np.ndarray, in_play: np.ndarray) -> tuple[list[int], list[int]]:
    """For each frame: the latest earlier frame of the episode with the same joint discrete state
    (every agent's state and who is still in play), or -1; and how many earlier frames had it."""
    last: dict[bytes, int] = {}
    count: dict[bytes, int] = {}
    before, times = [], []
    for t in range(len(states)):
        key = states[t].tobytes() + in_play[t].tobytes()
        before.append(last.get(key, -1))
        times.append(count.get(key, 0))
        last[key] = t
        count[key] = count.get(key, 0) + 1
    return before, times


def _episode_data(
    episode: _Episode, index: int, picked: Picked, blobs: list[bytes], offset: list[int]
) -> dict[str, Any]:
    n_agents = picked.game_config.n_agents
    poses = np.stack(episode.poses)  # (T+1, R, 3)
    states = np.stack(episode.observed).astype(np.int64)  # (T+1, R, D)
    in_play = np.stack(episode.in_play).astype(np.int8)
    steps = len(episode.actions)
    actions = np.stack(episode.actions) if steps else np.zeros((0, n_agents), dtype=np.int64)
    explored = np.stack(episode.explored).astype(np.int8) if steps else np.zeros((0, n_agents), dtype=np.int8)
    rewards = np.stack(episode.rewards) if steps else np.zeros((0, n_agents))
    before, times = _repeats(states, in_play)
    values: dict[str, list | None] = {}
    for agent in range(n_agents):
        rows = [step.get(agent) for step in episode.values]
        if agent in picked.learners and rows and all(r is not None for r in rows):
            values[str(agent)] = _significant(np.stack(rows))
        else:
            values[str(agent)] = None
    out: dict[str, Any] = {
        "index": index,
        "order": int(episode.order),
        "steps": int(episode.steps),
        "captured": bool(episode.captured),
        "poses": _rounded(poses.reshape(-1), 4),
        "states": states.reshape(-1).tolist(),
        "state_size": int(states.shape[-1]),
        "sensed": np.stack(episode.sensed).astype(np.int8).reshape(-1).tolist(),
        "in_play": in_play.reshape(-1).tolist(),
        "actions": (_rounded(actions.reshape(-1), 4) if actions.dtype.kind == "f" else actions.reshape(-1).tolist()),
        "continuous": bool(actions.dtype.kind == "f"),
        "explored": explored.reshape(-1).tolist(),
        "rewards": _rounded(rewards.reshape(-1), 6),
        "values": values,
        "seen_before": before,
        "seen_times": times,
        "belief": None,
        "estimate": None,
    }
    if episode.agent_beliefs:
        beliefs = np.stack(episode.agent_beliefs).astype(np.uint8)  # (frames, R, W, H)
        if len(beliefs) < len(poses):  # the last frame shows the belief before it
            beliefs = np.concatenate([beliefs, beliefs[-1:].repeat(len(poses) - len(beliefs), axis=0)])
        data = np.ascontiguousarray(beliefs).tobytes()
        out["belief"] = {"offset": offset[0], "shape": list(beliefs.shape)}
        blobs.append(data)
        offset[0] += len(data)
    if episode.estimates:
        means = np.stack([m for m, _ in episode.estimates])
        covs = np.stack([c for _, c in episode.estimates]).reshape(len(means), 4)
        out["estimate"] = _rounded(np.concatenate([means, covs], axis=1).reshape(-1), 4)
    return out


def replay_data(picked: Picked, run_dir: Path, config: ReplayConfig) -> tuple[dict[str, Any], bytes]:
    """The page's payload: a JSON-able header and the beliefs' bytes it points into."""
    game = picked.game_config
    game_map = game.map
    agents = []
    for i, name in enumerate(game.agents):
        team = TEAMS[int(game.teams[i])]
        learner = picked.learners.get(i)
        has_values = learner is not None and hasattr(learner, "action_values")
        label = getattr(learner, "values_label", "Q-value") if has_values else None
        agents.append(
            {
                "name": name,
                "team": team,
                "policy": picked.policies[team],
                "learner": learner.__class__.__name__ if learner is not None else None,
                "values_label": label,
            }
        )
    blobs: list[bytes] = []
    offset = [0]
    episodes = [_episode_data(e, i, picked, blobs, offset) for i, e in enumerate(picked.episodes)]
    fov = game.field_of_view
    header = {
        "format": FORMAT_VERSION,
        "run": Path(run_dir).resolve().name,
        "settings": {
            "pursuer": config.pursuer,
            "evader": config.evader,
            "seed": config.seed,
            "epsilon": config.epsilon,
            "pick": "capture" if config.until_capture else config.pick,
            "min_steps": config.min_steps,
        },
        "map": {
            "name": game_map.name,
            "width": game_map.width,
            "height": game_map.height,
            "walls": _rounded(np.asarray(game_map.walls).reshape(-1), 4),
            "solid": np.asarray(game_map.solid, dtype=np.int8).T.reshape(-1).tolist(),  # row y, column x
        },
        "field_of_view": {
            "range": fov.sensor_range,
            "angle": fov.fov,
            "occlusion": fov.occlusion,
        },
        "robot_radius": game.robot_radius,
        "capture_distance": game.capture_distance,
        "max_steps": game.max_steps,
        "agents": agents,
        "actions": [a.name.lower().replace("_", " ") for a in Action],
        "headings": [h.name.lower() for h in Heading],
        "sensor": _describe_sensor(game),
        "tracker": _describe_tracker(game),
        "episodes": episodes,
    }
    return header, b"".join(blobs)


# --------------------------------------------------------------------------- the page


def _payload(header: dict[str, Any], blob: bytes) -> str:
    text = json.dumps(header, separators=(",", ":"), allow_nan=False).encode("utf-8")
    raw = _MAGIC + struct.pack("<I", len(text)) + text + blob
    return base64.b64encode(zlib.compress(raw, 9)).decode("ascii")


def _asset(name: str) -> str:
    return resources.files("pursuit_physics").joinpath("viewer", name).read_text(encoding="utf-8")


def replay_page(data: tuple[dict[str, Any], bytes]) -> str:
    """The self-contained HTML page of a payload (see :func:`replay_data`)."""
    header, blob = data
    title = f"replay: {header['run']}"
    script = _asset("viewer.js").replace("</script", "<\\/script")
    style = _asset("viewer.css")
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<meta name='viewport' content='width=device-width, initial-scale=1'><title>{_escape(title)}</title>"
        f"<style>{style}</style></head><body>\n"
        f"<script type='application/octet-stream' id='{_DATA_ID}'>{_payload(header, blob)}</script>\n"
        f"<noscript>This replay needs JavaScript.</noscript>\n<script>{script}</script>\n</body></html>\n"
    )


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def read_replay(path: str | Path) -> dict[str, Any]:
    """The payload of a replay page: its header, with each episode's ``belief`` as a ``uint8`` array
    ``(frames, R, W, H)`` (or None). A file that is not a replay page is a one-line RunError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise runs.RunError(f"{path}: cannot read a replay page ({type(exc).__name__})") from None
    start = text.find(f"id='{_DATA_ID}'>")
    end = text.find("</script>", start)
    if start < 0 or end < 0:
        raise runs.RunError(f"{path}: not a replay page (no {_DATA_ID} payload)")
    try:
        raw = zlib.decompress(base64.b64decode(text[start + len(_DATA_ID) + 6 : end], validate=True))
        if raw[:4] != _MAGIC:
            raise ValueError("bad magic")
        (size,) = struct.unpack("<I", raw[4:8])
        header = json.loads(raw[8 : 8 + size])
    except (ValueError, zlib.error, struct.error) as exc:
        raise runs.RunError(f"{path}: damaged replay payload ({type(exc).__name__})") from None
    if header.get("format") != FORMAT_VERSION:
        raise runs.RunError(f"{path}: replay format {header.get('format')!r}, this version reads {FORMAT_VERSION}")
    blob = raw[8 + size :]
    for episode in header["episodes"]:
        belief = episode.get("belief")
        if belief is not None:
            n = math.prod(belief["shape"])
            episode["belief"] = np.frombuffer(blob, np.uint8, n, belief["offset"]).reshape(belief["shape"])
    return header
