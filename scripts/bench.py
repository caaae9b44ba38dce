"""Benchmark of the simulator and the trainer against the physical floor and a plain grid reference.

Everything is measured in this one process (and its workers), one after the other,
so the ratios hold on a shared, noisy machine:

(a) the bare pymunk loop of the same world and substeps: the native steps alone;
(a') the same world driven the way a pymunk program does it, body by body: set each
     control body's pose and velocity, ``Space.step`` per substep, read each robot's pose;
(b) one env through the PettingZoo API (random actions);
(c) the batched trainer at K in {1, 64, 256, 1024} games, in this process and with
    2 physics worker processes;
(d) a plain Python grid implementation of the paper's game, with no physics (the reference);

plus the peak memory (RSS) of a training process at K = 256.

    python scripts/bench.py [--map paper] [--seconds 4] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import random
import resource
import subprocess
import sys
import time

import numpy as np
from pymunk._chipmunk_cffi import lib as _lib

from pursuit_physics import PursuitEvasionEnv
from pursuit_physics.learning import TrainConfig, Trainer
from pursuit_physics.maps import load_map
from pursuit_physics.world import World


def bare_pymunk(map_name: str, k: int, seconds: float) -> float:
    """Microseconds per game-action of the native physics steps alone (robots driving forward)."""
    world = World(load_map(map_name), k)
    world.step(np.ones((k, 2), dtype=np.int64))  # set the control bodies moving
    spaces = [s._space_ptr for s in world._local.spaces]
    native, dt = _lib.cpSpaceStep, world.dt
    actions = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for space in spaces:
            for _ in range(world.substeps):
                native(space, dt)
        actions += 1
    return (time.perf_counter() - start) / (actions * k) * 1e6


def pymunk_body_by_body(map_name: str, seconds: float) -> float:
    """Microseconds per action of one game driven through pymunk's Python API, body by body."""
    world = World(load_map(map_name), 1)
    space = world._local.spaces[0]
    robots, controls, pivots = space.robots[0], space.controls[0], space.pivots[0]
    table = space._action_table
    rng = np.random.default_rng(0)
    anchor = [0.0, 0.0]
    actions = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for agent, action in enumerate(rng.integers(6, size=2).tolist()):
            body, control = robots[agent], controls[agent]
            radius, lin, ang = table[action]
            theta = body.angle
            x, y = body.position
            control.angle = theta
            control.position = (x - radius * math.sin(theta), y + radius * math.cos(theta))
            control.velocity = (lin * math.cos(theta), lin * math.sin(theta))
            control.angular_velocity = ang
            if radius != anchor[agent]:
                pivots[agent].anchor_a = (0.0, -radius)
                anchor[agent] = radius
        for _ in range(world.substeps):
            space.space.step(world.dt)
        _poses = [(b.position.x, b.position.y, b.angle) for b in robots]
        actions += 1
    return (time.perf_counter() - start) / actions * 1e6


def pettingzoo_env(map_name: str, seconds: float) -> float:
    """Microseconds per step of one env through the PettingZoo parallel API."""
    env = PursuitEvasionEnv(map=map_name)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        if not env.agents:
            env.reset()
        env.step({"pursuer": int(rng.integers(6)), "evader": int(rng.integers(6))})
        steps += 1
    return (time.perf_counter() - start) / steps * 1e6


def trainer(map_name: str, k: int, seconds: float, workers: int = 1) -> float:
    """Env-steps per second of the batched trainer (both agents learning) with K games.

    Each round plays 4 K episodes (at least 64), so the round's tail, where finished games
    wait for the longest episode, weighs as in a real run of 1000-episode rounds at K = 64-256.
    Early training (epsilon near 1) is the costly phase: robots bump into walls the most.
    """
    config = TrainConfig(map=map_name, episodes=10**9, envs=k, checkpoint_every=10**9, workers=workers)
    with Trainer(config) as t:
        t.run_round(k)  # starts the workers, if any: not part of the steady state
        steps = t.env_steps
        start = time.perf_counter()
        while True:
            t.run_round(max(4 * k, 64))
            if time.perf_counter() - start >= seconds:
                break
        return (t.env_steps - steps) / (time.perf_counter() - start)


def grid_reference(seconds: float) -> float:
    """Env-steps per second of the paper's game on a plain Python grid (no physics), both agents learning."""
    rnd = random.Random(0)
    size = 20
    blocked = [[(x < 5 or 10 <= x < 15) and (y < 5 or 10 <= y < 15) for y in range(size)] for x in range(size)]
    moves = ((1, 0), (0, 1), (-1, 0), (0, -1))
    q = [[0.0] * (size * size * 4 * 2 * 6) for _ in range(2)]
    free = [(x, y) for x in range(size) for y in range(size) if not blocked[x][y]]

    def sensed(a, b):
        dx, dy = b[0] - a[0], b[1] - a[1]
        hx, hy = moves[a[2]]
        return dx * dx + dy * dy <= 25 and dx * hx + dy * hy >= 0

    def state(a, z):
        return (((a[0] * size + a[1]) * 4 + a[2]) * 2 + z) * 6

    def act(table, s, eps):
        if rnd.random() < eps:
            return rnd.randrange(6)
        row = table[s : s + 6]
        return row.index(max(row))

    def move(a, action):
        x, y, h = a
        lin = action in (1, 4, 5)
        turn = {2: 1, 3: -1, 4: 1, 5: -1}.get(action, 0)
        if lin:
            nx, ny = x + moves[h][0], y + moves[h][1]
            if 0 <= nx < size and 0 <= ny < size and not blocked[nx][ny]:
                x, y = nx, ny
        return (x, y, (h + turn) % 4)

    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        p = (*rnd.choice(free), rnd.randrange(4))
        e = (*rnd.choice(free), rnd.randrange(4))
        for _ in range(999):
            zp, ze = (0 if sensed(p, e) else 1), (0 if sensed(e, p) else 1)
            sp, se = state(p, zp), state(e, ze)
            ap, ae = act(q[0], sp, 0.3), act(q[1], se, 0.3)
            p, e = move(p, ap), move(e, ae)
            captured = (p[0] - e[0]) ** 2 + (p[1] - e[1]) ** 2 <= 2.25
            zp2, ze2 = (0 if sensed(p, e) else 1), (0 if sensed(e, p) else 1)
            rp = 100.0 if captured else -1.0 + (2.0 if zp2 == 0 else 0.0)
            re = -100.0 if captured else 1.0 - (2.0 if ze2 == 0 else 0.0)
            for table, s, a, r, s2 in ((q[0], sp, ap, rp, state(p, zp2)), (q[1], se, ae, re, state(e, ze2))):
                target = r if captured else r + 0.9 * max(table[s2 : s2 + 6])
                table[s + a] += 0.01 * (target - table[s + a])
            steps += 1
            if captured:
                break
    return steps / (time.perf_counter() - start)


