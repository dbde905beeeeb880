"""PointGrid.nearest: the brute-force nearest point within the gate, from any window, and from
the one window of all the points (`whole`) for queries inside and far outside it."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bsplam.geometry.point_grid import PointGrid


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
