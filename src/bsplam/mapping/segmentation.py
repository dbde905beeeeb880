"""Scan segmentation: runs of consecutive returns, each end known as a real object end or a cut.

1. Breakpoints (Borges & Aldon 2004, adaptive breakpoint detector): consecutive returns p_{n-1}, p_n
   belong to different objects when |p_n - p_{n-1}| > D_max = r_{n-1} sin Δφ / sin(λ - Δφ) + 3σ_r,
   i.e. farther apart than a surface seen at incidence λ would put them, unless the points beyond
   continue the line of those before within the noise (one beam's 5σ noise, or a wall seen nearly
   along the beam, would otherwise cut it and make a false object end). No-return beams also cut.
2. End kinds: an end next to the scan edge or a no-return beam is a cut; across a breakpoint, the
   run whose neighbour is *closer* is occluded there (a cut); the run whose neighbour is *farther*
   ends there (a wall end, a door jamb: a real end) unless its surface runs along the beam there:
   a pillar's silhouette moves with the viewpoint (a cut). That last test needs the surface's
   direction at its very end, which only the fitted curve gives reliably (`fitting.end_kinds`).
3. Corners: a run is split where its direction turns sharply (≥ `corner_angle`) over arms short
   enough for a corner and long enough for the range noise; both pieces end at the intersection of
   the two arms' lines, flagged a real end (`CORNER`). Splitting keeps corners exact (a cubic would
   round them by centimetres) and gives the kidnap landmarks a shared corner point. A smooth bend is
   told from a corner twice: one arm away a corner's turn has faded, an arc's has not; over doubled
   arms a corner's turn stays, an arc's doubles. A corner less than one arm (0.12-0.45 m, growing
   with range noise) from a run's end, or in a run too short for the fading test, cannot be placed
   (or told from a tight arc) reliably: the run is still split there, so no curve wraps round a
   corner, but both ends are cuts (`ROUGH_CORNER`).
4. Runs too short to fit (points, metres, or multiples of their range noise) are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numba
import numpy as np

from bsplam.geometry.se2 import Pose
from bsplam.scan import Scan
from bsplam.sim.params import LaserParams

MIN_LENGTH_SIGMAS = 8.0  # a run must also span this many range-noise σ (0.28 m at 3.5 m): a
# shorter one at long range is a few noisy points whose fit is mostly noise
CONTINUATION_MIN_POINTS = 3  # fewer points a side cannot tell noise from a step: the cut stays
CONTINUATION_SIGMAS = 3.0  # a centroid's offset from the other side's line, fitted on m points and
# extrapolated ~one window, has std σ/√m·√(2 + 12) (two centroids, the line's direction): beyond 3
# of those the sides are different surfaces
CONTINUATION_MAX_GAP = 3.0  # × D_max: a gap this wide is a break even where the sides line up (a
# surface seen along the beam lines up with anything farther along it: mit-csail has returns at
# 4.2 then 12.6 m in the next 0.5° beam, 24 D_max); range noise and grazing walls stay under 2
CONTINUATION_POINT_SIGMAS = 12.0  # a single point's offset from the other side's line: its own σ
# and the line's extrapolation, ~√(1 + 14/m)·σ; range noise never reaches 12 σ, a second surface
# seen through a gap (mit-csail: a 10 m return between two at 4 m) does
CORNER_TURN_NOISE_RAD = 0.1  # target std of a measured turn: a 40° corner stands 7σ out
CORNER_ARM_MIN_M = 0.12  # [m] shortest corner arm: resolves door jambs and pillars of ~0.25 m
CORNER_ARC_RATIO = 1.35  # doubled arms: a corner's turn grows < 35 %, an arc's doubles
CORNER_PEAK_RATIO = 0.5  # one arm away a corner's turn has faded below half; an arc's has not
CORNER_MAX_OFFSET_M = 0.1  # [m] the arms' intersection must lie this close to the turning point
ROUGH_CORNER_MIN_POINTS = 5  # a rough corner needs this many points on its short side
CORNER_CLIPPED_SIGMAS = 4.0  # a turn over arms clipped by the run's end must be 4σ of its noise
EVEN_BEAMS_KEPT = 4  # lasers whose beam angles, cosines and sines are kept (a run has 1 or 2)
GAP_SINES_CACHED = 8  # distinct beam increments whose sines are kept (a scan's take ~4 values)
CORNER_SIGMA_FRACTION = 0.1  # the corner point (two lines over ≥ 2 arms) gets σ/10: weighted 10×,
# it pins both curves' ends to it within ~1 mm, where a spline's free end would wander by ~σ


class EndKind(IntEnum):
    """Why a run ends there. OBJECT_END and CORNER are real ends; the rest are cuts."""

    SCAN_EDGE = 0  # first or last beam of the scan
    NO_RETURN = 1  # the neighbouring beam has no echo (open space, range limit)
    OCCLUDED = 2  # the neighbour across the breakpoint is closer: something in front hides the rest
    GRAZING = 3  # the neighbour is farther but the surface runs along the beam (silhouette)
    OBJECT_END = 4  # the neighbour is farther: the object ends here
    CORNER = 5  # the run turns sharply here and was split
    ROUGH_CORNER = 6  # ... but one side is shorter than an arm: split where it turns, not placed

    @property
    def is_real(self) -> bool:
        return self in REAL_ENDS


REAL_ENDS = frozenset((EndKind.OBJECT_END, EndKind.CORNER))  # the real ends; the rest are cuts


@dataclass(frozen=True)
class SegmentationParams:
    """Breakpoint, noise and size settings; the noise model is the laser's (CONTRACT §2)."""

    breakpoint_lambda: float = math.radians(10.0)  # λ [rad]: Borges & Aldon's incidence limit
    sigma_near: float = 0.01  # [m] range noise std up to `near_limit`
    sigma_rel: float = 0.01  # [-] range noise std as a fraction of the range beyond
    near_limit: float = 1.0  # [m]
    min_points: int = 8  # fewer returns than this: too few for a cubic plus noise averaging
    min_length_m: float = 0.2  # [m] shorter runs (chair legs, noise clusters) are dropped
    split_corners: bool = True
    corner_angle: float = math.radians(40.0)  # [rad] a sharper turn inside a run is a corner

    @staticmethod
    def from_laser(laser: LaserParams) -> SegmentationParams:
        """The defaults with `laser`'s noise model (a world file may override the laser's)."""
        return SegmentationParams(
            sigma_near=laser.sigma_near, sigma_rel=laser.sigma_rel, near_limit=laser.near_limit
        )


