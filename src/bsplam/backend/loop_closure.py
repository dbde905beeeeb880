"""Loop closure over a run's keyframes: a pose graph of scan registrations, optimised at the end.

The online estimate (each pose corrected against the curve map as the map grew) closes a loop in
one jump, when the robot sees an old part of the map again: what was mapped in between keeps its
drift, in the trajectory and in the curves. Here the keyframes (the scans the map was built from)
are registered against each other and the drift is spread over a pose graph (`pose_graph`):

- consecutive keyframes of one tracking epoch (no new map was started between them, a kidnap
  breaks the chain): an odometry edge, its information from the odometry noise model, and
  registration edges (robust, as every registration: a wrong basin is always possible) when the
  registration holds;
- the odometry's distance scale is calibrated first (`odometry_scale`): along a featureless
  corridor the registrations do not see the motion and the odometry alone sets the corridor's
  length, so a wheel that reads 1 % long moves a whole wing 1 % of the corridor away;
- loop edges: each keyframe against earlier keyframes within LOOP_RADIUS_M of its online pose and
  facing within LOOP_MAX_TURN_RAD of it: of those at least LOOP_MIN_GAP keyframes back, the
  nearest of each earlier visit (a run of candidates without a gap of more than VISIT_GAP
  keyframes), the nearest LOOP_OLD visits; of the others the nearest LOOP_RECENT; robust
  (Cauchy) in the optimisation; a loop pair only when both ways hold and agree
  (LOOP_AGREEMENT). One edge per visit, not the nearest few keyframes, which mostly
  came from one visit: each visit's drift is its own, and only edges to all of them tie the
  visits together (curves seed 0: keyframe RMSE 0.169 m with the nearest 3 within 2.5 m, 0.035 m
  with one per visit within 4 m, both ways; lirmm seed 0: 0.134 and 0.097 m; office seed 1:
  0.035 and 0.026 m).

A registration of keyframe j on keyframe i: j's laser points against the B-spline curves fitted
to i's own scan (the localizer's `refine`, from the online relative pose), kept when at least
REGISTRATION_MIN_INLIERS points and REGISTRATION_MIN_SHARE of j's points lie on them and it moved
the relative pose less than REGISTRATION_MAX_MOVE; its information is the refinement's normal
matrix JᵀWJ over REGISTRATION_SIGMA_M² (so a corridor constrains across, not along, itself).
Every pair is registered both ways, each holding registration an edge of half the information
(the two share the same two scans' noise): a curve fitted to one noisy scan is biased (a far
wall's 1 % range noise, a short run's curvature), and one way only carries that fit's bias into
the edge; the other way carries the other scan's. A sparse view
(the first scans, turning on the spot) registered only onto a richer one's curves also holds
where the reverse, the rich view onto the sparse view's few curves, does not: one way only left
the start's keyframes hanging on one odometry edge (curves seed 5: keyframe RMSE 0.52 m against
0.13 m both ways).
Then the map is rebuilt: every keyframe's curves folded, in order, into a new curve map at its
corrected pose; the poses between keyframes follow their keyframes' corrections.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from bsplam.backend.pose_graph import Edge, component_anchors, optimize
from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose, wrap_angle
from bsplam.localization.curve_index import CurveIndex
from bsplam.localization.refine import point_normals, refine
from bsplam.localization.visibility import seen_through
from bsplam.mapping.curvemap import CurveMap
from bsplam.scan import Scan

LOOP_RADIUS_M = 4.0  # [m] loop candidates within this of the keyframe (online poses): the laser's
# range, so the two views can share walls (a registration that does not hold adds no edge); at
# 2.5 m fewer views along a corridor from its other visits were paired (lirmm seed 0, one edge
# per visit, before the both-ways rule: keyframe RMSE 0.126 m at 2.5 m, 0.086 m at 4 m)
LOOP_MAX_TURN_RAD = 2.0  # [rad] the 240° field of view shares little with a view turned further
LOOP_MIN_GAP = 20  # [keyframes] a candidate this far back in the sequence closes a loop...
VISIT_GAP = 3  # [keyframes] ...candidates no further apart than this in the sequence are one visit
LOOP_OLD = 6  # ...and the nearest keyframe of each of the nearest this many visits is registered
LOOP_RECENT = 2  # the nearest this many of the closer-in-time ones (not the previous keyframe)
LOOP_AGREEMENT = (0.05, 0.02)  # [m, rad] a loop pair is registered both ways, and both must hold
# and agree within this: regular structure seen from two views metres apart offers a basin one
# way only (office seed 1: desks 0.4 m off, one way holding with 50-60 % of the points, the other
# way failing or landing at the truth; 12 such pairs bent the map to 0.34 m with one edge per
# visit within 4 m, 0.026 m once both ways are required)
REGISTRATION_MIN_INLIERS = 20  # [points] within the refinement's INLIER_DISTANCE of i's curves:
# twice the refinement's minimum. Views of an open space hold 40-70 valid points (the curves
# world's start, under the apse): at 60 their edges were lost and the heading the robot carried out
# of there was the odometry's (curves seed 0: keyframe RMSE 0.28 m at 60, 0.09 m at 30, 0.08 at 20)
REGISTRATION_MIN_SHARE = 0.35  # of j's valid points: the two views must share most walls
REGISTRATION_MAX_MOVE = (0.5, 0.2)  # [m, rad] a registration that moved further found another
# basin (the online relative pose is map-corrected: it is off by the drift between the two views)
DRIFT_ALLOWANCE = (0.05, 0.01, 0.02, 0.001)  # [m, m/m, rad, rad/m] ...and by no more than this
# plus this per metre driven between them: regular structure (desks, doors, pillars) offers
# basins 0.4 m away that a registration of two views 20 keyframes apart must not take
REGISTRATION_SIGMA_M = 0.05  # [m] per-point residual scale of the information: the laser's 1 cm
# noise inflated for curve-fitting error and the correlation between neighbouring points
ODOMETRY_VAR_PER_M = (4e-4, 4e-4, 2e-4)  # [m²/m, m²/m, rad²/m] odometry edge variance growth
# with distance driven: about twice the simulated Pioneer's (alpha3 = 0.005 m/m over 4 cm steps
# gives 2e-4 m²/m; alpha2 = 0.002 rad/m gives 8e-5 rad²/m), for its uncalibrated bias
ODOMETRY_VAR_PER_RAD = (1e-4, 1e-4, 2e-3)  # [m²/rad, m²/rad, rad²/rad] ... with turning
ODOMETRY_VAR_MIN = (1e-6, 1e-6, 1e-6)  # floor, so a standstill edge stays finite
SCALE_MIN_MOVE_M = 0.2  # [m] increments shorter than this do not calibrate the scale (turns)
SCALE_MAX_STD = 0.002  # the calibration's standard error 1/√(Σ w d²) must be below 0.2 % (a
# tenth of a typical wheel error), else the scale stays 1: one well-registered 0.5 m increment
# gives ~1 %, so a few dozen are enough
SCALE_MIN_INCREMENTS = 30  # increments that must agree: a few wrong registrations of a short
# run (regular structure, a view of mostly clutter) must not set the scale
SCALE_INLIER = 0.05  # an increment's ratio this far from the weighted median is not used
SCALE_LIMITS = (0.9, 1.1)  # a calibration outside these is a failure, not a wheel
INDEX_CACHE = 256  # keyframe curve indexes kept at once (~50 kB each)


@dataclass(frozen=True, eq=False)
class Keyframe:
    """A map-update scan: step, online pose and dead-reckoning pose (start frame), the scan,
    its tracking epoch (keyframes of different epochs have a new map started between them), and
    the curves fitted to the scan (robot frame)."""

    step: int
    pose: Pose
    odom: Pose
    scan: Scan
    epoch: int
    curves: tuple[Curve, ...]


@dataclass(frozen=True)
class LoopClosure:
    """The corrected keyframe poses (N, 3), the edges by kind, and the pose graph's iterations."""

    poses: np.ndarray
    odometry_scale: float
    odometry_edges: int
    sequential_edges: int
    loop_edges: int
    loop_edges_kept: int  # loop edges the robust optimisation did not down-weight below 1/2
    iterations: int

    def summary(self, keyframes: int) -> dict:
        """metrics.json's `loop_closure` block: the graph's `keyframes`, edges and iterations."""
        return {
            "keyframes": keyframes,
            "odometry_scale": self.odometry_scale,
            "odometry_edges": self.odometry_edges,
            "sequential_edges": self.sequential_edges,
            "loop_edges": self.loop_edges,
            "loop_edges_kept": self.loop_edges_kept,
            "iterations": self.iterations,
        }


