"""Refinement: Gauss–Newton on laser-point-to-map-curve distances, in the observable subspace only.

Each valid laser point p_i (robot frame) lands at w_i = R(θ) p_i + t in the map frame; its residual
is the distance to the tangent line of the nearest map curve sample s_i with unit normal n_i,
r_i = n_iᵀ (w_i − s_i), with Jacobian [n_x, n_y, n_iᵀ J (w_i − t)] (J = rotation by +90°). Cauchy
weights (IRLS) down-weight wrong nearest-point pairs; the association gate shrinks over the rounds.
Associated pairs of real ends (an observed wall end and the map curve's end, from the association)
add point-to-point rows: the only two-sided information along a wall that ends.

Along a featureless corridor the normal equations are singular along the corridor: each step is
taken only along eigen-directions of JᵀWJ with enough support (in units of "equivalent points"),
and the final pose keeps the prediction's component along the others — it never jumps along a wall.
The loop is compiled (numba): a scan of 683 points takes ~0.1 ms per round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from bsplam.geometry.point_grid import grid_nearest_facing
from bsplam.geometry.se2 import Pose, wrap_angle
from bsplam.localization.curve_index import CurveIndex

GATES = (
    0.5,
    0.3,
    0.15,
    0.08,
    0.08,
)  # [m] association gate per round: wide first for a 0.3 m / 0.2 rad
# prediction error, then tight enough that a neighbouring wall (corridor ≥ 0.8 m wide) never pairs
INNER_STEPS = 2  # Gauss–Newton steps per round on fixed point-to-line pairs (re-pairing costs more)
ROBUST_FRACTION = 0.4  # Cauchy scale = this × the round's gate: a residual at the gate weighs ~0.14
ROBUST_MIN = 0.02  # [m] Cauchy scale floor: twice the laser's 1 cm range noise
ROTATION_SCALE = 1.0  # [m] length that turns rotation into distance for the eigen-analysis
DEGENERATE_EIGENVALUE = 5.0  # [equivalent points] a direction seen by fewer points is unobservable:
# five well-placed points pin a direction to σ/√5 ≈ 5 mm; fewer is curve-fitting wobble, not structure
DEGENERATE_RATIO = 0.02  # pose tracking (`LocalizerParams`): a direction with less than 2 % of
# the best-observed direction's information is unobservable too. There the fit follows the map
# curves' shape errors (a 5 cm wiggle in a mapped arc gave a ring corridor's rotation about its
# centre ~5 equivalent points among ~500 across it, and each pose "corrected" along it was mapped
# there again: the estimate walked metres round the curves world's apse), not the structure, and
# the prediction (one step of odometry, millimetres) is the better guess; a door jamb's or wall
# end's few points stay above it. 0 by default: a map-to-map fit (kidnap merge) has no such prior.
DEGENERATE_LEVER = 4.0  # [m] in the ratio rule the best direction's information counts at most
# as that of every paired point at this lever (LEVER² × the translational trace H_xx + H_yy): the
# 2 % was set with the simulated URG-04LX's 4 m range, where that does not bind (every point
# within 4 m: λ_max ≤ trace H ≤ 17 × the translational trace; seen: ≤ 4.7 over 9 000 lirmm, curves
# and hall fits). A long-range laser's far points give rotation a lever of tens of metres: the
# clinic log's 81.9 m SICK put ~8 000 equivalent points on rotation in its first corridor and
# 10-25 on each translation, and the uncapped rule left both translations to the odometry in
# 1 078 of its first 1 200 scans (73 with the cap), mapping that corridor's walls as a fan of
# copies
CONVERGED_STEP = 1e-6  # [m | rad] stop when a round at the tightest gate moves less than this
SETTLED_STEP = 1e-3  # [m | rad] a wider round that moves less than this jumps to the tightest gate:
# the pairs cannot change much any more, and a converged wide-gate fit is not the tight one
MIN_USED_POINTS = 10  # fewer pairs than this in a round: no correction
INLIER_DISTANCE = 0.05  # [m] a laser point this close to a map curve is an inlier: 5 σ of the near
# noise, ~1.5 σ at 4 m
END_WEIGHT = 3.0  # [equivalent points] an associated pair of real ends (a door jamb, a corner):
# about the beams a 0.1 m jamb face returns at 2 m. Above DEGENERATE_EIGENVALUE, but in tracking
# the 2 % ratio rules: along a corridor the best direction holds ~800 equivalent points (lirmm
# seed 0, median over 6 000 scans), a threshold of ~16, so a lone jamb pair leaves the direction
# along the wall unobservable and several are needed. 8 was tried, alone and with a limit on
# how far a real end cuts a wall back: README, Known limits, has what each did
MIN_NORMAL_COS = math.cos(math.radians(45.0))  # a laser point pairs only with map samples whose
# normal is within 45° of its own surface normal: a wrong pair (a wall end across a corner) is 90°
# off, while the point normals below err by ≤ ~10° (4 cm noise over a 0.3 m chord at 4 m)
NORMAL_HALF_CHORD = 0.1  # [m] a point's normal is that of the chord between the scan neighbours
# this far on each side: long enough to average the range noise, short enough for a 0.25 m pillar
NORMAL_MAX_NEIGHBOURS = 12  # beams searched on each side for that chord
NORMAL_GAP = (0.1, 0.05)  # [m, m/m] consecutive points farther apart than 0.1 m + 5 % of the range
# are on different surfaces (a depth jump): the chord stops there
NORMAL_STRAIGHTNESS = (0.02, 0.01)  # [m, m/m] the point must lie this close to its chord (2 cm +
# 1 % of the range: ~2 σ of the noise); else it is at a corner and its normal is unknown
REPASS_MOVE = (0.05, 0.02)  # [m, rad] a pass that moved the pose more than this starts again with
# the wide gates: points that were too far to pair at the start (a wall 3 m away under a 0.2 rad
# error) pair now, and may observe a direction the first pass could not
MAX_PASSES = 3

_SCALE = np.array([1.0, 1.0, ROTATION_SCALE])


class Refinement(NamedTuple):
    """Outcome of the refinement at `pose`. `used`: points paired in the last round (within its
    gate), `inliers`: those within INLIER_DISTANCE, `rms`: their RMS point-to-curve distance [m]
    (all three at the optimum before the projection, which only moves along unobserved
    directions). `hessian` = JᵀWJ (W: Cauchy weights ≤ 1), so its entries count equivalent points
    [1, m, m²]; `eigenvalues`/`eigenvectors` analyse it in scaled coordinates (x, y,
    ROTATION_SCALE·θ); `observable` flags each eigenvector."""

    pose: Pose
    used: int
    inliers: int
    rms: float
    hessian: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    observable: np.ndarray


@dataclass(frozen=True)
class RefineParams:
    """Tunables of the refinement; defaults are the module constants."""

    gates: tuple[float, ...] = GATES
    inner_steps: int = INNER_STEPS
    degenerate_eigenvalue: float = DEGENERATE_EIGENVALUE
    degenerate_ratio: float = 0.0  # DEGENERATE_RATIO for tracking
    degenerate_lever: float = DEGENERATE_LEVER


@numba.njit(cache=True)
def _normal_equations(P, x, pts, nrm, pair, c):  # noqa: ANN001,ANN202
    """H = JᵀWJ, g = JᵀWr, Σr² and the count of |r| ≤ INLIER_DISTANCE at pose x over the paired
    points (pair ≥ 0).
    The residual is the distance to the paired sample's tangent line."""
    cs = math.cos(x[2])
    sn = math.sin(x[2])
    H = np.zeros((3, 3))
    g = np.zeros(3)
    sr2 = 0.0
    n_in = 0
    for k in range(P.shape[0]):
        m = pair[k]
        if m < 0:
            continue
        rx = cs * P[k, 0] - sn * P[k, 1]
        ry = sn * P[k, 0] + cs * P[k, 1]
        nx = nrm[m, 0]
        ny = nrm[m, 1]
        r = nx * (rx + x[0] - pts[m, 0]) + ny * (ry + x[1] - pts[m, 1])
        j0 = nx
        j1 = ny
        j2 = ny * rx - nx * ry
        w = 1.0 / (1.0 + (r / c) ** 2)  # Cauchy IRLS weight
        H[0, 0] += w * j0 * j0
        H[0, 1] += w * j0 * j1
        H[0, 2] += w * j0 * j2
        H[1, 1] += w * j1 * j1
        H[1, 2] += w * j1 * j2
        H[2, 2] += w * j2 * j2
        g[0] += w * j0 * r
        g[1] += w * j1 * r
        g[2] += w * j2 * r
        sr2 += r * r
        if abs(r) <= INLIER_DISTANCE:
            n_in += 1
    H[1, 0] = H[0, 1]
    H[2, 0] = H[0, 2]
    H[2, 1] = H[1, 2]
    return H, g, sr2, n_in


