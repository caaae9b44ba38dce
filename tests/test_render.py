import math
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
from PIL import Image

from pursuit_physics import PursuitEvasionEnv
from pursuit_physics.cli import main
from pursuit_physics.learning import TrainConfig, train
from pursuit_physics.maps import load_map
from pursuit_physics.render import COLOURS, Renderer, VideoWriter, contact_sheet, field_polygon, map_image
from pursuit_physics.sensors import FieldOfView


def test_frame_shape_dtype_and_aspect():
    r = Renderer(load_map("floorplan"))  # 20 x 16 cells
    frame = r.draw(np.array([[2.5, 2.5, 0.0], [10.5, 10.5, 1.0]]))
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[1] == 640
    assert frame.shape[0] - r.margin_top == 512
    assert Renderer(load_map("paper"), size=320).draw(np.zeros((2, 3)) + 5.5).shape[1] == 320


def test_robot_drawn_at_known_pose():
    r = Renderer(load_map("open"), size=400)  # 20 px per cell
    frame = r.draw(np.array([[5.5, 5.5, math.pi / 2], [15.5, 15.5, 0.0]]))
    px, py = np.rint(r.to_pixels(np.array([5.5, 5.5]))).astype(int)
    # just off the centre, away from the heading mark (heading +y is up; look below the centre)
    assert tuple(frame[py + 3, px]) == COLOURS["pursuer"]
    ex, ey = np.rint(r.to_pixels(np.array([15.5, 15.5]))).astype(int)
    assert tuple(frame[ey + 3, ex]) == COLOURS["evader"]
    # far from both robots the background (or grid) shows, not a robot colour
    assert tuple(frame[py, px + 100]) not in (COLOURS["pursuer"], COLOURS["evader"])


def test_field_of_view_stops_at_wall_with_occlusion():
    game_map = load_map("paper")
    pose = np.array([2.5, 7.5, -math.pi / 2])  # in the corridor y in [5, 10), facing the block [0:5, 0:5] below
    free_poly = field_polygon(pose, None)
    blocked_poly = field_polygon(pose, game_map.walls)
    assert free_poly[:, 1].min() == pytest.approx(2.5, abs=0.01)  # the full half disc reaches y = 7.5 - 5
    above_block = blocked_poly[(blocked_poly[:, 0] > 0) & (blocked_poly[:, 0] < 5)]
    assert len(above_block) > 10 and above_block[:, 1].min() >= 5.0 - 1e-6  # rays stop at the block's top edge
    assert blocked_poly[:, 1].min() < 5.0  # while rays through the gap at x > 5 go on
    r_free = Renderer(game_map, FieldOfView(occlusion=False), size=400)
    r_occl = Renderer(game_map, FieldOfView(occlusion=True), size=400)
    poses = np.array([pose, [17.5, 17.5, 0.0]])
    probe = np.rint(r_free.to_pixels(np.array([2.3, 3.7]))).astype(int)  # inside the block, below its edge
    a = r_free.draw(poses)[probe[1], probe[0]].astype(int)
    b = r_occl.draw(poses)[probe[1], probe[0]].astype(int)
    assert tuple(b) == COLOURS["solid"]  # no field drawn behind the wall
    assert tuple(a) != COLOURS["solid"]  # the un-occluded half disc tints it


def test_env_render_returns_frame():
    env = PursuitEvasionEnv(render_mode="rgb_array")
    assert "rgb_array" in env.metadata["render_modes"] and env.metadata["render_fps"] > 0
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (672, 640, 3)
    assert PursuitEvasionEnv().render() is None


def _frames(n, w=160, h=120):
    out = []
    for i in range(n):
        f = np.full((h, w, 3), 30, np.uint8)
        f[:, (i * 7) % w :][:, :10] = (250, 40, 40)
        out.append(f)
    return out


@pytest.mark.parametrize("fmt", ["mp4", "webm"])
def test_video_files_read_back(tmp_path, fmt):
    path = tmp_path / f"v.{fmt}"
    with VideoWriter(path, fmt, fps=10) as w:
        for f in _frames(17):
            w.write(f)
    cap = cv2.VideoCapture(str(path))
    count, size = 0, None
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        count += 1
        size = frame.shape
    assert count == 17 and size == (120, 160, 3)


def test_gif_and_png_read_back(tmp_path):
    with VideoWriter(tmp_path / "v.gif", "gif", fps=10) as w:
        for f in _frames(9):
            w.write(f)
    im = Image.open(tmp_path / "v.gif")
    assert im.n_frames == 9 and im.size == (160, 120)
    with VideoWriter(tmp_path / "frames", "png") as w:
        for f in _frames(4):
            w.write(f)
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == [f"frame_{i:05d}.png" for i in range(4)]


def test_contact_sheet_and_map_image():
    sheet = contact_sheet(_frames(25), every=10, columns=2)
    assert sheet.shape == (2 * 120, 2 * 160, 3)  # frames 0, 10, 20 and the last, 24
    img = map_image(load_map("small"), size=200)
    assert img.shape[1] == 200 and img.dtype == np.uint8


def test_unknown_format():
    from pursuit_physics.render import VideoError

    with pytest.raises(VideoError, match="unknown video format"):
        VideoWriter("x.avi", "avi")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("render") / "run"
    train(TrainConfig.make(map="small", episodes=30, envs=8, max_steps=60, lr=0.1), run, progress=False)
    return run