def odometry_edge(i: int, j: int, a: Pose, b: Pose, scale: float = 1.0) -> Edge:
    """The dead-reckoning increment a → b, its translation times `scale`, as an edge; variance
    growing with distance and turn."""
    z = a.between(b)
    z = Pose(scale * z.x, scale * z.y, z.theta)
    d, turn = math.hypot(z.x, z.y), abs(z.theta)
    var = [
        max(lo, per_m * d + per_rad * turn)
        for lo, per_m, per_rad in zip(
            ODOMETRY_VAR_MIN, ODOMETRY_VAR_PER_M, ODOMETRY_VAR_PER_RAD, strict=True
        )
    ]
    return Edge(i, j, z, np.diag(1.0 / np.asarray(var)))


def register(
    points: np.ndarray,
    normals: np.ndarray,
    index: CurveIndex,
    guess: Pose,
    max_move: tuple[float, float] = REGISTRATION_MAX_MOVE,
) -> tuple[Pose, np.ndarray] | None:
    """The pose of a scan (its `points` and `normals`, robot frame) in the frame of `index`'s
    curves, from `guess`, and its information (3 × 3, the pose's own frame); None when the
    registration does not hold or moved further than `max_move` [m, rad] from `guess`."""
    if len(points) < REGISTRATION_MIN_INLIERS:
        return None
    res = refine(points, guess, guess, index, normals=normals)
    if res is None:
        return None
    if res.inliers < max(REGISTRATION_MIN_INLIERS, REGISTRATION_MIN_SHARE * len(points)):
        return None
    moved = guess.between(res.pose)
    if math.hypot(moved.x, moved.y) > max_move[0] or abs(moved.theta) > max_move[1]:
        return None
    c, s = math.cos(res.pose.theta), math.sin(res.pose.theta)
    G = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # z-frame error → parameters
    info = G.T @ res.hessian @ G / REGISTRATION_SIGMA_M**2
    info = 0.5 * (info + info.T) + 1e-9 * np.eye(3)  # positive definite for the Cholesky
    return res.pose, info


