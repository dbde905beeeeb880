"""Data association of observed curves with map curves, as the paper retakes it from BS-SLAM [9].

After the odometric prediction has put the observed curves in the map frame, an observed curve
matches a map curve when, over their overlap (the stretch of the observed curve whose samples
project inside the map curve, nearest to it among all map curves, nearly parallel to it):
1. they are close: the mean distance of the overlap samples to the map curve is under a threshold
   (every one of them is within the gate);
2. their lengths agree over the overlap: the arc length of the overlap on the observed curve and
   on the map curve differ by little (the authors' addition, from the B-splines' parametric form);
3. their ends agree (the paper's final check): where one curve has a real object end, the other
   does not run on past it, and where both have one it is at the same place on both.
Beyond the paper, before these: both curves face the same way. A curve runs in scan order, the
beams' increasing bearing, so the laser saw it from its left; a map curve keeps the direction of
the curves it was fitted from. Curves overlapping in opposite directions were seen from opposite
sides: the two faces of a wall, which end in different places (a face ends at each corner of the
room it bounds, the other face of the same wall runs on along the corridor) and, on a real wall,
lie its thickness apart. They are different surfaces, not one.
A match carries corresponding points (observed sample ↔ its closest map point) every ~10 cm of the
overlap, and the real-end pairs that passed check 3 (they pin the motion along a wall).

Map curves are sampled densely (`CurveSamples`); a sample's closest curve point is found from its
nearest sample (a KD-tree) refined on the two polyline segments beside it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numba
import numpy as np
from scipy.spatial import cKDTree

from bsplam.geometry.curve import Curve
from bsplam.mapping.fitting import arc_points, sample_curve, sample_curve_points

MAP_SPACING_M = 0.05  # [m] map curve samples: the chord then strays < 1.3 mm from a 0.25 m-radius
# pillar (Δs²/8R), well under the laser noise


class Projection(NamedTuple):
    """Closest points on a sampled curve (or set of curves) for K query points.

    `slot`: which sampled curve (index into the set; 0 for one curve); `s`: arc length of the foot
    along that curve [m]; `foot` (K, 2); `distance` (K,) [m]; `tangent` (K, 2) unit, at the foot;
    `clamped`: the foot is an end point the query lies beyond (no perpendicular foot)."""

    slot: np.ndarray
    s: np.ndarray
    foot: np.ndarray
    distance: np.ndarray
    tangent: np.ndarray
    clamped: np.ndarray


@numba.njit(cache=True)
def polyline_projection(P, j, pts, s, first, last):  # noqa: ANN001,ANN201 - compiled arrays
    """`project_on_polyline`, compiled, for compiled callers (arrays as it passes them)."""
    n = len(P)
    out_s = np.zeros(n)
    foot = np.zeros((n, 2))
    dist = np.full(n, np.inf)
    tan = np.zeros((n, 2))
    clamped = np.zeros(n, dtype=np.bool_)
    for k in range(n):
        for side in range(2):  # the segment before vertex j, then the one after
            if (side == 0 and first[j[k]]) or (side == 1 and last[j[k]]):
                continue
            i0 = j[k] - 1 + side
            dx = pts[i0 + 1, 0] - pts[i0, 0]
            dy = pts[i0 + 1, 1] - pts[i0, 1]
            L2 = dx * dx + dy * dy
            if L2 <= 0.0:
                continue
            raw = ((P[k, 0] - pts[i0, 0]) * dx + (P[k, 1] - pts[i0, 1]) * dy) / L2
            t = min(max(raw, 0.0), 1.0)
            fx = pts[i0, 0] + t * dx
            fy = pts[i0, 1] + t * dy
            d = math.hypot(P[k, 0] - fx, P[k, 1] - fy)
            if d < dist[k]:
                L = math.sqrt(L2)
                dist[k] = d
                out_s[k] = s[i0] + t * (s[i0 + 1] - s[i0])
                foot[k, 0] = fx
                foot[k, 1] = fy
                tan[k, 0] = dx / L
                tan[k, 1] = dy / L
                clamped[k] = (first[i0] and raw < 0.0) or (last[i0 + 1] and raw > 1.0)
        if not math.isfinite(dist[k]):  # a one-sample polyline (or repeated samples)
            foot[k] = pts[j[k]]
            out_s[k] = s[j[k]]
            dist[k] = math.hypot(P[k, 0] - pts[j[k], 0], P[k, 1] - pts[j[k], 1])
            clamped[k] = True
    return out_s, foot, dist, tan, clamped


def project_on_polyline(
    P: np.ndarray,
    j: np.ndarray,
    pts: np.ndarray,
    s: np.ndarray,
    first: np.ndarray,
    last: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of query points P (K, 2) on polylines, given each one's nearest vertex j.

    The segments before and after vertex j are tried (`first` / `last` flag polyline ends, where
    there is none). Returns s, foot, distance, unit tangent, clamped (beyond a polyline end)."""
    return polyline_projection(
        np.ascontiguousarray(P, dtype=float), np.asarray(j, dtype=np.int64), pts, s, first, last
    )


