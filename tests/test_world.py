"""Physical invariants of the pymunk world."""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pursuit_physics.constants import WALL_RADIUS, Action
from pursuit_physics.env.core import Game
from pursuit_physics.maps import load_map, wall_distance
from pursuit_physics.world import Drive, World, wrap_angle

from .conftest import BUNDLED, step_twins, twin_games

R = 0.3


def make(map_name="open", k=1):
    return World(load_map(map_name), k, robot_radius=R)


def place(world, pursuer, evader=(15.5, 15.5, 0.0)):
    world.set_poses(np.array([[pursuer, evader]], dtype=float))


def act(world, a, b=Action.STOP):
    before = world.poses[0, 0].copy()
    after = world.step(np.array([[int(a), int(b)]]))[0, 0]
    return before, after


def turned_deg(before, after):
    return math.degrees(float(wrap_angle(after[2] - before[2])))


@pytest.mark.parametrize("heading", [0.0, math.pi / 2, math.pi, -math.pi / 2, 0.3])
def test_forward_moves_one_cell_in_free_space(heading):
    w = make()
    place(w, (8.5, 8.5, heading))
    for _ in range(3):  # from rest and while already moving
        before, after = act(w, Action.FORWARD)
        assert np.hypot(*(after[:2] - before[:2])) == pytest.approx(1.0, abs=0.02)
        assert abs(turned_deg(before, after)) < 1.0
        direction = math.atan2(after[1] - before[1], after[0] - before[0])
        assert abs(math.degrees(float(wrap_angle(direction - heading)))) < 1.0


def test_turns_rotate_a_quarter_in_place():
    w = make()
    place(w, (8.5, 8.5, 0.0))
    act(w, Action.FORWARD)  # moving first: the turn must not inherit the lag
    for action, sign in [(Action.TURN_LEFT, 1), (Action.TURN_LEFT, 1), (Action.TURN_RIGHT, -1), (Action.TURN_LEFT, 1)]:
        before, after = act(w, action)
        assert turned_deg(before, after) == pytest.approx(90.0 * sign, abs=1.0)
        assert np.hypot(*(after[:2] - before[:2])) < 0.02


@pytest.mark.parametrize(("action", "side"), [(Action.MOVE_TURN_LEFT, 1), (Action.MOVE_TURN_RIGHT, -1)])
def test_move_and_turn_is_a_true_arc(action, side):
    w = make()
    place(w, (8.5, 8.5, 0.0))
    before, after = act(w, action)
    radius = 1.0 / (math.pi / 2)  # arc length one cell over a quarter turn
    expected = np.array([8.5 + radius, 8.5 + side * radius])
    assert np.allclose(after[:2], expected, atol=0.02)
    assert turned_deg(before, after) == pytest.approx(90.0 * side, abs=1.0)


def test_stop_stays_put():
    w = make()
    place(w, (8.5, 8.5, 0.0))
    act(w, Action.FORWARD)
    before, after = act(w, Action.STOP)
    assert np.allclose(before, after, atol=1e-6)


def test_slides_along_wall_when_driven_at_an_angle():
    w = make()
    place(w, (5.5, 1.5, -math.radians(60)))  # towards the bottom border, 30 degrees off its normal
    xs = []
    for _ in range(8):
        _, after = act(w, Action.FORWARD)
        xs.append(after[0])
        assert after[1] >= R - 0.05
    assert after[1] == pytest.approx(R + WALL_RADIUS, abs=0.05)  # in contact with the wall's surface
    assert xs[-1] - xs[-4] > 0.3 * 3  # still moving along it, a good part of a cell per step
    assert abs(math.degrees(float(wrap_angle(after[2] + math.radians(60))))) < 1.0


def test_wall_blocks_head_on():
    w = make()
    place(w, (1.5, 5.5, math.pi))
    for _ in range(4):
        _, after = act(w, Action.FORWARD)
    assert after[0] == pytest.approx(R + WALL_RADIUS, abs=0.05) and after[1] == pytest.approx(5.5, abs=1e-3)


def test_robots_push_each_other():
    w = make()
    w.set_poses(np.array([[[5.5, 5.5, 0.0], [6.5, 5.5, 0.0]]]))
    for _ in range(4):
        poses = w.step(np.array([[Action.FORWARD, Action.STOP]]))
    assert poses[0, 1, 0] > 7.5  # the stopped evader was shoved along
    assert poses[0, 1, 0] - poses[0, 0, 0] >= 2 * R - 0.05


