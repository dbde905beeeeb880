"""The curve index: ring-search nearest samples agree with brute force; end samples are flagged."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bsplam.geometry.bspline_basis import clamped_bspline
from bsplam.geometry.curve import Curve
from bsplam.geometry.point_grid import grid_nearest_facing, grid_nearest_one
from bsplam.localization.curve_index import CurveIndex


def _curves(rng: np.random.Generator, n: int) -> list[Curve]:
    out = []
    for _ in range(n):
        spline = clamped_bspline(rng.uniform(-6.0, 6.0, (5, 2)), 3)
        out.append(Curve(3, spline.t, spline.c, bool(rng.integers(2)), bool(rng.integers(2))))
    return out


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), gate=st.floats(0.05, 1.5))
def test_grid_nearest_is_the_brute_force_nearest_within_the_gate(seed: int, gate: float) -> None:
    rng = np.random.default_rng(seed)
    index = CurveIndex(_curves(rng, 4))
    center = rng.uniform(-2.0, 2.0, 2)
    queries = center + rng.uniform(-3.0, 3.0, (200, 2))
    nrm, pts, start, ox, oy, cell, nx, ny = index.grid(center, 4.5)
    assert len(pts) == len(index)  # the window holds every sample here
    for q in queries:
        j, d2 = grid_nearest_one(q[0], q[1], pts, start, ox, oy, cell, nx, ny, gate)
        d_all = np.hypot(*(pts - q).T)
        if d_all.min() < gate:
            assert j >= 0 and np.sqrt(d2) == pytest.approx(d_all.min(), abs=1e-12)
        else:
            assert j == -1


def test_samples_have_unit_normals_to_the_left_of_the_curve() -> None:
    spline = clamped_bspline(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]), 3)
    index = CurveIndex([Curve(3, spline.t, spline.c)], spacing=0.02)
    assert len(index) == 151  # 3 m every 2 cm, both ends
    assert np.allclose(index.normals, [0.0, 1.0])  # the tangent (1, 0) turned +90°


def test_within_returns_the_samples_of_the_disc() -> None:
    rng = np.random.default_rng(5)
    index = CurveIndex(_curves(rng, 3), spacing=0.1, cell=0.5)
    for center in rng.uniform(-4.0, 4.0, (10, 2)):
        pts, nrm = index.within(center, 2.0)
        expect = np.sum(np.hypot(*(index.points - center).T) <= 2.0)
        assert len(pts) == len(nrm) == expect
        assert np.all(np.hypot(*(pts - center).T) <= 2.0)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), gate=st.floats(0.05, 1.5))
def test_grid_nearest_facing_is_the_brute_force_nearest_facing_sample(
    seed: int, gate: float
) -> None:
    """The ring search's pruning (cells and rings too far to hold a nearer sample) never loses
    the nearest sample whose normal agrees with the query's; a zero normal takes any sample."""
    rng = np.random.default_rng(seed)
    index = CurveIndex(_curves(rng, 4))
    center = rng.uniform(-2.0, 2.0, 2)
    nrm, pts, start, ox, oy, cell, nx, ny = index.grid(center, 4.5)
    min_cos = math.cos(math.radians(45.0))
    for k in range(200):
        q = center + rng.uniform(-3.0, 3.0, 2)
        if k % 3 == 0:  # on a cell corner: the pruning's border case
            q = np.array([ox, oy]) + cell * np.round((q - [ox, oy]) / cell)
        a = rng.uniform(-math.pi, math.pi)
        qn = np.zeros(2) if k % 5 == 0 else np.array([math.cos(a), math.sin(a)])
        j, d2 = grid_nearest_facing(
            q[0], q[1], qn[0], qn[1], min_cos, nrm, pts, start, ox, oy, cell, nx, ny, gate, -1
        )
        d_all = np.hypot(*(pts - q).T)
        if qn.any():
            d_all[np.abs(nrm @ qn) < min_cos] = np.inf
        if d_all.min() < gate:
            assert j >= 0 and np.sqrt(d2) == pytest.approx(d_all.min(), abs=1e-12)
        else:
            assert j == -1
