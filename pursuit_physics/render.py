"""OpenCV rendering of game states into RGB frames, and headless video writers.

No display is needed: frames are numpy arrays drawn with OpenCV, and videos are
written with OpenCV's ``VideoWriter`` (mp4, webm) or Pillow (gif).
"""

from __future__ import annotations

import contextlib
import math
import os
import queue
import threading
from collections import deque
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .constants import SENSOR_FOV, SENSOR_RANGE, TEAMS, WALL_RADIUS
from .files import atomic_write
from .maps import Map
from .plugins import call_plugin, is_bundled
from .sensors import FieldOfView, Sensor

__all__ = ["COLOURS", "Renderer", "VideoError", "VideoWriter", "contact_sheet", "field_polygon", "map_image"]

COLOURS = {
    "background": (250, 250, 247),
    "grid": (226, 226, 222),
    "solid": (150, 150, 150),
    "wall": (40, 40, 40),
    "pursuer": (214, 39, 40),
    "evader": (31, 119, 180),
    "text": (20, 20, 20),
    "capture": (255, 170, 0),
    "belief": (148, 0, 211),
}
"""RGB colours of the drawing."""

FORMATS = ("mp4", "webm", "gif", "png")
MAX_IMAGE_SIDE = 4096
"""Most pixels along the longer side of a frame or map picture (a 4096 x 4096 frame is 48 MB)."""
_TRAIL_BANDS = 6  # a trail fades in this many steps of colour
_FOURCC = {"mp4": ("mp4v",), "webm": ("VP90", "VP80")}


class VideoError(RuntimeError):
    """A video could not be written (for example, the codec is not available)."""


