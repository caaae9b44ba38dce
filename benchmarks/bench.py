"""Benchmark of the simulator and the trainer against the physical floor and a plain grid reference.

Everything is measured in this one process (and its physics threads), one after the other,
so the ratios hold on a shared, noisy machine:

(a) the bare pymunk loop of the same world and substeps: the native steps alone;
(a') the same world driven the way a pymunk program does it, body by body: set each
     control body's pose and velocity, ``Space.step`` per substep, read each robot's pose;
(b) one env through the PettingZoo API (random actions);
(c) the batched trainer at K in {1, 64, 256, 1024} games with 1, auto and 2 physics threads,
    on an otherwise idle machine and again with a competing CPU load (one busy process);
(d) a plain Python grid implementation of the paper's game, with no physics;
(e) the fixed references, run in this command: ``benchmarks/grid_reference.py``
    (the grid Q-learner a user would write) and ``benchmarks/pymunk_floor.py`` (a
    body-by-body pymunk loop of the paper's world);
(f) each tracker's own cost per game-step, and the trainer at K = 64 with it over the trainer
    without one (``benchmarks/bench_tracking.py``);

plus the trainer's time over the native physics alone (the bare loop (a), and the native
steps timed inside a 1000-episode training round at K = 64 and 256: the same work, with the
trained games' wall contacts and the round's idle tail), and the peak memory (RSS) of a
training process at K = 256 with 1 and 2 threads. The first table holds the targets: each
with its figure for 1 and 2 threads and whether it is met.

    python -m benchmarks.bench [--map paper] [--seconds 4] [--shared FOLDER] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.measures import (
    pettingzoo_env,
    print_rows,
    provenance,
    tracking_figures,
    trainer,
    trainer_native_share,
)
from pursuit_physics.learning import TrainConfig
from pursuit_physics.maps import load_map
from pursuit_physics.world import World, testing


def bare_pymunk(map_name: str, k: int, seconds: float) -> float:
    """Microseconds per game-action of the native physics steps alone (robots driving forward)."""
    world = World(load_map(map_name), k)
    world.step(np.ones((k, 2), dtype=np.int64))  # set the control bodies moving
    spaces = testing.native_spaces(world)
    native, dt = testing.native_step, world.dt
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
    space = testing.local_spaces(world)[0]
    robots, controls, pivots = space.robots[:2], space.controls[:2], space.pivots[:2]
    table = space._action_table
    rng = np.random.default_rng(0)
    anchor = [0.0, 0.0]
    actions = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for agent, action in enumerate(rng.integers(6, size=2).tolist()):
            body, control = robots[agent], controls[agent]
            _, radius, _, lin, _, ang = table[action]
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
    """Peak resident memory (VmHWM from /proc) of a separate process that trains ``episodes`` episodes
    at K games with ``workers`` physics threads. ``ru_maxrss`` would not do: Linux carries it over a
    fork's exec, so a process reports at least the size of the process that started it."""
    code = (
        "import tempfile, pathlib\n"
        "from pursuit_physics.learning import TrainConfig, Trainer, train\n"
        "Trainer.compiled_episodes = 0  # the compiled round, as a long run plays it\n"
        f"c = TrainConfig.make(map={map_name!r}, episodes={episodes}, envs={k}, checkpoint_every={episodes}, "
        f"workers={workers})\n"
        "train(c, pathlib.Path(tempfile.mkdtemp()) / 'run', progress=False)\n"
        "print(next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return int(out.split()[-1]) / 1024.0


def goal_rows(figures: dict) -> list[dict]:
    """The speed and memory targets, each with its figure for 1 and 2 physics threads (where threads
    apply) and whether it is met."""
    speeds = {
        (r["envs"], r["workers"]): r["over_grid_reference"] for r in figures["trainer"] if not r["competing_load"]
    }
    floor = figures["pettingzoo_over_shared_floor"] or figures["pettingzoo_over_body_by_body"]
    rows = []

    def add(what: str, threads: int | str, value: float | None, goal: float, unit: str, at_least: bool) -> None:
        if value is None:
            return
        met = bool(value >= goal if at_least else value <= goal)  # a numpy comparison is no JSON bool
        sign = ">=" if at_least else "<="
        rows.append(
            {"what": what, "threads": threads, "now": float(value), "goal": f"{sign} {goal:g}{unit}", "met": met}
        )

    for threads in (1, 2, "auto"):
        add("trainer, K=64, over the grid reference", threads, speeds.get((64, threads)), 1.5, "x", True)
    for threads in (1, 2, "auto"):
        add("trainer, K=256, over the grid reference", threads, speeds.get((256, threads)), 2.0, "x", True)
    add("`train` at its default --envs 1, over the grid reference", 1, speeds.get((1, 1)), 0.5, "x", True)
    add("one PettingZoo step, over the body-by-body pymunk floor", 1, floor, 1.0, "x", False)
    histogram = next((r for r in figures.get("tracking", {}).get("trackers", []) if r["tracker"] == "histogram"), None)
    if histogram is not None:
        add(
            "trainer, K=64, histogram tracker over no tracker",
            1,
            histogram["trainer_k64_over_no_tracker"],
            0.8,
            "x",
            True,
        )
    add("peak memory, one process training at K=256", 1, figures["training_peak_rss_mb_k256"], 200, " MB", False)
    add(
        "peak memory, one process training at K=256",
        2,
        figures["training_peak_rss_mb_k256_2_threads"],
        200,
        " MB",
        False,
    )
    return rows


def shared_reference(folder: Path, script: str, seconds: float) -> dict | None:
    """One JSON line from a shared reference script, or None where it is not there."""
    path = folder / script
    if not path.is_file():
        return None
    out = subprocess.run([sys.executable, str(path), str(seconds)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


class CompetingLoad:
    """One process that keeps a core busy, as another user's job on a shared machine would."""

    def __enter__(self) -> CompetingLoad:
        self.process = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        time.sleep(0.5)
        return self

    def __exit__(self, *exc: object) -> None:
        self.process.kill()
        self.process.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="paper")
    parser.add_argument("--seconds", type=float, default=4.0, help="measuring time per figure")
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 64, 256, 1024])
    parser.add_argument("--workers", default="1,auto,2", help="physics threads of the (c) rows, comma-separated")
    parser.add_argument("--no-load", action="store_true", help="skip the rows with a competing CPU load")
    parser.add_argument(
        "--shared",
        type=Path,
        default=Path(__file__).resolve().parent,
        help="folder of the reference scripts grid_reference.py and pymunk_floor.py (default: these benchmarks')",
    )
    parser.add_argument(
        "--tracking-rounds",
        type=int,
        default=3,
        help="rounds of the (f) trainer rows, each setting once a round; each row is the median",
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable figures")
    args = parser.parse_args()
    settings = [w if w == "auto" else int(w) for w in args.workers.split(",")]

    floor_1 = bare_pymunk(args.map, 1, args.seconds)
    floor_256 = bare_pymunk(args.map, 256, args.seconds)
    by_body = pymunk_body_by_body(args.map, args.seconds)
    pz = pettingzoo_env(args.map, args.seconds)
    grid = grid_reference(args.seconds)
    shared_grid = shared_reference(args.shared, "grid_reference.py", args.seconds)
    shared_floor = shared_reference(args.shared, "pymunk_floor.py", args.seconds)
    loads = [False] if args.no_load else [False, True]
    rows = []
    for busy in loads:
        for w in settings:
            for k in args.envs:
                if w != 1 and k < 64:
                    continue
                if busy:
                    with CompetingLoad():
                        speed = trainer(args.map, k, args.seconds, w)
                else:
                    speed = trainer(args.map, k, args.seconds, w)
                rows.append({"envs": k, "workers": w, "competing_load": busy, "steps_per_s": round(speed)})
    shares = {k: trainer_native_share(TrainConfig.make(map=args.map, envs=k, workers=1), 1000) for k in (64, 256)}

    tracking = tracking_figures(args.map, args.seconds, args.tracking_rounds)
    rss = training_peak_rss_mb(args.map, 256, 512)
    rss_split = training_peak_rss_mb(args.map, 256, 512, 2)
    reference = shared_grid["env_steps_per_s"] if shared_grid else grid
    one_thread = {(r["envs"], r["competing_load"]): r["steps_per_s"] for r in rows if r["workers"] == 1}
    for r in rows:
        r["over_grid_reference"] = round(r["steps_per_s"] / reference, 2)
        r["over_one_thread"] = round(r["steps_per_s"] / one_thread[(r["envs"], r["competing_load"])], 2)
    k256 = next(r for r in rows if r["envs"] == 256 and r["workers"] == 1 and not r["competing_load"])
    trainer_over_native = 1e6 / k256["steps_per_s"] / floor_256
    figures = {
        "bare_pymunk_us_per_action_k1": round(floor_1, 2),
        "bare_pymunk_us_per_game_action_k256": round(floor_256, 2),
        "pymunk_body_by_body_us_per_action_k1": round(by_body, 2),
        "shared_pymunk_floor_us_per_action": shared_floor and round(shared_floor["us_per_action"], 2),
        "pettingzoo_us_per_step": round(pz, 2),
        "pettingzoo_over_bare_pymunk": round(pz / floor_1, 2),
        "pettingzoo_over_body_by_body": round(pz / by_body, 2),
        "pettingzoo_over_shared_floor": shared_floor and round(pz / shared_floor["us_per_action"], 2),
        "grid_steps_per_s": round(grid),
        "shared_grid_reference_steps_per_s": shared_grid and round(shared_grid["env_steps_per_s"]),
        "trainer": rows,
        "trainer_k256_over_native_physics": round(trainer_over_native, 2),
        "trainer_native_share": {
            str(k): {"steps_per_s": round(speed), "native_share": round(share, 3)}
            for k, (speed, share) in shares.items()
        },
        "training_peak_rss_mb_k256": round(rss, 1),
        "training_peak_rss_mb_k256_2_threads": round(rss_split, 1),
        "tracking": tracking,
    }
    figures["goals"] = goal_rows(figures)
    figures["measured"] = provenance()
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"map {args.map}, {args.seconds:g} s per figure, all in one command\n")
    print("| target | threads | now | goal | met |\n|---|---:|---:|---:|:---:|")
    for g in figures["goals"]:
        now = f"{g['now']:.0f} MB" if "MB" in g["goal"] else f"{g['now']:.2f}x"
        print(f"| {g['what']} | {g['threads']} | {now} | {g['goal']} | {'yes' if g['met'] else 'no'} |")
    print()
    print("| what | figure | ratio |\n|---|---:|---:|")
    print(f"| (a) bare pymunk loop, K=1 | {floor_1:.1f} us/action | 1.00 |")
    print(f"| (a) bare pymunk loop, K=256 | {floor_256:.1f} us/game-action | {floor_256 / floor_1:.2f} |")
    print(f"| (a') pymunk body by body, K=1 | {by_body:.1f} us/action | {by_body / floor_1:.2f} |")
    if shared_floor:
        f = shared_floor["us_per_action"]
        print(f"| (e) shared body-by-body pymunk floor | {f:.1f} us/action | {f / floor_1:.2f} |")
    pz_ratio = f"{pz / floor_1:.2f} x (a), {pz / by_body:.2f} x (a')"
    if shared_floor:
        pz_ratio += f", {pz / shared_floor['us_per_action']:.2f} x (e) floor"
    print(f"| (b) PettingZoo env step, K=1 | {pz:.1f} us/step | {pz_ratio} |")
    print(f"| (d) plain Python grid game, no physics | {grid:,.0f} steps/s | |")
    if shared_grid:
        print(f"| (e) shared grid reference | {shared_grid['env_steps_per_s']:,.0f} steps/s | 1.00 |")
    ref = "(e) grid" if shared_grid else "(d)"
    for r in rows:
        load = ", competing load" if r["competing_load"] else ""
        print(
            f"| (c) trainer, K={r['envs']}, threads {r['workers']}{load} | {r['steps_per_s']:,} steps/s | "
            f"{r['over_grid_reference']:.2f} x {ref}, {r['over_one_thread']:.2f} x 1 thread |"
        )
    print(f"| trainer time over native physics, K=256 | | {trainer_over_native:.2f} |")
    for k, (speed, share) in shares.items():
        print(
            f"| trainer, K={k}, 1000 episodes: its own native steps | {speed:,.0f} steps/s, "
            f"{share:.0%} native | {1 / share:.2f} x its native |"
        )
    print(f"| peak memory, training at K=256 | {rss:.0f} MB | |")
    print(f"| peak memory, training at K=256, 2 threads | {rss_split:.0f} MB | |")
    print_rows(tracking)


if __name__ == "__main__":
    main()