class Run(NamedTuple):
    """Consecutive returns of one surface: points (k, 2) in the robot frame [m], their noise
    std (k,) [m], the beam index range [first, last], why each end is there (OBJECT_END: a farther
    neighbour; fitting tells GRAZING from it) and the laser's position (2,) in the robot frame.

    A corner end carries the corner point as its first / last point, σ × `CORNER_SIGMA_FRACTION`."""

    points: np.ndarray
    sigma: np.ndarray
    first_beam: int
    last_beam: int
    start_kind: EndKind
    end_kind: EndKind
    laser_origin: np.ndarray


@numba.njit(cache=True)
def _apart(x, y, r, sig, j, dphi, sin_gap, sin_rest, lam, factor=1.0):  # noqa: ANN001,ANN202
    """Beams j and j + 1, Δφ = `dphi` apart, farther apart than `factor` × D_max(r_j, Δφ) (Borges
    & Aldon); sin_gap, sin_rest: sin Δφ and sin(λ - Δφ) (`_gap_sines`)."""
    if dphi >= lam:
        return True
    d_max = factor * (r[j] * sin_gap / sin_rest + 3.0 * sig[j])
    return (x[j + 1] - x[j]) ** 2 + (y[j + 1] - y[j]) ** 2 > d_max * d_max