def _wall_seeker(rng, k):
    # mostly forward, so robots keep driving into walls, with some turns to change the angle
    return rng.choice(6, size=(k, 2), p=[0.02, 0.7, 0.06, 0.06, 0.08, 0.08])


@pytest.mark.parametrize("map_name", BUNDLED)
@pytest.mark.parametrize("policy", ["random", "wall_seeker"])
def test_invariants_over_thousands_of_steps(map_name, policy):
    check_invariants(map_name, policy, k=8, steps=400)


@pytest.mark.parametrize(("map_name", "k", "steps"), [("maze", 1, 1500), ("paper", 64, 120), ("rooms", 256, 30)])
def test_invariants_hold_at_every_k(map_name, k, steps):
    check_invariants(map_name, "wall_seeker", k=k, steps=steps)


def check_invariants(map_name, policy, k, steps):
    game_map = load_map(map_name)
    world = World(game_map, k, robot_radius=R)
    game = Game(game_map, n_games=1)  # only for its spawner
    rng = np.random.default_rng(7)
    world.set_poses(game.spawn_poses(rng, k))
    for _ in range(steps):
        actions = rng.integers(6, size=(k, 2)) if policy == "random" else _wall_seeker(rng, k)
        poses = world.step(actions)
        assert np.isfinite(poses).all()
        xy = poses[..., :2]
        assert (wall_distance(xy, game_map.walls) >= R - 0.05).all()
        assert (xy >= R - 0.05).all()
        assert (xy[..., 0] <= game_map.width - R + 0.05).all() and (xy[..., 1] <= game_map.height - R + 0.05).all()
        cells = np.floor(xy).astype(int)
        assert not game_map.solid[cells[..., 0], cells[..., 1]].any()
        # two robots closing at two cells per time unit meet a fifth of a cell deep before the solver parts them
        assert (np.linalg.norm(xy[:, 0] - xy[:, 1], axis=1) >= 2 * R - 0.2).all()


def test_batched_games_see_what_lone_games_see_in_free_space(tmp_path):
    """A game in a batch and the same game alone (at the same origin) give identical discrete
    observations over 200 free-space steps. With few solver iterations the solver does not fully
    converge, so their poses agree closely but not to the last bit (the solve order differs)."""
    (tmp_path / "field.yaml").write_text("size: [60, 60]\n")
    game_map = load_map(tmp_path / "field.yaml")
    k = 8
    rng = np.random.default_rng(3)
    start = np.zeros((k, 2, 3))
    start[:, 0, :2] = [20.5, 30.5]  # far apart and far from the walls: 200 random steps stay in free space
    start[:, 1, :2] = [40.5, 30.5]
    start[:, :, 2] = rng.integers(4, size=(k, 2)) * (math.pi / 2)
    batched, singles = twin_games(game_map, start)
    for _ in range(200):
        res, ones = step_twins(batched, singles, rng.integers(6, size=(k, 2)))
        for g, (s, one) in enumerate(zip(singles, ones, strict=True)):
            assert np.array_equal(res.obs[g], one.obs[0])
            assert np.allclose(batched.poses[g], s.poses[0], atol=1e-3)
    xy = batched.poses[..., :2]
    assert (wall_distance(xy, game_map.walls) > 2).all()  # it was free space throughout


def _outcomes(game, episodes, seed):
    from pursuit_physics.learning.baselines import random_policy
    from pursuit_physics.learning.evaluate import play_episodes

    ep = play_episodes(game, random_policy, random_policy, episodes, np.random.default_rng(seed))
    return ep.captured.astype(float), ep.steps.astype(float)


