"""Analysis of runs and sweeps behind the tables of the docs (docs/paper.md), each module runnable with ``python -m``.

* :mod:`.paper_table`: the paper, the plain-grid control and a sweep over seeds in one table
  (``python -m pursuit_physics.analysis.paper_table SWEEP GRID.json ...``).
* :mod:`.late_training`: the late phase of training seed by seed, the arms race's stretches
  (``python -m pursuit_physics.analysis.late_training SWEEP_OR_RUN ...``).
* :mod:`.tracking_table`: the trackers judged by learning (docs/tracking.md).
* :mod:`.deep_table`: PPO, the tabular learner and the baselines side by side (docs/deep.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def finished_sweeps(description: str, argv: list[str] | None) -> list[Path] | None:
    """The sweep folders named on the command line, each with its ``summary.json``; None (after a
    one-line message) when one is not finished."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("sweeps", type=Path, nargs="+", help="sweep folders (with summary.json)")
    sweeps = parser.parse_args(argv).sweeps
    for sweep in sweeps:
        if not (sweep / "summary.json").is_file() or not (sweep / "sweep.json").is_file():
            print(f"{sweep}: no summary.json (run or finish the sweep first)", file=sys.stderr)
            return None
    return sweeps
