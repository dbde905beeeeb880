"""`align_graphs` (paper eq. 3-5): recovers a rigid transform, and moving both point sets by the
same rigid motion conjugates the answer."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bsplam.geometry.alignment import align_graphs
from bsplam.geometry.se2 import Pose

_pose = st.builds(
    Pose,
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.floats(-math.pi, math.pi),
)


def _points(seed: int, n: int) -> np.ndarray:
    """n landmarks spread over a room, at least 0.5 m apart (a well-posed alignment)."""
    rng = np.random.default_rng(seed)
    while True:
        P = rng.uniform(-5, 5, (n, 2))
        d = np.hypot(*(P[:, None, :] - P[None, :, :]).transpose(2, 0, 1))
        if np.all(d[np.triu_indices(n, 1)] > 0.5):
            return P


def _close(a: Pose, b: Pose, tol: float = 1e-6) -> bool:
    return (
        math.hypot(a.x - b.x, a.y - b.y) < tol
        and abs(math.remainder(a.theta - b.theta, 2 * math.pi)) < tol
    )


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 10), _pose)
def test_exact_correspondences_give_the_transform(seed, n, T):
    curr = _points(seed, n)
    assert _close(align_graphs(T.transform_points(curr), curr), T)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 10), _pose, _pose)
def test_moving_both_sets_conjugates_the_alignment(seed, n, T, G):
    """With noisy correspondences the answer is not T, but it moves with the frame:
    align(G·ref, G·curr) = G ∘ align(ref, curr) ∘ G⁻¹."""
    rng = np.random.default_rng(seed)
    curr = _points(seed, n)
    ref = T.transform_points(curr) + rng.normal(0, 0.05, curr.shape)
    w = rng.uniform(0.2, 1.0, n)
    base = align_graphs(ref, curr, w)
    moved = align_graphs(G.transform_points(ref), G.transform_points(curr), w)
    assert _close(moved, G.compose(base).compose(G.inverse()), 1e-6)
