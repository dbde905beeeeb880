"""Map agreement: the beam of each map sample found from a regular angle grid or an explicit one;
the map curves a scan sees through."""

from __future__ import annotations

import numpy as np
import pytest
from localization_helpers import map_from_scan

from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.localization.localizer import MapView
from bsplam.localization.visibility import map_agreement, seen_through
from bsplam.mapping.curvemap import CurveMap
from bsplam.scan import Scan
from bsplam.sim.laser import Laser
from bsplam.sim.world import World


def test_an_interlaced_scan_agrees_with_the_map_as_its_regular_twin(
    lirmm: World, lirmm_laser: Laser
) -> None:
    """The same beams listed even ones first (an interlaced log's explicit angles) confirm and
    contradict the same map samples; the truth agrees, a pose 0.3 m off much less."""
    true = lirmm.start
    view = MapView(map_from_scan(lirmm_laser, true).curves)
    scan = lirmm_laser.scan(true, np.random.default_rng(3))
    n = len(scan.ranges)
    order = np.r_[0:n:2, 1:n:2]
    interlaced = Scan(
        scan.ranges[order],
        scan.angle_min,
        scan.angle_increment,
        scan.range_min,
        scan.range_max,
        angles_override=scan.angles[order],
    )
    off = true.compose(Pose(0.3, 0.0, 0.0))
    regular = [map_agreement(scan, p, view.coarse) for p in (true, off)]
    explicit = [map_agreement(interlaced, p, view.coarse) for p in (true, off)]
    assert regular == explicit
    assert regular[0].in_view >= 50 and regular[0].share > 0.95
    assert regular[1].share < regular[0].share - 0.1


def _copy_toward(curve: Curve, laser_xy: np.ndarray, shift: float) -> Curve:
    """`curve` moved `shift` [m] (negative: away) towards the laser along the line from its
    middle: a copy of the wall mapped from a pose that was off."""
    mid = curve.evaluate(0.5 * sum(curve.domain))
    u = (laser_xy - mid) / np.linalg.norm(laser_xy - mid)
    return curve.transformed(Pose(*(shift * u), 0.0))


@pytest.mark.parametrize("heading", [0.0, 1.3, -2.4])
def test_a_copy_of_a_wall_in_front_of_it_is_seen_through_and_nothing_else(
    lirmm: World, lirmm_laser: Laser, heading: float
) -> None:
    """A map of the scan at the truth plus a copy of its longest wall 0.4 m nearer the laser: the
    scan at the truth sees through the copy only (the property holds at any heading); a copy
    0.4 m behind the wall is occluded, no evidence, and stays."""
    true = Pose(lirmm.start.x, lirmm.start.y, heading)
    base = map_from_scan(lirmm_laser, true)
    scan = lirmm_laser.scan(true, np.random.default_rng(7))
    wall = max(base.curves, key=lambda c: c.length)
    assert wall.length > 2.0
    laser = true.compose(scan.laser_pose)
    xy = np.array([laser.x, laser.y])
    assert seen_through(scan, true, base) == []
    for shift, expected_gone in ((0.4, True), (-0.4, False)):
        m = CurveMap.of([*base.curves, _copy_toward(wall, xy, shift)])
        copy_id = m.ids[-1]
        assert seen_through(scan, true, m) == ([copy_id] if expected_gone else [])


def test_the_curves_seen_through_are_removed_and_the_rest_kept(
    lirmm: World, lirmm_laser: Laser
) -> None:
    """`CurveMap.remove` takes out exactly the curves `seen_through` names."""
    true = lirmm.start
    base = map_from_scan(lirmm_laser, true)
    scan = lirmm_laser.scan(true, np.random.default_rng(8))
    laser = true.compose(scan.laser_pose)
    xy = np.array([laser.x, laser.y])
    copies = [_copy_toward(c, xy, 0.5) for c in base.curves if c.length > 1.5]
    m = CurveMap.of([*base.curves, *copies])
    m.remove(seen_through(scan, true, m))
    assert len(m) == len(base)
    assert all(a is b for a, b in zip(m.curves, base.curves))
