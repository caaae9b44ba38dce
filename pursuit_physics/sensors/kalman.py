"""A Kalman filter with a constant-velocity model: each robot's Gaussian estimate of each opponent.

The state is the opponent's position and velocity. Predict: constant velocity with white
acceleration noise (:data:`ACCEL_SIGMA`), the position kept on the map and the speed at most the
robots' top speed. Update, when the opponent is in the field of view: a position measurement at
the measured range along the measured bearing. The range is what the sensor reads: the middle of
its distance bin with the bin's spread (the ``range`` sensor), or, for a sensor that reads no
distance (``binary``), the field's centroid with the spread of a uniform distance over the
range. The bearing, which the front sensors do not give, is the heading, with the spread of a
uniform bearing over the field of view. With the lidar observation, which reads an opponent in
view's distance and bearing, the measurement is those, with :data:`READ_RANGE_SIGMA` and
:data:`READ_BEARING_SIGMA`. The measurement noise is that spread turned into the
map's frame, so the update is linear. Not seeing the opponent tells a Kalman filter nothing (no
negative information: that is what the histogram filter adds).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from .base import SensorView
from .cells import CellMoves, cell_moves
from .tracker import CONFIDENT_RADIUS, Tracker, bearing_readings, opponent_pairs, usable_pairs

__all__ = ["KalmanTracker"]

ACCEL_SIGMA = 0.3
"""Standard deviation of the opponent's acceleration per step, in cells per step squared."""
READ_RANGE_SIGMA = 0.05
"""Spread of a distance read by the lidar observation, in cells."""
READ_BEARING_SIGMA = 0.05
"""Spread of a bearing read by the lidar observation, in radians."""
CONFIDENT_SIGMA = CONFIDENT_RADIUS / math.sqrt(2 * math.log(2))
"""A Gaussian of this standard deviation holds the opponent within ``CONFIDENT_RADIUS`` with
probability a half: the confidence bit is set while the largest axis of the estimate is smaller."""


class KalmanTracker(Tracker):
    """A constant-velocity Kalman filter per robot and opponent, batched over the games.

    ``estimate()`` gives each pair's position mean and covariance; ``belief()`` the Gaussian on the
    cells where a robot can be. The reading is the bearing sector of the mean and whether the
    estimate's largest standard deviation is below :data:`CONFIDENT_SIGMA`.
    """

    def __init__(self) -> None:
        self._moves: CellMoves | None = None
        self._mean = np.zeros((0, 0, 4))
        self._cov = np.zeros((0, 0, 4, 4))
        self._prior_mean = np.zeros((0, 0, 4))
        self._prior_cov = np.zeros((0, 0, 4, 4))

    def reset(self, view: SensorView, games: np.ndarray) -> None:
        if self._moves is None or self._mean.shape[0] != view.poses.shape[0]:
            self._moves = cell_moves(view.map, view.robot_radius, view.max_speed)
            self.pairs = opponent_pairs(view.teams)
            shape = (view.poses.shape[0], len(self.pairs))
            self._mean, self._prior_mean = np.zeros((*shape, 4)), np.zeros((*shape, 4))
            self._cov, self._prior_cov = np.zeros((*shape, 4, 4)), np.zeros((*shape, 4, 4))
            self._speed = float(view.max_speed)
            self._bounds = np.array([view.map.width, view.map.height], dtype=np.float64)
            centres = self._moves.cells + 0.5
            start = np.zeros((4, 4))
            start[:2, :2] = np.cov(centres.T) + np.eye(2) / 12 if len(centres) > 1 else np.eye(2)
            start[2:, 2:] = np.eye(2) * (self._speed / 2) ** 2
            self._start = (np.concatenate([centres.mean(axis=0), [0.0, 0.0]]), start)
            field = view.field_of_view
            self._resolution = float(view.range_resolution)
            half = field.fov / 2
            self._unranged = (
                field.sensor_range * 2 * math.sin(half) / (3 * half),  # the field sector's centroid
                field.sensor_range / math.sqrt(12),
            )
            self._bearing_sigma = field.fov / math.sqrt(12)
            games = np.arange(shape[0])
        self._prior_mean[games] = self._start[0]
        self._prior_cov[games] = self._start[1]

    def predict(self) -> None:
        _predict(self._mean, self._cov, ACCEL_SIGMA, self._speed, self._bounds, self._prior_mean, self._prior_cov)

    def measure(self, view: SensorView) -> np.ndarray:
        observers, targets = self.pairs[:, 0], self.pairs[:, 1]
        seen = view.seen[:, observers, targets]
        usable = usable_pairs(view.in_play, self.pairs)
        bearings = np.zeros(seen.shape)
        bearing_sigma = self._bearing_sigma
        if view.reads_bearing:  # the lidar observation reads distance and bearing
            ranges = np.ascontiguousarray(view.distance[:, observers, targets])
            range_sigma = READ_RANGE_SIGMA
            mine, theirs = view.poses[:, observers], view.poses[:, targets]
            angle = np.arctan2(theirs[..., 1] - mine[..., 1], theirs[..., 0] - mine[..., 0]) - mine[..., 2]
            bearings = np.mod(angle + math.pi, 2 * math.pi) - math.pi
            bearing_sigma = READ_BEARING_SIGMA
        elif self._resolution > 0:  # the middle of the bin the sensor reads
            bins = np.floor(view.distance[:, observers, targets] / self._resolution)
            ranges = np.ascontiguousarray((bins + 0.5) * self._resolution)
            range_sigma = self._resolution / math.sqrt(12)
        else:
            ranges = np.full(seen.shape, self._unranged[0])
            range_sigma = self._unranged[1]
        _update(
            self._prior_mean,
            self._prior_cov,
            np.ascontiguousarray(view.poses[:, observers]),
            seen & usable,
            ranges,
            bearings,
            range_sigma,
            bearing_sigma,
            self._bounds,
            self._mean,
            self._cov,
        )
        position_cov = self._cov[..., :2, :2]
        largest = np.linalg.eigvalsh(position_cov)[..., -1]
        confident = largest <= CONFIDENT_SIGMA**2
        self._confident = confident
        return bearing_readings(view.poses, self.pairs, self._mean[..., :2], confident, usable, self.sectors)

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        return self._mean[..., :2].copy(), self._cov[..., :2, :2].copy()

    def point_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        return self._mean[..., :2], self._confident

    def belief(self) -> np.ndarray:
        moves = self._moves
        mean, cov = self.estimate()
        centres = moves.cells + 0.5  # (C, 2)
        gap = centres[None, None] - mean[:, :, None]  # (K, P, C, 2)
        precision = np.linalg.inv(cov + np.eye(2) * 1e-9)
        exponent = -0.5 * np.einsum("kpci,kpij,kpcj->kpc", gap, precision, gap)
        density = np.exp(exponent - exponent.max(axis=2, keepdims=True))
        density /= density.sum(axis=2, keepdims=True)
        out = np.zeros((*mean.shape[:2], moves.width, moves.height))
        out[:, :, moves.cells[:, 0], moves.cells[:, 1]] = density
        return out


