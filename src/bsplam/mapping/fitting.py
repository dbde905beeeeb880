"""Least-squares cubic B-spline fitting of scan runs (the paper's eq. 1-2).

A run of laser points p_i becomes C(u) = sum_j N_{j,3}(u) P_j with clamped knots, u_i the chord-length
parameter of p_i, and control points P minimising sum_i w_i² |C(u_i) - p_i|² (w_i = 1/σ_i, the
range noise). The knots start one span per `KNOT_SPACING_M` of run length, uniform in u; a span
whose residual stays well above the noise (high curvature) is split at its middle, so knots gather
where the curve bends. A one-span fit takes the lowest degree (line, parabola, cubic) the data
support (least BIC), so short noisy runs do not hook at their ends. Same problem as `scipy.interpolate.make_lsq_spline`, compiled here because
its ~60 µs fixed cost per call, times ~10-20 runs per scan, alone would spend the 1 ms budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from bsplam.geometry.curve import Curve, polygon_sides
from bsplam.geometry.se2 import Pose
from bsplam.mapping.segmentation import (
    REAL_ENDS,
    EndKind,
    Run,
    SegmentationParams,
    segment_arrays,
)
from bsplam.scan import Scan

DEGREE = 3  # cubic: C² curves, the paper's B-spline features
KNOT_SPACING_M = 0.75  # [m] initial span length: a straight wall needs none, a 0.5 m-radius arc
# is within 0.1 mm of a cubic over 0.75 m; refinement adds knots where this is not enough
MIN_POINTS_PER_SPAN = 5  # every span keeps this many points (Schoenberg-Whitney, with margin)
REFINE_CHI = 2.0  # split a span whose RMS residual exceeds this many noise σ (straight walls ≈ 1)
REFINE_ROUNDS = 3  # at most 2³ = 8 × the initial spans
ARC_TABLE_PER_SPAN = 16  # parameter steps per knot span for arc lengths (as `Curve` does)
PARAM_BLOCK = 5  # points averaged per block for the chord-length parameters: range noise
# would inflate raw chords up to ~2.5× at 4 m (σ = 4 cm, beam spacing 2.4 cm); blocks of 5 keep it < 10 %


@numba.njit(cache=True)
def _basis(t: np.ndarray, span: int, u: float, p: int, N: np.ndarray, work: np.ndarray) -> None:
    """The p + 1 non-zero basis functions N_{span-p..span,p}(u) into N (eq. 1, Cox-de Boor
    recursion); `work` (2, p + 1) is scratch space."""
    left = work[0]
    right = work[1]
    N[0] = 1.0
    for j in range(1, p + 1):
        left[j] = u - t[span + 1 - j]
        right[j] = t[span + j] - u
        saved = 0.0
        for r in range(j):
            den = right[r + 1] + left[j - r]
            temp = N[r] / den if den > 0.0 else 0.0
            N[r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        N[j] = saved


@numba.njit(cache=True)
def _spans(t: np.ndarray, u: np.ndarray, p: int) -> np.ndarray:
    """Knot span index of each parameter (the last span is closed at its right end)."""
    nc = len(t) - p - 1
    s = np.searchsorted(t, u, side="right") - 1
    for i in range(len(s)):
        s[i] = min(max(s[i], p), nc - 1)
    return s


@numba.njit(cache=True)
def _basis_rows(t: np.ndarray, u: np.ndarray):  # noqa: ANN202
    """Knot span (n,) of each parameter and its DEGREE + 1 non-zero basis functions (n, DEGREE + 1)
    on knots t: what the solve and the residuals of one knot vector share."""
    span = _spans(t, u, DEGREE)
    N = np.empty((len(u), DEGREE + 1))
    work = np.empty((2, DEGREE + 1))
    for i in range(len(u)):
        _basis(t, span[i], u[i], DEGREE, N[i], work)
    return span, N


@numba.njit(cache=True)
def _solve(nc: int, span: np.ndarray, N: np.ndarray, pts: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Control points (nc, 2) of the weighted least-squares cubic with these basis rows
    (`_basis_rows`; normal equations)."""
    A = np.zeros((nc, nc))
    b = np.zeros((nc, 2))
    for i in range(len(span)):
        w2 = w[i] * w[i]
        j0 = span[i] - DEGREE
        for a in range(DEGREE + 1):
            b[j0 + a, 0] += w2 * N[i, a] * pts[i, 0]
            b[j0 + a, 1] += w2 * N[i, a] * pts[i, 1]
            for c in range(DEGREE + 1):
                A[j0 + a, j0 + c] += w2 * N[i, a] * N[i, c]
    return np.linalg.solve(A, b)