@numba.njit(cache=True)
def _gap_sines(a, lam):  # noqa: ANN001,ANN202
    """Δφ = |a_j+1 - a_j| [rad] of each pair of neighbouring beams, sin Δφ and sin(λ - Δφ): the
    sines of each distinct Δφ computed once (a scan's increments take a handful of values, the
    first `GAP_SINES_CACHED` kept; the rest are computed where they occur)."""
    n = max(len(a) - 1, 0)
    gap = np.empty(n)
    sin_gap = np.empty(n)
    sin_rest = np.empty(n)
    seen = np.empty((GAP_SINES_CACHED, 3))
    m = 0
    for j in range(n):
        dphi = abs(a[j + 1] - a[j])
        q = 0
        while q < m and seen[q, 0] != dphi:
            q += 1
        if q < m:
            s_gap, s_rest = seen[q, 1], seen[q, 2]
        else:
            s_gap, s_rest = math.sin(dphi), math.sin(lam - dphi)
            if m < GAP_SINES_CACHED:
                seen[m, 0] = dphi
                seen[m, 1] = s_gap
                seen[m, 2] = s_rest
                m += 1
        gap[j] = dphi
        sin_gap[j] = s_gap
        sin_rest[j] = s_rest
    return gap, sin_gap, sin_rest


@numba.njit(cache=True)
def _line(x, y, lo, hi):  # noqa: ANN001,ANN202
    """Least-squares line of points lo..hi: its centroid and unit normal (mx, my, nx, ny)."""
    cnt = hi - lo + 1
    mx = x[lo : hi + 1].mean()
    my = y[lo : hi + 1].mean()
    cxx = cyy = cxy = 0.0
    for i in range(lo, hi + 1):
        cxx += (x[i] - mx) ** 2 / cnt
        cyy += (y[i] - my) ** 2 / cnt
        cxy += (x[i] - mx) * (y[i] - my) / cnt
    ang = 0.5 * math.atan2(2.0 * cxy, cxx - cyy)
    return mx, my, -math.sin(ang), math.cos(ang)


@numba.njit(cache=True)
def _offsets(x, y, lo, hi, p0, p1, q0, q1):  # noqa: ANN001,ANN202
    """Distances [m] to the least-squares line of points lo..hi: of the centroid of points
    p0..p1, and the largest of those of points q0..q1."""
    mx, my, nx, ny = _line(x, y, lo, hi)
    worst = 0.0
    for i in range(q0, q1 + 1):
        worst = max(worst, abs(nx * (x[i] - mx) + ny * (y[i] - my)))
    cx = x[p0 : p1 + 1].mean()
    cy = y[p0 : p1 + 1].mean()
    return abs(nx * (cx - mx) + ny * (cy - my)), worst


@numba.njit(cache=True)
def _continues(x, y, r, valid, sig, start, j, m):  # noqa: ANN001,ANN202
    """True when the points after beam j continue the surface of those before it: each side's
    centroid is within the noise of the other side's line (up to m points a side, at least
    `CONTINUATION_MIN_POINTS`), and so is every point of each side and beams j and j + 1 within
    `CONTINUATION_POINT_SIGMAS` of their own noise. A breakpoint there is the range noise of a
    beam or two, or a surface seen nearly along the beam. Beams j and j + 1 are left out of the
    lines: the noise that made the breakpoint sits on them, at the windows' ends, where it would
    tilt the lines most. The per-point test keeps a spike (a far surface seen through a gap for a
    beam or two) and a window that mixes two surfaces, whose centroid can fall on the other line
    by chance, out of the run."""
    m = min(m, j - start)
    k = 0
    while k < m and j + 2 + k < len(r) and valid[j + 2 + k]:
        k += 1
    m = min(m, k)
    if m < CONTINUATION_MIN_POINTS or not valid[j + 1]:
        return False
    tol = CONTINUATION_SIGMAS * math.sqrt(14.0) * sig[j] / math.sqrt(m)
    tol_point = CONTINUATION_POINT_SIGMAS * max(sig[j], sig[j + 1])
    a0, a1 = j - m, j - 1  # before: j-m .. j-1; after: j+2 .. j+m+1
    b0, b1 = j + 2, j + m + 1
    after_c, after_worst = _offsets(x, y, a0, a1, b0, b1, j + 1, b1)  # after side and beam j + 1
    before_c, before_worst = _offsets(x, y, b0, b1, a0, a1, a0, j)  # before side and beam j
    return after_c < tol and before_c < tol and max(after_worst, before_worst) < tol_point


