"""Rigid alignment of two corresponding point graphs: the paper's eq. 3-5.

Both the localization correction and the kidnap relocalization use it. Points i, j of the complete
graph over N corresponding points give a segment with orientation alpha_ij and midpoint M_ij; each
segment weighs c_ij = its length (short segments' orientations are sensitive to end-point noise).
"""

from __future__ import annotations

import math
from functools import lru_cache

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


def align_graphs(ref: np.ndarray, curr: np.ndarray, weights: np.ndarray | None = None) -> Pose:
    """The transform T with ref ≈ T(curr), from (N, 2) corresponding points, N ≥ 2.

    eq. 3: e_θ* = argmin Σ c_ij (α_ij^ref − (α_ij^curr + e_θ))², solved on the circle (the weighted
    mean direction of the wrapped differences). eq. 4-5: with curr rotated by e_θ*, e_x*, e_y* are the
    c_ij-weighted means of the midpoint differences M_ij^ref − M_ij^curr.
    `weights` (N,) optionally scales each point's segments (c_ij *= w_i w_j), e.g. inlier weights.
    """
    ref = np.asarray(ref, float)
    curr = np.asarray(curr, float)
    if ref.shape != curr.shape or ref.ndim != 2 or len(ref) < 2:
        raise ValueError("align_graphs needs two (N, 2) arrays of corresponding points, N >= 2")
    pairs, a_ref, m_ref, l_ref = complete_graph_segments(ref)
    _, a_cur, m_cur, l_cur = complete_graph_segments(curr)
    c = np.minimum(l_ref, l_cur)
    if weights is not None:
        w = np.asarray(weights, float)
        c = c * w[pairs[:, 0]] * w[pairs[:, 1]]
    if not (c > 0).any():
        raise ValueError("align_graphs: all points coincide; the rotation is unobservable")
    diff = np.mod(a_ref - a_cur + math.pi, 2 * math.pi) - math.pi
    # the arrays' own sum methods: np.sum's arithmetic (the same reduction) without its wrapper
    e_theta = math.atan2(float((c * np.sin(diff)).sum()), float((c * np.cos(diff)).sum()))
    cs, sn = math.cos(e_theta), math.sin(e_theta)
    m_rot = m_cur @ np.array([[cs, sn], [-sn, cs]])
    e_xy = (c[:, None] * (m_ref - m_rot)).sum(axis=0) / c.sum()
    return Pose(float(e_xy[0]), float(e_xy[1]), e_theta)