@pytest.mark.slow
def test_batched_and_lone_games_have_the_same_outcome_statistics():
    """2,000 random-policy episodes in batches of 64 and 1,000 one game at a time, from independent
    seeds: capture rate and median steps agree within their 95% confidence intervals."""
    game_map = load_map("small")
    settings = dict(max_steps=60)
    cap_a, steps_a = _outcomes(Game(game_map, n_games=64, **settings), 2000, seed=1)
    cap_b, steps_b = _outcomes(Game(game_map, n_games=1, **settings), 1000, seed=2)
    # capture rate: the 95% interval of the difference of two proportions contains 0
    pa, pb = cap_a.mean(), cap_b.mean()
    se = math.sqrt(pa * (1 - pa) / len(cap_a) + pb * (1 - pb) / len(cap_b))
    assert abs(pa - pb) <= 1.96 * se, (pa, pb, se)
    assert 0.05 < pa < 0.95  # a statistic that can tell the two apart
    # median steps: bootstrap intervals overlap
    rng = np.random.default_rng(0)

    def interval(steps):
        medians = np.median(rng.choice(steps, size=(2000, len(steps))), axis=1)
        return np.percentile(medians, [2.5, 97.5])

    (lo_a, hi_a), (lo_b, hi_b) = interval(steps_a), interval(steps_b)
    assert lo_a <= hi_b and lo_b <= hi_a, ((lo_a, hi_a), (lo_b, hi_b))


def test_bad_actions_and_arguments():
    w = make()
    with pytest.raises(ValueError, match="shape"):
        w.step(np.array([1, 2]))
    with pytest.raises(ValueError, match="integers"):
        w.step(np.array([[6, 0]]))
    with pytest.raises(ValueError, match="robot_radius"):
        World(load_map("open"), robot_radius=0.7)
    with pytest.raises(ValueError, match="substeps"):
        World(load_map("open"), substeps=1)


def test_wheel_speed_limit_slows_arcs():
    drive = Drive(max_wheel_speed=1.0)
    v = drive.body_velocities()
    assert v[Action.FORWARD].tolist() == [1.0, 0.0]
    assert (
        max(
            abs(v[Action.MOVE_TURN_LEFT, 0] - v[Action.MOVE_TURN_LEFT, 1] * drive.wheel_base / 2),
            abs(v[Action.MOVE_TURN_LEFT, 0] + v[Action.MOVE_TURN_LEFT, 1] * drive.wheel_base / 2),
        )
        <= 1.0 + 1e-12
    )
    # the ratio of the wheels, so the arc's radius, is kept
    default = Drive().body_velocities()
    assert v[Action.MOVE_TURN_LEFT, 0] / v[Action.MOVE_TURN_LEFT, 1] == pytest.approx(
        default[Action.MOVE_TURN_LEFT, 0] / default[Action.MOVE_TURN_LEFT, 1]
    )


def test_batched_and_lone_games_stay_close_through_wall_and_robot_contacts():
    """Through wall and robot contacts a batched game and its lone twin stay close and see the
    same cells almost always; exact equality is not promised (see the free-space test)."""
    game_map = load_map("small")
    k = 4
    game = Game(game_map)
    rng = np.random.default_rng(21)
    start = game.spawn_poses(rng, k)
    start[0] = [[4.5, 7.5, 0.0], [5.5, 7.5, math.pi]]  # face to face: they collide at once
    batched, singles = twin_games(game_map, start)
    touched_robot = touched_wall = False
    same_obs = total = 0
    for _ in range(200):
        res, ones = step_twins(batched, singles, _wall_seeker(rng, k))
        same_obs += sum(int(np.array_equal(res.obs[g], one.obs[0])) for g, one in enumerate(ones))
        total += k
        xy = batched.poses[..., :2]
        touched_robot |= bool((np.linalg.norm(xy[:, 0] - xy[:, 1], axis=1) < 2 * R + 0.02).any())
        touched_wall |= bool((wall_distance(xy, game_map.walls) < R + WALL_RADIUS + 0.01).any())
    assert touched_robot and touched_wall
    assert same_obs >= 0.9 * total, (same_obs, total)


def _contact_heavy_run(world, start, actions, reset_at=60):
    """Poses after every step, with a reset of some games midway and occlusion queries along the way."""
    world.set_poses(start)
    out, sight = [], []
    for t, a in enumerate(actions):
        if t == reset_at:
            world.set_poses(start[::2][::-1], np.arange(0, world.n_games, 2))
        out.append(world.step(a).copy())
        observers = np.arange(world.n_games) % 2
        sight.append(world.line_of_sight(np.arange(world.n_games), observers, 1 - observers))
    return np.array(out), np.array(sight)


