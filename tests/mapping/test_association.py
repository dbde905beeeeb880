"""Data association: close + same length over the overlap + agreeing real ends (the paper's tests)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mapping_scenes import Scene, scan_of

from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.mapping.association import (
    AssociationParams,
    CurveSamples,
    ObservedSamples,
    match_pair,
    sample_observed,
)
from bsplam.mapping.curvemap import CurveMap
from bsplam.mapping.fitting import extract_curves, fit_points

# a corridor: walls y = 0 and y = 1 (1 m apart), x in [0, 8], closed at both ends
CORRIDOR = Scene(np.array([[0, 0, 8, 0], [0, 1, 8, 1], [0, 0, 0, 1], [8, 0, 8, 1]], float))
VIEW = Pose(3.0, 0.5, 0.2)
ALONG = [
    Pose(x, 0.5, th) for x, th in ((1.0, 0.0), (3.0, 0.2), (5.0, -0.3), (7.0, 3.0), (1.5, 3.0))
]


def _map_of(scene: Scene, *poses: Pose) -> CurveMap:
    m = CurveMap()
    for pose in poses:
        m.integrate(extract_curves(scan_of(scene, pose), pose))
    return m


def _wall(c: Curve, scene_walls: np.ndarray) -> int:
    """Index of the scene wall a curve lies on."""
    d = [Scene(w[None]).distance(c.sample(0.1)).mean() for w in scene_walls]
    return int(np.argmin(d))


@settings(max_examples=30, deadline=None)
@given(
    dx=st.floats(-0.1, 0.1),
    dy=st.floats(-0.1, 0.1),
    dth=st.floats(-math.radians(3), math.radians(3)),
    seed=st.integers(0, 2**32 - 1),
)
def test_matches_its_own_wall_after_a_10cm_3deg_pose_error(
    dx: float, dy: float, dth: float, seed: int
) -> None:
    cmap = _map_of(CORRIDOR, *ALONG)
    assert len(cmap) == 4  # one curve per wall
    true = Pose(4.0, 0.5, -0.1)
    believed = true.compose(Pose(dx, dy, dth))
    observed = extract_curves(scan_of(CORRIDOR, true, np.random.default_rng(seed)), believed)
    matches = cmap.associate(observed)
    long_walls = {i for i, c in enumerate(observed) if c.length > 1.0}
    matched = {m.observed for m in matches}
    assert long_walls <= matched
    undo = true.compose(believed.inverse())  # believed map frame → true map frame
    for m in matches:  # never the wrong wall: the matched map curve is on the same true wall
        truth = observed[m.observed].transformed(undo)
        assert _wall(cmap.curve(m.map_id), CORRIDOR.segments) == _wall(truth, CORRIDOR.segments)
        # corresponding points: observed samples ↔ their closest map points, ~10 cm apart
        assert len(m.observed_points) == len(m.map_points) >= 3
        gap = np.hypot(*(m.observed_points - m.map_points).T)
        assert gap.max() <= 0.1 + 4.2 * abs(dth) + 0.05
        np.testing.assert_allclose(np.hypot(*m.map_normals.T), 1.0)


def test_parallel_wall_one_metre_away_does_not_match() -> None:
    lower = Scene(CORRIDOR.segments[[0]])  # the map knows only the wall y = 0
    cmap = _map_of(lower, VIEW)
    assert len(cmap) == 1
    upper = Scene(CORRIDOR.segments[[1]])  # what is observed is the wall y = 1
    observed = extract_curves(scan_of(upper, VIEW), VIEW)
    assert observed and cmap.associate(observed) == []
    # ... even with the loosest prediction error it is built for
    shifted = [c.transformed(Pose(0.1, -0.1, 0.0)) for c in observed]
    assert cmap.associate(shifted) == []


def test_each_sample_belongs_to_its_nearest_wall() -> None:
    # two parallel map walls 0.15 m apart (the two faces of a thick wall): an observation of one
    # face matches that face only
    a = fit_points(np.column_stack([np.linspace(0, 3, 100), np.zeros(100)]))
    b = fit_points(np.column_stack([np.linspace(0, 3, 100), np.full(100, 0.15)]))
    cmap = CurveMap()
    cmap.integrate([a])
    cmap.integrate([b])
    assert len(cmap) == 2
    obs = fit_points(np.column_stack([np.linspace(0.5, 2.5, 80), np.full(80, 0.12)]))
    matches = cmap.associate([obs])
    assert [m.map_id for m in matches] == [cmap.ids[1]]


def _segment_curve(x0: float, x1: float, real: tuple[bool, bool], y: float = 0.0) -> Curve:
    pts = np.column_stack([np.linspace(x0, x1, 100), np.full(100, y)])
    return fit_points(pts, 0.01, *real)


def test_real_ends_must_agree() -> None:
    target = CurveSamples.of(_segment_curve(0.0, 3.0, (True, True)))
    p = AssociationParams()
    same = ObservedSamples.of(_segment_curve(0.05, 3.05, (True, True)), p.spacing_m)
    m = match_pair(same, target, p)
    assert m is not None and m.end_pairs.shape == (2, 2, 2)
    np.testing.assert_allclose(m.end_pairs[:, 0], [[0.05, 0.0], [3.05, 0.0]], atol=1e-6)
    # the same line, but its real ends 0.6 m along: another wall of a row (or a bad prediction)
    slid = ObservedSamples.of(_segment_curve(0.6, 3.6, (True, True)), p.spacing_m)
    assert match_pair(slid, target, p) is None
    # cut ends inside the map wall say nothing about where it ends
    cut = ObservedSamples.of(_segment_curve(0.6, 2.4, (False, False)), p.spacing_m)
    m = match_pair(cut, target, p)
    assert m is not None and len(m.end_pairs) == 0
    # ... but no observation runs 0.6 m past the map wall's real end, nor has a real end 0.6 m
    # before the map's: unless integrating, where the union ends at the real end instead
    past = ObservedSamples.of(_segment_curve(0.6, 3.6, (False, False)), p.spacing_m)
    short = ObservedSamples.of(_segment_curve(0.6, 2.4, (True, False)), p.spacing_m)
    lenient = dataclasses.replace(p, strict_ends=False)
    for obs in (past, short):
        assert match_pair(obs, target, p) is None
        assert match_pair(obs, target, lenient) is not None
    # reversed direction: seen from the wall's other side, another surface ...
    rev = ObservedSamples.of(_segment_curve(3.05, 0.05, (True, False)), p.spacing_m)
    assert match_pair(rev, target, p) is None
    # ... unless sides are not told apart: then the observed start pairs with the map's end
    m = match_pair(rev, target, dataclasses.replace(p, same_side=False))
    assert m is not None and m.reversed
    np.testing.assert_allclose(m.end_pairs[0], [[3.05, 0.0], [3.0, 0.0]], atol=1e-3)


def test_lengths_must_agree_over_the_overlap() -> None:
    target = CurveSamples.of(_segment_curve(0.0, 3.0, (False, False)))
    x = np.linspace(0.5, 2.5, 400)
    wavy = fit_points(np.column_stack([x, 0.05 * np.sin(2 * math.pi * x / 0.4)]), 0.001)
    strict = AssociationParams(max_angle=math.radians(60), length_tol_m=0.05, length_tol_rel=0.05)
    # close to the wall (mean 3 cm) and along it, but 15 % longer than its shadow on the wall
    obs = ObservedSamples.of(wavy, strict.spacing_m)
    assert match_pair(obs, target, strict) is None
    loose = dataclasses.replace(strict, length_tol_rel=0.3)
    assert match_pair(obs, target, loose) is not None
    straight = ObservedSamples.of(_segment_curve(0.5, 2.5, (False, False), 0.02), strict.spacing_m)
    assert match_pair(straight, target, strict) is not None


def test_a_corner_neighbour_is_not_an_overlap() -> None:
    # an observed wall ending at a corner does not match the perpendicular wall starting there
    vertical = CurveSamples.of(fit_points(np.column_stack([np.zeros(100), np.linspace(0, 2, 100)])))
    p = AssociationParams()
    horizontal = ObservedSamples.of(_segment_curve(-2.0, 0.0, (False, True)), p.spacing_m)
    assert match_pair(horizontal, vertical, p) is None


@pytest.mark.xfail(
    strict=True,
    reason="known miss (1 noise draw in 400 at zero pose error): the 3.8 m wall is not associated "
    "with its exact map curve; found by hypothesis, not fixed yet",
)
def test_matches_its_own_wall_for_the_known_bad_noise_draw() -> None:
    cmap = _map_of(CORRIDOR, *ALONG)
    true = Pose(4.0, 0.5, -0.1)
    observed = extract_curves(scan_of(CORRIDOR, true, np.random.default_rng(311)), true)
    matched = {m.observed for m in cmap.associate(observed)}
    assert {i for i, c in enumerate(observed) if c.length > 1.0} <= matched


def test_sample_observed_stacks_each_curves_samples_bit_for_bit() -> None:
    """The association's one-call sampling of all observed curves gives, row for row, what
    `ObservedSamples.of` gives curve by curve (arc lengths, points, chord directions)."""
    curves = [c for pose in ALONG[:3] for c in extract_curves(scan_of(CORRIDOR, pose), pose)]
    assert len(curves) >= 3
    p = AssociationParams()
    bounds, s, pts, dirs = sample_observed(curves, p.spacing_m)
    assert bounds[0] == 0 and bounds[-1] == len(s) == len(pts) == len(dirs)
    for k, c in enumerate(curves):
        one = ObservedSamples.of(c, p.spacing_m)
        rows = slice(bounds[k], bounds[k + 1])
        assert np.array_equal(s[rows], one.s)
        assert np.array_equal(pts[rows], one.points)
        assert np.array_equal(dirs[rows], one.tangents)