def field_polygon(
    pose: np.ndarray,
    walls: np.ndarray | None = None,
    sensor_range: float = SENSOR_RANGE,
    fov: float = SENSOR_FOV,
    rays: int = 121,
) -> np.ndarray:
    """The sensor field of a robot at ``pose`` as a polygon ``(n, 2)`` in map coordinates.

    Without ``walls`` this is the sector (the paper's half disc). With ``walls``
    (``(N, 2, 2)`` segments) each ray stops at the first wall: the visible region.
    """
    x, y, theta = (float(v) for v in pose[:3])
    angles = theta + np.linspace(-fov / 2, fov / 2, rays)
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    reach = np.full(rays, sensor_range)
    if walls is not None and len(walls):
        a = walls[:, 0, :]
        e = walls[:, 1, :] - a
        # Solve origin + t d = a + s e for every ray and segment.
        denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
        w = a[None, :, :] - np.array([x, y])[None, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / denom
            s = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / denom
        hit = (np.abs(denom) > 1e-12) & (t > 1e-9) & (s >= 0) & (s <= 1)
        t = np.where(hit, t, np.inf)
        reach = np.minimum(reach, t.min(axis=1))
    points = np.array([x, y]) + d * reach[:, None]
    if fov < 2 * math.pi - 1e-9:
        points = np.vstack([[x, y], points])
    return points


class Renderer:
    """Draws game states of one map into RGB ``uint8`` frames.

    Args:
        game_map: the map.
        field_of_view: the robots' front field of view (range, angle, occlusion), tinted per robot.
        sensor: a sensor whose :meth:`~pursuit_physics.sensors.Sensor.render` overlay is drawn.
        size: pixels along the longer side of the map; the aspect follows the map.
        trail: how many recent positions the fading trail keeps.
        robot_radius: robot radius in cells.
        bgr: draw frames in BGR channel order (for OpenCV's writers) instead of RGB.
    """

    def __init__(
        self,
        game_map: Map,
        field_of_view: FieldOfView | None = None,
        size: int = 640,
        trail: int = 30,
        robot_radius: float = 0.3,
        bgr: bool = False,
        sensor: Sensor | None = None,
    ) -> None:
        if not 64 <= size <= MAX_IMAGE_SIDE:
            raise ValueError(f"size must be in [64, {MAX_IMAGE_SIDE}] pixels, got {size}")
        self.map = game_map
        self.bgr = bgr
        # OpenCV's video encoders take BGR: drawing in BGR spares a conversion per frame.
        self.colours = {k: (v[::-1] if bgr else v) for k, v in COLOURS.items()}
        self.field_of_view = field_of_view or FieldOfView()
        self.sensor = sensor
        self.robot_radius = robot_radius
        self.margin_top = max(24, size // 20)
        self.scale = size / max(game_map.width, game_map.height)
        self.width = int(round(game_map.width * self.scale))
        self.height = int(round(game_map.height * self.scale)) + self.margin_top
        self._trail_length = trail
        self._trails: list[deque] = []
        self._shades = {team: self._trail_shades(self.colours[team]) for team in TEAMS}
        self._background = self._draw_background()

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(height, width, 3)`` of every frame."""
        return (self.height, self.width, 3)

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Map coordinates to pixel coordinates (origin top left), as float."""
        xy = np.asarray(xy, dtype=np.float64)
        out = np.empty_like(xy)
        out[..., 0] = xy[..., 0] * self.scale
        out[..., 1] = self.margin_top + (self.map.height - xy[..., 1]) * self.scale
        return out

    def _px(self, xy: np.ndarray) -> np.ndarray:
        # OpenCV draws with fixed-point sub-pixel coordinates (shift=4) for smooth shapes.
        return np.rint(self.to_pixels(xy) * 16).astype(np.int32)

    def _draw_background(self) -> np.ndarray:
        img = np.empty(self.shape, dtype=np.uint8)
        img[:] = self.colours["background"]
        for x in range(self.map.width + 1):
            a, b = self._px(np.array([[x, 0], [x, self.map.height]]))
            cv2.line(img, tuple(a), tuple(b), self.colours["grid"], 1, cv2.LINE_AA, 4)
        for y in range(self.map.height + 1):
            a, b = self._px(np.array([[0, y], [self.map.width, y]]))
            cv2.line(img, tuple(a), tuple(b), self.colours["grid"], 1, cv2.LINE_AA, 4)
        for x in range(self.map.width):
            for y in range(self.map.height):
                if self.map.solid[x, y]:
                    corners = self._px(np.array([[x, y], [x + 1, y + 1]]))
                    cv2.rectangle(img, tuple(corners[0]), tuple(corners[1]), self.colours["solid"], -1, cv2.LINE_8, 4)
        thickness = max(2, int(round(2 * WALL_RADIUS * self.scale)))  # as thick as the physics' walls
        for seg in self.map.walls:
            a, b = self._px(seg)
            cv2.line(img, tuple(a), tuple(b), self.colours["wall"], thickness, cv2.LINE_AA, 4)
        img[: self.margin_top] = self.colours["background"]
        return img

    def _draw_belief(self, img: np.ndarray, belief: np.ndarray) -> None:
        """A heat map of ``belief`` (W, H): each cell tinted by its share of the largest cell's mass."""
        top = float(belief.max()) if belief.size else 0.0
        if belief.shape != (self.map.width, self.map.height) or not top > 0:
            return
        heat = (belief.T[::-1] / top).astype(np.float32)  # rows from the top of the map
        height = img.shape[0] - self.margin_top
        alpha = cv2.resize(heat, (img.shape[1], height), interpolation=cv2.INTER_NEAREST)[..., None] * 0.55
        roi = img[self.margin_top :]
        colour = np.array(self.colours["belief"], dtype=np.float32)
        roi[...] = (roi * (1.0 - alpha) + colour * alpha).astype(np.uint8)

    def _draw_ellipse(self, img: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> None:
        """The two-sigma ellipse of a Gaussian estimate, and a cross at its mean."""
        values, vectors = np.linalg.eigh(np.asarray(cov, dtype=np.float64))
        axes = 2.0 * np.sqrt(np.maximum(values, 0.0)) * self.scale
        angle = -math.degrees(math.atan2(vectors[1, 1], vectors[0, 1]))  # pixel rows grow downwards
        centre = self.to_pixels(np.asarray(mean, dtype=np.float64))
        size = (int(min(axes[1], 1e4) * 16), int(min(axes[0], 1e4) * 16))
        at = (int(centre[0] * 16), int(centre[1] * 16))
        colour = self.colours["belief"]
        cv2.ellipse(img, at, size, angle, 0, 360, colour, max(2, int(self.scale / 12)), cv2.LINE_AA, 4)
        cv2.drawMarker(img, (at[0] // 16, at[1] // 16), colour, cv2.MARKER_CROSS, int(self.scale), 2, cv2.LINE_AA)

    def _blend_fields(self, img: np.ndarray, polygons: list[np.ndarray], teams: np.ndarray) -> None:
        """Tint the sensor fields semi-transparently, blending only their bounding box (the costly part)."""
        points = np.concatenate(polygons) // 16
        x0, y0 = np.maximum(points.min(axis=0) - 2, 0)
        x1, y1 = np.minimum(points.max(axis=0) + 3, [img.shape[1], img.shape[0]])
        if x1 <= x0 or y1 <= y0:
            return
        roi = img[y0:y1, x0:x1]
        overlay = roi.copy()
        offset = np.array([x0, y0]) * 16
        for poly, team in zip(polygons, teams, strict=True):
            cv2.fillPoly(overlay, [poly - offset], self.colours[TEAMS[team]], cv2.LINE_AA, 4)
        cv2.addWeighted(overlay, 0.18, roi, 0.82, 0, dst=roi)

    def _trail_shades(self, colour: tuple[int, int, int]) -> list[tuple[int, ...]]:
        """The colours of a trail's bands, oldest first: from near the background to ``colour``."""
        background = np.array(self.colours["background"])
        return [
            tuple(
                int(v)
                for v in np.array(colour) * ((band + 1) / _TRAIL_BANDS) + background * (1 - (band + 1) / _TRAIL_BANDS)
            )
            for band in range(_TRAIL_BANDS)
        ]

    def _draw_trail(self, img: np.ndarray, points: np.ndarray, shades: list[tuple[int, ...]]) -> None:
        """Recent positions as a line that fades into the background with age, in a few bands."""
        if len(points) < 2:
            return
        px = self._px(points)
        edges = np.linspace(0, len(px) - 1, _TRAIL_BANDS + 1).round().astype(int)
        for band, shade in enumerate(shades):
            lo, hi = edges[band], edges[band + 1]
            if hi > lo:
                cv2.polylines(img, [px[lo : hi + 1]], False, shade, 2, cv2.LINE_AA, 4)

    def reset(self) -> None:
        """Forget the trails (a new episode)."""
        self._trails = []

    def _render_sensor(self, img: np.ndarray, poses: np.ndarray) -> None:
        """The sensor's overlay; what a plugin sensor's raises is a one-line PluginError naming it."""
        if is_bundled(self.sensor):
            self.sensor.render(img, self.to_pixels, poses)
        else:
            call_plugin(f"sensor {type(self.sensor).__name__}: render", self.sensor.render, img, self.to_pixels, poses)

    def draw(
        self,
        poses: np.ndarray,
        sensed: Sequence[bool] | np.ndarray | None = None,
        captured: bool | Sequence[bool] | np.ndarray = False,
        step: int = 0,
        returns: Sequence[float] | np.ndarray | None = None,
        episode: int | None = None,
        teams: Sequence[int] | np.ndarray | None = None,
        belief: np.ndarray | None = None,
        estimate: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """One RGB frame of the ``(R, 3)`` poses; also appends them to the trails.

        ``teams`` gives each robot's team (default: a pursuer and an evader), drawn in the team's
        colour with its index within the team; ``captured`` marks captured evaders (per robot,
        or True for the end of a one-against-one capture). A captured evader is drawn hollow,
        crossed out where it was caught, without its sensor field. ``belief`` ``(W, H)`` (a tracker's,
        scaled to its largest cell) is drawn as a translucent heat map under the robots, and
        ``estimate`` ``(mean (2,), cov (2, 2))`` as its two-sigma ellipse.
        """
        poses = np.asarray(poses, dtype=np.float64)
        n = len(poses)
        teams = np.array([0, 1] if teams is None else teams, dtype=np.int64)
        sensed = np.zeros(n, dtype=bool) if sensed is None else np.asarray(sensed, dtype=bool)
        caught = np.asarray(captured, dtype=bool)
        if caught.ndim == 0:  # the game's capture flag: its evaders are caught
            caught = (teams == 1) & bool(caught)
        over = bool(caught[teams == 1].all())
        if len(self._trails) != n:
            self._trails = [deque(maxlen=self._trail_length) for _ in range(n)]
        img = self._background.copy()
        if belief is not None:
            self._draw_belief(img, np.asarray(belief, dtype=np.float64))
        if estimate is not None:
            self._draw_ellipse(img, *estimate)
        field = self.field_of_view
        walls = self.map.walls if field.occlusion else None
        live = [i for i in range(n) if not caught[i]]
        if live:
            polygons = [self._px(field_polygon(poses[i], walls, field.sensor_range, field.fov)) for i in live]
            self._blend_fields(img, polygons, teams[live])
        for i in range(n):
            if not caught[i] or over:
                self._trails[i].append(poses[i, :2].copy())
            self._draw_trail(img, np.array(self._trails[i]), self._shades[TEAMS[teams[i]]])
        r_px = int(round(self.robot_radius * self.scale * 16))
        thin = max(2, int(self.scale / 12))
        labels = n > 2
        index = [int((teams[:i] == teams[i]).sum()) for i in range(n)]
        for i in range(n):
            centre = tuple(self._px(poses[i, :2]))
            colour = self.colours[TEAMS[teams[i]]]
            if caught[i] and not over:
                cv2.circle(img, centre, r_px, colour, thin, cv2.LINE_AA, 4)
                d = int(r_px * 0.7)
                for a, b in (((-d, -d), (d, d)), ((-d, d), (d, -d))):
                    cv2.line(
                        img,
                        (centre[0] + a[0], centre[1] + a[1]),
                        (centre[0] + b[0], centre[1] + b[1]),
                        self.colours["capture"],
                        thin,
                        cv2.LINE_AA,
                        4,
                    )
                continue
            if sensed[i]:
                cv2.circle(img, centre, int(r_px * 1.7), self.colours["capture"], thin, cv2.LINE_AA, 4)
            cv2.circle(img, centre, r_px, colour, -1, cv2.LINE_AA, 4)
            tip = poses[i, :2] + self.robot_radius * np.array([math.cos(poses[i, 2]), math.sin(poses[i, 2])])
            cv2.line(img, centre, tuple(self._px(tip)), (255, 255, 255), max(2, int(self.scale / 10)), cv2.LINE_AA, 4)
            if labels:
                at = (centre[0] // 16 + r_px // 16 + 2, centre[1] // 16 - r_px // 16)
                cv2.putText(img, str(index[i]), at, cv2.FONT_HERSHEY_SIMPLEX, self.scale / 60, colour, 1, cv2.LINE_AA)
        if self.sensor is not None and live:
            self._render_sensor(img, poses[live])
        if over:
            # between the last evader and its nearest pursuer (one against one: the two robots)
            evader = poses[np.flatnonzero(teams == 1)[-1], :2]
            chasers = poses[teams == 0, :2]
            nearest = chasers[np.argmin(np.linalg.norm(chasers - evader, axis=1))]
            mid = tuple(self._px(np.stack([nearest, evader]).mean(axis=0)))
            cv2.drawMarker(
                img,
                (mid[0] // 16, mid[1] // 16),
                self.colours["capture"],
                cv2.MARKER_STAR,
                int(self.scale * 2),
                3,
                cv2.LINE_AA,
            )
        returns = np.zeros(n) if returns is None else np.asarray(returns, dtype=np.float64)
        parts = [] if episode is None else [f"episode {episode}"]
        parts.append(f"step {step}")
        for team, name in enumerate(TEAMS):
            members = returns[teams == team]
            if len(members) == 1:
                parts.append(f"{name} {members[0]:+.0f}")
            elif len(members):
                parts.append(f"{name}s {members.mean():+.0f} each")
        n_evaders = int((teams == 1).sum())
        if n_evaders > 1:
            parts.append(f"caught {int(caught[teams == 1].sum())}/{n_evaders}")
        if over:
            parts.append("CAPTURED")
        self.header(img, "  ".join(parts))
        return img

    def header(self, img: np.ndarray, text: str) -> None:
        """Write ``text`` into the strip above the map, shrunk to fit the frame's width."""
        scale = self.margin_top / 48
        width = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0]
        scale *= min(1.0, (img.shape[1] - 16) / max(width, 1))
        cv2.putText(
            img,
            text,
            (8, int(self.margin_top * 0.72)),
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            self.colours["text"],
            1,
            cv2.LINE_AA,
        )


def map_image(game_map: Map, size: int = 640) -> np.ndarray:
    """An RGB picture of a map with its spawn cells (pursuer red, evader blue)."""
    renderer = Renderer(game_map, size=size)
    img = renderer._background.copy()
    overlay = img.copy()
    for agent in TEAMS:
        for x, y in game_map.spawn[agent]:
            a, b = renderer._px(np.array([[x + 0.15, y + 0.15], [x + 0.85, y + 0.85]]))
            cv2.rectangle(overlay, tuple(a), tuple(b), COLOURS[agent], -1, cv2.LINE_8, 4)
    img = cv2.addWeighted(overlay, 0.35, img, 0.65, 0)
    renderer.header(img, f"{game_map.name}  {game_map.width}x{game_map.height}  spawn: pursuer red, evader blue")
    return img


def contact_sheet(
    frames: Sequence[np.ndarray], every: int = 10, columns: int = 4, labels: Sequence[str] | None = None
) -> np.ndarray:
    """Every ``every``-th frame (and the last) in a grid, each with its label (default: its step)."""
    if not frames:
        raise ValueError("contact_sheet needs at least one frame")
    picks = list(range(0, len(frames), max(1, every)))
    if picks[-1] != len(frames) - 1:
        picks.append(len(frames) - 1)
    h, w = frames[0].shape[:2]
    rows = math.ceil(len(picks) / columns)
    sheet = np.full((rows * h, min(columns, len(picks)) * w, 3), 255, dtype=np.uint8)
    for k, idx in enumerate(picks):
        r, c = divmod(k, columns)
        tile = frames[idx].copy()
        label = labels[idx] if labels is not None else f"step {idx}"
        cv2.putText(tile, label, (8, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 2, cv2.LINE_AA)
        sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = tile
    return sheet


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an RGB image as PNG atomically."""
    path = Path(path)
    ok, data = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise VideoError(f"{path}: PNG encoding failed")
    atomic_write(path, data.tobytes())
    return path


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence file descriptor 2 (native libraries write there directly)."""
    try:
        saved = os.dup(2)
    except OSError:  # pragma: no cover - no stderr at all
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class VideoWriter:
    """Writes RGB frames to ``path`` in ``fmt`` (mp4, webm, gif, or png: a folder of frames).

    The file appears under its final name only when :meth:`close` succeeds.
    mp4 and webm frames are encoded on a background thread (OpenCV releases the
    GIL while encoding), so drawing the next frame overlaps encoding this one.
    """

    def __init__(self, path: str | Path, fmt: str = "mp4", fps: float = 10.0) -> None:
        if fmt not in FORMATS:
            raise VideoError(f"unknown video format {fmt!r} (expected one of {', '.join(FORMATS)})")
        if not fps > 0:
            raise VideoError(f"fps must be positive, got {fps}")
        self.path = Path(path)
        self.fmt = fmt
        self.fps = float(fps)
        self.frames = 0
        self._gif: list[np.ndarray] = []
        self._cv: Any = None
        self._tmp: Path | None = None
        self._queue: queue.Queue[np.ndarray | None] | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def write(self, frame: np.ndarray, bgr: bool = False) -> None:
        """Append one ``uint8`` frame, RGB (or BGR when ``bgr``)."""
        if self.fmt == "png":
            self.path.mkdir(parents=True, exist_ok=True)
            write_png(self.path / f"frame_{self.frames:05d}.png", frame[..., ::-1] if bgr else frame)
        elif self.fmt == "gif":
            self._gif.append(np.ascontiguousarray(frame[..., ::-1]) if bgr else frame)
        else:
            if self._cv is None:
                self._open(frame.shape[1], frame.shape[0])
                self._queue = queue.Queue(maxsize=16)
                self._thread = threading.Thread(target=self._encode, name="video-encoder", daemon=True)
                self._thread.start()
            if self._error is not None:
                raise VideoError(f"{self.path}: encoding failed: {self._error}")
            assert self._queue is not None
            self._queue.put(frame if bgr else cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def _open(self, width: int, height: int) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)  # on the first frame, not on construction
        self._tmp = self.path.with_name(f".{self.path.stem}.part{self.path.suffix}")
        with _quiet_stderr():  # probing codecs: FFmpeg reports the ones it lacks on stderr
            for code in _FOURCC[self.fmt]:
                writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*code), self.fps, (width, height))
                if writer.isOpened():
                    self._cv = writer
                    return
                writer.release()
        self._tmp.unlink(missing_ok=True)
        raise VideoError(
            f"{self.path}: no {self.fmt} encoder ({'/'.join(_FOURCC[self.fmt])}) in this OpenCV build; "
            "try --format mp4, gif or png"
        )

    def _encode(self) -> None:
        assert self._queue is not None
        while True:
            frame = self._queue.get()
            if frame is None:
                return
            if self._error is None:
                try:
                    self._cv.write(frame)
                except BaseException as exc:  # reported to the writing thread
                    self._error = exc

    def _finish_encoding(self) -> None:
        if self._thread is not None and self._queue is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None

    def close(self) -> Path:
        """Finish the file and return its path."""
        if self.fmt == "gif":
            self._write_gif()
        elif self._cv is not None:
            self._finish_encoding()
            self._cv.release()
            if self._error is not None:
                raise VideoError(f"{self.path}: encoding failed: {self._error}")
            self._cv = None
            assert self._tmp is not None
            os.replace(self._tmp, self.path)
        return self.path

    def _write_gif(self) -> None:
        try:
            from PIL import Image
        except ImportError:  # pragma: no cover - Pillow comes with matplotlib
            raise VideoError("gif output needs Pillow: pip install pillow") from None
        if not self._gif:
            raise VideoError(f"{self.path}: no frames to write")
        images = [Image.fromarray(f).quantize(colors=128, method=Image.Quantize.MEDIANCUT) for f in self._gif]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.stem}.part.gif")
        images[0].save(
            tmp, save_all=True, append_images=images[1:], duration=int(1000 / self.fps), loop=0, optimize=False
        )
        os.replace(tmp, self.path)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        if exc[0] is None:
            self.close()
        elif self._cv is not None:
            self._finish_encoding()
            self._cv.release()
            if self._tmp is not None:
                self._tmp.unlink(missing_ok=True)