@numba.njit(cache=True)
def _breakpoint_runs(x, y, r, a, valid, lam, sig, near, rel, near_limit):  # noqa: ANN001,ANN202
    """Runs [lo, hi] of consecutive valid beams split at adaptive breakpoints, with end kinds."""
    n = len(r)
    lo = np.empty(n, dtype=np.int64)
    hi = np.empty(n, dtype=np.int64)
    k_lo = np.empty(n, dtype=np.int64)
    k_hi = np.empty(n, dtype=np.int64)
    gap, sin_gap, sin_rest = _gap_sines(a, lam)
    m = 0
    i = 0
    while i < n:
        if not valid[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and valid[j + 1]:
            if _apart(x, y, r, sig, j, gap[j], sin_gap[j], sin_rest[j], lam):
                if _apart(
                    x, y, r, sig, j, gap[j], sin_gap[j], sin_rest[j], lam, CONTINUATION_MAX_GAP
                ):
                    break
                arm = corner_arm_points(r[j], gap[j], near, rel, near_limit)
                if not _continues(x, y, r, valid, sig, i, j, arm):
                    break
            j += 1
        lo[m] = i
        hi[m] = j
        k_lo[m] = _end_kind(i, i - 1, r, valid, n)
        k_hi[m] = _end_kind(j, j + 1, r, valid, n)
        m += 1
        i = j + 1
    return lo[:m], hi[:m], k_lo[:m], k_hi[:m]


@numba.njit(cache=True)
def _end_kind(end, nb, r, valid, n):  # noqa: ANN001,ANN202
    if nb < 0 or nb >= n:
        return 0  # SCAN_EDGE
    if not valid[nb]:
        return 1  # NO_RETURN
    if r[nb] < r[end]:
        return 2  # OCCLUDED
    return 4  # OBJECT_END (fitting may find it GRAZING)


@numba.njit(cache=True)
def _direction(S, lo, hi, x, y):  # noqa: ANN001,ANN202
    """Unit principal axis (dx, dy) of points lo..hi (prefix sums S), oriented lo → hi."""
    cnt = hi - lo + 1
    sx = (S[hi + 1, 0] - S[lo, 0]) / cnt
    sy = (S[hi + 1, 1] - S[lo, 1]) / cnt
    cxx = (S[hi + 1, 2] - S[lo, 2]) / cnt - sx * sx
    cyy = (S[hi + 1, 3] - S[lo, 3]) / cnt - sy * sy
    cxy = (S[hi + 1, 4] - S[lo, 4]) / cnt - sx * sy
    h = math.hypot(cxx - cyy, 2.0 * cxy)  # (cos 2a, sin 2a) = (cxx - cyy, 2 cxy) / h
    c2 = (cxx - cyy) / h if h > 0.0 else 1.0
    dx = math.sqrt(max(0.0, 0.5 * (1.0 + c2)))
    dy = math.sqrt(max(0.0, 0.5 * (1.0 - c2)))
    if cxy < 0.0:
        dy = -dy
    if dx * (x[hi] - x[lo]) + dy * (y[hi] - y[lo]) < 0.0:
        dx, dy = -dx, -dy
    return dx, dy


@numba.njit(cache=True)
def _line_residual(S, lo, hi):  # noqa: ANN001,ANN202
    """Sum of squared distances [m²] of points lo..hi to their best line (count × least eigenvalue)."""
    cnt = hi - lo + 1
    sx = (S[hi + 1, 0] - S[lo, 0]) / cnt
    sy = (S[hi + 1, 1] - S[lo, 1]) / cnt
    cxx = (S[hi + 1, 2] - S[lo, 2]) / cnt - sx * sx
    cyy = (S[hi + 1, 3] - S[lo, 3]) / cnt - sy * sy
    cxy = (S[hi + 1, 4] - S[lo, 4]) / cnt - sx * sy
    return cnt * (0.5 * (cxx + cyy) - math.hypot(0.5 * (cxx - cyy), cxy))


@numba.njit(cache=True)
def _centroid(S, lo, hi):  # noqa: ANN001,ANN202
    cnt = hi - lo + 1
    return (S[hi + 1, 0] - S[lo, 0]) / cnt, (S[hi + 1, 1] - S[lo, 1]) / cnt


@numba.njit(cache=True)
def _turn(S, l0, l1, r0, r1, x, y):  # noqa: ANN001,ANN202
    """|angle| [rad] between the axes of points l0..l1 and r0..r1."""
    ax, ay = _direction(S, l0, l1, x, y)
    bx, by = _direction(S, r0, r1, x, y)
    return _angle(ax, ay, bx, by)


@numba.njit(cache=True)
def _angle(ax, ay, bx, by):  # noqa: ANN001,ANN202
    """|angle| [rad] between unit directions a and b."""
    return abs(math.atan2(ax * by - ay * bx, ax * bx + ay * by))


@numba.njit(cache=True)
def _corners(x, y, k, sig, min_angle):  # noqa: ANN001,ANN202
    """Corners of one run: indices, corner points (m, 2) and whether each is rough (split, but not
    placed). x, y: the run's points; k (n,): each point's arm [points] (beams are denser near the
    laser, so arms in points follow the range); sig (n,): range noise std [m].

    Near the run's ends the arms are clipped; a turn measured there must also stand
    `CORNER_CLIPPED_SIGMAS` above its own noise, and is always rough."""
    n = len(x)
    ox = x.mean()
    oy = y.mean()
    S = np.zeros((n + 1, 5))
    for i in range(n):
        px = x[i] - ox
        py = y[i] - oy
        S[i + 1, 0] = S[i, 0] + px
        S[i + 1, 1] = S[i, 1] + py
        S[i + 1, 2] = S[i, 2] + px * px
        S[i + 1, 3] = S[i, 3] + py * py
        S[i + 1, 4] = S[i, 4] + px * py
    t1 = np.zeros(n)  # turn between the arms lo..i and i..hi
    full = np.zeros(n, dtype=np.bool_)
    # point i's right arm i..right_hi[i] and its direction: where arms keep their length, it is
    # point right_hi[i]'s left arm, whose direction is then not computed again
    right_hi = np.full(n, -1)
    right_dir = np.empty((n, 2))
    for i in range(n):
        lo = max(0, i - k[i])
        hi = min(n - 1, i + k[i])
        if i - lo + 1 < ROUGH_CORNER_MIN_POINTS or hi - i + 1 < ROUGH_CORNER_MIN_POINTS:
            continue
        if right_hi[lo] == i:
            ax, ay = right_dir[lo, 0], right_dir[lo, 1]
        else:
            ax, ay = _direction(S, lo, i, x, y)
        bx, by = _direction(S, i, hi, x, y)
        right_hi[i] = hi
        right_dir[i, 0] = bx
        right_dir[i, 1] = by
        t = _angle(ax, ay, bx, by)
        full[i] = lo == i - k[i] and hi == i + k[i]
        if not full[i]:  # a line over m points spanning L: direction std σ√(12/m)/L
            var = 0.0
            for j0, j1 in ((lo, i), (i, hi)):
                span = max(math.hypot(x[j1] - x[j0], y[j1] - y[j0]), 1e-6)
                var += 12.0 * sig[i] ** 2 / ((j1 - j0 + 1) * span * span)
            if t < CORNER_CLIPPED_SIGMAS * math.sqrt(var):
                continue
        t1[i] = t
    turn = np.zeros(n)
    untested = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        ki = k[i]
        if t1[i] < min_angle:
            continue
        # a corner's turn is concentrated: one arm away it has faded, where an arc's stays
        tested = False
        peaked = True
        for j in (i - ki, i + ki):
            if 0 <= j < n and full[j]:
                tested = True
                peaked = peaked and t1[j] <= CORNER_PEAK_RATIO * t1[i]
        t2 = _turn(S, max(0, i - 2 * ki), i, i, min(n - 1, i + 2 * ki), x, y)
        if peaked and t2 <= CORNER_ARC_RATIO * t1[i]:
            turn[i] = t1[i]
            untested[i] = not (tested and full[i])  # cannot be told from an arc: not placed
    cand = _by_turn(turn)
    taken = np.zeros(n, dtype=np.bool_)
    found = np.empty(n, dtype=np.int64)
    rough = np.zeros(n, dtype=np.bool_)
    cpx = np.zeros(n)
    cpy = np.zeros(n)
    m = 0
    for i in cand:
        if turn[i] <= 0.0:
            break
        ki = k[i]
        lo = max(0, i - ki)
        hi = min(n - 1, i + ki)
        if taken[lo : hi + 1].any():
            continue
        # the corner splits lo..hi where two lines fit best; its point is where they meet
        j = i
        best = np.inf
        for c in range(max(lo + 1, i - ki // 2), min(hi - 2, i + ki // 2) + 1):
            e = _line_residual(S, lo, c) + _line_residual(S, c + 1, hi)
            if e < best:
                best = e
                j = c
        if untested[i] or j - ki < 0 or j + 1 + ki > n - 1:  # a rough corner
            if min(j, n - 1 - j) < ROUGH_CORNER_MIN_POINTS:
                continue
            taken[j] = True
            found[m] = j
            rough[m] = True
            m += 1
            continue
        l0 = max(0, j - 2 * ki)  # the doubled arms the arc test found straight: 2.8× less noise
        r1 = min(n - 1, j + 1 + 2 * ki)
        dlx, dly = _direction(S, l0, j, x, y)
        drx, dry = _direction(S, j + 1, r1, x, y)
        lx, ly = _centroid(S, l0, j)
        rx, ry = _centroid(S, j + 1, r1)
        den = dlx * dry - dly * drx
        if abs(den) < 1e-9:
            continue
        s = ((rx - lx) * dry - (ry - ly) * drx) / den
        qx = lx + s * dlx + ox
        qy = ly + s * dly + oy
        if math.hypot(qx - x[j], qy - y[j]) > CORNER_MAX_OFFSET_M:
            continue
        taken[j] = True
        found[m] = j
        cpx[m] = qx
        cpy[m] = qy
        m += 1
    order = np.argsort(found[:m])
    pts = np.empty((m, 2))
    pts[:, 0] = cpx[:m][order]
    pts[:, 1] = cpy[:m][order]
    return found[:m][order], pts, rough[:m][order]


@numba.njit(cache=True)
def _by_turn(turn):  # noqa: ANN001,ANN202
    """Indices of the positive turns, largest first, in np.argsort(-turn)'s order, sorting those
    alone (a run has a few among its hundreds of points). Where two are equal, an order only that
    sort of all of them decides, or one is NaN, np.argsort(-turn) itself (its zeros end the list)."""
    pos = np.flatnonzero(turn > 0.0)
    order = pos[np.argsort(-turn[pos])]
    for q in range(len(order) - 1):
        if turn[order[q]] == turn[order[q + 1]]:
            return np.argsort(-turn)
    if np.isnan(turn).any():
        return np.argsort(-turn)
    return order


@numba.njit(cache=True)
def _sigma(r, near, rel, near_limit):  # noqa: ANN001,ANN202
    return near if r <= near_limit else rel * r


@numba.njit(cache=True)
def corner_arm_points(range_m, dphi, near, rel, near_limit):  # noqa: ANN001,ANN201
    """Corner arm [points] at a run's typical range [m], long enough that a measured turn has std
    `CORNER_TURN_NOISE_RAD`: a line fitted to m points spaced d over L = m·d has direction std
    σ·√(12/m)/L, so a turn (two arms) has √2·σ·√(12·d)·L^(-3/2)."""
    d = max(range_m * dphi, 1e-4)
    sigma = _sigma(range_m, near, rel, near_limit)
    arm = (math.sqrt(2.0) * sigma * math.sqrt(12.0 * d) / CORNER_TURN_NOISE_RAD) ** (2.0 / 3.0)
    return max(4, math.ceil(max(arm, CORNER_ARM_MIN_M) / d))


@numba.njit(cache=True)
def _segment(
    ranges,
    cos_a,
    sin_a,
    a,
    valid,
    dphi,
    lam,
    near,
    rel,
    near_limit,
    min_pts,
    min_len,
    corner_angle,
):  # noqa: ANN001,ANN202
    """All pieces of a scan (laser frame): points and σ concatenated, offsets, beams and end kinds.
    Beams not `valid` count as range 0."""
    n = len(ranges)
    r = np.empty(n)
    x = np.empty(n)
    y = np.empty(n)
    sig = np.empty(n)
    for i in range(n):
        r[i] = ranges[i] if valid[i] else 0.0
        x[i] = r[i] * cos_a[i]
        y[i] = r[i] * sin_a[i]
        sig[i] = _sigma(r[i], near, rel, near_limit)
    lo, hi, k_lo, k_hi = _breakpoint_runs(x, y, r, a, valid, lam, sig, near, rel, near_limit)
    pts = np.empty((3 * n, 2))
    psig = np.empty(3 * n)
    off = np.zeros(n + 1, dtype=np.int64)
    beams = np.empty((n, 2), dtype=np.int64)
    kinds = np.empty((n, 2), dtype=np.int64)
    m = 0
    for q in range(len(lo)):
        i0, i1 = lo[q], hi[q]
        run_len = max(
            min_len, MIN_LENGTH_SIGMAS * _sigma(r[i0 : i1 + 1].mean(), near, rel, near_limit)
        )
        if i1 - i0 + 1 < min_pts or math.hypot(x[i1] - x[i0], y[i1] - y[i0]) < run_len:
            continue
        xs, ys = x[i0 : i1 + 1], y[i0 : i1 + 1]
        k = np.empty(i1 - i0 + 1, dtype=np.int64)
        for i in range(i1 - i0 + 1):
            k[i] = corner_arm_points(r[i0 + i], dphi, near, rel, near_limit)
        c_idx, c_pts, c_rough = _corners(xs, ys, k, sig[i0 : i1 + 1], corner_angle)
        ks, ke = k_lo[q], k_hi[q]
        nc = len(c_idx)
        for j in range(nc + 1):  # piece j: own points b0..b1-1, closed by corner points
            b0 = 0 if j == 0 else c_idx[j - 1] + 1
            b1 = i1 - i0 + 1 if j == nc else c_idx[j]
            w = off[m]
            if j > 0 and not c_rough[j - 1]:
                pts[w] = c_pts[j - 1]
                psig[w] = sig[i0 + b0 - 1] * CORNER_SIGMA_FRACTION
                w += 1
            for i in range(b0, b1):
                pts[w, 0] = xs[i]
                pts[w, 1] = ys[i]
                psig[w] = sig[i0 + i]
                w += 1
            if j < nc and not c_rough[j]:
                pts[w] = c_pts[j]
                psig[w] = sig[i0 + b1] * CORNER_SIGMA_FRACTION
                w += 1
            first = off[m]
            if w - first < min_pts:
                continue
            if math.hypot(pts[w - 1, 0] - pts[first, 0], pts[w - 1, 1] - pts[first, 1]) < run_len:
                continue
            beams[m, 0] = i0 + b0
            beams[m, 1] = i0 + b1 - 1
            kinds[m, 0] = ks if j == 0 else (6 if c_rough[j - 1] else 5)  # ROUGH_CORNER, CORNER
            kinds[m, 1] = ke if j == nc else (6 if c_rough[j] else 5)
            off[m + 1] = w
            m += 1
    return pts[: off[m]], psig[: off[m]], off[: m + 1], beams[:m], kinds[:m]


class ScanRuns(NamedTuple):
    """The runs of one scan as concatenated arrays (`segment_scan` splits them into `Run`s): run q
    is rows offsets[q]:offsets[q + 1] of points (K, 2) in the robot frame [m] and sigma (K,) [m],
    with beams[q] its [first, last] beam and kinds[q] its two `EndKind` values; laser_origin (2,)
    as in `Run`."""

    points: np.ndarray
    sigma: np.ndarray
    offsets: np.ndarray
    beams: np.ndarray
    kinds: np.ndarray
    laser_origin: np.ndarray


def segment_scan(scan: Scan, params: SegmentationParams | None = None) -> list[Run]:
    """The runs of `scan` worth fitting, in beam order, points in the robot frame."""
    runs = segment_arrays(scan, params)
    off = runs.offsets
    return [
        Run(
            runs.points[o0:o1],
            runs.sigma[o0:o1],
            int(b[0]),
            int(b[1]),
            EndKind(int(k[0])),
            EndKind(int(k[1])),
            runs.laser_origin,
        )
        for o0, o1, b, k in zip(off[:-1], off[1:], runs.beams, runs.kinds)
    ]


def segment_arrays(scan: Scan, params: SegmentationParams | None = None) -> ScanRuns:
    """`segment_scan`'s runs without a `Run` per run (what fitting reads of them)."""
    p = _DEFAULT_PARAMS if params is None else params
    r = np.asarray(scan.ranges, dtype=float)
    valid = scan.valid
    if scan.angles_override is None:
        a, cos_a, sin_a = _even_beams(scan)
    else:
        a = np.asarray(scan.angles, dtype=float)
        if np.any(np.diff(a) < 0):
            order = np.argsort(a, kind="stable")
            r, a, valid = r[order], a[order], valid[order]
        cos_a, sin_a = np.cos(a), np.sin(a)
    dphi = abs(float(a[-1] - a[0])) / max(len(a) - 1, 1)
    pts, sig, off, beams, kinds = _segment(
        r,
        cos_a,
        sin_a,
        a,
        valid,
        dphi,
        p.breakpoint_lambda,
        p.sigma_near,
        p.sigma_rel,
        p.near_limit,
        p.min_points,
        p.min_length_m,
        p.corner_angle if p.split_corners else 4.0,  # > π: no turn qualifies
    )
    if scan.laser_pose != Pose(0.0, 0.0, 0.0):
        pts = scan.laser_pose.transform_points(pts)
    origin = np.array([scan.laser_pose.x, scan.laser_pose.y])
    return ScanRuns(pts, sig, off, beams, kinds, origin)


_DEFAULT_PARAMS = SegmentationParams()
_EVEN_BEAMS: dict[tuple[str, str, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _even_beams(scan: Scan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Angles [rad], cosines and sines of `scan`'s evenly spaced beams (read-only), kept per
    (angle_min, angle_increment, beams): every scan of a laser has the same, and numpy's cos and
    sin of them cost ~15 µs a scan."""
    if not (isinstance(scan.angle_min, float) and isinstance(scan.angle_increment, float)):
        a = np.asarray(scan.angles, dtype=float)
        return a, np.cos(a), np.sin(a)
    key = (scan.angle_min.hex(), scan.angle_increment.hex(), len(scan.ranges))  # hex: ±0 apart
    beams = _EVEN_BEAMS.get(key)
    if beams is None:
        if len(_EVEN_BEAMS) >= EVEN_BEAMS_KEPT:
            _EVEN_BEAMS.clear()
        a = np.asarray(scan.angles, dtype=float)
        beams = _EVEN_BEAMS[key] = (a, np.cos(a), np.sin(a))
        for v in beams:
            v.flags.writeable = False
    return beams