def test_games_are_spread_over_spaces_of_fixed_size():
    game_map = load_map("small")
    world = World(game_map, 7, games_per_space=3)
    assert [s.n_games for s in world._spaces.spaces] == [3, 3, 1]
    # each space tiles its own games from the origin, so game 3 lies where game 0 does
    assert np.array_equal(world.offsets[3], world.offsets[0]) and np.array_equal(world.offsets[6], [0, 0])
    with pytest.raises(ValueError, match="games_per_space"):
        World(game_map, 2, games_per_space=0)


def test_a_game_depends_only_on_its_own_space():
    # Game g of a world of several spaces evolves bit for bit as the same space alone does.
    game_map = load_map("small")
    rng = np.random.default_rng(5)
    start = Game(game_map).spawn_poses(rng, 6)
    actions = _wall_seeker(rng, 6 * 150).reshape(150, 6, 2)
    together, _ = _contact_heavy_run(World(game_map, 6, games_per_space=3), start, actions, reset_at=10**9)
    second, _ = _contact_heavy_run(World(game_map, 3, games_per_space=3), start[3:], actions[:, 3:], reset_at=10**9)
    assert np.array_equal(together[:, 3:], second)


def test_any_thread_count_gives_the_same_physics_bit_for_bit():
    game_map = load_map("small")
    rng = np.random.default_rng(9)
    k = 7
    start = Game(game_map).spawn_poses(rng, k)
    start[0] = [[4.5, 7.5, 0.0], [5.5, 7.5, math.pi]]  # a robot-robot contact at once
    actions = _wall_seeker(rng, k * 120).reshape(120, k, 2)
    here = World(game_map, k, games_per_space=2)
    expected, expected_sight = _contact_heavy_run(here, start, actions)
    for threads in (2, 3, 8):  # 8 threads for 4 spaces: one each
        with World(game_map, k, games_per_space=2, workers=threads) as threaded:
            got, sight = _contact_heavy_run(threaded, start, actions)
            assert np.array_equal(threaded.velocities, here.velocities)
            assert np.array_equal(threaded.steps, here.steps)
        assert np.array_equal(got, expected) and np.array_equal(sight, expected_sight)
    with World(game_map, 2, workers=2) as threaded:  # the published poses are read-only, bad input is refused
        with pytest.raises(ValueError):
            threaded.poses[0, 0, 0] = 1.0
        with pytest.raises(ValueError, match="finite"):
            threaded.set_poses(np.full((2, 2, 3), np.nan))
    for bad in (0, True, 1.5, "many"):
        with pytest.raises(ValueError, match="workers"):
            World(game_map, 2, workers=bad)


def test_worlds_in_several_threads_step_at_once_with_the_same_results():
    # Two worlds of two threads each, stepped from two user threads at once, share the physics pool.
    from concurrent.futures import ThreadPoolExecutor

    game_map = load_map("small")
    rng = np.random.default_rng(4)
    start = Game(game_map).spawn_poses(rng, 6)
    actions = _wall_seeker(rng, 6 * 80).reshape(80, 6, 2)
    expected, _ = _contact_heavy_run(World(game_map, 6, games_per_space=2), start, actions)

    def run(_: int) -> np.ndarray:
        return _contact_heavy_run(World(game_map, 6, games_per_space=2, workers=2), start, actions)[0]

    with ThreadPoolExecutor(2) as users:
        for got in users.map(run, range(4)):
            assert np.array_equal(got, expected)


def test_spaces_out_of_play_are_frozen_and_the_rest_unaffected():
    game_map = load_map("small")
    rng = np.random.default_rng(2)
    start = Game(game_map).spawn_poses(rng, 6)
    full, part = World(game_map, 6, games_per_space=2), World(game_map, 6, games_per_space=2)
    full.set_poses(start)
    part.set_poses(start)
    active = np.array([True, False, False, False, False, True])  # space 1 (games 2, 3) is out of play
    frozen = part.poses[2:4].copy()
    for _ in range(40):
        actions = _wall_seeker(rng, 6)
        a, b = full.step(actions), part.step(actions, active)
        assert np.array_equal(a[[0, 1, 4, 5]], b[[0, 1, 4, 5]])
        assert np.array_equal(b[2:4], frozen)
    assert part.steps.tolist() == [40, 40, 0, 0, 40, 40]