@dataclass(frozen=True, eq=False)
class CurveSamples:
    """A curve sampled every ~`MAP_SPACING_M`: arc lengths (M,) [m], points (M, 2), unit tangents."""

    curve: Curve
    s: np.ndarray
    points: np.ndarray
    tangents: np.ndarray

    @staticmethod
    def of(curve: Curve, spacing: float = MAP_SPACING_M) -> CurveSamples:
        return CurveSamples(curve, *sample_curve(curve, spacing))

    @cached_property
    def tree(self) -> cKDTree:
        return cKDTree(self.points)

    def project(self, points: np.ndarray) -> Projection:
        """Closest points of (K, 2) points on this curve."""
        P = np.atleast_2d(np.asarray(points, float))
        _, j = self.tree.query(P)
        m = len(self.points)
        first = np.zeros(m, dtype=bool)
        last = np.zeros(m, dtype=bool)
        first[0] = last[-1] = True
        s, foot, dist, tan, clamped = project_on_polyline(P, j, self.points, self.s, first, last)
        return Projection(np.zeros(len(P), dtype=np.int64), s, foot, dist, tan, clamped)


@dataclass(frozen=True)
class AssociationParams:
    """Thresholds of the three tests; the defaults absorb a prediction error of ~0.1 m and ~3°
    (a point 4 m away then moves ≤ 0.31 m), and reject a parallel wall 1 m away."""

    spacing_m: float = 0.1  # [m] observed-curve samples: the corresponding points
    gate_m: float = 0.5  # [m] a sample farther from the map curve is not in the overlap
    max_mean_distance_m: float = 0.3  # [m] test 1
    max_angle: float = math.radians(30.0)  # [rad] overlap samples are nearly parallel to the map
    min_overlap_m: float = (
        0.3  # [m] shorter overlaps (or under half the observed curve) prove little
    )
    length_tol_m: float = 0.1  # [m] test 2: |overlap on observed − overlap on map| ≤ this
    length_tol_rel: float = 0.15  # [-] ... + this × the overlap length
    end_tol_m: float = 0.4  # [m] test 3: matching real ends at most this far apart
    strict_ends: bool = True  # test 3 rejects a curve running on past the other's real end; off
    # when integrating, where the union ends there instead
    same_side: bool = True  # curves overlapping in opposite directions (seen from opposite sides:
    # two faces of a wall) do not match


class Match(NamedTuple):
    """An observed curve (index `observed`) matched with map curve `map_id`.

    `observed_points` (K, 2): observed samples along the overlap (map frame); `map_points` (K, 2):
    their closest map-curve points; `map_normals` (K, 2): unit normals of the map curve there.
    `end_pairs` (E, 2, 2): [observed real end, map real end] pairs that agreed. `reversed`: the two
    curves run in opposite directions. Overlap lengths [m] on each curve; distances [m]."""

    observed: int
    map_id: int
    observed_points: np.ndarray
    map_points: np.ndarray
    map_normals: np.ndarray
    end_pairs: np.ndarray
    mean_distance: float
    max_distance: float
    overlap_observed_m: float
    overlap_map_m: float
    reversed: bool


