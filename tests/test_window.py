"""render_mode="human": a real matplotlib window under Xvfb, checked on a screenshot of the display."""

import os
import shutil
import subprocess
import sys
import time

import pytest

WINDOW_SCRIPT = r"""
import numpy as np
from PIL import ImageGrab
from pettingzoo.test import render_test
from pettingzoo.utils.conversions import parallel_to_aec

import pursuit_physics as pp
from pursuit_physics.render import COLOURS

render_test(lambda render_mode=None: parallel_to_aec(pp.PursuitEvasionEnv(map="paper", render_mode=render_mode)))
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
check_env(gym.make("pursuit_physics/Pursuer-v0", map="small").unwrapped)  # every render mode, human included
env = pp.PursuitEvasionEnv(map="paper", render_mode="human")
env.reset(seed=0)
for _ in range(5):
    assert env.step({a: 1 for a in env.agents})[0] is not None
assert env.render() is None
shot = np.asarray(ImageGrab.grab(xdisplay=DISPLAY).convert("RGB")).astype(int)
def share(colour):
    return float((np.abs(shot - np.array(colour)).sum(axis=2) <= 12).mean())
print(shot.shape[1], shot.shape[0], share(COLOURS["background"]), share(COLOURS["solid"]), share(COLOURS["wall"]))
env.close()
"""


@pytest.fixture
def display():
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (Debian: apt-get install xvfb; .ci/run installs it)")
    number = 90 + os.getpid() % 500
    server = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 10
    while not os.path.exists(f"/tmp/.X11-unix/X{number}") and time.monotonic() < deadline:
        time.sleep(0.05)
    try:
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)


@pytest.mark.slow
def test_human_render_mode_draws_the_map_in_a_real_window(display):
    env = {**os.environ, "DISPLAY": display, "MPLBACKEND": "Agg"}  # Agg: the env must switch to a window itself
    script = f"DISPLAY = {display!r}\n{WINDOW_SCRIPT}"
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    width, height, background, solid, wall = (float(v) for v in proc.stdout.split()[-5:])
    assert (width, height) == (1024, 768)
    # the paper map's frame: its floor, its four grey blocks and their dark outlines are on the screen
    assert background > 0.15 and solid > 0.03 and wall > 0.003, proc.stdout


def test_human_render_mode_without_a_display_is_a_one_line_error(monkeypatch):
    import pursuit_physics as pp

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    for make in (
        lambda: pp.PursuitEvasionEnv(map="small", render_mode="human"),
        lambda: pp.env.vector.PursuitEvasionVectorEnv(num_envs=2, map="small", render_mode="human"),
    ):
        with pytest.raises(ValueError, match="needs a display") as info:
            make()
        assert "\n" not in str(info.value)