@pytest.mark.slow
def test_the_world_imports_neither_the_rules_nor_the_learners():
    # the physics layer stands below the env, the learners and the plotting (numba it needs)
    code = (
        "import sys, pursuit_physics.world; "
        "print(' '.join(m for m in ('pursuit_physics.env', 'pursuit_physics.learning', "
        "'pursuit_physics.sensors', 'cv2', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == ""
    # and the package's names still load on first use
    code = "import pursuit_physics as pp; print(pp.PursuitEvasionEnv.__name__, 'register_sensor' in dir(pp))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["PursuitEvasionEnv", "True"]
    # __all__ stays a literal for static tools; it must name exactly what loads on first use
    import pursuit_physics as pp

    assert set(pp.__all__) - {"__version__"} == set(pp._EXPORTS)


def test_a_long_lived_env_keeps_only_its_current_robots():
    """pymunk's Space.remove keeps each removed shape (and so its body) until Space.step, which the
    native step never calls: every reset then leaked the robots it replaced (1.8 KB a reset)."""
    import gc

    import pymunk

    from pursuit_physics import PursuitEvasionEnv

    def circles() -> int:
        gc.collect()
        return sum(type(o) is pymunk.Circle for o in gc.get_objects())  # no __class__ lookups

    env = PursuitEvasionEnv(map="small", pursuers=2, evaders=2)  # two evaders: one is caught and removed
    env.reset(seed=0)
    before = circles()
    for _ in range(100):
        env.reset()
        for _ in range(20):
            if not env.agents:
                break
            env.step({a: env.action_space(a).sample() for a in env.agents})
    assert circles() == before


def test_the_space_steps_named_arguments_are_its_kernels_parameters_in_order():
    """``step_space(*StepArguments(...))``: the record's fields are the kernel's parameters, by name
    and in order, and those before ``count`` are ``drive``'s, so a swap cannot pass unnoticed."""
    import inspect

    from pursuit_physics.world import _step

    def parameters(kernel) -> list[str]:
        return list(inspect.signature(getattr(kernel, "py_func", kernel)).parameters)

    assert list(_step.StepArguments._fields) == parameters(_step.step_space)
    arguments = World(load_map("small"), 2)._spaces.spaces[0].step_arguments(np.zeros((2, 2), dtype=np.int64))
    assert isinstance(arguments, _step.StepArguments)
    assert len(arguments.drive_arguments()) == len(parameters(_step.drive))
    assert list(_step.StepArguments._fields[: len(parameters(_step.drive))]) == parameters(_step.drive)


def test_the_compiled_step_reads_and_writes_what_pymunk_sees():
    """The compiled kernels reach bodies and joints through pymunk's batch iterators and a joint's
    memory: what they write is what pymunk's own getters read, and what they read is pymunk's."""
    import pymunk

    from pursuit_physics.world import _pymunk, _step

    space = pymunk.Space()
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    robot = pymunk.Body(1.0, math.inf)
    joints = [pymunk.PivotJoint(control, robot, (0, 0), (0, 0)) for _ in range(3)]
    space.add(control, robot, pymunk.Circle(robot, 0.3), *joints)
    robot.position, robot.angle, robot.velocity, robot.angular_velocity = (1.5, -2.25), 0.75, (0.5, -0.125), 2.0
    bodies = _pymunk.NativeBodies(space)
    bodies.resize(2)
    native = (_pymunk.NATIVE_FUNCTIONS, bodies.space, bodies.data, bodies.floats)
    live, rows = np.array([0]), np.array([int(robot.id == bodies.body_ids()[1])])
    flat, local = _step.read_poses(*native, bodies.state, rows, live, np.zeros((1, 3)), np.array([[1.0, 1.0, 0.0]]))
    assert flat.tolist() == [[1.5, -2.25, 0.75]] and local.tolist() == [[0.5, -3.25, 0.75]]
    assert bodies.state[rows[0]].tolist() == [0.75, 1.5, -2.25, 0.5, -0.125, 2.0]
    bodies.state[rows[0]] = [-0.5, 3.0, 4.0, -1.0, 1.0, -0.25]
    _step.write_bodies(*native)
    assert (robot.angle, tuple(robot.position), tuple(robot.velocity), robot.angular_velocity) == (
        -0.5, (3.0, 4.0), (-1.0, 1.0), -0.25
    )  # fmt: skip
    pivots = np.array([_pymunk.address(_pymunk.constraint_pointer(j)) for j in joints], dtype=np.uintp)
    radius = np.array([0.0, 0.0, 0.0])
    values = np.random.default_rng(0).uniform(-2, 2, (50, 3))
    for value in values:  # only the changed ones are written, each exactly
        _step.set_anchors(np.arange(3), value, radius, pivots, _pymunk.ANCHOR_A_OFFSET)
        assert [tuple(j.anchor_a) for j in joints] == [(0.0, -v) for v in value.tolist()]
    assert radius.tolist() == values[-1].tolist()


_WORLD_DIGEST = """
import hashlib, numpy as np
from pursuit_physics.maps import load_map
from pursuit_physics.world import World
rng = np.random.default_rng(3)
world = World(load_map("small"), 5, games_per_space=2, workers=2)
world.set_poses(np.concatenate([rng.uniform(1.5, 6.5, (5, 2, 2)), rng.uniform(-3, 3, (5, 2, 1))], -1))
digest = hashlib.sha256()
for t in range(120):
    actions = rng.uniform(-1, 1, (5, 2, 2)) if t % 3 == 2 else rng.integers(0, 6, (5, 2))
    digest.update(world.step(actions).tobytes() + world.velocities.tobytes())
    if t == 40:
        world.remove(np.array([1, 4]), np.array([0, 1]))
    if t == 80:
        world.set_poses(np.concatenate([rng.uniform(1.5, 6.5, (2, 2, 2)), np.zeros((2, 2, 1))], -1), np.array([1, 4]))
print(digest.hexdigest())
"""


@pytest.mark.slow
def test_the_compiled_step_and_plain_python_give_the_same_bytes():
    # NUMBA_DISABLE_JIT=1 runs the same kernels as Python, the native calls made through ctypes
    runs = [
        subprocess.run(
            [sys.executable, "-c", _WORLD_DIGEST],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, "NUMBA_DISABLE_JIT": flag},
        ).stdout.strip()
        for flag in ("0", "1")
    ]
    assert len(runs[0]) == 64 and runs[0] == runs[1]


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_world_stepped_in_a_forked_child_does_not_wait_for_threads_it_does_not_have():
    world = World(load_map("small"), 4, games_per_space=2, workers=2)
    actions = np.ones((4, 2), dtype=np.int64)
    world.step(actions)  # the pool's threads exist in this process
    expected = World(load_map("small"), 4, games_per_space=2)
    expected.step(actions)
    expected.step(actions)
    pid = os.fork()
    if pid == 0:  # the child: the same step, in this thread alone
        signal.alarm(30)  # a step waiting for threads that are not there fails the test, not hangs it
        try:
            os._exit(0 if np.array_equal(world.step(actions), expected.poses) else 1)
        except BaseException:  # noqa: BLE001
            os._exit(2)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0