@njit(cache=True, nogil=True)
def _predict(
    mean: np.ndarray,
    cov: np.ndarray,
    accel: float,
    speed: float,
    bounds: np.ndarray,
    out_mean: np.ndarray,
    out_cov: np.ndarray,
) -> None:
    games, pairs = mean.shape[:2]
    # white acceleration over one step: G = (1/2, 1) per axis
    noise = np.zeros((4, 4))
    q = accel * accel
    for axis in range(2):
        noise[axis, axis] = 0.25 * q
        noise[axis, axis + 2] = 0.5 * q
        noise[axis + 2, axis] = 0.5 * q
        noise[axis + 2, axis + 2] = q
    moved = np.empty((4, 4))
    for k in range(games):
        for p in range(pairs):
            m = mean[k, p]
            x, y, vx, vy = m[0] + m[2], m[1] + m[3], m[2], m[3]
            v = math.sqrt(vx * vx + vy * vy)
            if v > speed:
                vx *= speed / v
                vy *= speed / v
            out_mean[k, p, 0] = min(max(x, 0.0), bounds[0])
            out_mean[k, p, 1] = min(max(y, 0.0), bounds[1])
            out_mean[k, p, 2] = vx
            out_mean[k, p, 3] = vy
            # F P F^T with F = [[I, I], [0, I]]: rows then columns, position += velocity
            c = cov[k, p]
            for a in range(4):
                for b in range(4):
                    moved[a, b] = c[a, b]
            for b in range(4):
                moved[0, b] += c[2, b]
                moved[1, b] += c[3, b]
            for a in range(4):
                moved[a, 0] += moved[a, 2]
                moved[a, 1] += moved[a, 3]
            for a in range(4):
                for b in range(4):
                    out_cov[k, p, a, b] = moved[a, b] + noise[a, b]


@njit(cache=True, nogil=True)
def _update(
    prior_mean: np.ndarray,
    prior_cov: np.ndarray,
    observers: np.ndarray,
    seen: np.ndarray,
    ranges: np.ndarray,
    bearings: np.ndarray,
    range_sigma: float,
    bearing_sigma: float,
    bounds: np.ndarray,
    mean: np.ndarray,
    cov: np.ndarray,
) -> None:
    games, pairs = prior_mean.shape[:2]
    for k in range(games):
        for p in range(pairs):
            m = prior_mean[k, p].copy()
            c = prior_cov[k, p].copy()
            if seen[k, p]:
                ox, oy, theta = observers[k, p, 0], observers[k, p, 1], observers[k, p, 2]
                r = ranges[k, p]
                ux, uy = math.cos(theta + bearings[k, p]), math.sin(theta + bearings[k, p])
                zx, zy = ox + r * ux, oy + r * uy
                # noise: range along the bearing, bearing across it (at least half a cell's arm)
                along = range_sigma * range_sigma
                arm = max(r, 0.5) * bearing_sigma
                across = arm * arm
                r00 = along * ux * ux + across * uy * uy
                r01 = (along - across) * ux * uy
                r11 = along * uy * uy + across * ux * ux
                s00, s01, s11 = c[0, 0] + r00, c[0, 1] + r01, c[1, 1] + r11
                det = s00 * s11 - s01 * s01
                i00, i01, i11 = s11 / det, -s01 / det, s00 / det
                gain = np.empty((4, 2))
                for a in range(4):
                    gain[a, 0] = c[a, 0] * i00 + c[a, 1] * i01
                    gain[a, 1] = c[a, 0] * i01 + c[a, 1] * i11
                ex, ey = zx - m[0], zy - m[1]
                for a in range(4):
                    m[a] += gain[a, 0] * ex + gain[a, 1] * ey
                # (I - K H) P with H = [I 0]
                updated = c.copy()
                for a in range(4):
                    for b in range(4):
                        updated[a, b] = c[a, b] - gain[a, 0] * c[0, b] - gain[a, 1] * c[1, b]
                for a in range(4):
                    for b in range(4):
                        c[a, b] = 0.5 * (updated[a, b] + updated[b, a])
                m[0] = min(max(m[0], 0.0), bounds[0])
                m[1] = min(max(m[1], 0.0), bounds[1])
            # element by element: a slice assignment compiles numba's shape-error formatting (seconds)
            for a in range(4):
                mean[k, p, a] = m[a]
                for b in range(4):
                    cov[k, p, a, b] = c[a, b]