@numba.njit(cache=True)
def point_normals(P):  # noqa: ANN001,ANN201
    """Unit surface normals (K, 2) of laser points P (K, 2, scan order, robot frame) from the chord
    between the neighbours NORMAL_HALF_CHORD away on the same surface; (0, 0) where unknown (a
    corner, an isolated point)."""
    n = P.shape[0]
    out = np.zeros((n, 2))
    for k in range(n):
        r = math.hypot(P[k, 0], P[k, 1])
        gap2 = (NORMAL_GAP[0] + NORMAL_GAP[1] * r) ** 2
        a = k
        b = k
        for side in range(2):
            step = -1 if side == 0 else 1
            j = k
            for _ in range(NORMAL_MAX_NEIGHBOURS):
                nj = j + step
                if nj < 0 or nj >= n:
                    break
                if (P[nj, 0] - P[j, 0]) ** 2 + (P[nj, 1] - P[j, 1]) ** 2 > gap2:
                    break
                j = nj
                if (P[j, 0] - P[k, 0]) ** 2 + (P[j, 1] - P[k, 1]) ** 2 >= NORMAL_HALF_CHORD**2:
                    break
            if side == 0:
                a = j
            else:
                b = j
        dx = P[b, 0] - P[a, 0]
        dy = P[b, 1] - P[a, 1]
        L = math.hypot(dx, dy)
        if L < NORMAL_HALF_CHORD:
            continue
        nx = -dy / L
        ny = dx / L
        off = abs(nx * (P[k, 0] - P[a, 0]) + ny * (P[k, 1] - P[a, 1]))
        if off > NORMAL_STRAIGHTNESS[0] + NORMAL_STRAIGHTNESS[1] * r:
            continue
        out[k, 0] = nx
        out[k, 1] = ny
    return out