@pytest.mark.slow
def test_render_command_headless(tiny_run, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = tmp_path / "videos"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pursuit_physics.cli",
            "render",
            str(tiny_run),
            "--episodes",
            "2",
            "--out",
            str(out),
            "--format",
            "mp4",
            "--seed",
            "1",
            "--pursuer",
            "chase",
            "--evader",
            "random",
            "--until-capture",
            "--sheet-every",
            "5",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    videos = sorted(out.glob("*.mp4"))
    assert len(videos) == 2
    for video in videos:
        name = video.stem.split("_")
        assert name[0] == "episode" and name[2] == "captured"
        cap = cv2.VideoCapture(str(video))
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == int(name[3]) + 1  # the start and every step
    assert len(list(out.glob("*_sheet.png"))) == 2


def test_render_command_errors(tiny_run, tmp_path, capsys):
    assert main(["render", str(tiny_run), "--format", "avi", "--out", str(tmp_path)]) == 2
    assert main(["render", str(tiny_run), "--pursuer", "smart", "--out", str(tmp_path)]) == 2
    assert main(["render", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 3


def test_map_show(tmp_path):
    out = tmp_path / "m.png"
    assert main(["map", "show", "maze", "--out", str(out)]) == 0
    assert cv2.imread(str(out)) is not None


def test_writer_creates_nothing_until_it_writes(tmp_path):
    target = tmp_path / "not" / "yet" / "v.mp4"
    writer = VideoWriter(target, "mp4")
    assert not (tmp_path / "not").exists()
    writer.write(_frames(1)[0])
    writer.close()
    assert target.is_file()


def _fake_episodes(lengths_captured):
    """Played episodes of the given ``(steps, captured)``, as the candidate search keeps them."""
    from pursuit_physics.record import _Episode

    return [
        _Episode(
            [np.zeros((2, 3))] * (n + 1),
            [np.zeros(2, bool)] * (n + 1),
            [np.ones(2, bool)] * (n + 1),
            [np.zeros(2)] * n,
            c,
            n,
        )
        for n, c in lengths_captured
    ]


def _choose_from(monkeypatch, probe, rest, **settings):
    """What the render picks when its first batch of candidates is ``probe`` and every later one
    ``rest`` (lists of (steps, captured)); also returns how many batches it played."""
    from pursuit_physics import record
    from pursuit_physics.env.config import GameConfig

    batches = []

    def play(game, pursuer, evader, rngs, n, first, beliefs=True, tracer=None):
        episodes = _fake_episodes(rest if batches else probe)
        batches.append(n)
        for i, e in enumerate(episodes):
            e.order = first + i
        return episodes

    monkeypatch.setattr(record, "_play", play)
    config = record.RenderConfig(**settings)
    return record._choose(GameConfig.make("small"), None, None, config, config.pick, False), len(batches)


def test_render_falls_back_from_typical_to_any_capture_to_any_episode(monkeypatch, caplog):
    # the probe's captures are mostly 1 step long, so the typical window is 1-2 steps; later batches have none
    probe = [(1, True)] * 30 + [(40, True)] * 5 + [(60, False)] * 15
    rest = [(40, True)] * 5 + [(60, False)] * 45
    chosen, batches = _choose_from(monkeypatch, probe, rest, episodes=40)
    assert batches == 40  # 50 tries per video asked
    assert len(chosen) == 40
    assert sum(e.steps == 1 for e in chosen) == 30 and sum(e.steps == 40 for e in chosen) == 10
    assert [e.order for e in chosen] == sorted(e.order for e in chosen)  # in the order they were played
    assert "30 of 40 videos are captures of 1-2 steps (2000 episodes played); the rest: any capture" in caplog.text
    caplog.clear()
    probe = [(1, True)] * 2 + [(60, False)] * 48
    chosen, _ = _choose_from(monkeypatch, probe, [(60, False)] * 50, episodes=4)
    assert [e.steps for e in chosen] == [1, 1, 60, 60]
    assert "the rest: any episode" in caplog.text
    caplog.clear()
    chosen, batches = _choose_from(monkeypatch, [(60, False)] * 50, [(60, False)] * 50, episodes=4)
    assert len(chosen) == 4 and not any(e.captured for e in chosen) and batches == 1
    assert "no capture in 50 probe episodes" in caplog.text


def test_render_says_why_when_too_few_episodes_qualify(monkeypatch):
    from pursuit_physics.record import RenderError

    short = [(5, True)] * 50
    with pytest.raises(RenderError, match="only 0 of 2 episodes were at least 10 steps long in 100 played"):
        _choose_from(monkeypatch, short, short, episodes=2, min_steps=10)


def test_render_writes_every_video_asked_or_exits_nonzero(tiny_run, tmp_path, capsys):
    out = tmp_path / "videos"
    assert main(["render", str(tiny_run), "--episodes", "3", "--out", str(out), "--quiet"]) == 0
    assert len(list(out.glob("episode_*.mp4"))) == 3
    # tiny_run's episodes end by 60 steps: none is 100 long
    assert main(["render", str(tiny_run), "--episodes", "1", "--min-steps", "100", "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at least 100 steps" in err[0]


def test_render_epsilon_lets_the_learned_policies_explore(tiny_run, tmp_path, capsys):
    from pursuit_physics.learning.config import RenderConfig
    from pursuit_physics.record import record_run

    def names(epsilon, out):
        config = RenderConfig(episodes=3, format="gif", size=64, pick="any", epsilon=epsilon)
        return [p.name for p in record_run(tiny_run, tmp_path / out, config, progress=False)]

    greedy = names(0.0, "greedy")
    assert names(0.0, "again") == greedy  # seeded
    assert names(1.0, "exploring") != greedy
    assert main(["render", str(tiny_run), "--epsilon", "1.5", "--out", str(tmp_path / "bad")]) != 0
    assert "--epsilon" in capsys.readouterr().err
