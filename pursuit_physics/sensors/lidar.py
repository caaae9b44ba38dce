"""The continuous observation: a lidar ring, the robot's own pose and speeds, and what it sees of its
opponents, as one float vector per robot (``observation="lidar"``).

Layout of each robot's vector (:func:`lidar_layout` names every entry):

* its own pose: ``x / W``, ``y / H``, ``cos(theta)``, ``sin(theta)``;
* its speeds: forward speed over the drive's ``cell_speed``, angular speed over its ``turn_rate``
  (clipped to [-1, 1]: a push can briefly exceed them);
* ``rays`` lidar readings, evenly spaced over 360 degrees from the heading, counter-clockwise: the
  distance from the robot's centre to the first wall surface along the ray (the walls as their
  collision shapes, capsules of the physics' wall radius), over ``lidar_range``, clipped to 1.
  Rays see walls, not robots;
* per opponent slot (as many as the larger team has robots; a robot of the larger team leaves
  its extra slots 0), those in view first (nearest first), then the others in agent order: in view
  (the front field of view, its range and occlusion setting, as the sensor's), and if so its
  distance over the sensor range and its bearing relative to the heading over pi (0 otherwise);
* with a tracker, per opponent in agent order: its estimate's offset from the robot in the
  robot's frame (ahead, left) over the map's diagonal, and the confidence bit.

Every entry lies in [-1, 1].
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..constants import WALL_RADIUS
from ..maps import Map
from .base import SensorView
from .rays import ray_distance_grid, wall_grid

__all__ = ["lidar_layout", "lidar_observation", "lidar_size"]

OWN = ("x", "y", "cos", "sin", "speed", "turn")
OPPONENT = ("in_view", "distance", "bearing")
TRACKED = ("estimate_ahead", "estimate_left", "confident")


def lidar_size(rays: int, opponents: int, tracked: bool) -> int:
    """Length of each robot's observation vector."""
    return len(OWN) + rays + opponents * (len(OPPONENT) + (len(TRACKED) if tracked else 0))


def lidar_layout(rays: int, opponents: int, tracked: bool) -> list[str]:
    """The name of every entry of the observation vector, in order."""
    names = list(OWN) + [f"ray_{i}" for i in range(rays)]
    names += [f"opponent_{j}_{n}" for j in range(opponents) for n in OPPONENT]
    if tracked:
        names += [f"tracked_{j}_{n}" for j in range(opponents) for n in TRACKED]
    return names


