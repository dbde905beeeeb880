"""B-spline fitting: least squares as scipy does it, rigid equivariance, accuracy against true walls."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mapping_scenes import LASER, Scene, room_with_pillar, scan_of
from scipy.interpolate import make_lsq_spline

from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.mapping.fitting import (
    DEGREE,
    _basis_rows,
    _residuals,
    chord_parameters,
    extract_curves,
    fit_points,
    fit_run,
    fit_spline,
    spline_points,
)
from bsplam.mapping.segmentation import EndKind, segment_scan
from bsplam.scan import Scan

poses = st.builds(
    Pose,
    st.floats(-5.0, 5.0),
    st.floats(-5.0, 5.0),
    st.floats(-math.pi, math.pi),
)


def _noisy_arc(rng: np.random.Generator, n: int = 120) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    pts = np.column_stack([2.0 * t, 0.5 * np.sin(2.5 * t)])
    return pts + rng.normal(0.0, 0.01, pts.shape)


def test_least_squares_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    pts = _noisy_arc(rng)
    sigma = rng.uniform(0.005, 0.02, len(pts))
    u = chord_parameters(pts)
    t, P = fit_spline(u, pts, sigma, 0.5)
    ref = make_lsq_spline(u, pts, t, k=3, w=1.0 / sigma)
    np.testing.assert_allclose(P, ref.c, atol=1e-9)


@pytest.mark.parametrize("n_spans", [1, 2, 5])
def test_residuals_from_shared_basis_rows_are_the_evaluated_ones(n_spans: int) -> None:
    """The refinement reuses the solve's basis rows for its residuals: the same sums, bit for
    bit, as evaluating the spline afresh at the parameters."""
    rng = np.random.default_rng(n_spans)
    pts = _noisy_arc(rng)
    u = chord_parameters(pts)
    inner = np.sort(rng.uniform(u[0], u[-1], n_spans - 1))
    t = np.concatenate([np.full(DEGREE + 1, u[0]), inner, np.full(DEGREE + 1, u[-1])])
    P = rng.normal(size=(len(t) - DEGREE - 1, 2))
    span, N = _basis_rows(t, u)
    assert np.array_equal(_residuals(span, N, P, pts), spline_points(t, P, u) - pts)


@settings(max_examples=40, deadline=None)
@given(pose=poses, seed=st.integers(0, 2**32 - 1))
def test_fit_of_moved_points_is_the_moved_fit(pose: Pose, seed: int) -> None:
    pts = _noisy_arc(np.random.default_rng(seed))
    a = fit_points(pts, 0.01).transformed(pose)
    b = fit_points(pose.transform_points(pts), 0.01)
    np.testing.assert_allclose(a.knots, b.knots, atol=1e-9)
    u = np.linspace(*a.domain, 50)
    np.testing.assert_allclose(a.evaluate(u), b.evaluate(u), atol=1e-6)


def _moved(scene: Scene, move: Pose) -> Scene:
    return Scene(
        np.hstack(
            [
                move.transform_points(scene.segments[:, :2]),
                move.transform_points(scene.segments[:, 2:]),
            ]
        ),
        np.column_stack([move.transform_points(scene.circles[:, :2]), scene.circles[:, 2]]),
    )


@settings(max_examples=25, deadline=None)
@given(move=poses, seed=st.integers(0, 2**32 - 1))
def test_curves_of_a_rigidly_moved_scene_are_the_moved_curves(move: Pose, seed: int) -> None:
    scene = room_with_pillar()
    view = Pose(-1.0, -0.5, 0.3)
    normal = np.random.default_rng(seed).standard_normal(LASER.n_beams)  # the same noise draw
    scan = scan_of(scene, view, normal=normal)
    scan_moved = scan_of(_moved(scene, move), move.compose(view), normal=normal)
    a = [c.transformed(move) for c in extract_curves(scan, view)]
    b = extract_curves(scan_moved, move.compose(view))
    assert len(a) == len(b) > 0
    for ca, cb in zip(a, b):
        assert (ca.start_is_end, ca.end_is_end) == (cb.start_is_end, cb.end_is_end)
        np.testing.assert_allclose(ca.sample(0.05), cb.sample(0.05), atol=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_scan_curves_are_the_runs_fitted_one_by_one(seed: int) -> None:
    """extract_curves fits all runs in one compiled call and classifies their ends on Python
    floats: the same knots, control points and end flags, bit for bit, as `fit_run` of each run
    (where no rough corner joins runs, which are judged together), and the polygon length it
    caches is the property's own."""
    rng = np.random.default_rng(seed)
    pose = Pose(rng.uniform(-2.0, 2.0), rng.uniform(-1.0, 1.0), rng.uniform(-math.pi, math.pi))
    scan = scan_of(room_with_pillar(), pose, rng)
    runs = segment_scan(scan)
    curves = extract_curves(scan)
    assert len(curves) == len(runs) > 0
    for run, curve in zip(runs, curves):
        alone = fit_run(run)
        assert np.array_equal(curve.knots, alone.knots)
        assert np.array_equal(curve.control_points, alone.control_points)
        if EndKind.ROUGH_CORNER not in (run.start_kind, run.end_kind):
            assert (curve.start_is_end, curve.end_is_end) == (alone.start_is_end, alone.end_is_end)
        fresh = Curve(curve.degree, curve.knots, curve.control_points)
        assert curve.polygon_length == fresh.polygon_length