def _loop_candidates(poses: np.ndarray) -> list[tuple[int, int]]:
    """(i, j), i < j − 1: the keyframe pairs registered as loop edges."""
    tree = cKDTree(poses[:, :2])
    pairs = []
    for j, near in enumerate(tree.query_ball_point(poses[:, :2], LOOP_RADIUS_M)):
        near = [
            i
            for i in near
            if i < j - 1 and abs(wrap_angle(poses[j, 2] - poses[i, 2])) <= LOOP_MAX_TURN_RAD
        ]
        near.sort(key=lambda i: np.hypot(*(poses[j, :2] - poses[i, :2])))
        old = _one_per_visit([i for i in near if j - i >= LOOP_MIN_GAP])[:LOOP_OLD]
        recent = [i for i in near if j - i < LOOP_MIN_GAP][:LOOP_RECENT]
        pairs += [(i, j) for i in old + recent]
    return pairs


def _one_per_visit(nearest_first: list[int]) -> list[int]:
    """Of keyframe indices sorted nearest first, the first (nearest) of each visit: the indices
    split where the sequence jumps by more than VISIT_GAP; nearest first."""
    if not nearest_first:
        return []
    order = np.sort(nearest_first)
    visit = np.cumsum(np.diff(order, prepend=order[0]) > VISIT_GAP)
    of = dict(zip(order.tolist(), visit.tolist(), strict=True))
    seen: set[int] = set()
    out = []
    for i in nearest_first:
        if of[i] not in seen:
            seen.add(of[i])
            out.append(i)
    return out