def lidar_observation(
    view: SensorView,
    velocities: np.ndarray,
    slots: int,
    rays: int,
    cell_speed: float,
    turn_rate: float,
    lidar_range: float,
    estimates: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    casting: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(K, R, D)`` float32 observation vectors (see the module's layout) and the ``(K, R, rays)``
    lidar distances in cells they were made from, in one compiled pass.

    Args:
        view: the step's sensor view.
        velocities: ``(K, R, 3)`` robot velocities ``(vx, vy, omega)``.
        slots: opponent slots per vector, the most opponents any robot has (``GameConfig.opponent_slots``).
        rays: lidar rays per robot.
        cell_speed, turn_rate: the drive's top speeds, which the speeds are scaled by.
        lidar_range: the rays' reach, which the readings are scaled by.
        estimates: a tracker's ``(pairs (P, 2), positions (K, P, 2), confident (K, P))``, or None.
        casting: ``(R,)`` the robots whose rays are cast (default all); the others' rays are NaN,
            so that reading them by mistake shows.
    """
    teams = np.asarray(view.teams, dtype=np.int64)
    if estimates is None:
        k = view.poses.shape[0]
        pairs, positions, confident = np.zeros((0, 2), np.int64), np.zeros((k, 0, 2)), np.zeros((k, 0), np.bool_)
    else:
        pairs, positions, confident = estimates
    segments, starts, walls = _walls_of(view.map)
    robots = view.poses.shape[1]
    casting = np.ones(robots, dtype=np.bool_) if casting is None else np.ascontiguousarray(casting, dtype=np.bool_)
    return _observe(
        np.ascontiguousarray(view.poses, dtype=np.float64),
        np.ascontiguousarray(view.seen),
        np.ascontiguousarray(view.distance, dtype=np.float64),
        teams,
        np.ascontiguousarray(velocities, dtype=np.float64),
        segments,
        starts,
        walls,
        rays,
        float(lidar_range),
        WALL_RADIUS,
        float(view.map.width),
        float(view.map.height),
        float(cell_speed),
        float(turn_rate),
        float(view.field_of_view.sensor_range),
        slots,
        lidar_size(rays, slots, estimates is not None),
        np.ascontiguousarray(pairs, dtype=np.int64),
        np.ascontiguousarray(positions, dtype=np.float64),
        np.ascontiguousarray(confident, dtype=np.bool_),
        estimates is not None,
        casting,
    )


_WALLS: dict[int, tuple[Map, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}


def _walls_of(game_map: Map) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The map's walls on a grid (:func:`wall_grid`), cached per map object (kept alive with it, so
    its id is not reused; hashing the map's content every step would cost more than the rays)."""
    cached = _WALLS.get(id(game_map))
    if cached is None or cached[0] is not game_map:
        if len(_WALLS) >= 16:
            _WALLS.pop(next(iter(_WALLS)))
        cached = _WALLS[id(game_map)] = (game_map, wall_grid(game_map.walls, game_map.width, game_map.height))
    return cached[1]


@njit(cache=True, nogil=True)
def _observe(
    poses: np.ndarray,
    seen: np.ndarray,
    distance: np.ndarray,
    teams: np.ndarray,
    velocities: np.ndarray,
    segments: np.ndarray,
    starts: np.ndarray,
    walls: np.ndarray,
    rays: int,
    lidar_range: float,
    wall_radius: float,
    width: float,
    height: float,
    cell_speed: float,
    turn_rate: float,
    sensor_range: float,
    slots: int,
    size: int,
    pairs: np.ndarray,
    positions: np.ndarray,
    confident: np.ndarray,
    tracked: bool,
    casting: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    games, robots = poses.shape[0], poses.shape[1]
    grid_w, grid_h = int(width), int(height)
    out = np.zeros((games, robots, size), dtype=np.float32)
    readings = np.empty((games, robots, rays))
    step = 2.0 * math.pi / rays
    diagonal = math.sqrt(width * width + height * height)
    others = np.empty(robots, dtype=np.int64)
    keys = np.empty(robots)
    marks = np.full(segments.shape[0], -1, dtype=np.int64)
    stamp = np.int64(0)  # not the literal 0: numba would compile ray_distance_grid for it as well
    # each ray's direction relative to the heading, rotated by the heading below (no trig per ray)
    ray_cos = np.empty(rays)
    ray_sin = np.empty(rays)
    for ray in range(rays):
        ray_cos[ray], ray_sin[ray] = math.cos(ray * step), math.sin(ray * step)
    for k in range(games):
        for i in range(robots):
            x, y, theta = poses[k, i, 0], poses[k, i, 1], poses[k, i, 2]
            c, s = math.cos(theta), math.sin(theta)
            speed = velocities[k, i, 0] * c + velocities[k, i, 1] * s
            row = out[k, i]
            row[0] = x / width
            row[1] = y / height
            row[2] = c
            row[3] = s
            row[4] = min(max(speed / cell_speed, -1.0), 1.0)
            row[5] = min(max(velocities[k, i, 2] / turn_rate, -1.0), 1.0)
            for ray in range(rays):
                if not casting[i]:
                    readings[k, i, ray] = np.nan
                    row[6 + ray] = np.nan
                    continue
                d = ray_distance_grid(
                    segments,
                    starts,
                    walls,
                    grid_w,
                    grid_h,
                    x,
                    y,
                    c * ray_cos[ray] - s * ray_sin[ray],
                    s * ray_cos[ray] + c * ray_sin[ray],
                    lidar_range,
                    wall_radius,
                    marks,
                    stamp,
                )
                stamp += 1
                readings[k, i, ray] = d
                row[6 + ray] = min(d / lidar_range, 1.0)
            # the opponents: in view first, nearest first, then the others in agent order
            n = 0
            for j in range(robots):
                if teams[j] != teams[i]:
                    others[n] = j
                    keys[n] = distance[k, i, j] if seen[k, i, j] else sensor_range * 10.0 + n
                    n += 1
            # a stable insertion sort of the few opponents by key
            for m in range(1, n):
                key, who = keys[m], others[m]
                q = m - 1
                while q >= 0 and keys[q] > key:
                    keys[q + 1], others[q + 1] = keys[q], others[q]
                    q -= 1
                keys[q + 1], others[q + 1] = key, who
            at = 6 + rays
            for m in range(n):
                j = others[m]
                if seen[k, i, j]:
                    dx, dy = poses[k, j, 0] - x, poses[k, j, 1] - y
                    bearing = math.atan2(dy, dx) - theta
                    bearing = (bearing + math.pi) % (2.0 * math.pi) - math.pi
                    row[at + 3 * m] = 1.0
                    row[at + 3 * m + 1] = distance[k, i, j] / sensor_range
                    row[at + 3 * m + 2] = bearing / math.pi
            if tracked:
                at = 6 + rays + 3 * slots
                m = 0
                for p in range(pairs.shape[0]):
                    if pairs[p, 0] != i:
                        continue
                    dx, dy = positions[k, p, 0] - x, positions[k, p, 1] - y
                    row[at + 3 * m] = (dx * c + dy * s) / diagonal
                    row[at + 3 * m + 1] = (-dx * s + dy * c) / diagonal
                    row[at + 3 * m + 2] = 1.0 if confident[k, p] else 0.0
                    m += 1
    return out, readings