@numba.njit(cache=True)
def _add_anchors(A, B, x, c, weight, H, g):  # noqa: ANN001,ANN202
    """Add the point-to-point pairs (robot-frame A[k] ↔ map-frame B[k]) to H and g in place: two
    residual rows each (x and y), `weight` equivalent points, Cauchy-weighted on the distance."""
    cs = math.cos(x[2])
    sn = math.sin(x[2])
    for k in range(A.shape[0]):
        rx = cs * A[k, 0] - sn * A[k, 1]
        ry = sn * A[k, 0] + cs * A[k, 1]
        ex = rx + x[0] - B[k, 0]
        ey = ry + x[1] - B[k, 1]
        w = weight / (1.0 + (ex * ex + ey * ey) / (c * c))
        # rows [1, 0, -ry] (residual ex) and [0, 1, rx] (residual ey)
        H[0, 0] += w
        H[1, 1] += w
        H[0, 2] -= w * ry
        H[2, 0] -= w * ry
        H[1, 2] += w * rx
        H[2, 1] += w * rx
        H[2, 2] += w * (ry * ry + rx * rx)
        g[0] += w * ex
        g[1] += w * ey
        g[2] += w * (-ry * ex + rx * ey)


@numba.njit(cache=True)
def _scaled_eigh(H, scale):  # noqa: ANN001,ANN202
    """Eigenvalues (ascending) and eigenvectors (columns, C order as numpy's) of the 3 × 3 H in
    scaled coordinates: H_ab / (scale_a scale_b)."""
    Hs = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            Hs[a, b] = H[a, b] / (scale[a] * scale[b])
    lam, V = np.linalg.eigh(Hs)
    return lam, np.ascontiguousarray(V)


