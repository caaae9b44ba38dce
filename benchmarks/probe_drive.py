"""Probe: what other drive constructions, thicker walls or more collision slop would cost, and keep.

The package does not use these variants (but ``gearless``, its own); each is patched into the
world's robot construction in this process only, for the time of its measurement:

* ``gearless``: the package's drive: a pivot joint to a kinematic control body, the robot's
  moment infinite (contacts cannot spin it) and its angular velocity commanded directly;
  5 solver iterations, 10 substeps, walls 0.2 cells thick;
* ``tank``: the drive of pymunk's ``examples/tank.py`` (the package's before it): a finite
  moment and a GearJoint to the control body, with a torque limit, besides the pivot (the
  package's step still sets the robot's angular velocity to the commanded one, which the gear
  joint then holds against contacts: a warm start the earlier drive did not have);
* ``gearless-8``: the package's drive with 8 substeps and walls 0.3 cells thick (``WALL_RADIUS``
  0.15), which take the deeper overlap of longer substeps;
* ``slop-0.02``, ``slop-0.05``: the package's drive with a larger collision slop (ours is 0.005).

For each: the native steps' time per game-action at K = 256 on the paper map (random
actions; rounds interleave the variants, medians), then the motion errors and soak margins of
``benchmarks/bench_physics.py`` (the limits are the suite's).

    python -m benchmarks.probe_drive [--rounds 5] [--soak-steps 300] [--json]
        [--variants gearless,tank,gearless-8,slop-0.02]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pymunk

from benchmarks.measures import motion_errors, provenance, soak_margins
from pursuit_physics.analysis.bench_tables import drive_table
from pursuit_physics.constants import SOLVER_ITERATIONS, SUBSTEPS, WALL_RADIUS
from pursuit_physics.env.core import Game
from pursuit_physics.maps import load_map
from pursuit_physics.world import World, testing


@dataclass(frozen=True)
class Variant:
    name: str
    label: str
    """what the tables call it"""
    gear: bool
    """a GearJoint and a finite moment, as tank.py"""
    substeps: int = SUBSTEPS
    wall_radius: float = WALL_RADIUS
    collision_slop: float | None = None
    """None: the package's"""


TANK_MAX_TORQUE = 5.0
"""The gear joint's torque limit of the package's earlier drive."""

VARIANTS = {
    v.name: v
    for v in (
        Variant(
            "gearless",
            "gearless (ours: pivot only; infinite moment, angular velocity commanded; 5 x 10, walls 0.2 thick)",
            gear=False,
        ),
        Variant("tank", "tank (`examples/tank.py`: pivot + gear joint, finite moment)", gear=True),
        Variant("gearless-8", "gearless, 5 x 8, walls 0.3 thick", gear=False, substeps=8, wall_radius=0.15),
        Variant("slop-0.02", "gearless, collision slop 0.02", gear=False, collision_slop=0.02),
        Variant("slop-0.05", "gearless, collision slop 0.05", gear=False, collision_slop=0.05),
    )
}


@contextlib.contextmanager
def patched(variant: Variant) -> Iterator[None]:
    """The world builds ``variant``'s robots and walls until the block ends (through the testing hook;
    the replacements are written against the space's internals)."""
    methods = {}
    with testing.patch_spaces() as space_class:  # the originals, to call from the replacements
        init, build = space_class.__init__, space_class._build_robots

    def init_with_slop(self, *args, **kwargs) -> None:
        init(self, *args, **kwargs)
        self.space.collision_slop = variant.collision_slop

    def build_with_gear(self, g: int, poses: np.ndarray) -> None:
        build(self, g, poses)
        moment = pymunk.moment_for_circle(self.drive.mass, 0, self.robot_radius)
        for i in range(g * self.n_robots, (g + 1) * self.n_robots):
            control, body = self._parts[i][:2]
            body.moment = moment
            gear = pymunk.GearJoint(control, body, 0.0, 1.0)
            gear.error_bias = 0.0
            gear.max_bias = 4 * self.drive.turn_rate
            gear.max_force = TANK_MAX_TORQUE
            self.space.add(gear)
            self._parts[i].append(gear)

    if variant.gear:
        methods["_build_robots"] = build_with_gear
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
        "--variants", default="gearless,tank,gearless-8", help=f"comma-separated, of {', '.join(VARIANTS)}"
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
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
    rows = []
    for name in names:
        variant = VARIANTS[name]
        with patched(variant):
            motion = motion_errors(SOLVER_ITERATIONS, variant.substeps)
            soak = soak_margins(SOLVER_ITERATIONS, variant.substeps, args.soak_steps)
        cost = statistics.median(costs[name])
        rows.append({"variant": name, "label": variant.label, "native_us_per_game_action": cost, **motion, **soak})
    if args.json:
        print(json.dumps({"rounds": args.rounds, "variants": rows, "measured": provenance()}, indent=2))
        return
    print(drive_table(rows))
    print(f"\nsoak: {rows[0]['soak_game_steps']:,} game-steps per variant; cost: median of {args.rounds} rounds")


if __name__ == "__main__":
    main()
