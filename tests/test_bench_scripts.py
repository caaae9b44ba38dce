"""The benchmark scripts that measure where the trainer's time goes run, and leave nothing patched."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from pursuit_physics.cli import main
from pursuit_physics.learning import TrainConfig
from pursuit_physics.world import _pymunk

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def test_native_share_times_the_native_steps_of_a_round_and_restores_them(tmp_path):
    sys.path.insert(0, str(SCRIPTS))
    try:
        from native_share import trainer_native_share
    finally:
        sys.path.remove(str(SCRIPTS))
    native = _pymunk.native_step
    speed, share = trainer_native_share(TrainConfig(map="small", envs=8, workers=1, max_steps=60), 16)
    assert speed > 0 and 0.0 < share < 1.0
    assert _pymunk.native_step is native  # the timing wrapper is gone

    run = tmp_path / "run"
    args = "train --map small --episodes 20 --envs 4 --max-steps 60 --quiet --out".split()
    assert main([*args, str(run)]) == 0
    out = subprocess.run(
        [
            sys.executable,
            str(SCRIPTS / "native_share.py"),
            "--run",
            str(run),
            "--at",
            "20",
            "--envs",
            "4",
            "--episodes",
            "8",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "8 episodes from episode 20" in out and "native steps" in out
