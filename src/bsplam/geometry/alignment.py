"""Rigid alignment of two corresponding point graphs: the paper's eq. 3-5.

Both the localization correction and the kidnap relocalization use it. Points i, j of the complete
graph over N corresponding points give a segment with orientation alpha_ij and midpoint M_ij; each
segment weighs c_ij = its length (short segments' orientations are sensitive to end-point noise).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba
import numpy as np

from bsplam.geometry.se2 import Pose


@lru_cache(maxsize=64)
def _graph_pairs(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The complete graph's index pairs over n points (K, 2) and their columns i, j, read-only:
    `np.triu_indices` costs ~20 µs a call, more than the alignment's arithmetic."""
    i, j = np.triu_indices(n, k=1)
    pairs = np.column_stack([i, j])
    for a in (pairs, i, j):
        a.flags.writeable = False
    return pairs, i, j


def complete_graph_segments(
    pts: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Index pairs (i, j), i < j, with each segment's orientation [rad], midpoint (K, 2), length [m]."""
    pairs, i, j = _graph_pairs(len(pts))
    d = pts[j] - pts[i]
    return (
        pairs,
        np.arctan2(d[:, 1], d[:, 0]),
        0.5 * (pts[i] + pts[j]),
        np.hypot(d[:, 0], d[:, 1]),
    )


@numba.njit(cache=True)
def _align(ref, curr, w):  # noqa: ANN001,ANN202 - compiled arrays
    """eq. 3-5 over the complete graph of ref, curr (N, 2) with point weights w (N,): (e_x, e_y,
    e_θ) and Σ c_ij. Compiled: the numpy form spends ~0.15 ms of a 16-point graph on call overhead."""
    n = ref.shape[0]
    c = np.empty(n * (n - 1) // 2)  # c_ij, in (i, j) order
    ss = 0.0
    sc = 0.0
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            rx, ry = ref[j, 0] - ref[i, 0], ref[j, 1] - ref[i, 1]
            cx, cy = curr[j, 0] - curr[i, 0], curr[j, 1] - curr[i, 1]
            c[k] = min(math.hypot(rx, ry), math.hypot(cx, cy)) * w[i] * w[j]
            d = math.atan2(ry, rx) - math.atan2(cy, cx)  # eq. 3's α_ij^ref − α_ij^curr
            ss += c[k] * math.sin(d)
            sc += c[k] * math.cos(d)
            k += 1
    e_theta = math.atan2(ss, sc)
    cs, sn = math.cos(e_theta), math.sin(e_theta)
    tx = 0.0
    ty = 0.0
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            mx = 0.5 * (curr[i, 0] + curr[j, 0])
            my = 0.5 * (curr[i, 1] + curr[j, 1])
            tx += c[k] * (0.5 * (ref[i, 0] + ref[j, 0]) - (cs * mx - sn * my))  # eq. 4
            ty += c[k] * (0.5 * (ref[i, 1] + ref[j, 1]) - (sn * mx + cs * my))  # eq. 5
            k += 1
    total = c.sum()
    if total > 0.0:
        tx /= total
        ty /= total
    return tx, ty, e_theta, total


def align_graphs(ref: np.ndarray, curr: np.ndarray, weights: np.ndarray | None = None) -> Pose:
    """The transform T with ref ≈ T(curr), from (N, 2) corresponding points, N ≥ 2.

    eq. 3: e_θ* = argmin Σ c_ij (α_ij^ref − (α_ij^curr + e_θ))², solved on the circle (the weighted
    mean direction of the wrapped differences). eq. 4-5: with curr rotated by e_θ*, e_x*, e_y* are the
    c_ij-weighted means of the midpoint differences M_ij^ref − M_ij^curr.
    `weights` (N,) optionally scales each point's segments (c_ij *= w_i w_j), e.g. inlier weights.
    """
    ref = np.ascontiguousarray(ref, dtype=float)
    curr = np.ascontiguousarray(curr, dtype=float)
    if ref.shape != curr.shape or ref.ndim != 2 or len(ref) < 2:
        raise ValueError("align_graphs needs two (N, 2) arrays of corresponding points, N >= 2")
    w = np.ones(len(ref)) if weights is None else np.ascontiguousarray(weights, dtype=float)
    x, y, theta, total = _align(ref, curr, w)
    if not total > 0.0:
        raise ValueError("align_graphs: all points coincide; the rotation is unobservable")
    return Pose(x, y, theta)