@numba.njit(cache=True)
def _cutoff(lam, H, threshold, ratio, lever, scale):  # noqa: ANN001,ANN202
    """The smallest observable eigenvalue (scaled coordinates): `threshold`, and `ratio` × the
    largest eigenvalue capped at (lever / ROTATION_SCALE)² × (H_xx + H_yy) (DEGENERATE_LEVER)."""
    best = min(lam[2], (lever / scale[2]) ** 2 * (H[0, 0] + H[1, 1]))
    return max(threshold, ratio * best)


@numba.njit(cache=True)
def _observable_step(H, g, threshold, ratio, lever, scale):  # noqa: ANN001,ANN202
    """The Gauss–Newton step −H⁺g restricted to the eigen-directions with eigenvalue ≥ `_cutoff`."""
    lam, V = _scaled_eigh(H, scale)
    threshold = _cutoff(lam, H, threshold, ratio, lever, scale)
    step = np.zeros(3)
    for e in range(3):
        if lam[e] >= threshold:
            proj = 0.0
            for a in range(3):
                proj += V[a, e] * g[a] / scale[a]
            for a in range(3):
                step[a] -= V[a, e] * proj / lam[e]
    return step / scale


@numba.njit(cache=True)
def _refine_loop(
    P,
    Q,
    A,
    B,
    aw,
    x0,
    nrm,
    pts,
    start,
    ox,
    oy,
    cell,
    nx,
    ny,
    gates,
    inner,
    threshold,
    ratio,
    lever,
    scale,
):  # noqa: ANN001,ANN202
    """Rounds of (pair each point with its nearest sample within the gate whose normal agrees with
    the point's normal Q (robot frame; (0, 0): any); `inner` GN steps, the anchors A ↔ B added
    with weight aw); the last gate repeats (once) unless the pose stopped."""
    n = P.shape[0]
    x = x0.copy()
    pair = np.full(n, -1, dtype=np.int64)
    used = 0
    c = ROBUST_MIN
    last = len(gates) - 1
    i = 0
    extra = 1
    while i <= last:
        gate = gates[i]
        cs = math.cos(x[2])
        sn = math.sin(x[2])
        used = 0
        for k in range(n):
            wx = cs * P[k, 0] - sn * P[k, 1] + x[0]
            wy = sn * P[k, 0] + cs * P[k, 1] + x[1]
            qx = cs * Q[k, 0] - sn * Q[k, 1]
            qy = sn * Q[k, 0] + cs * Q[k, 1]
            m, _ = grid_nearest_facing(  # the last round's pair as the hint
                wx, wy, qx, qy, MIN_NORMAL_COS, nrm, pts, start, ox, oy, cell, nx, ny, gate, pair[k]
            )
            pair[k] = m
            if m >= 0:
                used += 1
        if used < MIN_USED_POINTS:
            return x, np.zeros((3, 3)), used, 0.0, 0
        c = max(ROBUST_FRACTION * gate, ROBUST_MIN)
        moved = 0.0
        for _ in range(inner):
            H, g, _, _ = _normal_equations(P, x, pts, nrm, pair, c)
            _add_anchors(A, B, x, c, aw, H, g)
            dx = _observable_step(H, g, threshold, ratio, lever, scale)
            x += dx
            moved = max(moved, np.max(np.abs(dx)))
        if i == last:
            if moved < CONVERGED_STEP or extra == 0:
                break
            extra -= 1
        else:
            i = last if moved < SETTLED_STEP else i + 1  # settled: straight to the tightest gate
    H, g, sr2, n_in = _normal_equations(P, x, pts, nrm, pair, c)
    _add_anchors(A, B, x, c, aw, H, g)
    return x, H, used, sr2, n_in


@numba.njit(cache=True)
def _max_norm(P):  # noqa: ANN001,ANN202
    """The largest |P_k| [m] of the (K, 2) points, 0 for none (np.hypot's, as libm's hypot)."""
    out = 0.0
    for k in range(P.shape[0]):
        out = max(out, math.hypot(P[k, 0], P[k, 1]))
    return out