def odometry_scale(odometry: Sequence[Edge], sequential: Sequence[Edge]) -> float:
    """The factor that brings the odometry's distances to the registrations': per increment of
    consecutive keyframes the registered distance along the direction driven over the odometry's,
    weighted by the registration's information along that direction; the weighted median, then
    least squares over the increments within SCALE_INLIER of it. 1 when fewer than
    SCALE_MIN_INCREMENTS agree, when the estimate is less sure than SCALE_MAX_STD, or outside
    SCALE_LIMITS."""
    by_pair = {(e.i, e.j): e.z for e in odometry} | {(e.j, e.i): e.z.inverse() for e in odometry}
    rows = []  # (registered / odometric distance, weight w d² [1])
    for reg in sequential:
        move = by_pair.get((reg.i, reg.j))  # the odometric increment the registration measured
        if move is None:
            continue
        d = math.hypot(move.x, move.y)
        if d < SCALE_MIN_MOVE_M:
            continue
        u = np.array([move.x / d, move.y / d, 0.0])
        w = float(u @ reg.information @ u)  # [1/m²] how well the registration sees the move
        rows.append((float(u[:2] @ (reg.z.x, reg.z.y)) / d, w * d * d))
    if len(rows) < SCALE_MIN_INCREMENTS:
        return 1.0
    ratio, weight = np.array(rows).T
    order = np.argsort(ratio)
    cum = np.cumsum(weight[order])
    median = ratio[order][np.searchsorted(cum, 0.5 * cum[-1])]
    inlier = np.abs(ratio - median) <= SCALE_INLIER
    if inlier.sum() < SCALE_MIN_INCREMENTS:
        return 1.0
    den = float(np.sum(weight[inlier]))
    scale = float(np.sum(weight[inlier] * ratio[inlier])) / den
    if 1.0 / math.sqrt(den) > SCALE_MAX_STD:
        return 1.0
    return scale if SCALE_LIMITS[0] <= scale <= SCALE_LIMITS[1] else 1.0


@dataclass(frozen=True)
class KeyframeGraph:
    """The edges of the keyframe pose graph: odometry (translations calibrated by
    `odometry_scale`), sequential registration, then loop edges."""

    edges: list[Edge]
    odometry_scale: float
    odometry: int
    sequential: int
    loops: int


def keyframe_graph(keyframes: Sequence[Keyframe]) -> KeyframeGraph:
    """Every edge of the keyframes' pose graph (see the module docstring)."""
    n = len(keyframes)
    X0 = np.array([k.pose.as_array() for k in keyframes]).reshape(-1, 3)
    points = [k.scan.points() for k in keyframes]
    normals = [point_normals(np.ascontiguousarray(p, dtype=float)) for p in points]

    steps = np.hypot(*np.diff(X0[:, :2], axis=0).T) if n > 1 else np.zeros(0)
    travel = np.concatenate([[0.0], np.cumsum(steps)])  # [m] online distance to each keyframe

    @lru_cache(maxsize=INDEX_CACHE)
    def index(i: int) -> CurveIndex:
        return CurveIndex(keyframes[i].curves, whole=True)

    def registration_edges(i: int, j: int, both_ways: bool = False) -> list[Edge]:
        d = abs(travel[j] - travel[i])
        b_m, per_m, b_rad, per_rad = DRIFT_ALLOWANCE
        limit = (
            min(REGISTRATION_MAX_MOVE[0], b_m + per_m * d),
            min(REGISTRATION_MAX_MOVE[1], b_rad + per_rad * d),
        )
        out = []
        for a, b in ((i, j), (j, i)):  # each way: b's points on the curves fitted to a's scan
            got = None
            if keyframes[a].curves:
                guess = keyframes[a].pose.between(keyframes[b].pose)
                got = register(points[b], normals[b], index(a), guess, limit)
            if got is not None:
                out.append(Edge(a, b, got[0], 0.5 * got[1], robust=True))
            elif both_ways:  # a loop pair needs both ways: the other is not tried
                return []
        if both_ways:  # ...and they must agree
            there_and_back = out[0].z.compose(out[1].z)
            if (
                math.hypot(there_and_back.x, there_and_back.y) > LOOP_AGREEMENT[0]
                or abs(there_and_back.theta) > LOOP_AGREEMENT[1]
            ):
                return []
        return out

    odometry: list[Edge] = []
    sequential: list[Edge] = []
    for i in range(n - 1):
        a, b = keyframes[i], keyframes[i + 1]
        if a.epoch != b.epoch:
            continue
        odometry.append(odometry_edge(i, i + 1, a.odom, b.odom))
        sequential += registration_edges(i, i + 1)
    loops = [e for i, j in _loop_candidates(X0) for e in registration_edges(i, j, both_ways=True)]
    scale = odometry_scale(odometry, sequential)
    odometry = [
        odometry_edge(e.i, e.j, keyframes[e.i].odom, keyframes[e.j].odom, scale) for e in odometry
    ]
    return KeyframeGraph(
        odometry + sequential + loops, scale, len(odometry), len(sequential), len(loops)
    )


