"""Analysis of runs and sweeps behind the tables of the docs (docs/paper.md), each module runnable with ``python -m``.

* :mod:`.paper_table`: the paper, the plain-grid control and a sweep over seeds in one table
  (``python -m pursuit_physics.analysis.paper_table SWEEP GRID.json ...``).
* :mod:`.late_training`: the late phase of training seed by seed, the arms race's stretches
  (``python -m pursuit_physics.analysis.late_training SWEEP_OR_RUN ...``).
"""