@numba.njit(cache=True)
def _residuals(span: np.ndarray, N: np.ndarray, P: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """C(u_i) - p_i (n, 2) [m] of the cubic with control points P, summed as `_evaluate` does."""
    res = np.empty((len(span), 2))
    for i in range(len(span)):
        j0 = span[i] - DEGREE
        x = 0.0
        y = 0.0
        for a in range(DEGREE + 1):
            x += N[i, a] * P[j0 + a, 0]
            y += N[i, a] * P[j0 + a, 1]
        res[i, 0] = x - pts[i, 0]
        res[i, 1] = y - pts[i, 1]
    return res


@numba.njit(cache=True)
def _evaluate(t: np.ndarray, P: np.ndarray, p: int, u: np.ndarray) -> np.ndarray:
    """C(u) (eq. 2) at each u: (len(u), 2)."""
    out = np.zeros((len(u), 2))
    N = np.empty(p + 1)
    work = np.empty((2, p + 1))
    span = _spans(t, u, p)
    for i in range(len(u)):
        _basis(t, span[i], u[i], p, N, work)
        j0 = span[i] - p
        for a in range(p + 1):
            out[i, 0] += N[a] * P[j0 + a, 0]
            out[i, 1] += N[a] * P[j0 + a, 1]
    return out


@numba.njit(cache=True)
def _derivative(t: np.ndarray, P: np.ndarray, p: int, u: np.ndarray) -> np.ndarray:
    """C'(u): the degree p - 1 spline on t[1:-1] with control points p (P_i+1 - P_i) / Δt."""
    n = len(P)
    Q = np.zeros((n - 1, 2))
    for i in range(n - 1):
        dt = t[i + p + 1] - t[i + 1]
        if dt > 0.0:
            Q[i, 0] = p * (P[i + 1, 0] - P[i, 0]) / dt
            Q[i, 1] = p * (P[i + 1, 1] - P[i, 1]) / dt
    return _evaluate(t[1:-1], Q, p - 1, u)


@numba.njit(cache=True)
def arc_points(t: np.ndarray, P: np.ndarray, p: int, spacing: float):  # noqa: ANN202
    """Arc lengths, parameters and points every ~`spacing` of arc length, ends included."""
    u0 = t[p]
    u1 = t[len(t) - p - 1]
    breaks = np.unique(t[p : len(t) - p])
    m = len(breaks) - 1
    u_tab = np.empty(m * ARC_TABLE_PER_SPAN + 1)
    for k in range(m):
        for j in range(ARC_TABLE_PER_SPAN):
            u_tab[k * ARC_TABLE_PER_SPAN + j] = (
                breaks[k] + (breaks[k + 1] - breaks[k]) * j / ARC_TABLE_PER_SPAN
            )
    u_tab[-1] = u1
    tab = _evaluate(t, P, p, u_tab)
    cum = np.zeros(len(u_tab))
    for i in range(1, len(u_tab)):
        cum[i] = cum[i - 1] + math.hypot(tab[i, 0] - tab[i - 1, 0], tab[i, 1] - tab[i - 1, 1])
    n = max(1, math.ceil(cum[-1] / spacing))
    s = np.linspace(0.0, cum[-1], n + 1)
    u = np.minimum(np.maximum(np.interp(s, cum, u_tab), u0), u1)
    return s, u, _evaluate(t, P, p, u)


@numba.njit(cache=True)
def _arc_samples(t: np.ndarray, P: np.ndarray, p: int, spacing: float):  # noqa: ANN202
    """Arc lengths, points and unit tangents every ~`spacing` of arc length, ends included."""
    s, u, pts = arc_points(t, P, p, spacing)
    d = _derivative(t, P, p, u)
    for i in range(len(u)):
        norm = math.hypot(d[i, 0], d[i, 1])
        if norm > 0.0:
            d[i, 0] /= norm
            d[i, 1] /= norm
    return s, pts, d


def spline_points(knots: np.ndarray, control_points: np.ndarray, u: np.ndarray) -> np.ndarray:
    """C(u) (eq. 2) of the cubic with these knots and control points at parameters u: (K, 2)."""
    return _evaluate(
        np.ascontiguousarray(knots, dtype=float),
        np.ascontiguousarray(control_points, dtype=float),
        DEGREE,
        np.ascontiguousarray(u, dtype=float),
    )


def sample_curve(curve: Curve, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`curve` every ~`spacing` [m] of arc length, both ends included: arc lengths (K,) [m], points
    (K, 2) and unit tangents (K, 2). Compiled: ~20× faster than going through scipy's BSpline."""
    return _arc_samples(*_spline_arrays(curve), float(spacing))


def sample_curve_points(curve: Curve, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """`sample_curve`'s arc lengths and points, without the tangents (a third of its cost)."""
    s, _, pts = arc_points(*_spline_arrays(curve), float(spacing))
    return s, pts


def _spline_arrays(curve: Curve) -> tuple[np.ndarray, np.ndarray, int]:
    """Knots, control points and degree of `curve` as the compiled evaluations take them."""
    return (
        np.ascontiguousarray(curve.knots, dtype=float),
        np.ascontiguousarray(curve.control_points, dtype=float),
        int(curve.degree),
    )


@numba.njit(cache=True)
def chord_parameters(pts: np.ndarray) -> np.ndarray:
    """Chord-length parameters [m] from 0, measured between block centroids (see PARAM_BLOCK)."""
    n = len(pts)
    u = np.zeros(n)
    nb = n // PARAM_BLOCK
    if nb < 2:
        for i in range(1, n):
            u[i] = u[i - 1] + math.hypot(pts[i, 0] - pts[i - 1, 0], pts[i, 1] - pts[i - 1, 1])
        return u
    cx = np.zeros(nb)
    cy = np.zeros(nb)
    ci = np.zeros(nb)
    for b in range(nb):
        lo = b * PARAM_BLOCK
        hi = n if b == nb - 1 else lo + PARAM_BLOCK
        for i in range(lo, hi):
            cx[b] += pts[i, 0]
            cy[b] += pts[i, 1]
            ci[b] += i
        cx[b] /= hi - lo
        cy[b] /= hi - lo
        ci[b] /= hi - lo
    cs = np.zeros(nb)
    for b in range(1, nb):
        cs[b] = cs[b - 1] + math.hypot(cx[b] - cx[b - 1], cy[b] - cy[b - 1])
    for i in range(n):  # piecewise linear in the point index, extrapolated past the end blocks
        b = min(max(np.searchsorted(ci, i) - 1, 0), nb - 2)
        slope = (cs[b + 1] - cs[b]) / (ci[b + 1] - ci[b])
        u[i] = cs[b] + slope * (i - ci[b])
    return u - u[0]


@numba.njit(cache=True)
def _initial_knots(u: np.ndarray, n_spans: int) -> np.ndarray:
    """Clamped knots with `n_spans` spans uniform in u, or at point quantiles if a span is starved."""
    n = len(u)
    n_spans = max(1, min(n_spans, n // MIN_POINTS_PER_SPAN))
    u0 = u[0]
    u1 = u[-1]
    inner = np.empty(n_spans - 1)
    for k in range(1, n_spans):
        inner[k - 1] = u0 + (u1 - u0) * k / n_spans
    counts = np.zeros(n_spans, dtype=np.int64)
    for i in range(n):
        counts[min(np.searchsorted(inner, u[i], side="right"), n_spans - 1)] += 1
    if counts.min() < MIN_POINTS_PER_SPAN:
        for k in range(1, n_spans):
            i = (k * n) // n_spans
            inner[k - 1] = 0.5 * (u[i - 1] + u[i])
    t = np.empty(n_spans + 2 * DEGREE + 1)
    t[: DEGREE + 1] = u0
    t[DEGREE + 1 : DEGREE + n_spans] = inner
    t[DEGREE + n_spans :] = u1
    return t


@numba.njit(cache=True)
def _bezier_fit(powers: np.ndarray, pts: np.ndarray, w: np.ndarray, d: int):  # noqa: ANN202
    """Weighted least-squares Bézier curve of degree d on parameters t_i in [0, 1], `powers`
    (n, 2, DEGREE + 1) their t_i ** j and (1 - t_i) ** j: control points (d+1, 2), elevated to the
    cubic's 4 (exactly the same curve), and its χ²."""
    n = len(powers)
    A = np.zeros((d + 1, d + 1))
    b = np.zeros((d + 1, 2))
    B = np.empty((n, d + 1))  # Bernstein polynomials, kept for the χ²
    binom = np.array([1.0, float(d), d * (d - 1) / 2.0, 1.0])[: d + 1]
    binom[d] = 1.0
    for i in range(n):
        for j in range(d + 1):
            B[i, j] = binom[j] * powers[i, 0, j] * powers[i, 1, d - j]
        w2 = w[i] * w[i]
        for j in range(d + 1):
            b[j, 0] += w2 * B[i, j] * pts[i, 0]
            b[j, 1] += w2 * B[i, j] * pts[i, 1]
            for c in range(d + 1):
                A[j, c] += w2 * B[i, j] * B[i, c]
    P = np.linalg.solve(A, b)
    chi2 = 0.0
    for i in range(n):
        x = 0.0
        y = 0.0
        for j in range(d + 1):
            x += B[i, j] * P[j, 0]
            y += B[i, j] * P[j, 1]
        chi2 += w[i] * w[i] * ((x - pts[i, 0]) ** 2 + (y - pts[i, 1]) ** 2)
    while len(P) < DEGREE + 1:  # degree elevation: Q_i = i/(e+1) P_(i-1) + (1 - i/(e+1)) P_i
        e = len(P) - 1
        Q = np.empty((e + 2, 2))
        Q[0] = P[0]
        Q[e + 1] = P[e]
        for i in range(1, e + 1):
            Q[i] = i / (e + 1) * P[i - 1] + (1.0 - i / (e + 1)) * P[i]
        P = Q
    return P, chi2


@numba.njit(cache=True)
def _simplest_single_span(u: np.ndarray, pts: np.ndarray, w: np.ndarray) -> np.ndarray:
    """A one-span fit's control points: the Bézier of degree 1, 2 or 3 with the least BIC
    (χ² + 2(d+1)·ln n), as a cubic. A short noisy run gets a line, not a cubic hooking at its
    ends; a pillar's arc, whose χ² a line cannot bring down, keeps its cubic."""
    t = (u - u[0]) / max(u[-1] - u[0], 1e-12)
    powers = np.empty((len(t), 2, DEGREE + 1))  # shared by the three degrees' fits
    for i in range(len(t)):
        for j in range(DEGREE + 1):
            powers[i, 0, j] = t[i] ** j
            powers[i, 1, j] = (1.0 - t[i]) ** j
    best = np.inf
    out = np.zeros((DEGREE + 1, 2))
    for d in range(1, DEGREE + 1):
        P, chi2 = _bezier_fit(powers, pts, w, d)
        bic = chi2 + 2.0 * (d + 1) * math.log(len(u))
        if bic < best:
            best = bic
            out = P
    return out


@numba.njit(cache=True)
def fit_spline(
    u: np.ndarray, pts: np.ndarray, sigma: np.ndarray, knot_spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """(knots, control points) of the cubic least-squares fit with adaptive knots (see module doc).

    `u` increasing parameters [m], `pts` (n, 2), `sigma` (n,) noise std [m] (weights 1/σ); n ≥ 4.
    """
    n = len(u)
    w = 1.0 / sigma
    length = u[-1] - u[0]
    t = _initial_knots(u, int(round(length / knot_spacing)))
    span, N = _basis_rows(t, u)
    P = _solve(len(t) - DEGREE - 1, span, N, pts, w)
    for _ in range(REFINE_ROUNDS):
        res = _residuals(span, N, P, pts)
        breaks = t[DEGREE : len(t) - DEGREE]
        ns = len(breaks) - 1
        chi2 = np.zeros(ns)
        cnt = np.zeros(ns, dtype=np.int64)
        for i in range(n):
            s = min(np.searchsorted(breaks, u[i], side="right") - 1, ns - 1)
            chi2[s] += (res[i, 0] ** 2 + res[i, 1] ** 2) * w[i] * w[i]
            cnt[s] += 1
        new = np.empty(ns)
        n_new = 0
        for s in range(ns):
            if cnt[s] >= 2 * MIN_POINTS_PER_SPAN and chi2[s] > REFINE_CHI**2 * cnt[s]:
                # split where the span's points divide in two halves
                k = 0
                mid = 0.0
                for i in range(n):
                    if breaks[s] <= u[i] < breaks[s + 1]:
                        k += 1
                        if k == cnt[s] // 2:
                            mid = u[i]
                if breaks[s] < mid < breaks[s + 1]:
                    new[n_new] = mid
                    n_new += 1
        if n_new == 0:
            break
        t = np.sort(np.concatenate((t, new[:n_new])))
        span, N = _basis_rows(t, u)
        P = _solve(len(t) - DEGREE - 1, span, N, pts, w)
    if len(t) == 2 * (DEGREE + 1):
        P = _simplest_single_span(u, pts, w)
    return t, P


@numba.njit(cache=True)
def _fit_ordered(pts: np.ndarray, sigma: np.ndarray, knot_spacing: float):  # noqa: ANN202
    return fit_spline(chord_parameters(pts), pts, sigma, knot_spacing)


@numba.njit(cache=True)
def _fit_runs(points, sigma, offsets, knot_spacing):  # noqa: ANN001,ANN202 - compiled arrays
    """(knots, control points, control polygon sides [m]) of each run q, rows
    offsets[q]:offsets[q + 1] of points (K, 2) [m] and sigma (K,) [m]: `_fit_ordered` and
    `polygon_sides` in one call per scan instead of two per run."""
    fits = []
    for q in range(len(offsets) - 1):
        lo, hi = offsets[q], offsets[q + 1]
        t, P = _fit_ordered(points[lo:hi], sigma[lo:hi], knot_spacing)
        fits.append((t, P, polygon_sides(P)))
    return fits


def fit_points(
    points: np.ndarray,
    sigma: np.ndarray | float = 0.01,
    start_is_end: bool = False,
    end_is_end: bool = False,
    knot_spacing: float = KNOT_SPACING_M,
) -> Curve:
    """The cubic B-spline through ordered (n, 2) points [m] (n ≥ 4), chord-length parametrised;
    `sigma` the points' noise std [m] (scalar or (n,))."""
    pts = np.ascontiguousarray(points, dtype=float)
    sig = np.asarray(sigma, dtype=float)
    if sig.ndim == 0:
        sig = np.full(len(pts), float(sig))
    t, P = _fit_ordered(pts, np.ascontiguousarray(sig), knot_spacing)
    return Curve(DEGREE, t, P, start_is_end, end_is_end)


@dataclass(frozen=True)
class FitParams:
    """Fitting and end-classification settings."""

    knot_spacing_m: float = KNOT_SPACING_M
    grazing_angle: float = math.radians(25.0)  # [rad] a farther-neighbour end whose surface meets
    # the beam at less than this is a silhouette: keeps ≥ 97 % of pillar (r 0.15-1 m) ends out while
    # a wall end is cut only when seen more than ~60° off its normal
    round_turn: float = math.radians(90.0)  # [rad] a corner-free run turning this much between its
    # ends is a round object, whose farther-neighbour ends are silhouettes; so is one turning
    round_min_turn: float = math.radians(45.0)  # [rad] at least this much ...
    round_radius_m: float = (
        1.0  # [m] ... with a mean radius (length / turn) this tight: pillars and
    )
    # tables (r ≤ 0.5 m in the worlds) pass, a 2 m-radius curved wall does not


def _end_tangents(rows: list[list[float]]) -> tuple[tuple[float, float], tuple[float, float]]:
    """Unit tangents at the start and end of a clamped spline, its control points as `rows` (n
    [x, y] [m]): along P_1 - P_0 and P_n - P_(n-1) (Python floats: numpy's per-row calls cost ~1 µs
    each, for the same IEEE operations)."""
    (x0, y0), (x1, y1) = rows[0], rows[1]
    (x2, y2), (x3, y3) = rows[-2], rows[-1]
    ax, ay = x1 - x0, y1 - y0
    bx, by = x3 - x2, y3 - y2
    na = max(math.hypot(ax, ay), 1e-12)
    nb = max(math.hypot(bx, by), 1e-12)
    return (ax / na, ay / na), (bx / nb, by / nb)


def _turn(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Signed angle [rad] from direction a to direction b."""
    return math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])


def end_kinds(
    run: Run,
    curve: Curve,
    params: FitParams | None = None,
    turn: float | None = None,
    length: float | None = None,
) -> tuple[EndKind, EndKind]:
    """The run's end kinds with OBJECT_END turned GRAZING where the fitted surface runs along the
    beam (a silhouette), or where the run is round (`FitParams`): `turn` [rad] and `length` [m]
    default to the curve's own (end tangent to end tangent, end to end along the control polygon)."""
    p = FitParams() if params is None else params
    rows = curve.control_points.tolist()
    tangents = _end_tangents(rows)
    if turn is None:
        turn = _turn(*tangents)
    if length is None:
        length = curve.polygon_length
    k0, k1 = _grazing_ends(
        (run.start_kind, run.end_kind), rows, tangents, run.laser_origin.tolist(), turn, length, p
    )
    return EndKind(k0), EndKind(k1)


def _grazing_ends(
    kinds: tuple[int, int],
    rows: list[list[float]],
    tangents: tuple[tuple[float, float], tuple[float, float]],
    origin: list[float],
    turn: float,
    length: float,
    p: FitParams,
) -> tuple[int, int]:
    """`end_kinds` of a curve given as its control points' `rows` and end `tangents`, the
    laser at `origin` [m]: the `EndKind` values `kinds` with OBJECT_END turned GRAZING."""
    bend = abs(turn)
    round_run = bend >= p.round_turn or (
        bend >= p.round_min_turn and length <= p.round_radius_m * bend
    )
    sin_grazing = math.sin(p.grazing_angle)
    out = list(kinds)
    for e, (end, tan) in enumerate(((rows[0], tangents[0]), (rows[-1], tangents[1]))):
        if out[e] != EndKind.OBJECT_END:
            continue
        bx, by = end[0] - origin[0], end[1] - origin[1]
        if (
            round_run
            or abs(tan[0] * by - tan[1] * bx) / max(math.hypot(bx, by), 1e-9) < sin_grazing
        ):
            out[e] = EndKind.GRAZING
    return out[0], out[1]


def fit_run(run: Run, params: FitParams | None = None, turn: float | None = None) -> Curve:
    """The curve of one segmented run, flagged real at its OBJECT_END / CORNER ends (`end_kinds`;
    `turn` as there)."""
    p = FitParams() if params is None else params
    curve = fit_points(run.points, run.sigma, knot_spacing=p.knot_spacing_m)
    k0, k1 = end_kinds(run, curve, p, turn)
    return curve.with_ends(k0.is_real, k1.is_real)


def _rough_chains(kinds: list[list[int]], beams: list[list[int]]) -> list[list[int]]:
    """Indices of runs (their [start, end] kinds and [first, last] beams) grouped into chains
    joined by rough corners (one surface, split)."""
    chains: list[list[int]] = []
    for i, (k, b) in enumerate(zip(kinds, beams)):
        joined = (
            chains
            and k[0] == EndKind.ROUGH_CORNER
            and kinds[chains[-1][-1]][1] == EndKind.ROUGH_CORNER
            and beams[chains[-1][-1]][1] + 2 == b[0]
        )
        if joined:
            chains[-1].append(i)
        else:
            chains.append([i])
    return chains


def extract_curves(
    scan: Scan,
    pose: Pose | None = None,
    segmentation: SegmentationParams | None = None,
    fit: FitParams | None = None,
) -> list[Curve]:
    """Segment `scan` and fit one curve per run: robot frame, or the frame `pose` is given in.

    Runs joined by rough corners are judged round or not together (a tight arc split where it
    could not be told from a corner is still round)."""
    p = FitParams() if fit is None else fit
    runs = segment_arrays(scan, segmentation)
    fits = _fit_runs(runs.points, runs.sigma, runs.offsets, p.knot_spacing_m)
    rows = [P.tolist() for _, P, _ in fits]
    tangents = [_end_tangents(r) for r in rows]
    turns = [_turn(t0, t1) for t0, t1 in tangents]
    lengths = [float(sides.sum()) for _, _, sides in fits]  # as Curve.polygon_length sums them
    kinds = runs.kinds.tolist()
    origin = runs.laser_origin.tolist()
    out: list[Curve] = []
    for chain in _rough_chains(kinds, runs.beams.tolist()):
        turn = 0.0
        length = 0.0
        prev = None
        for i in chain:  # the pieces' own turns and the turns at the joints between them
            t0, t1 = tangents[i]
            turn += turns[i] + (0.0 if prev is None else _turn(prev, t0))
            length += lengths[i]
            prev = t1
        joined = len(chain) > 1
        for i in chain:
            k0, k1 = _grazing_ends(
                kinds[i],
                rows[i],
                tangents[i],
                origin,
                turn if joined else turns[i],
                length if joined else lengths[i],
                p,
            )
            t, P, _ = fits[i]
            out.append(Curve.fitted(DEGREE, t, P, lengths[i], k0 in REAL_ENDS, k1 in REAL_ENDS))
    if pose is None:
        return out
    return [c.transformed(pose) for c in out]
