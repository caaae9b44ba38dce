"""The project's benchmarks and probes, each runnable with ``python -m benchmarks.NAME`` from a checkout.

The fixed references the speed targets are measured against live here too, so every figure of
the docs can be rerun from a clone: ``grid_reference`` (a plain grid Q-learner),
``pymunk_floor`` (a body-by-body pymunk loop) and ``grid_paper_run`` (the paper's game on a
grid, trained the paper's way). Benchmarks reach the physics' internals only through the
documented hook :mod:`pursuit_physics.world.testing`.
"""
