"""PointGrid.nearest: the brute-force nearest point within the gate, from any window, and from
the one window of all the points (`whole`) for queries inside and far outside it."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bsplam.geometry.point_grid import PointGrid, grid_nearest_facing


@settings(max_examples=20, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    gate=st.floats(0.05, 1.5),
    cell=st.floats(0.05, 1.0),
    whole=st.booleans(),
)
def test_nearest_is_the_brute_force_nearest_within_the_gate(
    seed: int, gate: float, cell: float, whole: bool
) -> None:
    rng = np.random.default_rng(seed)
    points = rng.uniform(-20.0, 20.0, (400, 2))
    grid = PointGrid(points, cell, whole)
    # each batch elsewhere, some beyond the points (whole: their window's edge): windows re-bucketed
    for center in rng.uniform(-22.0, 22.0, (4, 2)):
        queries = center + rng.uniform(-3.0, 3.0, (50, 2))
        j = grid.nearest(queries, gate)
        d = np.hypot(*(points[None] - queries[:, None]).transpose(2, 0, 1))
        expect = np.where(d.min(axis=1) < gate, d.argmin(axis=1), -1)
        assert np.array_equal(j, expect)


def test_nearest_of_no_query_is_empty() -> None:
    assert PointGrid(np.zeros((3, 2)), 0.1).nearest(np.zeros((0, 2)), 0.5).shape == (0,)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), gate=st.floats(0.05, 1.0), cell=st.floats(0.05, 0.5))
def test_facing_search_is_the_brute_force_answer_whatever_the_hint(
    seed: int, gate: float, cell: float
) -> None:
    """Among the samples facing the query's normal (|cos| ≥ 0.7; a zero normal: all), the nearest
    within the gate, with no hint, the answer as hint, or any other sample (near, far, or not
    facing) as hint."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-5.0, 5.0, (300, 2))
    angle = rng.uniform(0.0, np.pi, 300)
    normals = np.column_stack([np.cos(angle), np.sin(angle)])
    w = PointGrid(points, cell).window(np.zeros(2), 6.0)
    nrm = np.ascontiguousarray(normals[w.order])
    for q in rng.uniform(-5.0, 5.0, (40, 2)):
        a = rng.uniform(0.0, 2 * np.pi)
        qn = np.zeros(2) if rng.random() < 0.2 else np.array([np.cos(a), np.sin(a)])
        ok = (np.abs(nrm @ qn) >= 0.7) | (not qn.any())
        d = np.where(ok, np.hypot(*(w.points - q).T), np.inf)
        expect = int(d.argmin()) if d.min() < gate else -1
        hints = [-1, max(expect, -1), *rng.integers(0, len(points), 4).tolist()]
        for hint in hints:
            j, d2 = grid_nearest_facing(
                q[0], q[1], qn[0], qn[1], 0.7, nrm, w.points, w.start, w.ox, w.oy, w.cell,
                w.n, w.n, gate, hint,
            )  # fmt: skip
            assert j == expect
            if j >= 0:
                assert d2 == np.sum((w.points[j] - q) ** 2)