def training_peak_rss_mb(map_name: str, k: int, episodes: int, workers: int = 1) -> float:
    """Peak resident memory of a separate process that trains ``episodes`` episodes at K games,
    plus ``workers - 1`` times the largest peak of its physics workers (an upper bound of their sum)."""
    code = (
        "import resource, tempfile, pathlib\n"
        "from pursuit_physics.learning import TrainConfig, train\n"
        f"c = TrainConfig(map={map_name!r}, episodes={episodes}, envs={k}, checkpoint_every={episodes}, "
        f"workers={workers})\n"
        "train(c, pathlib.Path(tempfile.mkdtemp()) / 'run', progress=False)\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    main_kb, worker_kb = (int(v) for v in out.split()[-2:])
    return (main_kb + (workers - 1) * worker_kb) / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="paper")
    parser.add_argument("--seconds", type=float, default=4.0, help="measuring time per figure")
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 64, 256, 1024])
    parser.add_argument("--workers", type=int, default=2, help="worker processes of the (c) rows with workers")
    parser.add_argument("--json", action="store_true", help="print machine-readable figures")
    args = parser.parse_args()

    floor_1 = bare_pymunk(args.map, 1, args.seconds)
    floor_256 = bare_pymunk(args.map, 256, args.seconds)
    by_body = pymunk_body_by_body(args.map, args.seconds)
    pz = pettingzoo_env(args.map, args.seconds)
    grid = grid_reference(args.seconds)
    batched = {k: trainer(args.map, k, args.seconds) for k in args.envs}
    split = {k: trainer(args.map, k, args.seconds, args.workers) for k in args.envs if k >= 64}
    rss = training_peak_rss_mb(args.map, 256, 512)
    rss_split = training_peak_rss_mb(args.map, 256, 512, args.workers)
    figures = {
        "bare_pymunk_us_per_action_k1": round(floor_1, 2),
        "bare_pymunk_us_per_game_action_k256": round(floor_256, 2),
        "pymunk_body_by_body_us_per_action_k1": round(by_body, 2),
        "pettingzoo_us_per_step": round(pz, 2),
        "pettingzoo_over_bare_pymunk": round(pz / floor_1, 2),
        "pettingzoo_over_body_by_body": round(pz / by_body, 2),
        "grid_reference_steps_per_s": round(grid),
        "trainer_steps_per_s": {str(k): round(v) for k, v in batched.items()},
        "trainer_over_grid": {str(k): round(v / grid, 2) for k, v in batched.items()},
        f"trainer_{args.workers}_workers_steps_per_s": {str(k): round(v) for k, v in split.items()},
        f"trainer_{args.workers}_workers_over_grid": {str(k): round(v / grid, 2) for k, v in split.items()},
        "training_peak_rss_mb_k256": round(rss, 1),
        f"training_peak_rss_mb_k256_{args.workers}_workers": round(rss_split, 1),
        "this_process_peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"map {args.map}, {args.seconds:g} s per figure, all in one process\n")
    print("| what | figure | ratio |\n|---|---:|---:|")
    print(f"| (a) bare pymunk loop, K=1 | {floor_1:.1f} us/action | 1.00 |")
    print(f"| (a) bare pymunk loop, K=256 | {floor_256:.1f} us/game-action | {floor_256 / floor_1:.2f} |")
    print(f"| (a') pymunk body by body, K=1 | {by_body:.1f} us/action | {by_body / floor_1:.2f} |")
    print(f"| (b) PettingZoo env step, K=1 | {pz:.1f} us/step | {pz / floor_1:.2f} x (a), {pz / by_body:.2f} x (a') |")
    print(f"| (d) plain Python grid game, no physics | {grid:,.0f} steps/s | 1.00 |")
    for k, v in batched.items():
        print(f"| (c) batched trainer, K={k} | {v:,.0f} steps/s | {v / grid:.2f} x (d) |")
    for k, v in split.items():
        print(f"| (c) batched trainer, K={k}, {args.workers} workers | {v:,.0f} steps/s | {v / grid:.2f} x (d) |")
    print(f"| peak memory, training at K=256 | {rss:.0f} MB | |")
    print(f"| peak memory, training at K=256, {args.workers} workers (all processes) | {rss_split:.0f} MB | |")


if __name__ == "__main__":
    main()
