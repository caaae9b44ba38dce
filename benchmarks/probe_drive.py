"""Probe: what a cheaper drive construction, thicker walls or more collision slop would save, and keep.

The package does not use these variants; each is patched into the world's robot construction
in this process only, for the time of its measurement:

* ``tank``: the package's drive (pymunk's ``examples/tank.py``: a pivot and a gear joint to a
  kinematic control body), 5 solver iterations, 10 substeps, walls 0.2 cells thick;
* ``gearless``: no gear joint; the robot's moment is infinite (contacts cannot spin it) and its
  angular velocity is commanded directly, the pivot joint still drags it after its control body;
* ``gearless-8``: the same with 8 substeps and walls 0.3 cells thick (``WALL_RADIUS`` 0.15),
  which take the deeper overlap of longer substeps;
* ``slop-0.02``, ``slop-0.05``: the package's drive with a larger collision slop (ours is 0.005).

For each: the native steps' time per game-action at K = 256 on the paper map (random
actions; rounds interleave the variants, medians), then the motion errors and soak margins of
``benchmarks/bench_physics.py`` (the limits are the suite's).

    python -m benchmarks.probe_drive [--rounds 5] [--soak-steps 300] [--variants tank,gearless,gearless-8,slop-0.02]
"""

from __future__ import annotations

import argparse
import contextlib
import math
import statistics
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from benchmarks import bench_physics
from pursuit_physics.constants import SOLVER_ITERATIONS, SUBSTEPS, WALL_RADIUS
from pursuit_physics.env.core import Game
from pursuit_physics.maps import load_map
from pursuit_physics.world import World, testing


@dataclass(frozen=True)
class Variant:
    name: str
    gearless: bool
    substeps: int = SUBSTEPS
    wall_radius: float = WALL_RADIUS
    collision_slop: float | None = None
    """None: the package's"""


VARIANTS = {
    v.name: v
    for v in (
        Variant("tank", gearless=False),
        Variant("gearless", gearless=True),
        Variant("gearless-8", gearless=True, substeps=8, wall_radius=0.15),
        Variant("slop-0.02", gearless=False, collision_slop=0.02),
        Variant("slop-0.05", gearless=False, collision_slop=0.05),
    )
}


@contextlib.contextmanager
def patched(variant: Variant) -> Iterator[None]:
    """The world builds ``variant``'s robots and walls until the block ends (through the testing hook;
    the replacements are written against the space's internals)."""
    methods = {}
    with testing.patch_spaces() as space_class:  # the originals, to call from the replacements
        init, build, step = space_class.__init__, space_class._build_robots, space_class.step

    def init_with_slop(self, spec) -> None:
        init(self, spec)
        self.space.collision_slop = variant.collision_slop

    def build_gearless(self, g: int, poses: np.ndarray) -> None:
        build(self, g, poses)
        for i in range(g * self.n_robots, (g + 1) * self.n_robots):
            control, body, shape, pivot, gear = self._parts[i]
            self.space.remove(gear)
            body.moment = math.inf
            self._parts[i] = [control, body, shape, pivot]

    def step_gearless(self, actions: np.ndarray) -> None:
        flat = actions.reshape(-1)
        row = self._action_table[flat if self._all_live else flat[self._live]]
        self._state[self._robot_rows, 5] = row[:, 5]  # the commanded angular speed
        step(self, actions)

    if variant.gearless:
        methods.update(_build_robots=build_gearless, step=step_gearless)
    if variant.collision_slop is not None:
        methods["__init__"] = init_with_slop
    with testing.patch_spaces(wall_radius=variant.wall_radius, **methods):
        yield


def native_us(substeps: int, k: int = 256, steps: int = 60) -> float:
    """Microseconds of native steps per game-action at K = ``k``, random actions (each call timed
    by the cheap wall clock: a call is tens of microseconds, too short to be preempted often)."""
    game_map = load_map("paper")
    world = World(game_map, k, substeps=substeps)
    rng = np.random.default_rng(0)
    world.set_poses(Game(game_map).spawn_poses(rng, k))
    for _ in range(5):
        world.step(rng.integers(6, size=(k, 2)))
    actions = [rng.integers(6, size=(k, 2)) for _ in range(steps)]
    with testing.native_timer() as spent:
        for a in actions:
            world.step(a)
    return spent[0] / steps / k * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--soak-steps", type=int, default=300, help="steps per map and policy, K = 64")
    parser.add_argument(
        "--variants", default="tank,gearless,gearless-8", help=f"comma-separated, of {', '.join(VARIANTS)}"
    )
    args = parser.parse_args()
    names = args.variants.split(",")
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        sys.exit(f"--variants: unknown {', '.join(unknown)} (choose from {', '.join(VARIANTS)})")
    costs: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(args.rounds):
        for name in names:
            with patched(VARIANTS[name]):
                costs[name].append(native_us(VARIANTS[name].substeps))
    base = statistics.median(costs[names[0]])
    print(
        "| drive | native us per game-action | ratio | forward err (<= 0.02) | turn err (<= 1 deg) "
        "| arc err (<= 0.02) | wall margin (>= -0.05) | passed walls | robots (>= -0.2) |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in names:
        variant = VARIANTS[name]
        with patched(variant):
            motion = bench_physics.motion_errors(SOLVER_ITERATIONS, variant.substeps)
            soak = bench_physics.soak_margins(SOLVER_ITERATIONS, variant.substeps, args.soak_steps)
        cost = statistics.median(costs[name])
        print(
            f"| {name} | {cost:.2f} | {cost / base:.2f} | {motion['forward']:.4f} | {motion['turn_deg']:.3f} "
            f"| {motion['arc']:.4f} | {soak['wall']:+.3f} | {soak['passed']} | {soak['robots']:+.3f} |"
        )
    print(f"\nsoak: {soak['soak_game_steps']:,} game-steps per variant; cost: median of {args.rounds} rounds")


if __name__ == "__main__":
    main()