def eigen_analysis(
    H: np.ndarray, threshold: float, ratio: float = 0.0, lever: float = DEGENERATE_LEVER
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues (ascending), eigenvectors (columns) of H in scaled coordinates, observable flags
    (eigenvalue ≥ threshold and ≥ ratio × the largest, that capped at lever² [m²] × H_xx + H_yy).
    Compiled: numpy's eigh of a 3 × 3 costs ~4× the LAPACK call it wraps."""
    H = np.ascontiguousarray(H, dtype=float)
    lam, V = _scaled_eigh(H, _SCALE)
    return lam, V, lam >= _cutoff(lam, H, threshold, ratio, lever, _SCALE)


def project_onto_observable(
    prior: Pose, pose: Pose, eigenvectors: np.ndarray, observable: np.ndarray
) -> Pose:
    """`prior` moved towards `pose` only along the observable eigen-directions (scaled coordinates)."""
    d = np.array([pose.x - prior.x, pose.y - prior.y, wrap_angle(pose.theta - prior.theta)])
    V = eigenvectors[:, observable]
    ds = V @ (V.T @ (d * _SCALE))
    return Pose.from_array(prior.as_array() + ds / _SCALE)


def refine(
    points: np.ndarray,
    start: Pose,
    prior: Pose,
    index: CurveIndex,
    params: RefineParams | None = None,
    anchors: tuple[np.ndarray, np.ndarray] | None = None,
    normals: np.ndarray | None = None,
) -> Refinement | None:
    """Minimise Σ ρ(point-to-curve distance) over the pose from `start`; None when a round pairs
    fewer than MIN_USED_POINTS points.

    `points` (K, 2) are the valid laser points in the robot frame; `prior` (the odometric
    prediction) keeps the pose along the directions the points do not observe. `anchors`: real
    end points of observed curves (robot frame, (E, 2)) and the map curve ends they were
    associated with (map frame, (E, 2)): point-to-point pairs, the only two-sided information
    along a wall that ends (a point-to-curve residual cannot tell a scan that stops short of the
    map curve's end), each weighing END_WEIGHT laser points. `normals` (K, 2): the points' unit
    surface normals (robot frame, `point_normals`; (0, 0) unknown); a point pairs only with map
    samples facing the same way (MIN_NORMAL_COS). None: any sample.
    """
    p = params or RefineParams()
    if len(index) == 0:
        return None
    P = np.ascontiguousarray(points, dtype=float)
    if anchors is None:
        A = B = np.zeros((0, 2))
    else:
        A, B = (np.ascontiguousarray(a, dtype=float).reshape(-1, 2) for a in anchors)
    Q = (
        np.zeros_like(P)
        if normals is None
        else np.ascontiguousarray(normals, dtype=float).reshape(-1, 2)
    )
    x = start.as_array()
    # the disc the queries stay in: the farthest point, the widest gate, and the moves a
    # correction may make (a wider move is refused by the caller anyway)
    reach = _max_norm(P) + max(p.gates) + 1.0
    for _ in range(MAX_PASSES):
        x0 = x
        x, H, used, sr2, n_in = _refine_loop(
            P,
            Q,
            A,
            B,
            END_WEIGHT,
            x0,
            *index.grid(x0[:2], reach),
            np.asarray(p.gates, float),
            p.inner_steps,
            p.degenerate_eigenvalue,
            p.degenerate_ratio,
            p.degenerate_lever,
            _SCALE,
        )
        if used < MIN_USED_POINTS:
            return None
        if (
            math.hypot(x[0] - x0[0], x[1] - x0[1]) < REPASS_MOVE[0]
            and abs(x[2] - x0[2]) < REPASS_MOVE[1]
        ):
            break
    lam, V, obs = eigen_analysis(H, p.degenerate_eigenvalue, p.degenerate_ratio, p.degenerate_lever)
    pose = project_onto_observable(prior, Pose.from_array(x), V, obs)
    return Refinement(pose, used, n_in, math.sqrt(sr2 / used), H, lam, V, obs)