def test_idle_cores_count_only_other_programs_load():
    from pursuit_physics.world.threads import idle_share

    # 2 cores over 20 ticks: 4 idle, 16 busy, 8 of them this process's own
    assert idle_share((100, 1000, 50), (104, 1020, 58), 2) == pytest.approx(1.2)
    # every busy tick its own (a compiler or BLAS helper spinning while it samples): an idle machine
    assert idle_share((100, 1000, 50), (102, 1020, 68), 2) == 2.0
    assert idle_share((100, 1000, 50), (120, 1020, 50), 2) == 2.0  # nothing ran
    assert idle_share((100, 1000, 50), (100, 1020, 50), 2) == 0.0  # others kept both cores busy
    assert idle_share((1, 1, 1), (1, 1, 1), 4) == 4.0  # no tick passed: no evidence of load


def test_auto_gives_an_idle_machine_one_thread_per_core(monkeypatch):
    from pursuit_physics.world import threads

    # this process busy on every core during the sample, the machine otherwise idle
    samples = iter([(0, 0), (0, 20)])
    own = iter([0, 20])
    monkeypatch.setattr(threads, "_machine_ticks", lambda: next(samples))
    monkeypatch.setattr(threads, "_own_ticks", lambda: next(own))
    monkeypatch.setattr(threads.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(threads, "usable_cores", lambda: 2)
    assert threads.auto_workers(256) == 2
    samples = iter([(0, 0), (0, 20)])
    own = iter([0, 10])  # half the ticks another program's: one core left
    assert threads.auto_workers(256) == 1


def test_the_idle_gauge_gives_each_call_the_cores_idle_since_the_last(monkeypatch):
    from pursuit_physics.world import threads

    # reading after reading of 2 cores: the machine's (idle, total) ticks and this process's own
    readings = iter(
        [
            ((0, 0), 0),  # the first reading: the count chosen at the start
            ((0, 20), 20),  # every tick this process's: the machine is ours, both cores
            ((0, 40), 30),  # half the ticks another program's: one core
            ((0, 40), 30),  # no tick since: as before
            ((20, 60), 30),  # the other program gone, this process idle: both again
            ((20, 80), 30),  # both cores another program's: one thread, never none
            ((20, 80), 30),  # the next gauge's first reading
        ]
    )
    current = {}

    def own():  # read first, as a reading does
        current["reading"] = next(readings)
        return current["reading"][1]

    monkeypatch.setattr(threads, "_own_ticks", own)
    monkeypatch.setattr(threads, "_machine_ticks", lambda: current["reading"][0])
    monkeypatch.setattr(threads.os, "cpu_count", lambda: 2)
    gauge = threads.IdleGauge(most=2, first=1)
    assert [gauge.threads() for _ in range(6)] == [1, 2, 1, 1, 2, 1]
    assert threads.IdleGauge(most=8, first=20).threads() == 8  # never more than the most


def test_own_ticks_grow_with_this_process_work():
    from pursuit_physics.world.threads import _own_ticks

    before = _own_ticks()
    end = time.process_time() + 0.3
    while time.process_time() < end:
        pass
    assert _own_ticks() - before >= 10  # 0.3 s of CPU at 100 ticks a second, less rounding


def _rebuild_in_place(world: World, poses: np.ndarray, games: np.ndarray) -> None:
    """``world.set_poses(poses, games)`` done by the compiled rebuild, space by space."""
    from pursuit_physics.world._step import rebuild_games

    physics = world.native_physics()
    local = world.poses.reshape(-1, 3).copy()
    bounds = physics.spaces.bounds // world.n_robots
    for s in range(len(bounds) - 1):
        mine = (games >= bounds[s]) & (games < bounds[s + 1])
        if mine.any():
            rebuild_games(
                physics.functions, physics.spaces, s, games[mine] - bounds[s], poses[mine], physics.flat,
                physics.robot_offsets, local,
            )  # fmt: skip
    world.adopt_native(physics, local)
    world.steps[games] = 0


@pytest.mark.parametrize("map_name", ["small", "paper"])
def test_a_compiled_rebuild_of_games_is_a_placement_with_new_parts_bit_for_bit(map_name):
    """Restarting games with the same bodies, shapes and joints (the compiled round's restarts)
    leaves the bytes that new ones leave: through contacts, joint impulses and later restarts."""
    game_map = load_map(map_name)
    k = 12
    worlds = [World(game_map, k, robot_radius=R, games_per_space=5) for _ in range(2)]
    rng = np.random.default_rng(4)
    game = Game(game_map, k)
    start = game.spawn_poses(rng, k)
    for world in worlds:
        world.set_poses(start)
    rebuilt = worlds[1]
    for step in range(600):
        actions = rng.integers(6, size=(k, 2))
        poses = [world.step(actions) for world in worlds]
        assert np.array_equal(poses[0], poses[1]), f"step {step}"
        if step % 37 == 36:  # some games of each space restart, the others go on
            games = np.sort(rng.choice(k, size=int(rng.integers(1, 6)), replace=False))
            new = game.spawn_poses(rng, len(games))
            worlds[0].set_poses(new, games)
            _rebuild_in_place(rebuilt, new, games)
            assert np.array_equal(worlds[0].poses, rebuilt.poses)
            assert np.array_equal(worlds[0].velocities, rebuilt.velocities)
            assert np.array_equal(worlds[0].steps, rebuilt.steps)
    # the rows the rebuild moved the bodies to are where pymunk's own bookkeeping finds them
    arrays = rebuilt._spaces.arrays
    rows = arrays.robot_rows.copy(), arrays.control_rows.copy()
    for space in rebuilt._spaces.spaces:
        space._index_rows()
    assert np.array_equal(rows[0], arrays.robot_rows) and np.array_equal(rows[1], arrays.control_rows)