def test_moved_scene_gives_the_same_ranges() -> None:
    """The premise of the test above: the analytic scan of a moved scene from the moved pose."""
    scene = room_with_pillar()
    move, view = Pose(2.0, -1.0, 0.7), Pose(-1.0, -0.5, 0.3)
    np.testing.assert_allclose(
        scan_of(_moved(scene, move), move.compose(view)).ranges,
        scan_of(scene, view).ranges,
        atol=1e-9,
    )


def test_laser_mount_moves_the_curves() -> None:
    scene = room_with_pillar()
    mount = Pose(0.22, 0.05, 0.1)
    base = scan_of(scene, Pose(-1.0, -0.5, 0.3).compose(mount))
    mounted = Scan(base.ranges, base.angle_min, base.angle_increment, 0.02, 4.0, laser_pose=mount)
    for a, b in zip(extract_curves(base, mount), extract_curves(mounted)):
        np.testing.assert_allclose(a.sample(0.05), b.sample(0.05), atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(-2.5, 2.5),
    y=st.floats(-1.5, 1.5),
    theta=st.floats(-math.pi, math.pi),
    seed=st.integers(0, 2**32 - 1),
)
def test_curves_lie_within_the_noise_of_the_true_walls(
    x: float, y: float, theta: float, seed: int
) -> None:
    scene = room_with_pillar()
    pose = Pose(x, y, theta)
    if np.hypot(x - 1.5, y - 0.5) < 0.6:  # inside / against the pillar
        return
    scan = scan_of(scene, pose, np.random.default_rng(seed))
    runs = segment_scan(scan)
    curves = extract_curves(scan, pose)
    relative = []
    for run, curve in zip(runs, curves):
        d = scene.distance(curve.sample(0.02))
        r = float(np.mean(np.hypot(*run.points.T)))
        sigma = max(LASER.sigma_near, LASER.sigma_rel * r)
        assert math.sqrt(np.mean(d**2)) < 1.5 * sigma, (r, d.max())  # even a 13-point run
        relative.append(d / sigma)
    assert curves and np.mean(np.concatenate(relative)) < 0.4  # least squares averages the noise


def test_straight_wall_is_one_cubic_and_exact() -> None:
    pts = np.column_stack([np.linspace(0.0, 1.0, 80), np.linspace(0.0, 0.3, 80)])
    c = fit_points(pts, 0.01)
    assert len(c.control_points) == 4
    s = c.sample(0.01)
    assert np.abs(s[:, 1] - 0.3 * s[:, 0]).max() < 1e-9
    np.testing.assert_allclose(c.endpoints, pts[[0, -1]], atol=1e-9)
    assert abs(c.length - math.hypot(1.0, 0.3)) < 1e-6


