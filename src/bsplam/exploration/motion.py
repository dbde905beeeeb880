"""MOVE_TO(q_curr, q_dest): pick, step after step, the entry of a precomputed list of control inputs
(list_U) whose one-step predicted pose is best for reaching q_dest along the straight segment
from the node the robot left (the segment lies inside a star-shaped LSR, so staying on it is
staying safe).

The metric of a predicted pose p' (segment A → B, unit direction t, normal n, length L):

    J = |L − (p' − A)·t|  +  K_LAT · |(p' − A)·n|  +  K_HEAD · |α'| · min(1, |p' − B| / HEAD_FADE_M)

with α' the heading error against the bearing from p' to a look-ahead point on the segment.
Translating with a heading error α trades cos α of progress for K_LAT·sin α of lateral cost, so
the robot drives only while tan α < 1 / K_LAT and otherwise turns in place first (turn-then-go);
a step past B makes the first term grow, so the greedy choice never overshoots; the look-ahead
bearing steers a robot that is off the line back onto it.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from bsplam.geometry.se2 import Pose

K_LAT = 10.0  # [-] lateral cost per metre of progress: translate only with |α| < atan(0.1) ≈ 5.7°
K_HEAD = 1.0  # [m/rad] heading cost: a full-speed turn step (0.1 rad) beats a full-speed drive step
LOOKAHEAD_M = 0.5  # [m] look-ahead along the segment for the heading reference (pure pursuit)
HEAD_FADE_M = 0.3  # [m] the heading term fades inside this distance of B: position rules there
# fractions of v_max / ω_max in list_U: coarse for cruising, fine for the last centimetres and
# the last hundredths of a radian (one step at 0.025 · 0.4 m/s is 1 mm)
V_FRACTIONS = (0.0, 0.025, 0.05, 0.125, 0.25, 0.5, 0.75, 1.0)
W_FRACTIONS = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0)


def control_inputs(v_max: float, w_max: float) -> np.ndarray:
    """list_U: (K, 2) grid of (v [m/s], ω [rad/s]) within the limits, both signs, pure rotations
    and the stop included."""
    v = np.unique(np.concatenate([-np.array(V_FRACTIONS), V_FRACTIONS])) * v_max
    w = np.unique(np.concatenate([-np.array(W_FRACTIONS), W_FRACTIONS])) * w_max
    V, W = np.meshgrid(v, w, indexing="ij")
    return np.column_stack([V.ravel(), W.ravel()])


def predict(pose: Pose, U: np.ndarray, dt: float) -> np.ndarray:
    """(K, 3) exact unicycle poses after holding each (v, ω) of U for dt [s] (arcs)."""
    out = np.empty((len(U), 3))
    for i in range(len(U)):
        out[i] = _predict(pose.x, pose.y, pose.theta, U[i, 0], U[i, 1], dt)
    return out


@numba.njit(cache=True)
def _predict(x, y, th, v, w, dt):  # noqa: ANN001, ANN202 - numba scalars
    """One exact unicycle step: the chord of the arc has length v·dt·sinc(ωdt/2) and heading
    θ + ωdt/2."""
    half = 0.5 * w * dt
    sinc = math.sin(half) / half if abs(half) > 1e-9 else 1.0
    chord = v * dt * sinc
    return x + chord * math.cos(th + half), y + chord * math.sin(th + half), th + w * dt


@numba.njit(cache=True)
def _cost(x, y, th, seg, reverse):  # noqa: ANN001, ANN202 - numba scalars
    """J of one pose; seg = (ax, ay, tx, ty, length, gx, gy) (see the module doc)."""
    ax, ay, tx, ty, length, gx, gy = seg[0], seg[1], seg[2], seg[3], seg[4], seg[5], seg[6]
    rx, ry = x - ax, y - ay
    s = rx * tx + ry * ty
    lat = -rx * ty + ry * tx
    ahead = min(max(s, 0.0) + LOOKAHEAD_M, length)
    bearing = math.atan2(ay + ahead * ty - y, ax + ahead * tx - x)
    facing = th + math.pi if reverse else th
    alpha = abs((facing - bearing + math.pi) % (2.0 * math.pi) - math.pi)
    fade = min(1.0, math.hypot(x - gx, y - gy) / HEAD_FADE_M)
    return abs(length - s) + K_LAT * abs(lat) + K_HEAD * alpha * fade


@numba.njit(cache=True)
def _sweep_clear(ex, ey, points, radius):  # noqa: ANN001, ANN202 - numba arrays
    """False when the centre moving from the origin to (ex, ey) (robot frame) comes nearer than
    `radius` to one of `points` (K, 2) and nearer than it starts: points the move leaves as far
    or farther (beside, behind) do not count."""
    length2 = ex * ex + ey * ey
    for k in range(points.shape[0]):
        qx, qy = points[k, 0], points[k, 1]
        s = (qx * ex + qy * ey) / length2 if length2 > 0.0 else 0.0
        s = min(max(s, 0.0), 1.0)
        gap = math.hypot(qx - s * ex, qy - s * ey)
        if gap < radius and gap < math.hypot(qx, qy) - 1e-9:
            return False
    return True


@numba.njit(cache=True)
def _best_input(x, y, th, U, dt, seg, reverse, obstacles, radius, lookahead):  # noqa: ANN001, ANN202
    """(index of the least-J entry of U, its J, J of standing still). A forward entry whose
    step plus `lookahead` [m] of straight travel would bring the disc of `radius` nearer to one of
    `obstacles` (robot frame) is not admissible."""
    best, best_j = 0, math.inf
    for i in range(U.shape[0]):
        if obstacles.shape[0] > 0 and U[i, 0] > 0.0:
            ex, ey, eth = _predict(0.0, 0.0, 0.0, U[i, 0], U[i, 1], dt)
            ex, ey = ex + lookahead * math.cos(eth), ey + lookahead * math.sin(eth)
            if not _sweep_clear(ex, ey, obstacles, radius):
                continue
        px, py, pth = _predict(x, y, th, U[i, 0], U[i, 1], dt)
        j = _cost(px, py, pth, seg, reverse)
        if j < best_j:
            best, best_j = i, j
    return best, best_j, _cost(x, y, th, seg, reverse)


def sweep_clear(points: np.ndarray, end: tuple[float, float], radius: float) -> bool:
    """False when moving the robot's centre straight from its position to `end` (robot frame,
    m) brings it nearer than `radius` [m] to one of `points` (K, 2, robot frame: laser returns)
    and nearer than it is now."""
    P = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
    return bool(_sweep_clear(float(end[0]), float(end[1]), P, float(radius)))


NO_OBSTACLES = np.zeros((0, 2))


class SegmentFollower:
    """Drives from A to B along the segment A → B with list_U (forward, or backward when
    `reverse`: the robot's back leads, as when retracing a tree edge)."""

    def __init__(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        U: np.ndarray,
        dt: float,
        reverse: bool = False,
    ) -> None:
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        d = self.goal - self.start
        length = float(np.hypot(*d))
        t = d / length if length > 0.0 else np.array([1.0, 0.0])
        self.seg = np.array([*self.start, *t, length, *self.goal])
        self.reverse = reverse
        self.U = np.ascontiguousarray(U[U[:, 0] <= 0.0] if reverse else U[U[:, 0] >= 0.0])
        self.dt = dt

    def cost(self, pose: Pose) -> float:
        """J of a pose (see the module doc)."""
        return float(_cost(pose.x, pose.y, pose.theta, self.seg, self.reverse))

    def command(
        self,
        pose: Pose,
        obstacles: np.ndarray = NO_OBSTACLES,
        radius: float = 0.0,
        lookahead: float = 0.0,
    ) -> tuple[float, float, float]:
        """(v, ω, J now): the list_U entry whose predicted pose has the least J; (0, 0) when no
        entry improves on standing still. With `obstacles` (K, 2, robot frame [m]: this scan's
        returns), a forward entry whose step plus `lookahead` [m] brings the disc of `radius` [m]
        nearer to one of them is left out (a guard that needs no pose estimate)."""
        i, j, stand = _best_input(
            pose.x,
            pose.y,
            pose.theta,
            self.U,
            self.dt,
            self.seg,
            self.reverse,
            np.ascontiguousarray(obstacles, dtype=float),
            radius,
            lookahead,
        )
        if j >= stand:
            return 0.0, 0.0, float(stand)
        return float(self.U[i, 0]), float(self.U[i, 1]), float(stand)

    def remaining(self, pose: Pose) -> float:
        """Distance [m] from the pose's position to B."""
        return float(np.hypot(pose.x - self.goal[0], pose.y - self.goal[1]))