class ObservedSamples(NamedTuple):
    """An observed curve sampled along its arc length: s (K,) [m], points (K, 2), and unit chord
    directions (K, 2) between the neighbouring samples: a short noisy curve's spline may hook at
    its ends; its chords over 10-20 cm still follow the surface."""

    curve: Curve
    s: np.ndarray
    points: np.ndarray
    tangents: np.ndarray

    @staticmethod
    def of(curve: Curve, spacing: float) -> ObservedSamples:
        s, pts = sample_curve_points(curve, spacing)
        return ObservedSamples(curve, s, pts, _chord_directions(pts))


def sample_observed(
    curves: Sequence[Curve], spacing: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """`ObservedSamples.of` of each curve, concatenated in one compiled call: row offsets
    (n + 1,), arc lengths s [m], points (K, 2) and chord directions (K, 2)."""
    knots = [np.asarray(c.knots, dtype=float) for c in curves]
    ctrl = [np.asarray(c.control_points, dtype=float) for c in curves]
    return _sample_all(
        np.concatenate(knots),
        np.cumsum([0] + [len(t) for t in knots]),
        np.concatenate(ctrl),
        np.cumsum([0] + [len(P) for P in ctrl]),
        np.array([c.degree for c in curves], dtype=np.int64),
        float(spacing),
    )


@numba.njit(cache=True)
def _sample_all(knots, knot_rows, ctrl, ctrl_rows, degrees, spacing):  # noqa: ANN001,ANN202
    """`sample_observed` of the curves whose knots and control points are stacked (rows
    [rows[i], rows[i + 1]) the i-th curve's)."""
    n = len(degrees)
    parts = []
    bounds = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        t = np.ascontiguousarray(knots[knot_rows[i] : knot_rows[i + 1]])
        P = np.ascontiguousarray(ctrl[ctrl_rows[i] : ctrl_rows[i + 1]])
        s, _, pts = arc_points(t, P, degrees[i], spacing)
        parts.append((s, pts, _chord_directions(pts)))
        bounds[i + 1] = bounds[i] + len(s)
    s_all = np.empty(bounds[n])
    pts_all = np.empty((bounds[n], 2))
    dir_all = np.empty((bounds[n], 2))
    for i in range(n):
        s, pts, d = parts[i]
        s_all[bounds[i] : bounds[i + 1]] = s
        pts_all[bounds[i] : bounds[i + 1]] = pts
        dir_all[bounds[i] : bounds[i + 1]] = d
    return bounds, s_all, pts_all, dir_all


@numba.njit(cache=True)
def _chord_directions(pts):  # noqa: ANN001,ANN202
    """Unit directions (K, 2) of np.gradient's central differences of pts (K ≥ 2, one-sided at
    the ends); compiled, as five numpy calls cost more than the arithmetic."""
    n = len(pts)
    d = np.empty_like(pts)
    for k in range(1, n - 1):
        d[k, 0] = 0.5 * (pts[k + 1, 0] - pts[k - 1, 0])
        d[k, 1] = 0.5 * (pts[k + 1, 1] - pts[k - 1, 1])
    for c in range(2):
        d[0, c] = pts[1, c] - pts[0, c]
        d[n - 1, c] = pts[n - 1, c] - pts[n - 2, c]
    for k in range(n):
        h = math.hypot(d[k, 0], d[k, 1])
        if h < 1e-12:  # as np.maximum: a NaN stays NaN
            h = 1e-12
        d[k, 0] /= h
        d[k, 1] /= h
    return d


@numba.njit(cache=True)
def _overlap_core(obs_s, obs_t, dist, clamped, assigned, proj_t, gate, cos_max, min_overlap):  # noqa: ANN001,ANN202
    """The overlap of `evaluate_overlap`: the longest stretch a..b of ok samples (assigned, within
    the gate, a perpendicular foot, nearly parallel), single-sample gaps bridged; the ok mask inside
    it, the sum of tangent dot products there, the overlap length on the observed curve, and the
    mean and max of `dist` over the mask. a = -1 when there is no stretch or it is too short
    (under `min_overlap`, fewer than 2 samples)."""
    n = len(obs_s)
    ok = np.zeros(n, dtype=np.bool_)
    dot = np.empty(n)
    for k in range(n):
        dot[k] = obs_t[k, 0] * proj_t[k, 0] + obs_t[k, 1] * proj_t[k, 1]
        ok[k] = assigned[k] and dist[k] < gate and not clamped[k] and abs(dot[k]) >= cos_max
    best_a, best_b, best_len = -1, -1, -1
    start = -1
    prev = -10
    for k in range(n):  # stretches of ok indices whose steps are at most 2
        if not ok[k]:
            continue
        if start < 0 or k - prev > 2:
            if start >= 0 and prev - start > best_len:
                best_a, best_b, best_len = start, prev, prev - start
            start = k
        prev = k
    if start >= 0 and prev - start > best_len:
        best_a, best_b = start, prev
    if best_a < 0:
        return -1, -1, ok, 0.0, 0.0, 0.0, 0.0
    a, b = best_a, best_b
    count = 0
    dsum = 0.0
    dist_sum = 0.0
    dist_max = -np.inf
    for k in range(n):
        if k < a or k > b:
            ok[k] = False
        elif ok[k]:
            count += 1
            dsum += dot[k]
            dist_sum += dist[k]
            dist_max = max(dist_max, dist[k])
    length_obs = obs_s[b] - obs_s[a]
    if length_obs < min(min_overlap, 0.5 * obs_s[n - 1]) or count < 2:
        return -1, -1, ok, 0.0, 0.0, 0.0, 0.0
    return a, b, ok, dsum, length_obs, dist_sum / count, dist_max


@numba.njit(cache=True)
def _overlap_pairs(obs_points, foot, tangent, ok):  # noqa: ANN001,ANN202
    """The overlap's observed points, their feet on the map curve and the map normals there
    (tangent turned +90°: (-t_y, t_x)), each (K, 2), K = the ok count."""
    n = 0
    for k in range(len(ok)):
        n += ok[k]
    a = np.empty((n, 2))
    b = np.empty((n, 2))
    c = np.empty((n, 2))
    m = 0
    for k in range(len(ok)):
        if ok[k]:
            a[m, 0], a[m, 1] = obs_points[k, 0], obs_points[k, 1]
            b[m, 0], b[m, 1] = foot[k, 0], foot[k, 1]
            c[m, 0], c[m, 1] = -tangent[k, 1], tangent[k, 0]
            m += 1
    return a, b, c


def tolerances(p: AssociationParams) -> tuple[tuple[float, ...], tuple[bool, bool]]:
    """The thresholds of `p` as the compiled tests take them: (gate_m, cos(max_angle),
    min_overlap_m, max_mean_distance_m, length_tol_m, length_tol_rel, end_tol_m) and (same_side,
    strict_ends)."""
    tol = (
        p.gate_m,
        math.cos(p.max_angle),
        p.min_overlap_m,
        p.max_mean_distance_m,
        p.length_tol_m,
        p.length_tol_rel,
        p.end_tol_m,
    )
    return tol, (p.same_side, p.strict_ends)


@numba.njit(cache=True)
def overlap_test(
    obs_s,
    obs_t,
    obs_points,
    obs_real,
    proj_s,
    foot,
    dist,
    tangent,
    clamped,
    assigned,
    map_length,
    map_ends,
    map_real,
    tol,
    flags,
):  # noqa: ANN001,ANN201 - compiled arrays
    """Tests 1-3 of the module doc over arrays (`evaluate_overlap`; `tolerances` gives tol and
    flags): a (-1 when they fail), reversed, the mean and max distance, the overlap lengths on
    both curves [m], the agreeing real-end pairs (E, 2, 2) and the overlap's points (`_overlap_pairs`).
    `obs_real`, `map_real`: the curves' (start, end) real-end flags; `map_length` [m]."""
    gate, cos_max, min_overlap, max_mean, length_tol, length_rel, end_tol = tol
    same_side, strict = flags
    a, b, ok, dot_sum, length_obs, mean_d, max_d = _overlap_core(
        obs_s, obs_t, dist, clamped, assigned, tangent, gate, cos_max, min_overlap
    )
    rev = dot_sum < 0.0
    length_map = abs(proj_s[b] - proj_s[a]) if a >= 0 else 0.0
    passed = (
        a >= 0
        and not (rev and same_side)  # seen from the other side (module doc)
        and not mean_d > max_mean  # test 1
        and not abs(length_obs - length_map) > length_tol + length_rel * length_obs  # test 2
    )
    pairs = np.empty((0, 2, 2))
    if passed:  # test 3
        passed, pairs = _end_pairs(
            obs_s,
            obs_points,
            obs_real,
            proj_s,
            map_length,
            map_ends,
            map_real,
            a,
            b,
            rev,
            end_tol,
            strict,
        )
    if not passed:
        ok[:] = False
        a = -1
    observed_points, map_points, map_normals = _overlap_pairs(obs_points, foot, tangent, ok)
    return (
        a,
        rev,
        mean_d,
        max_d,
        length_obs,
        length_map,
        pairs,
        observed_points,
        map_points,
        map_normals,
    )


def evaluate_overlap(
    obs: ObservedSamples,
    proj: Projection,
    assigned: np.ndarray,
    target: CurveSamples,
    observed_index: int,
    map_id: int,
    params: AssociationParams,
) -> Match | None:
    """Tests 1-3 of the module doc for one observed curve against one map curve.

    `proj`: the observed samples projected on `target`; `assigned`: the samples for which `target`
    is the nearest map curve (a sample belongs to one wall only)."""
    a, rev, mean_d, max_d, length_obs, length_map, pairs, obs_pts, map_pts, map_nrm = overlap_test(
        obs.s,
        obs.tangents,
        obs.points,
        (obs.curve.start_is_end, obs.curve.end_is_end),
        proj.s,
        proj.foot,
        proj.distance,
        proj.tangent,
        proj.clamped,
        assigned,
        float(target.s[-1]),
        target.curve.endpoints,
        (target.curve.start_is_end, target.curve.end_is_end),
        *tolerances(params),
    )
    if a < 0:
        return None
    return Match(
        observed=observed_index,
        map_id=map_id,
        observed_points=obs_pts,
        map_points=map_pts,
        map_normals=map_nrm,
        end_pairs=pairs,
        mean_distance=float(mean_d),
        max_distance=float(max_d),
        overlap_observed_m=float(length_obs),
        overlap_map_m=float(length_map),
        reversed=bool(rev),
    )


@numba.njit(cache=True)
def _end_pairs(
    obs_s, obs_points, obs_real, map_s, map_length, map_ends, map_real, a, b, rev, tol, strict
):  # noqa: ANN001,ANN202,E501
    """Test 3, the real-end test on both sides of the overlap a..b: whether it passed (not when
    `strict` and one curve runs on past the other's real end by > `tol`), and the agreeing
    real-end pairs (E, 2, 2). On each side, each curve reaches past the overlap's last sample by
    some arc length; the difference tells which one ends first there. `map_s`: the observed
    samples' arc lengths on the map curve, `map_length` its length [m]; `obs_real`, `map_real`:
    the (start, end) real-end flags; `tol` end_tol_m."""
    out = np.empty((2, 2, 2))
    e = 0
    for side in range(2):
        k = a if side == 0 else b
        obs_reach = obs_s[k] if side == 0 else obs_s[-1] - obs_s[k]
        toward_start = (side == 0) != rev  # the map end this side of the overlap faces
        map_side = 0 if toward_start else 1
        map_reach = map_s[k] if toward_start else map_length - map_s[k]
        diff = obs_reach - map_reach  # > 0: the observation runs on past the map curve's end
        if strict and ((obs_real[side] and diff < -tol) or (map_real[map_side] and diff > tol)):
            return False, out[:0]
        if obs_real[side] and map_real[map_side] and abs(diff) <= tol:
            out[e, 0] = obs_points[0 if side == 0 else -1]
            out[e, 1] = map_ends[map_side]
            e += 1
    return True, out[:e]


def match_pair(
    obs: ObservedSamples, target: CurveSamples, params: AssociationParams, map_id: int = -1
) -> Match | None:
    """Tests 1-3 of one observed curve against one map curve alone (no competing curves)."""
    proj = target.project(obs.points)
    return evaluate_overlap(obs, proj, np.ones(len(obs.s), dtype=bool), target, -1, map_id, params)