def close_loops(keyframes: Sequence[Keyframe]) -> LoopClosure:
    """The keyframe poses corrected by the pose graph of odometry, sequential and loop edges."""
    X0 = np.array([k.pose.as_array() for k in keyframes]).reshape(-1, 3)
    g = keyframe_graph(keyframes)
    if not g.edges:
        return LoopClosure(X0, 1.0, 0, 0, 0, 0, 0)
    sol = optimize(X0, g.edges, fixed=component_anchors(len(keyframes), g.edges))
    kept = int(np.sum(sol.weights[len(g.edges) - g.loops :] >= 0.5))
    return LoopClosure(
        sol.poses, g.odometry_scale, g.odometry, g.sequential, g.loops, kept, sol.iterations
    )


def rebuild_map(
    keyframes: Sequence[Keyframe], poses: np.ndarray, clear_seen_through: bool = False
) -> CurveMap:
    """A new curve map: each keyframe's curves folded in, in order, at its pose (N, 3);
    `clear_seen_through`: after the map curves its scan sees through there are removed (as the
    replay's online map: `seen_through`)."""
    curve_map = CurveMap()
    for k, p in zip(keyframes, poses, strict=True):
        pose = Pose(*p)
        if clear_seen_through:
            curve_map.remove(seen_through(k.scan, pose, curve_map))
        curve_map.integrate([c.transformed(pose) for c in k.curves], pose[:2])
    return curve_map


def with_keyframe(p: Pose, keyframe: Keyframe, corrected: np.ndarray) -> np.ndarray:
    """p (online map) moved with its keyframe: its pose relative to the keyframe kept, the
    keyframe at its `corrected` pose (3,)."""
    return Pose(*corrected).compose(keyframe.pose.between(p)).as_array()


def carried(poses: np.ndarray, keyframes: Sequence[Keyframe], corrected: np.ndarray) -> np.ndarray:
    """Poses (M, 3) of things placed in the online map (tree nodes, points with θ = 0) moved
    with the correction of the keyframe nearest each: its pose relative to that keyframe kept."""
    P = np.array(poses, dtype=float).reshape(-1, 3)
    if len(P) == 0 or len(keyframes) == 0:
        return P
    online = np.array([k.pose.as_array() for k in keyframes])
    _, nearest = cKDTree(online[:, :2]).query(P[:, :2])
    return np.array(
        [
            with_keyframe(Pose(*p), keyframes[k], corrected[k])
            for p, k in zip(P, nearest, strict=True)
        ]
    ).reshape(-1, 3)


def corrected_trajectory(
    est: np.ndarray,
    epochs: np.ndarray,
    keyframes: Sequence[Keyframe],
    poses: np.ndarray,
) -> np.ndarray:
    """The online estimates `est` (T, 3; step t has tracking epoch `epochs[t]`) moved with the
    keyframes of their epoch: between two keyframes the pose relative to each, carried by its
    correction, blended by time; before the first or after the last, the nearest one's. Steps of
    an epoch without keyframes are returned unchanged."""
    out = np.array(est, dtype=float).reshape(-1, 3)
    steps = np.array([k.step for k in keyframes])
    kf_epochs = np.array([k.epoch for k in keyframes])
    for epoch in np.unique(epochs):
        ks = np.flatnonzero(kf_epochs == epoch)
        ts = np.flatnonzero(epochs == epoch)
        if len(ks) == 0:
            continue
        s = steps[ks]
        after = np.clip(np.searchsorted(s, ts, side="right"), 1, len(ks)) - 1  # last kf ≤ t
        nxt = np.minimum(after + 1, len(ks) - 1)
        span = s[nxt] - s[after]
        frac = np.where(span > 0, np.clip((ts - s[after]) / np.maximum(span, 1), 0.0, 1.0), 0.0)
        frac = np.where(ts < s[0], 0.0, frac)
        for t, a, b, f in zip(ts, ks[after], ks[nxt], frac, strict=True):
            p = Pose(*est[t])
            pa = with_keyframe(p, keyframes[a], poses[a])
            if f <= 0.0 or a == b:
                out[t] = pa
                continue
            pb = with_keyframe(p, keyframes[b], poses[b])
            out[t, :2] = (1 - f) * pa[:2] + f * pb[:2]
            out[t, 2] = wrap_angle(pa[2] + f * wrap_angle(pb[2] - pa[2]))
    return out
