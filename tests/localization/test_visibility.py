"""Map agreement: the beam of each map sample found from a regular angle grid or an explicit one."""

from __future__ import annotations

import numpy as np
from localization_helpers import map_from_scan

from bsplam.geometry.se2 import Pose
from bsplam.localization.localizer import MapView
from bsplam.localization.visibility import map_agreement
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
