"""The `Curve` value type against shapes whose answers are known: an arc's curvature is 1/R with
its turning sign, and the closest point to a point off the arc lies on the radius through it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bsplam.geometry.se2 import Pose
from bsplam.mapping.fitting import fit_points

R = 2.0  # [m] arc radius


def _arc(counter_clockwise: bool) -> np.ndarray:
    """Points every ~1 cm along 90° of a circle of radius R about the origin."""
    a = np.linspace(0.0, math.pi / 2, 315)
    if not counter_clockwise:
        a = a[::-1]
    return R * np.column_stack([np.cos(a), np.sin(a)])


@pytest.mark.parametrize("ccw", [True, False])
def test_an_arcs_curvature_is_one_over_its_radius_with_its_turning_sign(ccw: bool) -> None:
    curve = fit_points(_arc(ccw))
    u0, u1 = curve.domain
    k = curve.curvature(np.linspace(u0, u1, 50)[5:-5])  # away from the clamped ends
    assert np.allclose(k, (1.0 if ccw else -1.0) / R, atol=0.01)


def test_the_closest_point_is_on_the_radius_through_the_point() -> None:
    curve = fit_points(_arc(True))
    ang = np.radians([15.0, 45.0, 70.0])
    for r in (1.2, 2.5, 3.4):  # inside and outside the arc
        P = r * np.column_stack([np.cos(ang), np.sin(ang)])
        u, foot, dist = curve.closest(P)
        assert np.allclose(dist, abs(r - R), atol=1e-3)
        assert np.allclose(foot, R * np.column_stack([np.cos(ang), np.sin(ang)]), atol=1e-3)
        assert np.allclose(curve.evaluate(u), foot, atol=1e-9)


def test_a_rigid_transform_moves_closest_points_and_keeps_curvature() -> None:
    curve = fit_points(_arc(True))
    g = Pose(3.0, -1.0, 0.8)
    moved = curve.transformed(g)
    P = np.array([[1.0, 1.0], [2.5, 0.4], [0.3, 2.9]])
    _, foot, dist = curve.closest(P)
    _, foot_m, dist_m = moved.closest(g.transform_points(P))
    assert np.allclose(dist_m, dist, atol=1e-6)
    assert np.allclose(foot_m, g.transform_points(foot), atol=1e-6)
    u0, u1 = curve.domain
    u = np.linspace(u0, u1, 20)
    assert np.allclose(moved.curvature(u), curve.curvature(u), atol=1e-9)
