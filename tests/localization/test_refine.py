"""Refinement's observability rule on a long-range laser: the ratio cut-off's lever cap."""

from __future__ import annotations

import numpy as np
import pytest
from scene_helpers import SICK, world_of

from bsplam.geometry.bspline_basis import clamped_uniform_knots
from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose, wrap_angle
from bsplam.localization.curve_index import CurveIndex
from bsplam.localization.refine import DEGENERATE_RATIO, RefineParams, refine
from bsplam.sim.laser import Laser

WALLS = [[-200.0, -1.2, 200.0, -1.2], [-200.0, 1.2, 200.0, 1.2]]  # a 2.4 m corridor along x


def _wall(x1: float, y1: float, x2: float, y2: float) -> Curve:
    """A straight wall as a cubic B-spline (one span)."""
    return Curve(3, clamped_uniform_knots(4, 3), np.linspace([x1, y1], [x2, y2], 4))


def _corridor(g: Pose) -> tuple[list[Curve], Laser]:
    """The corridor's walls as map curves and the laser in it, both moved rigidly by g."""
    ends = [g.transform_points(np.reshape(w, (2, 2))) for w in WALLS]
    walls = [_wall(*a[0], *a[1]) for a in ends]
    return walls, Laser(world_of([[*a[0], *a[1]] for a in ends]), SICK)


@pytest.mark.parametrize("g", [Pose(0.0, 0.0, 0.0), Pose(30.0, -12.0, 2.2)])
@pytest.mark.parametrize("noisy", [False, True])
def test_long_range_corridor_corrects_across_and_keeps_the_prediction_along(
    g: Pose, noisy: bool
) -> None:
    """Far returns give rotation a lever of tens of metres; the cross-corridor direction, seen by
    every beam, must stay observable (uncapped, the 2 % rule left it to the prediction)."""
    walls, laser = _corridor(g)
    true = g.compose(Pose(0.0, 0.3, 0.0))
    scan = laser.scan(true, np.random.default_rng(5) if noisy else None)
    points = scan.points()
    offset = Pose(0.2, -0.1, 0.01)  # robot frame: along, across, turn
    pred = true.compose(offset)
    tracking = RefineParams(degenerate_ratio=DEGENERATE_RATIO)
    ref = refine(points, pred, pred, CurveIndex(walls), tracking)
    assert ref is not None
    e = true.between(ref.pose)
    tol = (0.01, 0.002) if noisy else (1e-4, 1e-5)
    assert abs(e.y) <= tol[0]  # across: corrected
    assert abs(wrap_angle(e.theta)) <= tol[1]
    assert e.x == pytest.approx(offset.x, abs=0.01)  # along: no structure, the prediction
    assert int(ref.observable.sum()) == 2
    # the scene the cap is for: the best (rotation) direction holds > 40× the translations' trace
    assert ref.eigenvalues[-1] > 40 * (ref.hessian[0, 0] + ref.hessian[1, 1])
    uncapped = refine(
        points,
        pred,
        pred,
        CurveIndex(walls),
        RefineParams(degenerate_ratio=DEGENERATE_RATIO, degenerate_lever=1e6),
    )
    assert uncapped is not None
    assert int(uncapped.observable.sum()) == 1  # the old rule: only the rotation