def test_knots_follow_length_and_curvature() -> None:
    long_wall = np.column_stack([np.linspace(0.0, 4.0, 400), np.zeros(400)])
    assert len(fit_points(long_wall).control_points) == 3 + round(4.0 / 0.75)
    # a 0.25 m-radius half circle is 0.79 m long (one span); one cubic misses it by 5 mm, within
    # 1 cm noise but not within 0.5 mm: spans are split until their RMS residual is < 2σ
    a = np.linspace(0.0, math.pi, 300)
    half = np.column_stack([0.25 * np.cos(a), 0.25 * np.sin(a)])
    coarse = fit_points(half, 0.01)
    fine = fit_points(half, 0.0005)
    assert len(coarse.control_points) == 4 < len(fine.control_points)
    err = [np.abs(np.hypot(*c.sample(0.005).T) - 0.25) for c in (coarse, fine)]
    assert err[0].max() > 0.004 and err[1].max() < 0.0025
    assert np.sqrt(np.mean(err[1] ** 2)) < 2 * 0.0005


def test_a_short_noisy_run_is_a_straight_line_not_a_hooked_cubic() -> None:
    rng = np.random.default_rng(4)
    x = np.linspace(0.0, 0.3, 14)  # 14 points at 3.5 m: σ = 3.5 cm
    pts = np.column_stack([x, rng.normal(0.0, 0.035, len(x))])
    c = fit_points(pts, 0.035)
    P = c.control_points
    cross = (P[:, 0] - P[0, 0]) * (P[-1, 1] - P[0, 1]) - (P[:, 1] - P[0, 1]) * (P[-1, 0] - P[0, 0])
    assert np.abs(cross).max() < 1e-12  # collinear control points: a line
    # a well-sampled arc of the same length keeps its curvature
    a = np.linspace(0.0, 1.0, 60)
    arc = fit_points(np.column_stack([0.3 * np.sin(a), 0.3 - 0.3 * np.cos(a)]), 0.005)
    assert np.abs(np.hypot(*(arc.sample(0.01) - [0.0, 0.3]).T) - 0.3).max() < 0.003


@settings(max_examples=25, deadline=None)
@given(poses, st.integers(0, 2**32 - 1))
def test_control_polygon_bounds_the_arc_length_and_moves_rigidly(pose: Pose, seed: int) -> None:
    """A clamped B-spline lies in its control polygon's convex hull piece by piece, so the
    polygon is never shorter than the curve; both lengths are invariant under a rigid motion."""
    curve = fit_points(_noisy_arc(np.random.default_rng(seed)), 0.01)
    moved = curve.transformed(pose)
    assert curve.polygon_length >= curve.length - 1e-9
    assert curve.polygon_length <= 1.05 * curve.length  # a fitted run: within a few %
    assert math.isclose(moved.polygon_length, curve.polygon_length, rel_tol=1e-9)
    assert math.isclose(moved.length, curve.length, rel_tol=1e-6)
    carried = curve.transformed(pose)  # takes the known polygon length along: it must be right
    fresh = Curve(carried.degree, carried.knots, carried.control_points)
    assert math.isclose(carried.polygon_length, fresh.polygon_length, rel_tol=1e-9)


def test_with_ends_changes_the_flags_only() -> None:
    """`with_ends` shares the computed geometry (spline, arc-length table, polygon length, end
    points): the copy must evaluate, measure and end exactly as a curve built afresh."""
    curve = fit_points(_noisy_arc(np.random.default_rng(7)), 0.01)
    _ = curve.length, curve.polygon_length, curve.endpoints  # fill the caches
    flagged = curve.with_ends(True, False)
    fresh = Curve(curve.degree, curve.knots, curve.control_points, True, False)
    assert (flagged.start_is_end, flagged.end_is_end) == (True, False)
    assert (curve.start_is_end, curve.end_is_end) == (False, False)
    u = np.linspace(*fresh.domain, 50)
    assert np.array_equal(flagged.evaluate(u), fresh.evaluate(u))
    assert flagged.length == fresh.length and flagged.polygon_length == fresh.polygon_length
    assert np.array_equal(flagged.endpoints, fresh.endpoints)
